// Rotation-correct building blocks of motion editing: quaternion log/exp/slerp, the
// split of a motion's channels into rotations (joints with three distinct rotation
// axes, handled as quaternions) and scalars (positions and 1- or 2-axis rotations),
// Euler unrolling, and the "unrolled rotation signal" that lets linear filters act on
// rotations.
//
// The unrolled signal of a rotation track q_0..q_{n-1} is W_0 = 0,
// W_{i+1} = W_i + log(q_i^-1 q_{i+1}): the sum of the body-frame angular displacements
// (Lee and Shin 2002). A linear filter F with unit DC gain applied to W gives the
// rotations q'_i = q_i exp(F(W)_i - W_i): exactly the scalar filter for a rotation about
// a fixed axis, exact for constant angular velocity under any symmetric filter, free of
// q/-q and Euler wraps, and the identity when F is.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <vector>

#include "core/skeleton.h"

namespace mocap::edit {

// Rotation vector (angle * axis, angle in [0, pi]) of a unit quaternion.
Eigen::Vector3d QuatLog(const Eigen::Quaterniond& q);
// Unit quaternion of a rotation vector.
Eigen::Quaterniond QuatExp(const Eigen::Vector3d& v);
// Shortest-path spherical interpolation, t in [0, 1].
Eigen::Quaterniond Slerp(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b, double t);
// The angle (radians) of the rotation's twist about the world Z axis (its heading
// change), from the swing-twist decomposition.
double YawOf(const Eigen::Quaterniond& q);
// Rotation about Z by `yaw`.
Eigen::Quaterniond YawRotation(double yaw);

// A joint whose rotation channels are three distinct axes: edited as a quaternion.
struct RotationJoint {
  int joint = -1;
  std::array<int, 3> channel{};  // indices into a frame's values, in the joint's order
  EulerOrder order = EulerOrder::kXYZ;
};

// How a skeleton's channels are edited.
struct ChannelLayout {
  std::vector<RotationJoint> rotations;  // 3-axis rotation joints
  std::vector<int> scalars;              // every other channel
  std::vector<char> scalar_is_angle;     // per scalar: a rotation channel (unwrapped by 2 pi)
  int root_rotation = -1;                // index in rotations of the root joint, -1 if none
  int num_signals() const { return static_cast<int>(scalars.size() + 3 * rotations.size()); }
};
ChannelLayout LayoutOf(const Skeleton& skel);

// The local rotation of a rotation joint in one frame.
Eigen::Quaterniond JointQuat(const RotationJoint& r, const double* frame);
// Writes `q` into the joint's channels as the Euler angles closest to `near` (radians,
// the joint's three channel values of a neighbouring frame): no 359 -> 0 jumps.
void SetJointQuat(const RotationJoint& r, const Eigen::Quaterniond& q, const double* near,
                  double* frame);
// The value of `x` shifted by a multiple of 2 pi to lie within pi of `ref`.
double UnwrapNear(double x, double ref);

// A motion as linear signals (see the file comment).
struct MotionSignals {
  ChannelLayout layout;
  int frames = 0;
  // frames x num_signals: the scalars (angles unwrapped), then W (3 columns) for each
  // rotation joint.
  Eigen::MatrixXd x;
  std::vector<Eigen::Quaterniond> q;  // frames x rotations, row-major: the joint rotations
  const Eigen::Quaterniond& quat(int f, int r) const {
    return q[size_t(f) * layout.rotations.size() + r];
  }
  int rotation_column(int r) const { return static_cast<int>(layout.scalars.size()) + 3 * r; }
};
MotionSignals ToSignals(const Skeleton& skel, const Motion& motion);
// The motion whose signals are `x` (same frames as `s`): scalars as given, rotations as
// q_i exp(x_i - W_i) in each input frame's own Euler solution, then unrolled (no wraps).
// `like` (the input) gives the frame time and any channel not in the layout.
Motion FromSignals(const MotionSignals& s, const Eigen::MatrixXd& x, const Motion& like);

struct UnrollSummary {
  int values_changed = 0;  // joint-frames (or single angles) that were rewritten
  double largest_jump_removed = 0;  // radians: the largest frame-to-frame jump before
};
// Rewrites every rotation channel so that it is continuous from frame to frame: angles
// are shifted by multiples of 2 pi towards the previous frame's, and a 3-axis joint
// takes the other Euler solution only where its decomposition flipped (a jump over
// 90 deg that the other solution halves). Rotations do not change.
UnrollSummary UnrollEuler(const Skeleton& skel, Motion* motion);
UnrollSummary UnrollEulerLayout(const ChannelLayout& layout, Motion* motion);

}  // namespace mocap::edit
