// Marker sets moved between skeletons, and synthetic takes of any skeleton's motion
// (see marker_transfer.h).
#include "data-synth/marker_transfer.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "data-synth/performer.h"

namespace mocap::synth {

namespace {

using V3 = Eigen::Vector3d;

// Indices of a joint's rotation channels (in channel order) and whether they are three
// distinct axes, so that any rotation can be written in them.
bool FullRotation(const Joint& j, std::vector<int>* idx, EulerOrder* order) {
  idx->clear();
  std::vector<int> axes;
  for (size_t c = 0; c < j.channels.size(); ++c)
    if (IsRotation(j.channels[c])) {
      idx->push_back(j.first_channel + static_cast<int>(c));
      axes.push_back(ChannelAxis(j.channels[c]));
    }
  return axes.size() == 3 && EulerOrderFromAxes(axes[0], axes[1], axes[2], order);
}

// Writes the local rotation L into joint j's rotation channels (three distinct axes),
// the solution nearest `near`'s values of those channels when given.
bool SetLocalRotation(const Skeleton& s, int j, const Eigen::Matrix3d& L, double* v,
                      const double* near = nullptr) {
  std::vector<int> idx;
  EulerOrder order;
  if (!FullRotation(s.joints[j], &idx, &order)) return false;
  const V3 e = near ? MatrixToEulerNear(L, order, V3(near[idx[0]], near[idx[1]], near[idx[2]]))
                    : MatrixToEuler(L, order);
  for (int k = 0; k < 3; ++k) v[idx[k]] = e[k];
  return true;
}

// A joint by name, end sites included (Skeleton::Find leaves them out).
int FindJoint(const Skeleton& s, const std::string& name) {
  for (int j = 0; j < s.num_joints(); ++j)
    if (s.joints[j].name == name) return j;
  return -1;
}

double DistanceToSegment(const V3& p, const V3& a, const V3& b) {
  const V3 d = b - a;
  const double len2 = d.squaredNorm();
  const double t = len2 > 1e-18 ? std::clamp((p - a).dot(d) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * d)).norm();
}

// Body axes of a skeleton at rest from its two hip joints: columns forward, left, up (Z).
Eigen::Matrix3d BodyAxes(const std::vector<Eigen::Isometry3d>& T, int left_hip, int right_hip,
                         const std::string& what) {
  V3 left = T[left_hip].translation() - T[right_hip].translation();
  left.z() = 0;
  if (left.norm() < 1e-6) throw Error(what + ": the hip joints do not lie side by side at rest");
  left.normalize();
  const V3 up = V3::UnitZ();
  Eigen::Matrix3d R;
  R.col(0) = left.cross(up);
  R.col(1) = left;
  R.col(2) = up;
  return R;
}

// How a source segment's rest-pose points land on the target's T-pose.
struct SegmentMap {
  bool axis = false;  // axis scheme, else centroid scheme
  V3 u = V3::UnitZ(), source_mean = V3::Zero(), anchor = V3::Zero();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // Ralign * R0
  double k_axis = 1, k = 1;
  std::vector<std::pair<int, int>> bones;  // (carrier joint, next joint) in the target
  V3 Apply(const V3& o) const {
    if (!axis) return anchor + R * (k * (o - source_mean));
    const double along = o.dot(u);
    return anchor + R * (k_axis * along * u + k * (o - along * u));
  }
};

}  // namespace

std::vector<JointPair> BuiltinToCmuJointMap() {
  std::vector<JointPair> m = {{"Hips", "root"},       {"Spine", "lowerback"},
                              {"Neck", "upperneck"},  {"HeadTop", "head_End"}};
  for (int side = 0; side < 2; ++side) {
    const std::string P = side == 0 ? "Left" : "Right";
    const std::string p = side == 0 ? "l" : "r";
    m.push_back({P + "UpLeg", p + "femur"});
    m.push_back({P + "Leg", p + "tibia"});
    m.push_back({P + "Foot", p + "foot"});
    m.push_back({P + "Toe", p + "toes_End"});
    m.push_back({P + "Arm", p + "humerus"});
    m.push_back({P + "ForeArm", p + "radius"});
    m.push_back({P + "Hand", p + "hand"});  // CMU's wrist bone is the forearm's distal half
    m.push_back({P + "HandEnd", p + "fingers_End"});
  }
  return m;
}

