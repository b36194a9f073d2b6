// Subject calibration (see subject.h). The big solve has analytic Jacobians: a marker's
// position is linear in every offset on its chain (d p / d offset_i = the world rotation
// of joint i's parent, d p / d marker offset = its segment's rotation), and its pose
// derivatives are the IK's. Poses are eliminated first (Schur), leaving a small dense
// system over the offsets.
#include "retarget/subject.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/error.h"
#include "retarget/functional.h"
#include "retarget/ik.h"
#include "retarget/kinematics.h"

namespace mocap {

bool SubjectOptions::IsValid(std::string* e) const {
  if (max_frames < 10) return *e = "max frames must be >= 10", false;
  if (!(tpose_seconds >= 0)) return *e = "T-pose seconds must be >= 0", false;
  if (!(marker_prior_m > 0 && bone_prior_m > 0)) return *e = "priors must be positive", false;
  if (!(distance_sigma_m > 0 && functional_sigma_m > 0 && anatomical_sigma_ratio > 0))
    return *e = "sigmas must be positive", false;
  if (!(anchor_radius_m > 0)) return *e = "anchor radius must be positive", false;
  if (!(rest_gauge_sigma_rad >= 0)) return *e = "rest gauge sigma must be >= 0", false;
  if (!(min_score_conditioning >= 0 && max_cluster_rms_m > 0 && max_sphere_error_m > 0))
    return *e = "functional centre checks must be positive", false;
  if (!(robust_scale > 0)) return *e = "robust scale must be positive", false;
  if (max_iterations < 1) return *e = "max iterations must be >= 1", false;
  for (const auto& d : distances)
    if (!(d.distance >= 0)) return *e = "distance for " + d.marker + " must be >= 0", false;
  return true;
}

std::vector<std::pair<std::string, double>> BoneLengths(const Skeleton& s) {
  std::vector<std::pair<std::string, double>> out;
  for (const Joint& j : s.joints)
    if (j.parent >= 0) out.push_back({j.name, j.offset.norm()});
  return out;
}

namespace {

// A point of the body (a marker or a joint centre) observed in one frame.
class PointCost : public ceres::CostFunction {
 public:
  PointCost(const KinematicModel* model, const std::vector<Eigen::Vector3d>* base, int joint,
            bool marker_param, const Eigen::Vector3d& fixed_offset, const Eigen::Vector3d& observed,
            double scale)
      : model_(model), base_(base), joint_(joint), marker_param_(marker_param), fixed_(fixed_offset),
        obs_(observed), scale_(scale) {
    for (int i : model->ChainJoints(joint))
      if (model->skeleton().joints[i].parent >= 0) chain_.push_back(i);
    set_num_residuals(3);
    mutable_parameter_block_sizes()->push_back(model->num_channels());
    for (size_t k = 0; k < chain_.size(); ++k) mutable_parameter_block_sizes()->push_back(3);
    if (marker_param_) mutable_parameter_block_sizes()->push_back(3);
  }
  const std::vector<int>& chain() const { return chain_; }

  bool Evaluate(double const* const* p, double* r, double** J) const override {
    std::vector<Eigen::Vector3d> off = *base_;
    for (size_t k = 0; k < chain_.size(); ++k) off[chain_[k]] = Eigen::Map<const Eigen::Vector3d>(p[1 + k]);
    PoseState s;
    model_->Evaluate(p[0], &s, &off);
    const Eigen::Vector3d o =
        marker_param_ ? Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(p[1 + chain_.size()])) : fixed_;
    const Eigen::Vector3d w = s.R[joint_] * o + s.t[joint_];
    Eigen::Map<Eigen::Vector3d> res(r);
    res = scale_ * (w - obs_);
    if (!J) return true;
    const int n = model_->num_channels();
    if (J[0]) {
      std::fill(J[0], J[0] + 3 * n, 0.0);
      Eigen::Matrix<double, 3, Eigen::Dynamic> Jp;
      model_->PointJacobian(s, {joint_, o}, w, &Jp);
      const auto& ch = model_->ChainChannels(joint_);
      for (size_t k = 0; k < ch.size(); ++k)
        for (int a = 0; a < 3; ++a) J[0][a * n + ch[k]] = scale_ * Jp(a, k);
    }
    for (size_t k = 0; k < chain_.size(); ++k)
      if (J[1 + k]) {
        Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Jo(J[1 + k]);
        Jo = scale_ * s.R_parent[chain_[k]];
      }
    if (marker_param_ && J[1 + chain_.size()]) {
      Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Jm(J[1 + chain_.size()]);
      Jm = scale_ * s.R[joint_];
    }
    return true;
  }

