// Clips on one skeleton: re-resting a source on the target's rest posture, then the
// suite's retargeting.
#include "retarget/graph_clips.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>

#include "core/error.h"
#include "core/rotation.h"

namespace mocap::graph {

bool SameSkeleton(const Skeleton& a, const Skeleton& b) {
  constexpr double kOffsetTolM = 1e-3;  // bone lengths and directions agree to 1 mm
  if (a.num_joints() != b.num_joints() || a.num_channels() != b.num_channels()) return false;
  for (int j = 0; j < a.num_joints(); ++j) {
    const Joint &x = a.joints[j], &y = b.joints[j];
    if (x.name != y.name || x.parent != y.parent || x.channels != y.channels || x.end_site != y.end_site) return false;
    if ((x.offset - y.offset).norm() > kOffsetTolM) return false;
  }
  return true;
}

namespace {

// The rotation that best turns the unit vectors `from` onto `to` (one pair: the
// smallest such rotation; more: least squares, Kabsch).
Eigen::Matrix3d BestTurn(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to) {
  if (from.size() == 1) return Eigen::Quaterniond::FromTwoVectors(from[0], to[0]).toRotationMatrix();
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < from.size(); ++i) H += from[i] * to[i].transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixV() * D * svd.matrixU().transpose();
}

bool IsDescendant(const Skeleton& s, int j, int ancestor) {
  for (int p = s.joints[j].parent; p >= 0; p = s.joints[p].parent)
    if (p == ancestor) return true;
  return false;
}

}  // namespace

