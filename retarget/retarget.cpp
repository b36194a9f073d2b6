// Retargeting (see retarget.h). Rotations go through the world: for a mapped joint,
// W_target = (W_source * W_source_rest^T) * W_target_rest, then each target joint's
// local rotation is W_parent^T * W and is written into its own channel order, chosen
// closest to the previous frame's angles.
#include "retarget/retarget.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "core/error.h"
#include "core/fileio.h"

namespace mocap {

bool RetargetOptions::IsValid(std::string* e) const {
  if (!(root_scale >= 0 && root_scale < 1e3)) return *e = "root scale must be 0..1000 (0: the leg-length ratio)", false;
  return feet.IsValid(e);
}

JointMap ParseJointMap(const std::string& text, const std::string& path) {
  JointMap m;
  std::istringstream in(text);
  std::string line;
  long n = 0;
  std::map<std::string, long> source_line, target_line;  // where each joint was mapped
  while (std::getline(in, line)) {
    ++n;
    if (n == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // UTF-8 byte order mark
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::string a, b, extra;
    if (!(ls >> a)) continue;
    if (!(ls >> b) || (ls >> extra)) throw Error(AtLine(path, n) + "expected 'source_joint target_joint'");
    // One joint mapped twice would leave which rotation wins to the order of the lines.
    if (const auto it = source_line.find(a); it != source_line.end())
      throw Error(AtLine(path, n) + "source joint '" + a + "' is mapped already (line " + std::to_string(it->second) + ")");
    if (const auto it = target_line.find(b); it != target_line.end())
      throw Error(AtLine(path, n) + "target joint '" + b + "' is mapped already (line " + std::to_string(it->second) + ")");
    source_line[a] = n;
    target_line[b] = n;
    m.pairs.push_back({a, b});
  }
  if (m.pairs.empty()) throw Error(path + ": the joint map is empty");
  return m;
}

JointMap ReadJointMap(const std::string& path) { return ParseJointMap(ReadFile(path), path); }

JointMap SameNameJointMap(const Skeleton& a, const Skeleton& b) {
  JointMap m;
  for (const Joint& j : a.joints)
    if (!j.end_site && b.Find(j.name) >= 0) m.pairs.push_back({j.name, j.name});
  return m;
}

double LegLength(const Skeleton& s, const FootOptions& feet) {
  const FootContactPoints c = FindFootContacts(s, feet);
  std::vector<double> zero(s.num_channels(), 0.0);
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(zero.data(), &T);
  double lowest = 1e300;
  for (const auto& [f, t] : c.feet) lowest = std::min({lowest, T[f].translation().z(), T[t].translation().z()});
  return T[0].translation().z() - lowest;
}

namespace {

// Euler values of R in a joint's rotation channels (two-channel joints drop the third
// axis of the order they start).
void SetJointRotation(const Joint& j, const Eigen::Matrix3d& R, const double* near, double* v) {
  std::vector<int> idx, axes;
  for (size_t c = 0; c < j.channels.size(); ++c)
    if (IsRotation(j.channels[c])) {
      idx.push_back(j.first_channel + static_cast<int>(c));
      axes.push_back(ChannelAxis(j.channels[c]));
    }
  if (axes.empty()) return;
  while (axes.size() < 3) {
    for (int a = 0; a < 3; ++a)
      if (std::find(axes.begin(), axes.end(), a) == axes.end()) {
        axes.push_back(a);
        break;
      }
  }
  EulerOrder order;
  if (!EulerOrderFromAxes(axes[0], axes[1], axes[2], &order)) return;  // repeated axes: left as is
  Eigen::Vector3d prev = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < idx.size(); ++k) prev[k] = near ? near[idx[k]] : 0.0;
  const Eigen::Vector3d e = near ? MatrixToEulerNear(R, order, prev) : MatrixToEuler(R, order);
  for (size_t k = 0; k < idx.size(); ++k) v[idx[k]] = e[k];
}

}  // namespace

Motion Retarget(const Skeleton& src, const Motion& in, const Skeleton& dst, const JointMap& map,
                const RetargetOptions& o, RetargetSummary* summary) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("retarget: " + err);
  if (in.num_channels != src.num_channels()) throw Error("retarget: the motion's channels do not match its skeleton");
  RetargetSummary sum;
  std::vector<int> src_of(dst.num_joints(), -1);
  for (const auto& [a, b] : map.pairs) {
    const int sa = src.Find(a), tb = dst.Find(b);
    if (sa < 0) throw Error("retarget: joint map names '" + a + "', which the source skeleton lacks");
    if (tb < 0) throw Error("retarget: joint map names '" + b + "', which the target skeleton lacks");
    src_of[tb] = sa;
  }
  if (src_of[0] < 0) throw Error("retarget: the joint map must map the target's root '" + dst.joints[0].name + "'");
  for (int s : src_of) sum.mapped_joints += s >= 0;
  sum.root_scale = o.root_scale > 0 ? o.root_scale : LegLength(dst, o.feet) / LegLength(src, o.feet);

