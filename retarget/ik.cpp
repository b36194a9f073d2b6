// IK over a take with the analytic frame solver: each frame starts from a
// constant-velocity prediction of the two before it, is pulled gently towards the
// previous pose (the smoothness term), and fits every labelled marker with Cauchy's
// loss so that one wrong marker cannot drag a limb.
#include "retarget/ik.h"

#include <chrono>
#include <cmath>

#include "core/error.h"
#include "reconstruct/label.h"
#include "retarget/frame_solver.h"

namespace mocap {

bool IKOptions::IsValid(std::string* e) const {
  if (!(robust_scale > 0)) return *e = "robust scale must be positive", false;
  if (!(smoothness >= 0)) return *e = "smoothness must be >= 0", false;
  if (max_iterations < 1) return *e = "max iterations must be >= 1", false;
  if (min_markers < 3) return *e = "min markers must be >= 3", false;
  if (!(outlier_distance > 0)) return *e = "outlier distance must be positive", false;
  return true;
}

std::vector<MarkerBinding> BindMarkers(const Skeleton& skel, const MarkerSet& ms,
                                       const MarkerTrajectories& mk) {
  std::vector<MarkerBinding> out;
  for (size_t i = 0; i < ms.markers.size(); ++i) {
    const MarkerDef& d = ms.markers[i];
    const int c = mk.Find(d.name), j = skel.Find(d.segment);
    if (c < 0 || j < 0) continue;
    out.push_back({c, static_cast<int>(i), j, d.offset_in_segment});
  }
  return out;
}

void InitialiseRootFromMarkers(const Skeleton& s, const std::vector<int>& joint,
                               const std::vector<Eigen::Vector3d>& offset,
                               const std::vector<Eigen::Vector3d>& obs, double* v) {
  std::vector<double> zero(s.num_channels(), 0.0);
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(zero.data(), &T);
  std::vector<Eigen::Vector3d> rest;
  for (size_t k = 0; k < joint.size(); ++k) rest.push_back(T[joint[k]] * offset[k]);
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  FitRigid(rest, obs, &R, &t);
  const Joint& root = s.joints[0];
  std::vector<int> rot_axes;
  for (Channel c : root.channels)
    if (IsRotation(c)) rot_axes.push_back(ChannelAxis(c));
  // Root transform: world = Translate(offset + pos) * R_root; rest has R_root = I and
  // pos = 0, so the fitted (R, t) maps rest-world to world: R_root = R, and
  // offset + pos = R * offset + t  =>  pos = R * offset + t - offset.
  const Eigen::Vector3d pos = R * root.offset + t - root.offset;
  EulerOrder order;
  Eigen::Vector3d e = Eigen::Vector3d::Zero();
  if (rot_axes.size() == 3 && EulerOrderFromAxes(rot_axes[0], rot_axes[1], rot_axes[2], &order))
    e = MatrixToEuler(R, order);
  int k = 0;
  for (size_t c = 0; c < root.channels.size(); ++c) {
    if (IsRotation(root.channels[c])) {
      if (k < 3) v[root.first_channel + c] = e[k];
      ++k;
    } else {
      v[root.first_channel + c] = pos[ChannelAxis(root.channels[c])];
    }
  }
}

namespace {

Motion SolveIKAnalytic(const Skeleton& skel, const std::vector<MarkerBinding>& bind,
                       const MarkerTrajectories& mk, const IKOptions& o, IKSummary* summary,
                       const std::function<void(long, long)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const KinematicModel model(skel);
  FrameSolver solver(model);
  const int n = skel.num_channels();
  std::vector<char> all(n, 1), root_only(n, 0);
  for (size_t c = 0; c < skel.joints[0].channels.size(); ++c) root_only[skel.joints[0].first_channel + c] = 1;

  Motion m;
  m.frame_time = 1.0 / mk.fps;
  m.Resize(mk.num_frames, n);
  std::vector<double> x(n, 0.0), prev(n, 0.0), prev2(n, 0.0);
  int solved_run = 0;  // consecutive solved frames just before this one
  IKSummary s;
  s.frames = mk.num_frames;
  FrameSolveOptions fo;
  fo.robust_scale = o.robust_scale;
  fo.max_iterations = o.max_iterations;
  fo.use_limits = o.use_limits;
  std::vector<PointTarget> targets;
  targets.reserve(bind.size());
  double sq = 0, inl_sq = 0, iters = 0;
  long nres = 0, ninl = 0;
  bool initialised = false;
  for (int f = 0; f < mk.num_frames; ++f) {
    targets.clear();
    for (const MarkerBinding& b : bind)
      if (mk.valid(f, b.column)) targets.push_back({{b.joint, b.offset}, mk.at(f, b.column), 1.0});
    const int nm = static_cast<int>(targets.size());
    if (nm < o.min_markers) {
      ++s.skipped_frames;
      std::copy(x.begin(), x.end(), m.frame(f));
      solved_run = 0;
      continue;
    }
    if (!initialised) {
      // First solved frame: place the root by a rigid fit, solve the root alone, then all.
      std::vector<int> joint;
      std::vector<Eigen::Vector3d> offset, obs;
      for (const PointTarget& t : targets) {
        joint.push_back(t.point.joint);
        offset.push_back(t.point.offset);
        obs.push_back(t.target);
      }
      InitialiseRootFromMarkers(skel, joint, offset, obs, x.data());
      solver.SetFreeChannels(root_only);
      fo.prior_weight = 0;
      solver.Solve(targets, nullptr, fo, x.data());
      solver.SetFreeChannels(all);
      initialised = true;
    } else if (o.predict && solved_run >= 2) {
      for (int i = 0; i < n; ++i) x[i] = 2 * prev[i] - prev2[i];
    }
    const bool use_prior = o.smoothness > 0 && solved_run >= 1;
    fo.prior_weight = use_prior ? o.smoothness : 0.0;
    FrameSolveSummary fs = solver.Solve(targets, use_prior ? prev.data() : nullptr, fo, x.data());
    iters += fs.iterations;
    // A marker left far off while the rest fit well is wrong (mislabelled, a ghost):
    // drop it and solve again, since Cauchy's loss still lets it pull a little.
    {
      std::vector<double> d = solver.distances();
      std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
      const double median = d[d.size() / 2];
      if (median < o.outlier_distance / 3) {
        std::vector<PointTarget> kept;
        for (size_t k = 0; k < targets.size(); ++k)
          if (solver.distances()[k] <= o.outlier_distance) kept.push_back(targets[k]);
        if (kept.size() < targets.size() && static_cast<int>(kept.size()) >= o.min_markers) {
          fs = solver.Solve(kept, use_prior ? prev.data() : nullptr, fo, x.data());
          iters += fs.iterations;
          solver.Evaluate(targets, x.data());  // distances of every marker, the dropped included
        }
      }
    }
    std::copy(x.begin(), x.end(), m.frame(f));
    for (double d : solver.distances()) {
      sq += d * d;
      ++nres;
      if (d > o.outlier_distance) {
        ++s.outlier_samples;
      } else {
        inl_sq += d * d;
        ++ninl;
      }
    }
    prev2.swap(prev);
    prev = x;
    ++solved_run;
    if (progress && (f % 256 == 0 || f + 1 == mk.num_frames)) progress(f + 1, mk.num_frames);
  }
  const int solved = s.frames - s.skipped_frames;
  s.rms_residual_m = nres ? std::sqrt(sq / nres) : 0;
  s.inlier_rms_residual_m = ninl ? std::sqrt(inl_sq / ninl) : 0;
  s.mean_markers = solved ? static_cast<double>(nres) / solved : 0;
  s.mean_iterations = solved ? iters / solved : 0;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = s;
  return m;
}

}  // namespace

Motion SolveIK(const Skeleton& skel, const MarkerSet& ms, const MarkerTrajectories& mk,
               const IKOptions& o, IKSummary* summary,
               const std::function<void(long, long)>& progress) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("ik: " + err);
  const std::vector<MarkerBinding> bind = BindMarkers(skel, ms, mk);
  if (bind.size() < static_cast<size_t>(o.min_markers))
    throw Error("ik: only " + std::to_string(bind.size()) +
                " of the marker set's markers are in the trajectories (labels do not match?)");
  if (o.solver == IKSolver::kCeres) return internal::SolveIKCeres(skel, bind, mk, o, summary, progress);
  return SolveIKAnalytic(skel, bind, mk, o, summary, progress);
}

}  // namespace mocap