void RestOnTarget(const Skeleton& src, const Motion& motion, const Skeleton& dst, const JointMap& map,
                  Skeleton* rested, Motion* rested_motion) {
  if (motion.num_channels != src.num_channels()) throw Error("re-rest: the motion's channels do not match its skeleton");
  std::vector<int> dst_of(src.num_joints(), -1), src_of(dst.num_joints(), -1);
  for (const auto& [a, b] : map.pairs) {
    const int s = src.Find(a), t = dst.Find(b);
    if (s < 0) throw Error("re-rest: the joint map names '" + a + "', which the source skeleton lacks");
    if (t < 0) throw Error("re-rest: the joint map names '" + b + "', which the target skeleton lacks");
    dst_of[s] = t;
    src_of[t] = s;
  }
  std::vector<double> zs(src.num_channels(), 0.0), zt(dst.num_channels(), 0.0);
  std::vector<Eigen::Isometry3d> Ps, Pt;
  src.ForwardKinematics(zs.data(), &Ps);
  dst.ForwardKinematics(zt.data(), &Pt);

  // G[j]: the world rotation of source joint j in the pose that puts the source in the
  // target's rest posture (the source's rest has identity world rotations).
  std::vector<Eigen::Matrix3d> G(src.num_joints(), Eigen::Matrix3d::Identity());
  for (int j = 0; j < src.num_joints(); ++j) {
    const int p = src.joints[j].parent;
    const Eigen::Matrix3d Gp = p >= 0 ? G[p] : Eigen::Matrix3d::Identity();
    G[j] = Gp;
    const int t = dst_of[j];
    if (t < 0 || src.joints[j].end_site) continue;
    // The target joint's bones to mapped children, and the source's to the same joints
    // (unmapped joints between them turn with j).
    std::vector<Eigen::Vector3d> from, to;
    for (int tc : dst.Children(t)) {
      const int sc = src_of[tc];
      if (sc < 0 || !IsDescendant(src, sc, j)) continue;
      const Eigen::Vector3d us = Gp * (Ps[sc].translation() - Ps[j].translation());
      const Eigen::Vector3d ut = Pt[tc].translation() - Pt[t].translation();
      if (us.norm() < 1e-6 || ut.norm() < 1e-6) continue;
      from.push_back(us.normalized());
      to.push_back(ut.normalized());
    }
    if (from.empty()) continue;
    if (p < 0) {
      // The root only turns about the vertical, to face the target's way: its bones (to
      // the hips and the spine) differ between skeletons, and tilting it would tilt the
      // target's pelvis.
      double cross = 0, dot = 0;
      for (size_t i = 0; i < from.size(); ++i) {
        cross += from[i].x() * to[i].y() - from[i].y() * to[i].x();
        dot += from[i].x() * to[i].x() + from[i].y() * to[i].y();
      }
      G[j] = Eigen::AngleAxisd(std::atan2(cross, dot), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    } else {
      G[j] = BestTurn(from, to) * Gp;
    }
  }

  // The re-rested skeleton: bones as they lie in that pose, three rotation channels each.
  Skeleton out;
  for (int j = 0; j < src.num_joints(); ++j) {
    const Joint& J = src.joints[j];
    Joint n;
    n.name = J.name;
    n.parent = J.parent;
    n.end_site = J.end_site;
    n.offset = J.parent >= 0 ? Eigen::Vector3d(G[J.parent] * J.offset) : J.offset;
    if (!J.end_site) {
      bool moves = J.parent < 0;
      for (Channel c : J.channels) moves |= !IsRotation(c);
      if (moves) n.channels = {Channel::kXpos, Channel::kYpos, Channel::kZpos};
      n.channels.insert(n.channels.end(), {Channel::kZrot, Channel::kYrot, Channel::kXrot});
    }
    out.Add(std::move(n));
  }
  out.Finalize();

  // The motion on it: world rotations W' = W G^T keep every bone's world vector
  // (W' G o = W o), and positions carry over (turned into the parent's new frame).
  Motion m;
  m.frame_time = motion.frame_time;
  m.Resize(motion.num_frames, out.num_channels());
  std::vector<Eigen::Isometry3d> W;
  std::vector<Eigen::Matrix3d> Wn(src.num_joints());
  for (int f = 0; f < motion.num_frames; ++f) {
    const double* in = motion.frame(f);
    double* v = m.frame(f);
    const double* prev = f > 0 ? m.frame(f - 1) : nullptr;
    src.ForwardKinematics(in, &W);
    for (int j = 0; j < src.num_joints(); ++j) {
      const Joint &J = src.joints[j], &N = out.joints[j];
      Wn[j] = W[j].linear() * G[j].transpose();
      if (J.end_site) continue;
      int c = N.first_channel;
      if (N.channels.size() == 6) {
        Eigen::Vector3d pos = Eigen::Vector3d::Zero();
        for (size_t k = 0; k < J.channels.size(); ++k)
          if (!IsRotation(J.channels[k])) pos[ChannelAxis(J.channels[k])] += in[J.first_channel + k];
        if (J.parent >= 0) pos = G[J.parent] * pos;
        for (int a = 0; a < 3; ++a) v[c++] = pos[a];
      }
      const Eigen::Matrix3d L = J.parent >= 0 ? Eigen::Matrix3d(Wn[J.parent].transpose() * Wn[j]) : Wn[j];
      const Eigen::Vector3d e = prev ? MatrixToEulerNear(L, EulerOrder::kZYX, Eigen::Vector3d(prev[c], prev[c + 1], prev[c + 2]))
                                     : MatrixToEuler(L, EulerOrder::kZYX);
      for (int a = 0; a < 3; ++a) v[c + a] = e[a];
    }
  }
  *rested = std::move(out);
  *rested_motion = std::move(m);
}

Motion OntoGraphSkeleton(const Skeleton& target, const Skeleton& source, const Motion& motion, const JointMap& map,
                         const std::string& what, OntoSkeletonSummary* summary) {
  OntoSkeletonSummary s;
  if (SameSkeleton(source, target)) {
    if (summary) *summary = s;
    return motion;
  }
  JointMap m = map;
  if (m.pairs.empty()) {
    m = SameNameJointMap(source, target);
    if (m.pairs.empty())
      throw Error(what + ": its skeleton differs from the one it is put on (the graph's, or the first clip's) and shares no joint names with it (give a joint map, or retarget it first: mocap retarget --map)");
  }
  try {
    Skeleton rested;
    Motion rested_motion;
    RestOnTarget(source, motion, target, m, &rested, &rested_motion);
    // Foot plants are held when both skeletons have feet to find (joints named *Foot).
    RetargetOptions ro;
    try {
      FindFootContacts(rested, ro.feet);
      FindFootContacts(target, ro.feet);
    } catch (const Error&) {
      ro.lock_feet = false;
    }
    RetargetSummary r;
    Motion out = Retarget(rested, rested_motion, target, m, ro, &r);
    s.retargeted = true;
    s.mapped_joints = r.mapped_joints;
    s.root_scale = r.root_scale;
    if (summary) *summary = s;
    return out;
  } catch (const Error& e) {
    throw Error(what + ": put on the other skeleton: " + e.what());
  }
}

}  // namespace mocap::graph