  std::vector<double> zs(src.num_channels(), 0.0), zt(dst.num_channels(), 0.0);
  std::vector<Eigen::Isometry3d> Ts_rest, Tt_rest, Ts;
  src.ForwardKinematics(zs.data(), &Ts_rest);
  dst.ForwardKinematics(zt.data(), &Tt_rest);
  Motion out;
  out.frame_time = in.frame_time;
  out.Resize(in.num_frames, dst.num_channels());
  std::vector<Eigen::Matrix3d> W(dst.num_joints());
  for (int f = 0; f < in.num_frames; ++f) {
    src.ForwardKinematics(in.frame(f), &Ts);
    double* v = out.frame(f);
    const double* near = f > 0 ? out.frame(f - 1) : nullptr;
    for (int j = 0; j < dst.num_joints(); ++j) {
      const Joint& J = dst.joints[j];
      const Eigen::Matrix3d Wp = J.parent >= 0 ? W[J.parent] : Eigen::Matrix3d::Identity();
      if (src_of[j] >= 0) {
        const int s = src_of[j];
        W[j] = Ts[s].linear() * Ts_rest[s].linear().transpose() * Tt_rest[j].linear();
      } else {
        W[j] = Wp;  // an unmapped joint keeps its rest angles
      }
      if (J.end_site) continue;
      SetJointRotation(J, Wp.transpose() * W[j], near, v);
    }
    // Root path: the source root's displacement from its rest place, scaled.
    const Eigen::Vector3d src_rest = Ts_rest[src_of[0]].translation();
    const Eigen::Vector3d disp = Ts[src_of[0]].translation() - src_rest;
    const Eigen::Vector3d pos = Tt_rest[0].translation() + sum.root_scale * disp;
    const Joint& troot = dst.joints[0];
    // Root position channels hold world position minus the root's offset.
    for (size_t c = 0; c < troot.channels.size(); ++c)
      if (!IsRotation(troot.channels[c]))
        v[troot.first_channel + c] = pos[ChannelAxis(troot.channels[c])] - troot.offset[ChannelAxis(troot.channels[c])];
  }
  if (o.lock_feet) {
    // Plants found on the source, feet matched through the map.
    const FootContactPoints cs = FindFootContacts(src, o.feet);
    FootOptions tf = o.feet;
    tf.feet.clear();
    for (const auto& [foot, toe] : cs.feet) {
      int tfoot = -1, ttoe = -1;
      for (int j = 0; j < dst.num_joints(); ++j) {
        if (src_of[j] == foot) tfoot = j;
        if (src_of[j] == toe) ttoe = j;
      }
      if (tfoot < 0) throw Error("retarget: the source foot '" + src.joints[foot].name +
                                 "' is not mapped (map it, or give --no-lock-feet)");
      if (ttoe < 0) {
        const auto kids = dst.Children(tfoot);
        if (kids.empty()) throw Error("retarget: the target foot '" + dst.joints[tfoot].name + "' has no toe");
        ttoe = kids[0];
      }
      tf.feet.push_back({dst.joints[tfoot].name, dst.joints[ttoe].name});
    }
    FootOptions sf = o.feet;
    const std::vector<FootPlant> plants = DetectFootPlants(src, in, sf);
    out = LockFeet(dst, out, tf, &sum.feet, plants);
  }
  if (summary) *summary = sum;
  return out;
}

}  // namespace mocap
