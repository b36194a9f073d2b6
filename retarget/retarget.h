// Retargeting a motion onto another skeleton (other limb lengths, other joint names):
// each mapped joint takes the source joint's rotation relative to its rest pose in the
// world (so differently oriented joint frames do not matter, as long as both rest
// poses are the same posture, a T-pose), the root path is scaled by the ratio of leg
// lengths, and the source's foot plants are held on the target by leg IK that stays as
// close to the transferred angles as the contacts allow.
#pragma once
#include <string>
#include <utility>
#include <vector>

#include "core/skeleton.h"
#include "retarget/foot.h"

namespace mocap {

// Source joint name -> target joint name.
struct JointMap {
  std::vector<std::pair<std::string, std::string>> pairs;
};
// A text file, one "source target" pair per line; '#' starts a comment.
JointMap ReadJointMap(const std::string& path);
JointMap ParseJointMap(const std::string& text, const std::string& path_for_errors);
// Joints with the same name in both.
JointMap SameNameJointMap(const Skeleton& source, const Skeleton& target);

struct RetargetOptions {
  double root_scale = 0;     // scale of the root path; 0: target / source leg length
  bool lock_feet = true;     // hold the source's foot plants on the target
  FootOptions feet;          // contact detection (on the source) and locking
  bool IsValid(std::string* error) const;
};

struct RetargetSummary {
  double root_scale = 1;
  int mapped_joints = 0;
  FootLockSummary feet;      // plants and skate, measured on the target
};

Motion Retarget(const Skeleton& source, const Motion& motion, const Skeleton& target,
                const JointMap& map, const RetargetOptions& opt, RetargetSummary* summary = nullptr);

// The rest-pose height of the root above the lowest foot contact point.
double LegLength(const Skeleton& skel, const FootOptions& feet);

}  // namespace mocap
