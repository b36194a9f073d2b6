// The built-in performer: a skeleton of adult CMU-database proportions carrying the
// 41-marker CMU marker set, and the body's collision capsules used for occlusion.
// World frame Z up; in the rest pose (T-pose) the body faces +X, its left side is +Y.
#pragma once
#include <string>
#include <vector>

#include "core/markerset.h"
#include "core/skeleton.h"

namespace mocap {

// The 41 CMU labels in their customary order (CONTRACT.md).
const std::vector<std::string>& CmuMarkerLabels();

Skeleton BuiltinSkeleton();
MarkerSet BuiltinMarkerSet();

// A capsule between a joint and a point in its frame (usually the child joint).
struct BodyCapsule {
  std::string segment;
  Eigen::Vector3d a_in_segment, b_in_segment;
  double radius;
};
std::vector<BodyCapsule> BuiltinCapsules();

// Height of the root above the floor in the rest pose (feet flat on the floor).
double BuiltinStandingRootHeight();

}  // namespace mocap
