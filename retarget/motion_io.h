// Writing and reading solved motions by extension: BVH (chosen units, up axis and
// rotation order) and ASF/AMC (the .asf written beside the .amc).
#pragma once
#include <string>

#include "formats/asf_amc.h"
#include "formats/bvh.h"

namespace mocap {

struct MotionWriteOptions {
  BvhWriteOptions bvh;     // units, up axis, order for .bvh
  AsfConvertOptions asf;   // up axis for .asf/.amc
};
// From command-line words: units "cm" (mm, m, in or a number per metre), up 'Y'/'Z',
// order "" (keep) or an Euler order such as "ZXY". Throws UsageError on a bad one.
MotionWriteOptions ParseMotionWriteOptions(const std::string& units, char up, const std::string& order);

// .bvh, or .amc (with PATH.asf beside it). Atomic writes.
void WriteMotion(const std::string& path, const Skeleton& skel, const Motion& motion,
                 const MotionWriteOptions& opt = {});
// .bvh (cm, Y up unless told), or .amc with its skeleton `asf` (default: the .amc's
// name with .asf) read with `asf_opt` (its up axis).
void ReadMotion(const std::string& path, Skeleton* skel, Motion* motion, const std::string& asf = "",
                const BvhOptions& bvh = {}, const AsfConvertOptions& asf_opt = {});

}  // namespace mocap
