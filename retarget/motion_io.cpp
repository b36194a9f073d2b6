// Motion files by extension (see motion_io.h).
#include "retarget/motion_io.h"

#include <filesystem>

#include "core/error.h"
#include "formats/convert.h"

namespace mocap {

namespace fs = std::filesystem;


MotionWriteOptions ParseMotionWriteOptions(const std::string& units, char up, const std::string& order) {
  MotionWriteOptions o;
  try {
    o.bvh.file_units_per_metre = ParseUnitsPerMetre(units);
  } catch (const Error& e) {
    throw UsageError(std::string("--units: ") + e.what());
  }
  up = static_cast<char>(std::toupper(static_cast<unsigned char>(up)));
  if (up != 'Y' && up != 'Z') throw UsageError("--up must be Y or Z");
  o.bvh.up = up;
  o.asf.up = up;
  if (!order.empty()) {
    EulerOrder eo;
    if (!ParseEulerOrder(order, &eo)) throw UsageError("--order: '" + order + "' is not an Euler order (XYZ, ZXY, ...)");
    o.bvh.order = eo;
    o.asf.order = eo;
  }
  return o;
}

void WriteMotion(const std::string& path, const Skeleton& skel, const Motion& motion, const MotionWriteOptions& o) {
  const std::string e = LowerExtension(path);
  if (e == ".bvh") return WriteBvh(path, skel, motion, o.bvh);
  if (e == ".amc") {
    AsfSkeleton asf;
    AmcMotion amc;
    MotionToAsfAmc(skel, motion, o.asf, &asf, &amc);
    WriteAsf(fs::path(path).replace_extension(".asf").string(), asf);
    WriteAmc(path, asf, amc);
    return;
  }
  throw UsageError(path + ": unsupported motion file type '" + e + "' (.bvh or .amc)");
}

void ReadMotion(const std::string& path, Skeleton* skel, Motion* motion, const std::string& asf_path,
                const BvhOptions& bvh, const AsfConvertOptions& asf_opt) {
  const std::string e = LowerExtension(path);
  if (e == ".bvh") {
    BvhFile f = ReadBvh(path, bvh);
    *skel = std::move(f.skeleton);
    *motion = std::move(f.motion);
    return;
  }
  if (e == ".amc") {
    const std::string ap = asf_path.empty() ? fs::path(path).replace_extension(".asf").string() : asf_path;
    const AsfSkeleton asf = ReadAsf(ap);
    const AmcMotion amc = ReadAmc(path, asf);
    AsfConvertOptions o;
    o.up = asf_opt.up;
    AsfAmcToMotion(asf, amc, o, skel, motion);
    return;
  }
  throw UsageError(path + ": unsupported motion file type '" + e + "' (.bvh or .amc)");
}

}  // namespace mocap