TransferredBody TransferBody(const Skeleton& src, const MarkerSet& markers,
                             const std::vector<BodyCapsule>& capsules, const Skeleton& tgt,
                             const std::vector<JointPair>& map) {
  TransferredBody out;
  out.markerset.name = markers.name;
  const int S = src.num_joints();
  out.joint_of_source.assign(S, -1);
  for (const JointPair& p : map) {
    const int a = FindJoint(src, p.source), b = FindJoint(tgt, p.target);
    if (a < 0) throw Error("joint map: no joint '" + p.source + "' in the source skeleton");
    if (b < 0) throw Error("joint map: no joint '" + p.target + "' in the target skeleton");
    out.joint_of_source[a] = b;
  }
  const int lh = src.Find("LeftUpLeg"), rh = src.Find("RightUpLeg");
  if (lh < 0 || rh < 0 || out.joint_of_source[lh] < 0 || out.joint_of_source[rh] < 0)
    throw Error("joint map: LeftUpLeg and RightUpLeg must be mapped (they give the heading)");

  std::vector<double> zs(src.num_channels(), 0.0), q(tgt.num_channels(), 0.0);
  std::vector<Eigen::Isometry3d> Ps, Pt;
  src.ForwardKinematics(zs.data(), &Ps);
  tgt.ForwardKinematics(q.data(), &Pt);
  const Eigen::Matrix3d R0 = BodyAxes(Pt, out.joint_of_source[lh], out.joint_of_source[rh], "target") *
                             BodyAxes(Ps, lh, rh, "source").transpose();
  out.target_from_source = R0;

  std::vector<std::vector<int>> kids(S);
  for (int j = 0; j < S; ++j)
    for (int c : src.Children(j))
      if (out.joint_of_source[c] >= 0) kids[j].push_back(c);
  auto source_mean = [&](int j) {
    V3 m = V3::Zero();
    double len = 0;
    for (int c : kids[j]) m += src.joints[c].offset / kids[j].size(), len += src.joints[c].offset.norm() / kids[j].size();
    return std::pair{m, len};
  };
  auto target_mean = [&](int j, const std::vector<Eigen::Isometry3d>& P) {
    V3 m = V3::Zero();
    for (int c : kids[j]) m += P[out.joint_of_source[c]].translation() / kids[j].size();
    return m;
  };
  auto uses_axis = [&](int j) {
    const auto [m, len] = source_mean(j);
    return !kids[j].empty() && m.norm() >= 0.3 * len;
  };

  // The T-pose: turn each mapped joint with three rotation channels so its axis points as
  // the source's, parents first (a joint's turn moves everything below it).
  for (int j = 0; j < S; ++j) {
    const int t = out.joint_of_source[j];
    if (t < 0 || !uses_axis(j)) continue;
    tgt.ForwardKinematics(q.data(), &Pt);
    const V3 have = target_mean(j, Pt) - Pt[t].translation();
    if (have.norm() < 1e-9) continue;
    const V3 want = R0 * source_mean(j).first;
    const Eigen::Matrix3d D = Eigen::Quaterniond::FromTwoVectors(have, want).toRotationMatrix();
    const int parent = tgt.joints[t].parent;
    const Eigen::Matrix3d Wp = parent >= 0 ? Eigen::Matrix3d(Pt[parent].linear()) : Eigen::Matrix3d::Identity();
    SetLocalRotation(tgt, t, Wp.transpose() * D * Pt[t].linear(), q.data());
  }
  tgt.ForwardKinematics(q.data(), &Pt);
  out.tpose = q;

  // The overall scale: mapped bones, target T-pose against source rest.
  double ls = 0, lt = 0;
  for (int j = 1; j < S; ++j) {
    const int p = src.joints[j].parent, tj = out.joint_of_source[j];
    if (p < 0 || tj < 0 || out.joint_of_source[p] < 0) continue;
    ls += src.joints[j].offset.norm();
    lt += (Pt[tj].translation() - Pt[out.joint_of_source[p]].translation()).norm();
  }
  if (!(ls > 0 && lt > 0)) throw Error("joint map: no mapped bone to scale by");
  out.scale = lt / ls;

  std::vector<SegmentMap> seg(S);
  for (int j = 0; j < S; ++j) {
    const int t = out.joint_of_source[j];
    if (t < 0) continue;
    SegmentMap& sm = seg[j];
    sm.k = out.scale;
    const auto [m, len] = source_mean(j);
    if (uses_axis(j)) {
      const V3 mt = target_mean(j, Pt) - Pt[t].translation();
      sm.axis = true;
      sm.u = m.normalized();
      sm.k_axis = mt.norm() / m.norm();
      sm.anchor = Pt[t].translation();
      sm.R = Eigen::Quaterniond::FromTwoVectors(R0 * sm.u, mt).toRotationMatrix() * R0;
    } else {
      sm.source_mean = kids[j].empty() ? V3::Zero() : m;
      sm.anchor = kids[j].empty() ? V3(Pt[t].translation()) : target_mean(j, Pt);
      sm.R = R0;
    }
    // The bones a point of this segment may ride: from the mapped joint down to each
    // mapped child.
    for (int c : kids[j]) {
      int k = out.joint_of_source[c];
      while (k != t) {
        const int p = tgt.joints[k].parent;
        if (p < 0)
          throw Error("joint map: '" + tgt.joints[out.joint_of_source[c]].name + "' is not below '" +
                      tgt.joints[t].name + "' in the target");
        if (std::find(sm.bones.begin(), sm.bones.end(), std::pair{p, k}) == sm.bones.end())
          sm.bones.push_back({p, k});
        k = p;
      }
    }
    if (sm.bones.empty()) sm.bones.push_back({t, t});
  }
  // A point of source segment j: its target world position (T-pose) and carrier.
  auto place = [&](int j, const V3& o, const std::string& what) {
    if (out.joint_of_source[j] < 0)
      throw Error("joint map: " + what + " rides '" + src.joints[j].name + "', which is not mapped");
    const V3 p = seg[j].Apply(o);
    int best = seg[j].bones.front().first;
    double bd = 1e300;
    for (auto [a, b] : seg[j].bones) {
      const double d = DistanceToSegment(p, Pt[a].translation(), Pt[b].translation());
      if (d < bd - 1e-12) bd = d, best = a;
    }
    return std::pair{best, V3(Pt[best].inverse() * p)};
  };
  for (const MarkerDef& m : markers.markers) {
    const int j = src.Find(m.segment);
    if (j < 0) throw Error("marker " + m.name + ": no segment '" + m.segment + "' in the source skeleton");
    const auto [c, off] = place(j, m.offset_in_segment, "marker " + m.name);
    out.markerset.markers.push_back({m.name, tgt.joints[c].name, off});
  }
  for (const BodyCapsule& bc : capsules) {
    const int j = src.Find(bc.segment);
    if (j < 0) throw Error("capsule: no segment '" + bc.segment + "' in the source skeleton");
    const auto [ca, a] = place(j, bc.a_in_segment, "a capsule");
    const auto [cb, b] = place(j, bc.b_in_segment, "a capsule");
    out.capsules.push_back({tgt.joints[ca].name, tgt.joints[cb].name, a, b, bc.radius * out.scale});
  }
  return out;
}

