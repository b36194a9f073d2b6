// Skeleton bookkeeping and forward kinematics.
#include "core/skeleton.h"

#include <cctype>
#include <set>

#include "core/error.h"

namespace mocap {

namespace {
constexpr const char* kChannelNames[] = {"Xposition", "Yposition", "Zposition",
                                         "Xrotation", "Yrotation", "Zrotation"};
bool IEquals(const std::string& a, const char* b) {
  size_t n = 0;
  for (; b[n]; ++n) {
    if (n >= a.size() || std::tolower(static_cast<unsigned char>(a[n])) !=
                             std::tolower(static_cast<unsigned char>(b[n])))
      return false;
  }
  return n == a.size();
}
}  // namespace

std::string ChannelName(Channel c) { return kChannelNames[static_cast<int>(c)]; }

bool ParseChannelName(const std::string& s, Channel* c) {
  for (int i = 0; i < 6; ++i) {
    if (IEquals(s, kChannelNames[i])) {
      *c = static_cast<Channel>(i);
      return true;
    }
  }
  return false;
}

int Skeleton::Find(const std::string& name) const {
  for (size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == name && !joints[i].end_site) return static_cast<int>(i);
  return -1;
}

int Skeleton::Add(Joint j) {
  j.first_channel = num_channels_;
  num_channels_ += static_cast<int>(j.channels.size());
  joints.push_back(std::move(j));
  return static_cast<int>(joints.size()) - 1;
}

void Skeleton::Finalize() {
  num_channels_ = 0;
  for (size_t i = 0; i < joints.size(); ++i) {
    Joint& j = joints[i];
    if (j.parent >= static_cast<int>(i))
      throw Error("skeleton: joint '" + j.name + "' comes before its parent");
    if (j.parent >= 0 && joints[j.parent].end_site)
      throw Error("skeleton: joint '" + j.name + "' has an end site as parent");
    if (!j.limits.empty() && j.limits.size() != j.channels.size())
      throw Error("skeleton: joint '" + j.name + "' has limits for a different channel count");
    j.first_channel = num_channels_;
    num_channels_ += static_cast<int>(j.channels.size());
  }
}

std::vector<int> Skeleton::Children(int p) const {
  std::vector<int> c;
  for (size_t i = 0; i < joints.size(); ++i)
    if (joints[i].parent == p) c.push_back(static_cast<int>(i));
  return c;
}

void Skeleton::ForwardKinematics(const double* values,
                                 std::vector<Eigen::Isometry3d>* world) const {
  std::vector<Eigen::Matrix3d> R;
  std::vector<Eigen::Vector3d> t;
  ForwardKinematicsT(values, &R, &t);
  world->resize(joints.size());
  for (size_t j = 0; j < joints.size(); ++j) {
    (*world)[j].linear() = R[j];
    (*world)[j].translation() = t[j];
    (*world)[j].makeAffine();
  }
}

Eigen::Matrix3d Skeleton::LocalRotation(int j, const double* values) const {
  const Joint& J = joints[j];
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  for (size_t c = 0; c < J.channels.size(); ++c)
    if (IsRotation(J.channels[c]))
      R = R * AxisRotation(ChannelAxis(J.channels[c]), values[J.first_channel + c]);
  return R;
}

}  // namespace mocap

namespace mocap {

AxisMap AxisMap::Inverse() const {
  AxisMap inv;
  for (int i = 0; i < 3; ++i) {
    inv.src[src[i]] = i;
    inv.sign[src[i]] = sign[i];
  }
  return inv;
}

void ChangeAxes(const AxisMap& map, double s, Skeleton* skel, Motion* motion) {
  const AxisMap inv = map.Inverse();  // for old axis a: new axis inv.src[a], sign inv.sign[a]
  for (Joint& j : skel->joints) {
    j.offset = map.Apply(j.offset) * s;
    for (size_t c = 0; c < j.channels.size(); ++c) {
      const int a = ChannelAxis(j.channels[c]);
      const int na = inv.src[a];
      const double sg = inv.sign[a];
      const bool rot = IsRotation(j.channels[c]);
      j.channels[c] = static_cast<Channel>((rot ? 3 : 0) + na);
      for (int f = 0; motion && f < motion->num_frames; ++f) {
        double& v = motion->frame(f)[j.first_channel + c];
        v = rot ? sg * v : sg * v * s;
      }
      if (!j.limits.empty() && sg < 0) j.limits[c] = {-j.limits[c].second, -j.limits[c].first};
    }
  }
}

void ReorderRotations(EulerOrder order, Skeleton* skel, Motion* motion) {
  Skeleton out = *skel;
  const auto axes = EulerAxes(order);
  for (Joint& j : out.joints) {
    int nrot = 0;
    std::vector<Channel> ch;
    for (Channel c : j.channels)
      if (!IsRotation(c)) ch.push_back(c); else ++nrot;
    if (nrot > 0)
      for (int a : axes) ch.push_back(static_cast<Channel>(3 + a));
    j.channels = ch;
    j.limits.clear();
  }
  out.Finalize();
  Motion m = *motion;
  m.Resize(motion->num_frames, out.num_channels());
  for (size_t ji = 0; ji < out.joints.size(); ++ji) {
    const Joint& src = skel->joints[ji];
    const Joint& dst = out.joints[ji];
    Eigen::Vector3d prev = Eigen::Vector3d::Zero();
    for (int f = 0; f < motion->num_frames; ++f) {
      const double* in = motion->frame(f);
      double* o = m.frame(f);
      int k = 0;
      for (size_t c = 0; c < src.channels.size(); ++c)
        if (!IsRotation(src.channels[c])) o[dst.first_channel + k++] = in[src.first_channel + c];
      if (k < static_cast<int>(dst.channels.size())) {
        const Eigen::Matrix3d R = skel->LocalRotation(static_cast<int>(ji), in);
        const Eigen::Vector3d e = f == 0 ? MatrixToEuler(R, order) : MatrixToEulerNear(R, order, prev);
        prev = e;
        for (int i = 0; i < 3; ++i) o[dst.first_channel + k + i] = e[i];
      }
    }
  }
  *skel = out;
  *motion = m;
}

}  // namespace mocap