 private:
  const KinematicModel* model_;
  const std::vector<Eigen::Vector3d>* base_;
  int joint_;
  bool marker_param_;
  Eigen::Vector3d fixed_, obs_;
  double scale_;
  std::vector<int> chain_;
};

struct OffsetPrior {
  Eigen::Vector3d o0;
  double inv_sigma;
  template <typename T>
  bool operator()(const T* o, T* r) const {
    for (int a = 0; a < 3; ++a) r[a] = (o[a] - T(o0[a])) * T(inv_sigma);
    return true;
  }
};

// The mean of n offsets = mean (a gauge fixing, stiff).
struct MeanPrior {
  Eigen::Vector3d mean;
  int n;
  double w;
  template <typename T>
  bool operator()(T const* const* o, T* r) const {
    for (int a = 0; a < 3; ++a) {
      T s(0);
      for (int k = 0; k < n; ++k) s += o[k][a];
      r[a] = (s / T(n) - T(mean[a])) * T(w);
    }
    return true;
  }
};

// |marker offset - joint offset| = d (joint a child of the marker's segment).
struct DistancePrior {
  double d, inv_sigma;
  template <typename T>
  bool operator()(const T* m, const T* j, T* r) const {
    using std::sqrt;
    const T dx = m[0] - j[0], dy = m[1] - j[1], dz = m[2] - j[2];
    r[0] = (sqrt(dx * dx + dy * dy + dz * dz + T(1e-18)) - T(d)) * T(inv_sigma);
    return true;
  }
};
// The same for a joint at the segment's own origin: |marker offset| = d.
struct OriginDistancePrior {
  double d, inv_sigma;
  template <typename T>
  bool operator()(const T* m, T* r) const {
    using std::sqrt;
    r[0] = (sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2] + T(1e-18)) - T(d)) * T(inv_sigma);
    return true;
  }
};

// A joint's rest position relative to the mean rest position of the markers around it
// (its anchors: on its parent segment, offsets in the parent's frame, or on its own
// segment, where the joint is the origin) = `target`. All rest frames are parallel (the
// rest pose has zero angles), so the difference is linear in the offsets. Blocks: the
// joint's offset, then the parent-side anchors, then the own-side anchors.
struct AnatomicalPrior {
  Eigen::Vector3d target;
  int n_parent, n_own;
  double w;
  template <typename T>
  bool operator()(T const* const* p, T* r) const {
    const int n = n_parent + n_own;
    for (int a = 0; a < 3; ++a) {
      T s(0);
      for (int k = 0; k < n_parent; ++k) s += p[1 + k][a] - p[0][a];
      for (int k = 0; k < n_own; ++k) s += p[1 + n_parent + k][a];
      r[a] = (s / T(n) - T(target[a])) * T(w);
    }
    return true;
  }
};

// The small rotation that best carries a segment's template points (its markers' and
// child joints' offsets in its frame, `p`) onto the calibrated ones, = 0: with
// q = p + w x p, sum p x q = M w for M = sum (|p|^2 I - p p^T), so w = M^-1 sum p x q,
// linear in the offsets. Holds the segment's frame where the template has it against
// its points, which the markers alone cannot tell from a turned frame.
struct RotationGauge {
  std::vector<Eigen::Vector3d> p;
  Eigen::Matrix3d m_inv;
  double w;
  template <typename T>
  bool operator()(T const* const* q, T* r) const {
    T s[3] = {T(0), T(0), T(0)};
    for (size_t k = 0; k < p.size(); ++k) {
      s[0] += T(p[k].y()) * q[k][2] - T(p[k].z()) * q[k][1];
      s[1] += T(p[k].z()) * q[k][0] - T(p[k].x()) * q[k][2];
      s[2] += T(p[k].x()) * q[k][1] - T(p[k].y()) * q[k][0];
    }
    for (int a = 0; a < 3; ++a) r[a] = T(w) * (T(m_inv(a, 0)) * s[0] + T(m_inv(a, 1)) * s[1] + T(m_inv(a, 2)) * s[2]);
    return true;
  }
};