std::vector<WorldCapsule> LinkedCapsulesInWorld(const Skeleton& s, const std::vector<LinkedCapsule>& caps,
                                                const double* v) {
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(v, &T);
  std::vector<WorldCapsule> out;
  for (const LinkedCapsule& c : caps) {
    const int a = s.Find(c.segment_a), b = s.Find(c.segment_b);
    if (a < 0 || b < 0) continue;
    out.push_back({T[a] * c.a, T[b] * c.b, c.radius});
  }
  return out;
}

int LeadInFrames(const Motion& m, const LeadInOptions& o) {
  return static_cast<int>(std::lround(o.hold_seconds / m.frame_time)) +
         static_cast<int>(std::lround(o.blend_seconds / m.frame_time));
}

Motion WithTposeLeadIn(const Skeleton& s, const TransferredBody& body, const Motion& motion,
                       const LeadInOptions& o) {
  if (!(o.hold_seconds >= 0 && o.blend_seconds >= 0)) throw UsageError("lead-in: seconds must be >= 0");
  if (motion.num_frames < 1 || motion.num_channels != s.num_channels() ||
      static_cast<int>(body.tpose.size()) != s.num_channels())
    throw Error("lead-in: the motion does not match the skeleton");
  const Joint& root = s.joints[0];
  int pos[3] = {-1, -1, -1};
  for (size_t c = 0; c < root.channels.size(); ++c)
    if (!IsRotation(root.channels[c])) pos[ChannelAxis(root.channels[c])] = root.first_channel + static_cast<int>(c);
  if (pos[0] < 0 || pos[1] < 0 || pos[2] < 0) throw Error("lead-in: the root has no X, Y and Z position channels");
  const double* f0 = motion.frame(0);
  std::vector<Eigen::Isometry3d> T0, Tq;
  s.ForwardKinematics(f0, &T0);

  // The T-pose with the first frame's heading, then re-written near the first frame's
  // angles so that the blend turns the short way.
  std::vector<double> q = body.tpose;
  const V3 fwd_rest = body.target_from_source.col(0);
  const V3 fwd0 = T0[0].linear() * fwd_rest;
  const double yaw = std::atan2(fwd0.y(), fwd0.x()) - std::atan2(fwd_rest.y(), fwd_rest.x());
  const Eigen::Matrix3d Rroot = Eigen::AngleAxisd(yaw, V3::UnitZ()).toRotationMatrix() * s.LocalRotation(0, q.data());
  if (!SetLocalRotation(s, 0, Rroot, q.data(), f0)) throw Error("lead-in: the root has no three rotation channels");
  for (int j = 1; j < s.num_joints(); ++j) SetLocalRotation(s, j, s.LocalRotation(j, q.data()), q.data(), f0);
  for (int a = 0; a < 2; ++a) q[pos[a]] = f0[pos[a]];
  s.ForwardKinematics(q.data(), &Tq);
  double low0 = 1e300, lowq = 1e300;
  for (int j = 0; j < s.num_joints(); ++j) low0 = std::min(low0, T0[j].translation().z()), lowq = std::min(lowq, Tq[j].translation().z());
  q[pos[2]] += low0 - lowq;

  Eigen::Vector2d shift = Eigen::Vector2d::Zero();
  if (o.centre) {
    std::vector<Eigen::Isometry3d> T;
    for (int f = 0; f < motion.num_frames; ++f) {
      s.ForwardKinematics(motion.frame(f), &T);
      shift -= T[0].translation().head<2>() / motion.num_frames;
    }
  }
  const int nh = static_cast<int>(std::lround(o.hold_seconds / motion.frame_time));
  const int nb = static_cast<int>(std::lround(o.blend_seconds / motion.frame_time));
  Motion m;
  m.frame_time = motion.frame_time;
  m.Resize(nh + nb + motion.num_frames, s.num_channels());
  const int n = s.num_channels();
  for (int f = 0; f < m.num_frames; ++f) {
    double* v = m.frame(f);
    if (f < nh) {
      std::copy(q.begin(), q.end(), v);
    } else if (f < nh + nb) {
      const double x = double(f - nh + 1) / (nb + 1), w = x * x * (3 - 2 * x);
      for (int c = 0; c < n; ++c) v[c] = (1 - w) * q[c] + w * f0[c];
    } else {
      std::copy(motion.frame(f - nh - nb), motion.frame(f - nh - nb) + n, v);
    }
    v[pos[0]] += shift.x();
    v[pos[1]] += shift.y();
  }
  return m;
}

