// Forward kinematics with analytic derivatives, for solvers that need the Jacobian of
// points fixed in segments with respect to the channel values (joint angles, root
// position), and with respect to the bone and point offsets (subject calibration).
//
// A rotation channel turns everything below it about a world axis through its joint's
// origin, so d(point)/d(angle) = axis x (point - joint origin); a position channel moves
// it along its parent's axis. The chain rule over the tree is therefore one cross
// product per (point, ancestor channel): no automatic differentiation, no allocation
// per evaluation once the state is sized.
#pragma once
#include <Eigen/Core>
#include <vector>

#include "core/skeleton.h"

namespace mocap {

// Where a point is: joint index and offset in that joint's frame.
struct BodyPoint {
  int joint = 0;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};

// Everything forward kinematics computes for one frame's values.
struct PoseState {
  std::vector<Eigen::Matrix3d> R;          // per joint: world rotation
  std::vector<Eigen::Vector3d> t;          // per joint: world position of its origin
  std::vector<Eigen::Vector3d> axis;       // per channel: world axis it rotates or moves along
  std::vector<Eigen::Vector3d> pivot;      // per channel: world point a rotation turns about
  std::vector<Eigen::Matrix3d> R_parent;   // per joint: world rotation of its parent (I for a root)
};

class KinematicModel {
 public:
  explicit KinematicModel(const Skeleton& skel);

  const Skeleton& skeleton() const { return skel_; }
  int num_channels() const { return skel_.num_channels(); }
  int num_joints() const { return skel_.num_joints(); }
  // Channels that move joint j's frame: its own and its ancestors', ascending.
  const std::vector<int>& ChainChannels(int j) const { return chain_channels_[j]; }
  // Joints from the root down to j (inclusive).
  const std::vector<int>& ChainJoints(int j) const { return chain_joints_[j]; }
  bool IsRotationChannel(int c) const { return is_rotation_[c] != 0; }
  int JointOfChannel(int c) const { return joint_of_channel_[c]; }

  // Forward kinematics of one frame. `offsets`, when given, replaces every joint's
  // offset (one per joint) — what calibration varies.
  void Evaluate(const double* values, PoseState* state,
                const std::vector<Eigen::Vector3d>* offsets = nullptr) const;

  Eigen::Vector3d Position(const PoseState& s, const BodyPoint& p) const {
    return s.R[p.joint] * p.offset + s.t[p.joint];
  }
  // Jacobian of a point's world position w.r.t. the channels of its chain, as a 3 x k
  // block whose columns follow ChainChannels(p.joint). `world` is the point's position.
  void PointJacobian(const PoseState& s, const BodyPoint& p, const Eigen::Vector3d& world,
                     Eigen::Matrix<double, 3, Eigen::Dynamic>* J) const;

 private:
  Skeleton skel_;
  std::vector<std::vector<int>> chain_channels_, chain_joints_;
  std::vector<char> is_rotation_;
  std::vector<int> joint_of_channel_;
};

}  // namespace mocap
