// Reading and writing the motions that the editing commands work on: BVH, or ASF+AMC
// (the AMC's skeleton given separately), chosen by extension.
#pragma once
#include <memory>
#include <string>

#include "core/skeleton.h"
#include "formats/asf_amc.h"

namespace mocap::edit {

struct MotionFileOptions {
  double units_per_metre = 100.0;  // BVH length unit (100: centimetres)
  char up = 'Y';                   // BVH/ASF up axis; 'Z' keeps the file's axes as they are
  std::string skeleton;            // the ASF of an AMC file
  double amc_fps = 120.0;          // AMC files carry no rate
};

struct MotionFile {
  Skeleton skeleton;
  Motion motion;
  // The ASF an AMC was read with: an AMC output keeps it (bones, dofs, axes, limits)
  // and writes the motion in its dofs. Null for a BVH.
  std::shared_ptr<const AsfSkeleton> asf;
};

// Throws Error naming the file for unreadable input or an unknown extension.
MotionFile ReadMotionFile(const std::string& path, const MotionFileOptions& opt = {});
// Writes a BVH (atomically) with the same units and up axis, or an AMC with its ASF
// beside it: `asf` (the input's, MotionFile::asf) as it is when the skeleton is that
// ASF's, else one made from the skeleton. An AMC of a motion that is not at 120 Hz is
// warned of: AMC files carry no rate.
void WriteMotionFile(const std::string& path, const Skeleton& skel, const Motion& motion,
                     const MotionFileOptions& opt = {}, const AsfSkeleton* asf = nullptr);

}  // namespace mocap::edit