SynthTruth MakeTakeTruth(const Skeleton& s, const TransferredBody& body, const Motion& motion,
                         const StudioOptions& rig, const RenderOptions& render) {
  std::string err;
  if (!rig.IsValid(&err) || !render.IsValid(&err)) throw UsageError(err);
  if (motion.num_channels != s.num_channels()) throw Error("take: the motion does not match the skeleton");
  SynthTruth t;
  t.rig = MakeStudioRig(rig);
  t.skeleton = s;
  t.markerset = body.markerset;
  t.motion = motion;
  t.markers = MarkerTrajectoriesOf(s, body.markerset, motion);
  const int F = motion.num_frames;
  t.views.resize(F);
  t.body.resize(F);
  for (int f = 0; f < F; ++f) {
    t.body[f] = LinkedCapsulesInWorld(s, body.capsules, motion.frame(f));
    std::vector<Eigen::Vector3d> pts(t.markers.num_markers());
    for (int k = 0; k < t.markers.num_markers(); ++k) pts[k] = t.markers.at(f, k);
    t.views[f].resize(t.rig.cameras.size());
    for (size_t c = 0; c < t.rig.cameras.size(); ++c) t.views[f][c] = ViewMarkers(t.rig.cameras[c], pts, t.body[f], render);
  }
  return t;
}

}  // namespace mocap::synth