void ScaleSkeleton(double s, Skeleton* sk, MarkerSet* ms) {
  for (Joint& j : sk->joints) j.offset *= s;
  for (MarkerDef& m : ms->markers) m.offset_in_segment *= s;
}

}  // namespace

Subject CalibrateSubject(const Skeleton& tmpl, const MarkerSet& tms, const MarkerTrajectories& trial,
                         const SubjectOptions& o, SubjectSummary* summary) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("subject calibration: " + err);
  const auto t0 = std::chrono::steady_clock::now();
  SubjectSummary sum;
  Subject out{tmpl, tms};
  std::vector<MarkerBinding> bind = BindMarkers(tmpl, tms, trial);
  if (bind.size() < 6) throw Error("subject calibration: fewer than 6 of the marker set's markers are in the trial");
  const int tpose_frames = std::min(trial.num_frames, static_cast<int>(o.tpose_seconds * trial.fps));

  // 1. Scale: spread of the rest-pose markers against the T-pose's.
  if (o.scale_template && tpose_frames > 0) {
    std::vector<double> zero(tmpl.num_channels(), 0.0);
    std::vector<Eigen::Isometry3d> T;
    tmpl.ForwardKinematics(zero.data(), &T);
    std::vector<Eigen::Vector3d> a, b;
    for (const MarkerBinding& k : bind)
      if (trial.valid(0, k.column)) {
        a.push_back(T[k.joint] * k.offset);
        b.push_back(trial.at(0, k.column));
      }
    if (a.size() >= 4) {
      Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
      for (size_t i = 0; i < a.size(); ++i) ca += a[i], cb += b[i];
      ca /= a.size();
      cb /= b.size();
      double sa = 0, sb = 0;
      for (size_t i = 0; i < a.size(); ++i) sa += (a[i] - ca).squaredNorm(), sb += (b[i] - cb).squaredNorm();
      sum.template_scale = std::sqrt(sb / sa);
      ScaleSkeleton(sum.template_scale, &out.skeleton, &out.markerset);
      bind = BindMarkers(out.skeleton, out.markerset, trial);
    }
  }
  const Skeleton& sk = out.skeleton;
  const int n = sk.num_channels(), J = sk.num_joints();

  // 2. Starting poses.
  IKOptions io;
  const Motion start = SolveIK(sk, out.markerset, trial, io, nullptr);

  // Frames: the T-pose's (a few) and the rest, each with most markers seen.
  std::vector<int> frames, tpose;
  auto enough = [&](int f) {
    int v = 0;
    for (const MarkerBinding& k : bind) v += trial.valid(f, k.column);
    return v >= 0.8 * bind.size();
  };
  for (int k = 0; k < 3 && tpose_frames > 0; ++k) {
    const int f = k * (tpose_frames - 1) / 2;
    if (enough(f) && (tpose.empty() || tpose.back() != f)) tpose.push_back(f);
  }
  // The rest spread evenly over the trial.
  const int rest_begin = tpose_frames;
  const int want = o.max_frames - static_cast<int>(tpose.size());
  const double stride = std::max(1.0, double(trial.num_frames - rest_begin) / want);
  for (double x = rest_begin; x < trial.num_frames; x += stride)
    if (enough(static_cast<int>(x))) frames.push_back(static_cast<int>(x));
  if (frames.size() < 10) throw Error("subject calibration: fewer than 10 usable frames in the trial");

  // 3. Functional joint centres, as world positions per frame.
  std::vector<std::vector<int>> seg_cols(J);
  for (const MarkerBinding& k : bind) seg_cols[k.joint].push_back(k.column);
  struct Functional {
    int joint;
    std::vector<Eigen::Vector3d> world;  // per trial frame (NaN where unknown)
  };
  std::vector<Functional> functional;
  if (o.functional_centres) {
    std::vector<std::vector<Eigen::Isometry3d>> frames_of(J);
    std::vector<std::vector<char>> valid_of(J);
    for (int j = 0; j < J; ++j)
      if (seg_cols[j].size() >= 3) ClusterFrames(trial, seg_cols[j], &frames_of[j], &valid_of[j]);
    // How rigidly each cluster moves: the RMS distance of its markers from their
    // reference shape carried by the cluster's frame.
    std::vector<double> cluster_rms(J, 0.0);
    for (int j = 0; j < J; ++j) {
      if (seg_cols[j].size() < 3) continue;
      int f0 = 0;
      while (f0 < trial.num_frames && !valid_of[j][f0]) ++f0;
      double sq = 0;
      long cnt = 0;
      for (int f = f0; f < trial.num_frames; ++f)
        if (valid_of[j][f])
          for (int col : seg_cols[j]) {
            sq += (frames_of[j][f] * trial.at(f0, col) - trial.at(f, col)).squaredNorm();
            ++cnt;
          }
      cluster_rms[j] = cnt ? std::sqrt(sq / cnt) : 0;
    }
    for (int j = 0; j < J; ++j) {
      const int p = sk.joints[j].parent;
      if (p < 0 || sk.joints[j].end_site) continue;
      const size_t np = seg_cols[p].size(), nj = seg_cols[j].size();
      Functional fn{j, std::vector<Eigen::Vector3d>(trial.num_frames, MissingPoint())};
      SubjectSummary::Centre c{sk.joints[j].name, "", 0, 0};
      if (np >= 3 && nj >= 3) {
        std::vector<char> v(trial.num_frames);
        for (int f = 0; f < trial.num_frames; ++f) v[f] = valid_of[p][f] && valid_of[j][f];
        const CentreEstimate e = ScoreCentre(frames_of[p], frames_of[j], v);
        if (e.frames < 30 || e.rms > 0.005 || e.conditioning < o.min_score_conditioning) continue;
        if (cluster_rms[p] > o.max_cluster_rms_m || cluster_rms[j] > o.max_cluster_rms_m) continue;
        for (int f = 0; f < trial.num_frames; ++f)
          if (v[f]) fn.world[f] = frames_of[p][f] * e.in_parent;
        c.method = "score";
        c.rms_m = e.rms;
        c.frames = e.frames;
      } else if ((np >= 3 && nj >= 1) || (nj >= 3 && np >= 1)) {
        const int fixed = np >= 3 ? p : j, moving = np >= 3 ? j : p;
        std::vector<std::vector<Eigen::Vector3d>> pts;
        for (int col : seg_cols[moving]) {
          std::vector<Eigen::Vector3d> q(trial.num_frames, MissingPoint());
          for (int f = 0; f < trial.num_frames; ++f)
            if (valid_of[fixed][f] && trial.valid(f, col)) q[f] = frames_of[fixed][f].inverse() * trial.at(f, col);
          pts.push_back(std::move(q));
        }
        const CentreEstimate e = SphereCentre(pts);
        if (e.frames < 30 || e.rms > 0.005 || e.conditioning < 1e-3) continue;
        if (cluster_rms[fixed] > o.max_cluster_rms_m || e.standard_error > o.max_sphere_error_m) continue;
        for (int f = 0; f < trial.num_frames; ++f)
          if (valid_of[fixed][f]) fn.world[f] = frames_of[fixed][f] * e.in_parent;
        c.method = "sphere";
        c.rms_m = e.rms;
        c.frames = e.frames;
      } else {
        continue;
      }
      functional.push_back(std::move(fn));
      sum.functional.push_back(c);
    }
  }

  // 4. The joint solve.
  const KinematicModel model(sk);
  std::vector<Eigen::Vector3d> base(J), joint_off(J), marker_off(out.markerset.markers.size());
  for (int j = 0; j < J; ++j) base[j] = joint_off[j] = sk.joints[j].offset;
  for (size_t m = 0; m < marker_off.size(); ++m) marker_off[m] = out.markerset.markers[m].offset_in_segment;
  std::vector<int> all = tpose;
  all.insert(all.end(), frames.begin(), frames.end());
  std::vector<std::vector<double>> pose(all.size());
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  std::vector<int> constant;
  for (int c = 0; c < n; ++c)
    if (model.JointOfChannel(c) != 0) constant.push_back(c);
  auto* ordering = new ceres::ParameterBlockOrdering;
  std::vector<char> joint_used(J, 0), marker_used(marker_off.size(), 0);
  for (size_t i = 0; i < all.size(); ++i) {
    const int f = all[i];
    pose[i].assign(start.frame(f), start.frame(f) + n);
    const bool is_tpose = i < tpose.size();
    if (is_tpose)
      for (int c : constant) pose[i][c] = 0.0;
    for (const MarkerBinding& k : bind) {
      if (!trial.valid(f, k.column)) continue;
      auto* cost = new PointCost(&model, &base, k.joint, true, Eigen::Vector3d::Zero(), trial.at(f, k.column), 1.0);
      std::vector<double*> blocks{pose[i].data()};
      for (int j : cost->chain()) {
        blocks.push_back(joint_off[j].data());
        joint_used[j] = 1;
      }
      blocks.push_back(marker_off[k.marker].data());
      marker_used[k.marker] = 1;
      problem.AddResidualBlock(cost, new ceres::CauchyLoss(o.robust_scale), blocks);
    }
    for (const Functional& fn : functional) {
      if (std::isnan(fn.world[f].x())) continue;
      auto* cost = new PointCost(&model, &base, fn.joint, false, Eigen::Vector3d::Zero(), fn.world[f],
                                 1.0 / o.functional_sigma_m * 0.001);
      std::vector<double*> blocks{pose[i].data()};
      for (int j : cost->chain()) blocks.push_back(joint_off[j].data());
      problem.AddResidualBlock(cost, new ceres::CauchyLoss(0.02 * 0.001 / o.functional_sigma_m), blocks);
    }
    ordering->AddElementToGroup(pose[i].data(), 0);
    if (is_tpose && !constant.empty()) problem.SetManifold(pose[i].data(), new ceres::SubsetManifold(n, constant));
  }
  // Weak priors to the (scaled) template; they only decide what the markers cannot.
  // Residuals are in millimetre-like units (scale 0.001 / sigma) to match the markers'.
  for (int j = 0; j < J; ++j)
    if (joint_used[j]) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<OffsetPrior, 3, 3>(
                                   new OffsetPrior{base[j], 0.001 / o.bone_prior_m}),
                               nullptr, joint_off[j].data());
      ordering->AddElementToGroup(joint_off[j].data(), 1);
    }
  // Where the root's origin sits is a convention markers cannot see (root position,
  // root children and root markers can all shift together): keep the mean of the root's
  // children's offsets where the template has it.
  {
    std::vector<int> kids;
    for (int c : sk.Children(0))
      if (joint_used[c]) kids.push_back(c);
    if (!kids.empty()) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (int c : kids) mean += base[c] / kids.size();
      auto* fn = new ceres::DynamicAutoDiffCostFunction<MeanPrior, 4>(
          new MeanPrior{mean, static_cast<int>(kids.size()), 1.0});
      std::vector<double*> blocks;
      for (int c : kids) {
        fn->AddParameterBlock(3);
        blocks.push_back(joint_off[c].data());
      }
      fn->SetNumResiduals(3);
      problem.AddResidualBlock(fn, nullptr, blocks);
    }
  }
  for (size_t m = 0; m < marker_off.size(); ++m)
    if (marker_used[m]) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<OffsetPrior, 3, 3>(
                                   new OffsetPrior{marker_off[m], 0.001 / o.marker_prior_m}),
                               nullptr, marker_off[m].data());
      ordering->AddElementToGroup(marker_off[m].data(), 1);
    }
  // Marker-to-joint distances: given, or the template's where the joint's parent
  // segment carries too few markers for a functional centre.
  std::vector<MarkerJointDistance> dist = o.distances;
  if (dist.empty()) {
    for (const MarkerDef& m : out.markerset.markers) {
      const int s = sk.Find(m.segment);
      if (s < 0 || seg_cols[s].size() >= 3) continue;
      for (int c : sk.Children(s)) {
        if (sk.joints[c].end_site) continue;
        const double d = (m.offset_in_segment - sk.joints[c].offset).norm();
        if (d < 0.08) dist.push_back({m.name, sk.joints[c].name, d});
      }
    }
  }
  for (const MarkerJointDistance& d : dist) {
    const int mi = out.markerset.Find(d.marker), ji = sk.Find(d.joint);
    if (mi < 0 || ji < 0 || !marker_used[mi]) throw Error("subject calibration: distance " + d.marker + "-" + d.joint + ": no such marker or joint in the trial");
    const int seg = sk.Find(out.markerset.markers[mi].segment);
    if (ji == seg) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<OriginDistancePrior, 1, 3>(
                                   new OriginDistancePrior{d.distance, 0.001 / o.distance_sigma_m}),
                               nullptr, marker_off[mi].data());
    } else if (sk.joints[ji].parent == seg && joint_used[ji]) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<DistancePrior, 1, 3, 3>(
                                   new DistancePrior{d.distance, 0.001 / o.distance_sigma_m}),
                               nullptr, marker_off[mi].data(), joint_off[ji].data());
    } else {
      throw Error("subject calibration: distance " + d.marker + "-" + d.joint +
                  ": the joint is neither the marker's segment nor its child");
    }
  }
  // Anatomical places for the joints the trial leaves without a functional centre (not
  // exercised, or not cleanly): each joint held where the template has it relative to
  // the markers around it, as firmly as one more marker in every frame, so that the
  // marker fit cannot slide it along the directions the motion does not show.
  if (o.anatomical_priors) {
    std::vector<char> has_centre(J, 0);
    for (const Functional& fn : functional) has_centre[fn.joint] = 1;
    // Joints with a measured marker-to-joint distance are held by the measurement (the
    // template's own distances, the default, say no more than the anatomical place).
    std::vector<char> has_distance(J, 0);
    for (const MarkerJointDistance& d : o.distances) has_distance[sk.Find(d.joint)] = 1;
    std::vector<Eigen::Vector3d> rest_joint(J);
    for (int j = 0; j < J; ++j)  // parents come first
      rest_joint[j] = sk.joints[j].offset +
                      (sk.joints[j].parent >= 0 ? rest_joint[sk.joints[j].parent] : Eigen::Vector3d::Zero());
    for (int j = 0; j < J; ++j) {
      const int p = sk.joints[j].parent;
      if (p < 0 || sk.joints[j].end_site || !joint_used[j] || has_centre[j] || has_distance[j]) continue;
      std::vector<int> par, own;
      std::vector<std::pair<double, int>> parent_by_distance;
      for (size_t m = 0; m < marker_off.size(); ++m) {
        if (!marker_used[m]) continue;
        const int seg = sk.Find(out.markerset.markers[m].segment);
        if (seg != p && seg != j) continue;
        const double d = (rest_joint[seg] + marker_off[m] - rest_joint[j]).norm();
        if (d < o.anchor_radius_m) (seg == p ? par : own).push_back(static_cast<int>(m));
        if (seg == p) parent_by_distance.push_back({d, static_cast<int>(m)});
      }
      // No marker over the joint: the parent's two nearest (the lumbar joint from the
      // posterior pelvis markers, the neck from C7 and CLAV).
      if (par.empty() && own.empty()) {
        std::sort(parent_by_distance.begin(), parent_by_distance.end());
        for (size_t k = 0; k < std::min<size_t>(2, parent_by_distance.size()); ++k)
          par.push_back(parent_by_distance[k].second);
      }
      if (par.empty() && own.empty()) continue;
      Eigen::Vector3d target = Eigen::Vector3d::Zero();
      double reach = 0;  // mean distance of the anchors from the joint
      for (int m : par) {
        target += marker_off[m] - sk.joints[j].offset;
        reach += (marker_off[m] - sk.joints[j].offset).norm();
      }
      for (int m : own) {
        target += marker_off[m];
        reach += marker_off[m].norm();
      }
      target /= double(par.size() + own.size());
      reach /= double(par.size() + own.size());
      // The further the markers, the less they say: sigma a share of their distance.
      const double sigma = std::max(o.anatomical_sigma_ratio * reach, 1e-3);
      const double w = 0.001 / sigma * std::sqrt(double(all.size()));
      auto* fn = new ceres::DynamicAutoDiffCostFunction<AnatomicalPrior, 4>(
          new AnatomicalPrior{target, static_cast<int>(par.size()), static_cast<int>(own.size()), w});
      std::vector<double*> blocks{joint_off[j].data()};
      fn->AddParameterBlock(3);
      for (int m : par) fn->AddParameterBlock(3), blocks.push_back(marker_off[m].data());
      for (int m : own) fn->AddParameterBlock(3), blocks.push_back(marker_off[m].data());
      fn->SetNumResiduals(3);
      problem.AddResidualBlock(fn, nullptr, blocks);
      sum.anatomical.push_back(sk.joints[j].name);
    }
  }
  // Without a T-pose nothing in the markers fixes a segment's frame against its offsets
  // (the segment turned one way, its markers and child joints the other, fit the same
  // wherever the joint above it turns about all three axes): each such segment's points
  // are kept unturned against the template's, so that the rest pose keeps the
  // template's bone directions while the offsets still take the subject's shape.
  if (tpose.empty() && o.rest_gauge_sigma_rad > 0) {
    for (int j = 0; j < J; ++j) {
      if (sk.joints[j].end_site) continue;
      int rotations = 0;
      for (Channel c : sk.joints[j].channels) rotations += IsRotation(c);
      if (rotations < 3) continue;
      std::vector<double*> blocks;
      std::vector<Eigen::Vector3d> p;
      for (size_t m = 0; m < marker_off.size(); ++m)
        if (marker_used[m] && sk.Find(out.markerset.markers[m].segment) == j) {
          blocks.push_back(marker_off[m].data());
          p.push_back(marker_off[m]);
        }
      for (int c : sk.Children(j))
        if (joint_used[c]) {
          blocks.push_back(joint_off[c].data());
          p.push_back(base[c]);
        }
      Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
      double scale = 0;
      for (const Eigen::Vector3d& q : p) {
        M += q.squaredNorm() * Eigen::Matrix3d::Identity() - q * q.transpose();
        scale += q.squaredNorm();
      }
      if (p.size() < 2 || scale <= 0) continue;
      // A segment whose points lie on a line (two of them through its origin) cannot
      // show a turn about that line: M is regularised there.
      M += 1e-6 * scale * Eigen::Matrix3d::Identity();
      auto* fn = new ceres::DynamicAutoDiffCostFunction<RotationGauge, 4>(new RotationGauge{
          p, M.inverse(), 0.001 / o.rest_gauge_sigma_rad * std::sqrt(double(all.size()))});
      for (size_t k = 0; k < p.size(); ++k) fn->AddParameterBlock(3);
      fn->SetNumResiduals(3);
      problem.AddResidualBlock(fn, nullptr, blocks);
    }
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;
  so.linear_solver_ordering.reset(ordering);
  so.max_num_iterations = o.max_iterations;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-10;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary cs;
  ceres::Solve(so, &problem, &cs);
  sum.iterations = static_cast<int>(cs.iterations.size());
  sum.converged = cs.termination_type == ceres::CONVERGENCE;

  for (int j = 0; j < J; ++j)
    if (joint_used[j]) out.skeleton.joints[j].offset = joint_off[j];
  for (size_t m = 0; m < marker_off.size(); ++m)
    if (marker_used[m]) out.markerset.markers[m].offset_in_segment = marker_off[m];
  // Marker residual of the fit, unweighted.
  {
    const KinematicModel fitted(out.skeleton);
    PoseState s;
    double sq = 0;
    long cnt = 0;
    for (size_t i = 0; i < all.size(); ++i) {
      fitted.Evaluate(pose[i].data(), &s);
      for (const MarkerBinding& k : bind) {
        if (!trial.valid(all[i], k.column)) continue;
        const Eigen::Vector3d w = s.R[k.joint] * marker_off[k.marker] + s.t[k.joint];
        sq += (w - trial.at(all[i], k.column)).squaredNorm();
        ++cnt;
      }
    }
    sum.rms_residual_m = cnt ? std::sqrt(sq / cnt) : 0;
  }
  sum.frames_used = static_cast<int>(all.size());
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = sum;
  return out;
}

}  // namespace mocap
