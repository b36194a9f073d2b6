// Reading and writing the motions that the editing commands work on: BVH, or ASF+AMC
// (the AMC's skeleton given separately), chosen by extension.
#pragma once
#include <string>

#include "core/skeleton.h"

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
};

// Throws Error naming the file for unreadable input or an unknown extension.
MotionFile ReadMotionFile(const std::string& path, const MotionFileOptions& opt = {});
// Writes a BVH (atomically) with the same units and up axis.
void WriteMotionFile(const std::string& path, const Skeleton& skel, const Motion& motion,
                     const MotionFileOptions& opt = {});

}  // namespace mocap::edit
