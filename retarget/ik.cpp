// IK with Ceres: one residual block per frame holding every marker, the forward
// kinematics differentiated automatically over the frame's channel vector.
#include "retarget/ik.h"

#include <ceres/ceres.h>

#include <chrono>
#include <cmath>

#include "core/error.h"
#include "reconstruct/label.h"

namespace mocap {

bool IKOptions::IsValid(std::string* e) const {
  if (!(robust_scale > 0)) return *e = "robust scale must be positive", false;
  if (!(smoothness >= 0)) return *e = "smoothness must be >= 0", false;
  if (max_iterations < 1) return *e = "max iterations must be >= 1", false;
  if (min_markers < 3) return *e = "min markers must be >= 3", false;
  return true;
}

namespace {

struct MarkerCost {
  const Skeleton* skel;
  std::vector<int> joint;
  std::vector<Eigen::Vector3d> offset, observed;

  template <typename T>
  bool operator()(T const* const* params, T* r) const {
    std::vector<Eigen::Matrix<T, 3, 3>> R;
    std::vector<Eigen::Matrix<T, 3, 1>> t;
    skel->ForwardKinematicsT(params[0], &R, &t);
    for (size_t k = 0; k < joint.size(); ++k) {
      const Eigen::Matrix<T, 3, 1> p = R[joint[k]] * offset[k].cast<T>() + t[joint[k]];
      for (int a = 0; a < 3; ++a) r[3 * k + a] = p[a] - T(observed[k][a]);
    }
    return true;
  }
};

struct PriorCost : ceres::CostFunction {
  std::vector<double> prev;
  double w;
  PriorCost(std::vector<double> p, double weight) : prev(std::move(p)), w(weight) {
    set_num_residuals(static_cast<int>(prev.size()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(prev.size()));
  }
  bool Evaluate(double const* const* x, double* r, double** J) const override {
    const int n = static_cast<int>(prev.size());
    for (int i = 0; i < n; ++i) r[i] = w * (x[0][i] - prev[i]);
    if (J && J[0]) {
      std::fill(J[0], J[0] + size_t(n) * n, 0.0);
      for (int i = 0; i < n; ++i) J[0][size_t(i) * n + i] = w;
    }
    return true;
  }
};

// Root pose from a rigid fit of the rest-pose marker positions to the observed ones.
void InitialiseRoot(const Skeleton& s, const std::vector<int>& joint,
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

}  // namespace

Motion SolveIK(const Skeleton& skel, const MarkerSet& ms, const MarkerTrajectories& mk,
               const IKOptions& o, IKSummary* summary,
               const std::function<void(long, long)>& progress) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("ik: " + err);
  const auto t0 = std::chrono::steady_clock::now();
  // Marker set entries that have a trajectory and a segment in this skeleton.
  std::vector<int> col, joint;
  std::vector<Eigen::Vector3d> offset;
  for (const MarkerDef& d : ms.markers) {
    const int c = mk.Find(d.name), j = skel.Find(d.segment);
    if (c < 0 || j < 0) continue;
    col.push_back(c);
    joint.push_back(j);
    offset.push_back(d.offset_in_segment);
  }
  if (col.size() < static_cast<size_t>(o.min_markers))
    throw Error("ik: only " + std::to_string(col.size()) +
                " of the marker set's markers are in the trajectories (labels do not match?)");
  Motion m;
  m.frame_time = 1.0 / mk.fps;
  m.Resize(mk.num_frames, skel.num_channels());
  std::vector<double> x(skel.num_channels(), 0.0);
  bool initialised = false;
  IKSummary s;
  s.frames = mk.num_frames;
  double sq = 0;
  long nres = 0, used = 0;
  for (int f = 0; f < mk.num_frames; ++f) {
    auto* cost = new MarkerCost{&skel, {}, {}, {}};
    for (size_t k = 0; k < col.size(); ++k) {
      if (!mk.valid(f, col[k])) continue;
      cost->joint.push_back(joint[k]);
      cost->offset.push_back(offset[k]);
      cost->observed.push_back(mk.at(f, col[k]));
    }
    const int n = static_cast<int>(cost->joint.size());
    if (n < o.min_markers) {
      delete cost;
      ++s.skipped_frames;
      std::copy(x.begin(), x.end(), m.frame(f));
      continue;
    }
    if (!initialised) {
      InitialiseRoot(skel, cost->joint, cost->offset, cost->observed, x.data());
      initialised = true;
    }
    ceres::Problem problem;
    auto* fn = new ceres::DynamicAutoDiffCostFunction<MarkerCost, 8>(cost);
    fn->AddParameterBlock(skel.num_channels());
    fn->SetNumResiduals(3 * n);
    problem.AddResidualBlock(fn, new ceres::CauchyLoss(o.robust_scale), x.data());
    if (o.smoothness > 0 && f > 0 && s.skipped_frames < f)
      problem.AddResidualBlock(new PriorCost(x, o.smoothness), nullptr, x.data());
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = o.max_iterations;
    so.function_tolerance = 1e-10;
    so.parameter_tolerance = 1e-10;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary sum;
    ceres::Solve(so, &problem, &sum);
    std::copy(x.begin(), x.end(), m.frame(f));
    // Marker residuals at the solution, without the robust loss.
    std::vector<double> r(3 * n);
    const double* params[] = {x.data()};
    (*cost)(params, r.data());
    for (double v : r) sq += v * v;
    nres += n;
    used += n;
    if (progress && (f % 64 == 0 || f + 1 == mk.num_frames)) progress(f + 1, mk.num_frames);
  }
  s.rms_residual_m = nres ? std::sqrt(sq / nres) : 0;
  const int solved = s.frames - s.skipped_frames;
  s.mean_markers = solved ? static_cast<double>(used) / solved : 0;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = s;
  return m;
}

}  // namespace mocap
