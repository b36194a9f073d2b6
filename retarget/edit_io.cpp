// Motion file input and output for the editing commands.
#include "retarget/edit_io.h"

#include <algorithm>
#include <cctype>
#include <filesystem>

#include "core/error.h"
#include "core/fileio.h"
#include "core/warn.h"
#include "formats/asf_amc.h"
#include "formats/bvh.h"

namespace mocap::edit {

namespace {
// FILE.amc's skeleton by default: FILE.asf.
std::string BesideAsf(const std::string& amc) {
  return std::filesystem::path(amc).replace_extension(".asf").string();
}

std::string Extension(const std::string& path) {
  const auto dot = path.find_last_of('.');
  std::string e = dot == std::string::npos ? "" : path.substr(dot + 1);
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}
}  // namespace

MotionFile ReadMotionFile(const std::string& path, const MotionFileOptions& opt) {
  const std::string ext = Extension(path);
  MotionFile out;
  if (ext == "bvh") {
    BvhOptions b;
    b.file_units_per_metre = opt.units_per_metre;
    b.up = opt.up;
    BvhFile f = ReadBvh(path, b);
    out.skeleton = std::move(f.skeleton);
    out.motion = std::move(f.motion);
  } else if (ext == "amc") {
    const std::string asf_path = opt.skeleton.empty() ? AsfBesideAmc(path) : opt.skeleton;
    if (asf_path.empty() || !std::filesystem::is_regular_file(asf_path))
      throw Error(path + ": an AMC motion needs its ASF skeleton (--skeleton FILE.asf, or " + BesideAsf(path) +
                  ", or the only .asf in its folder)");
    auto asf = std::make_shared<AsfSkeleton>(ReadAsf(asf_path));
    AmcMotion amc = ReadAmc(path, *asf);
    amc.frame_time = 1.0 / opt.amc_fps;
    AsfConvertOptions c;
    c.up = opt.up;
    AsfAmcToMotion(*asf, amc, c, &out.skeleton, &out.motion);
    out.asf = std::move(asf);
  } else {
    throw UsageError(path + ": not a motion file (expected .bvh or .amc)");
  }
  if (out.motion.num_frames < 1) throw Error(path + ": the motion has no frames");
  return out;
}

void WriteMotionFile(const std::string& path, const Skeleton& skel, const Motion& motion,
                     const MotionFileOptions& opt, const AsfSkeleton* keep) {
  const std::string ext = Extension(path);
  if (ext == "amc") {
    // The ASF goes beside the AMC; it must not replace the one the input was read with.
    const std::string asf_path = BesideAsf(path);
    if (!opt.skeleton.empty() && SamePath(asf_path, opt.skeleton))
      throw UsageError(path + ": its skeleton " + asf_path + " would replace the input's; write the AMC under another name");
    WarnOfAmcRate(path, motion.frame_time);
    AsfConvertOptions c;
    c.up = opt.up;
    AsfSkeleton asf;
    AmcMotion amc;
    if (keep && MotionToAmcOfAsf(*keep, skel, motion, c, &amc)) {
      asf = *keep;
    } else {
      MotionToAsfAmc(skel, motion, c, &asf, &amc);
    }
    WriteAsf(asf_path, asf);
    WriteAmc(path, asf, amc, 10);  // the digits of the BVH output below
    return;
  }
  if (ext != "bvh") throw UsageError(path + ": motions are written as .bvh or .amc (with its .asf beside)");
  BvhWriteOptions w;
  w.file_units_per_metre = opt.units_per_metre;
  w.up = opt.up;
  w.precision = 10;
  WriteBvh(path, skel, motion, w);
}

}  // namespace mocap::edit
