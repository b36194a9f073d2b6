// Forward kinematics with per-channel world axes and pivots (see kinematics.h).
#include "retarget/kinematics.h"

#include <algorithm>

namespace mocap {

KinematicModel::KinematicModel(const Skeleton& skel) : skel_(skel) {
  const int J = skel_.num_joints();
  chain_channels_.resize(J);
  chain_joints_.resize(J);
  is_rotation_.assign(skel_.num_channels(), 0);
  joint_of_channel_.assign(skel_.num_channels(), -1);
  for (int j = 0; j < J; ++j) {
    const Joint& jt = skel_.joints[j];
    if (jt.parent >= 0) {
      chain_channels_[j] = chain_channels_[jt.parent];
      chain_joints_[j] = chain_joints_[jt.parent];
    }
    chain_joints_[j].push_back(j);
    for (size_t c = 0; c < jt.channels.size(); ++c) {
      const int idx = jt.first_channel + static_cast<int>(c);
      chain_channels_[j].push_back(idx);
      is_rotation_[idx] = IsRotation(jt.channels[c]) ? 1 : 0;
      joint_of_channel_[idx] = j;
    }
    std::sort(chain_channels_[j].begin(), chain_channels_[j].end());
  }
}

void KinematicModel::Evaluate(const double* v, PoseState* s,
                              const std::vector<Eigen::Vector3d>* offsets) const {
  const int J = skel_.num_joints();
  s->R.resize(J);
  s->t.resize(J);
  s->R_parent.resize(J);
  s->axis.resize(skel_.num_channels());
  s->pivot.resize(skel_.num_channels());
  for (int j = 0; j < J; ++j) {
    const Joint& jt = skel_.joints[j];
    const Eigen::Matrix3d Rp = jt.parent >= 0 ? s->R[jt.parent] : Eigen::Matrix3d::Identity();
    const Eigen::Vector3d tp = jt.parent >= 0 ? s->t[jt.parent] : Eigen::Vector3d::Zero();
    Eigen::Vector3d local_t = offsets ? (*offsets)[j] : jt.offset;
    for (size_t c = 0; c < jt.channels.size(); ++c)
      if (!IsRotation(jt.channels[c])) local_t[ChannelAxis(jt.channels[c])] += v[jt.first_channel + c];
    const Eigen::Vector3d origin = Rp * local_t + tp;
    Eigen::Matrix3d R = Rp;
    for (size_t c = 0; c < jt.channels.size(); ++c) {
      const int idx = jt.first_channel + static_cast<int>(c);
      const int a = ChannelAxis(jt.channels[c]);
      if (IsRotation(jt.channels[c])) {
        // The axis of this channel in the world is the current (partial) rotation's column.
        s->axis[idx] = R.col(a);
        s->pivot[idx] = origin;
        R = R * AxisRotation(a, v[idx]);
      } else {
        s->axis[idx] = Rp.col(a);
        s->pivot[idx] = origin;
      }
    }
    s->R_parent[j] = Rp;
    s->R[j] = R;
    s->t[j] = origin;
  }
}

void KinematicModel::PointJacobian(const PoseState& s, const BodyPoint& p, const Eigen::Vector3d& w,
                                   Eigen::Matrix<double, 3, Eigen::Dynamic>* J) const {
  const std::vector<int>& ch = chain_channels_[p.joint];
  J->resize(3, static_cast<Eigen::Index>(ch.size()));
  for (size_t k = 0; k < ch.size(); ++k) {
    const int c = ch[k];
    if (is_rotation_[c])
      J->col(k) = s.axis[c].cross(w - s.pivot[c]);
    else
      J->col(k) = s.axis[c];
  }
}

}  // namespace mocap
