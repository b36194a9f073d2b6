// Blending and transitions between clips: the second clip is moved on the floor (yaw
// about Z and a translation in the XY plane) so that its root meets the first clip's at
// the start of the blend window, then every joint rotation is slerped with a C1 ease
// curve over the window (positions and 1-/2-axis angles are interpolated as scalars;
// the root's heading as an angle followed through the window, so that clips turning at
// different rates blend without a jump, and its tilt by slerp).
// Optionally the window is time-aligned first (dynamic time warping of the two
// windows' joint positions). The similarity score of a window is the sum, over its
// frames and over every degree of freedom, of the two clips' differences.
#pragma once
#include <Eigen/Core>
#include <string>

#include "core/skeleton.h"
#include "retarget/edit_rotation.h"

namespace mocap::edit {

// The root's channels: three positions and a 3-axis rotation (every BVH/ASF root).
struct RootChannels {
  int pos[3] = {-1, -1, -1};  // indices of the X, Y, Z position channels
  RotationJoint rot;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};
// Throws Error when joint 0 lacks three position channels or a 3-axis rotation.
RootChannels FindRoot(const Skeleton& skel);

// A rigid motion of the floor: p -> Rz(yaw) p + (shift, 0).
struct FloorTransform {
  double yaw = 0;
  Eigen::Vector2d shift = Eigen::Vector2d::Zero();
  Eigen::Vector3d Apply(const Eigen::Vector3d& p) const;
  FloorTransform Then(const FloorTransform& outer) const;  // outer(this(p))
  FloorTransform Inverse() const;
};
// The world root position of a frame.
Eigen::Vector3d RootPosition(const RootChannels& root, const double* frame);
// Moves the root of frames [first, last) by `T`.
void TransformRoot(const RootChannels& root, const FloorTransform& T, Motion* motion, int first,
                   int last);
// The floor transform taking b's root (floor position and heading) onto a's.
FloorTransform AlignRoots(const RootChannels& root, const double* a_frame, const double* b_frame);

// Ease weights: "smooth" 3u^2 - 2u^3 (zero slope at both ends: C1 joins), "linear" u.
double Ease(const std::string& curve, double u);

struct BlendOptions {
  int window = 30;               // frames over which the clips overlap
  bool align_root = true;        // move the second clip onto the first on the floor
  bool time_align = false;       // dynamic time warping of the two windows before blending
  std::string ease = "smooth";   // "smooth" (C1) or "linear" (C0 only)
  bool IsValid(std::string* error) const;
};

struct BlendSimilarity {
  double sum = 0;           // over frames and degrees of freedom: radians + metres
  double rotation_sum = 0;  // of joint rotation differences (geodesic angles), radians
  double position_sum = 0;  // of position channel differences, metres
  double mean_rotation_deg = 0;  // per joint and frame, degrees
};
// Compares a's frames [a0, a0 + len) with b's [b0, b0 + len), b moved onto a at the
// first frame when `align_root`.
BlendSimilarity WindowSimilarity(const Skeleton& skel, const Motion& a, int a0, const Motion& b,
                                 int b0, int len, bool align_root = true);

struct BlendSummary {
  int window = 0;
  int frames_out = 0;
  FloorTransform moved;        // applied to the second clip
  BlendSimilarity similarity;  // of the window, after alignment
  int warp_path_length = 0;    // dynamic time warping path steps (0 without time alignment)
};

// a's frames up to the window, the blended window (a's last `window` frames with b's
// first), then the rest of b. Length a + b - window.
Motion BlendMotions(const Skeleton& skel, const Motion& a, const Motion& b, const BlendOptions& opt,
                    BlendSummary* summary = nullptr);

}  // namespace mocap::edit
