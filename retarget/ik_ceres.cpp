// The reference IK: one Ceres problem per frame, one residual block holding every
// marker, the forward kinematics differentiated automatically over the frame's channel
// vector. Kept as the obvious alternative the analytic solver is tested and
// benchmarked against (IKSolver::kCeres).
#include <ceres/ceres.h>

#include <chrono>
#include <cmath>

#include "retarget/ik.h"

namespace mocap::internal {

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

}  // namespace

Motion SolveIKCeres(const Skeleton& skel, const std::vector<MarkerBinding>& bind,
                    const MarkerTrajectories& mk, const IKOptions& o, IKSummary* summary,
                    const std::function<void(long, long)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  Motion m;
  m.frame_time = 1.0 / mk.fps;
  m.Resize(mk.num_frames, skel.num_channels());
  std::vector<double> x(skel.num_channels(), 0.0);
  bool initialised = false;
  IKSummary s;
  s.frames = mk.num_frames;
  double sq = 0, inl_sq = 0, iters = 0;
  long nres = 0, ninl = 0;
  for (int f = 0; f < mk.num_frames; ++f) {
    auto* cost = new MarkerCost{&skel, {}, {}, {}};
    for (const MarkerBinding& b : bind) {
      if (!mk.valid(f, b.column)) continue;
      cost->joint.push_back(b.joint);
      cost->offset.push_back(b.offset);
      cost->observed.push_back(mk.at(f, b.column));
    }
    const int n = static_cast<int>(cost->joint.size());
    if (n < o.min_markers) {
      delete cost;
      ++s.skipped_frames;
      std::copy(x.begin(), x.end(), m.frame(f));
      continue;
    }
    const bool have_prev = initialised;
    if (!initialised) {
      InitialiseRootFromMarkers(skel, cost->joint, cost->offset, cost->observed, x.data());
      initialised = true;
    }
    ceres::Problem problem;
    auto* fn = new ceres::DynamicAutoDiffCostFunction<MarkerCost, 8>(cost);
    fn->AddParameterBlock(skel.num_channels());
    fn->SetNumResiduals(3 * n);
    problem.AddResidualBlock(fn, new ceres::CauchyLoss(o.robust_scale), x.data());
    if (o.smoothness > 0 && have_prev)
      problem.AddResidualBlock(new PriorCost(x, o.smoothness), nullptr, x.data());
    if (o.use_limits)
      for (const Joint& j : skel.joints)
        for (size_t c = 0; c < j.limits.size(); ++c) {
          problem.SetParameterLowerBound(x.data(), j.first_channel + static_cast<int>(c), j.limits[c].first);
          problem.SetParameterUpperBound(x.data(), j.first_channel + static_cast<int>(c), j.limits[c].second);
        }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = o.max_iterations;
    so.function_tolerance = 1e-10;
    so.parameter_tolerance = 1e-10;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary sum;
    ceres::Solve(so, &problem, &sum);
    iters += sum.iterations.size();
    std::copy(x.begin(), x.end(), m.frame(f));
    std::vector<double> r(3 * n);
    const double* params[] = {x.data()};
    (*cost)(params, r.data());
    for (int k = 0; k < n; ++k) {
      const double d2 = r[3 * k] * r[3 * k] + r[3 * k + 1] * r[3 * k + 1] + r[3 * k + 2] * r[3 * k + 2];
      sq += d2;
      ++nres;
      if (d2 > o.outlier_distance * o.outlier_distance) {
        ++s.outlier_samples;
      } else {
        inl_sq += d2;
        ++ninl;
      }
    }
    if (progress && (f % 64 == 0 || f + 1 == mk.num_frames)) progress(f + 1, mk.num_frames);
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

}  // namespace mocap::internal
