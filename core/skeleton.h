// Skeleton (joint hierarchy with offsets and channel lists) and motion (frames of
// channel values), with forward kinematics. Lengths in metres, angles in radians.
// A joint's transform in its parent is
//   parent_from_joint = Translate(offset + position channels) * R(rotation channels),
// with the rotation channels multiplied in the order they are listed (BVH semantics).
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <string>
#include <vector>

#include "core/rate.h"
#include "core/rotation.h"

namespace mocap {

enum class Channel { kXpos, kYpos, kZpos, kXrot, kYrot, kZrot };
std::string ChannelName(Channel c);                    // "Xposition", ..., "Zrotation"
bool ParseChannelName(const std::string& s, Channel* c);  // case-insensitive
inline bool IsRotation(Channel c) { return c >= Channel::kXrot; }
inline int ChannelAxis(Channel c) { return static_cast<int>(c) % 3; }

struct Joint {
  std::string name;
  int parent = -1;                                   // index of the parent, -1 for a root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // in the parent's frame
  std::vector<Channel> channels;
  int first_channel = 0;  // index of channels[0] in a frame's values
  bool end_site = false;  // a BVH End Site: no channels, no children
  // Optional limits per rotation channel (radians), same length as channels when set.
  std::vector<std::pair<double, double>> limits;
};

class Skeleton {
 public:
  std::vector<Joint> joints;  // parents come before their children

  int num_channels() const { return num_channels_; }
  int num_joints() const { return static_cast<int>(joints.size()); }
  int Find(const std::string& name) const;  // -1 if absent
  // Adds a joint and assigns its channel slots; returns its index.
  int Add(Joint j);
  // Recomputes first_channel and checks the hierarchy; throws Error on a bad one.
  void Finalize();
  std::vector<int> Children(int j) const;

  // Transforms of every joint in the world (root's parent frame) for one frame's values.
  void ForwardKinematics(const double* values, std::vector<Eigen::Isometry3d>* world) const;
  template <typename T>
  void ForwardKinematicsT(const T* values,
                          std::vector<Eigen::Matrix<T, 3, 3>>* R_world,
                          std::vector<Eigen::Matrix<T, 3, 1>>* t_world) const;
  // The local rotation of a joint for the given values.
  Eigen::Matrix3d LocalRotation(int j, const double* values) const;

 private:
  int num_channels_ = 0;
};

struct Motion {
  double frame_time = 1.0 / 120.0;  // seconds
  int num_frames = 0;
  int num_channels = 0;
  std::vector<double> values;  // num_frames x num_channels, row-major

  double* frame(int f) { return values.data() + size_t(f) * num_channels; }
  const double* frame(int f) const { return values.data() + size_t(f) * num_channels; }
  void Resize(int frames, int channels) {
    num_frames = frames;
    num_channels = channels;
    values.assign(size_t(frames) * channels, 0.0);
  }
};

// ---- template implementation ----
template <typename T>
void Skeleton::ForwardKinematicsT(const T* values, std::vector<Eigen::Matrix<T, 3, 3>>* Rw,
                                  std::vector<Eigen::Matrix<T, 3, 1>>* tw) const {
  Rw->resize(joints.size());
  tw->resize(joints.size());
  for (size_t j = 0; j < joints.size(); ++j) {
    const Joint& J = joints[j];
    Eigen::Matrix<T, 3, 1> t = J.offset.cast<T>();
    Eigen::Matrix<T, 3, 3> R = Eigen::Matrix<T, 3, 3>::Identity();
    for (size_t c = 0; c < J.channels.size(); ++c) {
      const T& v = values[J.first_channel + c];
      const Channel ch = J.channels[c];
      if (IsRotation(ch)) {
        R = R * AxisRotation(ChannelAxis(ch), v);
      } else {
        t[ChannelAxis(ch)] += v;
      }
    }
    if (J.parent < 0) {
      (*Rw)[j] = R;
      (*tw)[j] = t;
    } else {
      (*Rw)[j] = (*Rw)[J.parent] * R;
      (*tw)[j] = (*Rw)[J.parent] * t + (*tw)[J.parent];
    }
  }
}

}  // namespace mocap

namespace mocap {

// A change of axes x_new[i] = sign[i] * x_old[src[i]] (a signed permutation with
// determinant +1, e.g. Z-up to Y-up: (x, y, z) -> (x, z, -y)), plus a length scale.
// Rewrites channel letters and values exactly: no Euler re-decomposition is needed.
struct AxisMap {
  int src[3] = {0, 1, 2};
  double sign[3] = {1, 1, 1};
  static AxisMap Identity() { return {}; }
  static AxisMap ZupToYup() { return {{0, 2, 1}, {1, 1, -1}}; }
  AxisMap Inverse() const;
  Eigen::Vector3d Apply(const Eigen::Vector3d& v) const {
    return {sign[0] * v[src[0]], sign[1] * v[src[1]], sign[2] * v[src[2]]};
  }
};
void ChangeAxes(const AxisMap& map, double length_scale, Skeleton* skel, Motion* motion);

// Re-expresses every joint's rotation channels in `order` (same rotations, same world
// joint positions); position channels come first. Angles stay continuous across frames.
void ReorderRotations(EulerOrder order, Skeleton* skel, Motion* motion);

}  // namespace mocap
