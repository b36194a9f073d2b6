// Motion file input and output for the editing commands.
#include "retarget/edit_io.h"

#include <algorithm>
#include <cctype>

#include "core/error.h"
#include "formats/asf_amc.h"
#include "formats/bvh.h"

namespace mocap::edit {

namespace {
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
    if (opt.skeleton.empty()) throw Error(path + ": an AMC motion needs its ASF skeleton (--skeleton FILE.asf)");
    const AsfSkeleton asf = ReadAsf(opt.skeleton);
    AmcMotion amc = ReadAmc(path, asf);
    amc.frame_time = 1.0 / opt.amc_fps;
    AsfConvertOptions c;
    c.up = opt.up;
    AsfAmcToMotion(asf, amc, c, &out.skeleton, &out.motion);
  } else {
    throw Error(path + ": not a motion file (expected .bvh or .amc)");
  }
  if (out.motion.num_frames < 1) throw Error(path + ": the motion has no frames");
  return out;
}

void WriteMotionFile(const std::string& path, const Skeleton& skel, const Motion& motion,
                     const MotionFileOptions& opt) {
  if (Extension(path) != "bvh") throw Error(path + ": motions are written as BVH (.bvh)");
  BvhWriteOptions w;
  w.file_units_per_metre = opt.units_per_metre;
  w.up = opt.up;
  w.precision = 10;
  WriteBvh(path, skel, motion, w);
}

}  // namespace mocap::edit
