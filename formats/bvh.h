// BVH (Biovision hierarchy) reading and writing. In memory the skeleton is in metres,
// Z up; a file's units and up axis are given by the options.
#pragma once
#include <optional>
#include <string>

#include "core/skeleton.h"

namespace mocap {

struct BvhOptions {
  double file_units_per_metre = 100.0;  // 100: the file is in centimetres
  char up = 'Y';                        // 'Y' (Blender, MotionBuilder) or 'Z'
};

struct BvhWriteOptions : BvhOptions {
  std::optional<EulerOrder> order;  // re-express every joint's rotations in this order
  int precision = 8;                // significant digits of the motion values
};

struct BvhFile {
  Skeleton skeleton;
  Motion motion;
};

BvhFile ReadBvh(const std::string& path, const BvhOptions& opt = {});
BvhFile ParseBvh(std::string_view text, const std::string& path_for_errors,
                 const BvhOptions& opt = {});
std::string BvhToString(const Skeleton& skel, const Motion& motion, const BvhWriteOptions& opt = {});
void WriteBvh(const std::string& path, const Skeleton& skel, const Motion& motion,
              const BvhWriteOptions& opt = {});

}  // namespace mocap
