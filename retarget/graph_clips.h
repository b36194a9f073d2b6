// Clips of a motion graph on one skeleton. A graph compares and blends poses, so every
// clip must drive the same skeleton; a clip captured on another one (a CMU ASF/AMC take
// next to walks on the built-in performer) is retargeted onto the graph's skeleton
// (retarget/retarget.h) first.
//
// The suite's retargeting carries each joint's rotation relative to its rest pose, so
// both rest poses must be the same posture. They often are not: the CMU ASF rest has the
// legs 20 degrees apart, the built-in performer's hangs them straight down, and two
// skeletons may face different ways at rest. So the source is first re-rested on the
// target's rest posture: each mapped source joint is turned (in the source's rest pose)
// so that its bones point where the target's mapped bones point (the smallest such turn
// for one bone, the least-squares turn for several), unmapped joints move with their
// parent, and the motion is re-expressed on the re-rested skeleton with every world
// joint position unchanged.
#pragma once
#include <string>
#include <vector>

#include "core/skeleton.h"
#include "retarget/retarget.h"

namespace mocap::graph {

// Whether a clip on `a` can be used on `b` as it is: the same joints (names, parents,
// channels) with offsets within 1 mm.
bool SameSkeleton(const Skeleton& a, const Skeleton& b);

// `motion` (on `source`) on a copy of `source` whose rest pose is the target's rest
// posture, as above; `map` pairs source joints with target joints (source -> target
// names). The copy has three rotation channels (Z, Y, X) on every joint and the same
// joint names, so the map still applies to it; world joint positions are unchanged in
// every frame.
void RestOnTarget(const Skeleton& source, const Motion& motion, const Skeleton& target, const JointMap& map,
                  Skeleton* rested, Motion* rested_motion);

struct OntoSkeletonSummary {
  bool retargeted = false;   // false: the clip was already on the graph's skeleton
  int mapped_joints = 0;
  double root_scale = 1;     // of the root path: target / source leg length
};

// A clip put on the graph's skeleton `target`: as it is if SameSkeleton, otherwise
// re-rested (RestOnTarget) and retargeted with Retarget's defaults (foot plants held,
// when both skeletons have joints named *Foot).
// `map` pairs source joints with target joints; empty: joints with the same names.
// Throws Error naming `what` when nothing pairs up.
Motion OntoGraphSkeleton(const Skeleton& target, const Skeleton& source, const Motion& motion,
                         const JointMap& map, const std::string& what, OntoSkeletonSummary* summary = nullptr);

}  // namespace mocap::graph
