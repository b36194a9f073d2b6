// Ceres bundle adjustment of camera poses (and optionally intrinsics) with every frame's
// wand as a rigid, exactly spaced set of collinear markers.
#include "calibrate/wand_bundle.h"

#include "calibrate/wand_cost.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

namespace mocap::calib {

namespace {

constexpr int kIntrSize = kWandIntrSize;  // fx fy cx cy k[5]

template <typename T>
void WandPoint(int n, const double* off, const T* wand, int i, T* X) {
  if (n == 1) {
    X[0] = wand[0], X[1] = wand[1], X[2] = wand[2];
    return;
  }
  for (int k = 0; k < 3; ++k) X[k] = wand[k] + off[i] * wand[3 + k];
}

std::array<double, kIntrSize> PackIntr(const Intrinsics& K) {
  return {K.fx, K.fy, K.cx, K.cy, K.dist[0], K.dist[1], K.dist[2], K.dist[3], K.dist[4]};
}
void UnpackIntr(const std::array<double, kIntrSize>& a, Intrinsics* K) {
  K->fx = a[0], K->fy = a[1], K->cx = a[2], K->cy = a[3];
  for (int i = 0; i < 5; ++i) K->dist[i] = a[4 + i];
  if (K->model == LensModel::kFisheyeKB) K->dist[4] = 0;
}

double Rms(const WandBundleProblem& p, bool inliers_only) {
  double s = 0;
  long n = 0;
  for (const WandObservation& o : p.obs) {
    if ((inliers_only && !o.inlier) || !p.frame_used[o.frame]) continue;
    for (int i = 0; i < o.n; ++i) {
      s += WandMarkerError(p, o, i).squaredNorm();
      ++n;
    }
  }
  return n ? std::sqrt(s / n) : 0.0;
}

struct Pass {
  int iterations = 0;
  bool converged = false;
  std::string message;
  int residuals = 0;
  int parameters = 0;
};

Pass Solve(const BundleOptions& opt, bool robust, WandBundleProblem* p) {
  const int n = static_cast<int>(p->offsets.size());
  const int C = static_cast<int>(p->cameras.size());
  std::vector<std::array<double, 6>> poses(C);
  std::vector<std::array<double, kIntrSize>> intr(C);
  for (int c = 0; c < C; ++c) {
    const CameraPose& q = p->cameras[c].pose;
    poses[c] = {q.rvec.x(), q.rvec.y(), q.rvec.z(), q.tvec.x(), q.tvec.y(), q.tvec.z()};
    intr[c] = PackIntr(p->cameras[c].intrinsics);
  }
  // One loss and one manifold of each kind shared by all blocks, owned here (and so
  // declared before the problem that refers to them).
  using PointDirection = ceres::ProductManifold<ceres::EuclideanManifold<3>, ceres::SphereManifold<3>>;
  PointDirection point_direction;
  ceres::SubsetManifold free_intr(kIntrSize, {6, 7, 8});
  ceres::CauchyLoss cauchy(std::max(opt.robust_loss_px, 1e-9));
  ceres::LossFunction* loss = robust && opt.robust_loss_px > 0 ? &cauchy : nullptr;
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  std::vector<bool> cam_used(C, false), frame_in(p->wands.size(), false);
  Pass pass;
  for (const WandObservation& o : p->obs) {
    if (!o.inlier || !p->frame_used[o.frame]) continue;
    double observed[6];
    for (int i = 0; i < o.n; ++i) {
      observed[2 * i] = o.Px(i).x();
      observed[2 * i + 1] = o.Px(i).y();
    }
    ceres::CostFunction* cost =
        NewWandCost(opt.derivatives, p->cameras[o.camera].intrinsics.model, n, p->offsets.data(),
                    observed, intr[o.camera].data(), opt.refine_intrinsics);
    double* wand = p->wands[o.frame].data();
    if (opt.refine_intrinsics)
      problem.AddResidualBlock(cost, loss, poses[o.camera].data(), wand, intr[o.camera].data());
    else
      problem.AddResidualBlock(cost, loss, poses[o.camera].data(), wand);
    cam_used[o.camera] = true;
    frame_in[o.frame] = true;
    pass.residuals += 2 * o.n;
  }
  if (pass.residuals == 0) return pass;
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (size_t f = 0; f < p->wands.size(); ++f) {
    if (!frame_in[f]) continue;
    if (n >= 2) {
      problem.SetManifold(p->wands[f].data(), &point_direction);
      pass.parameters += 5;
    } else {
      pass.parameters += 3;
    }
    ordering->AddElementToGroup(p->wands[f].data(), 0);
  }
  for (int c = 0; c < C; ++c) {
    if (!cam_used[c]) continue;
    ordering->AddElementToGroup(poses[c].data(), 1);
    if (c == p->fixed_camera) {
      problem.SetParameterBlockConstant(poses[c].data());
    } else if (n == 1 && c == p->scale_camera) {
      // The translation keeps its length: the distance to the fixed camera at the origin.
      problem.SetManifold(poses[c].data(), &point_direction);
      pass.parameters += 5;
    } else {
      pass.parameters += 6;
    }
    if (opt.refine_intrinsics) {
      ordering->AddElementToGroup(intr[c].data(), 1);
      problem.SetManifold(intr[c].data(), &free_intr);
      pass.parameters += 6;
    }
  }
  ceres::Solver::Options so;
  so.max_num_iterations = opt.max_iterations;
  so.num_threads = std::max(1, opt.threads);
  so.function_tolerance = opt.function_tolerance;
  so.gradient_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  switch (opt.solver) {
    case BundleLinearSolver::kDenseSchur:
      so.linear_solver_type = ceres::DENSE_SCHUR;
      break;
    case BundleLinearSolver::kSparseSchur:
      so.linear_solver_type = ceres::SPARSE_SCHUR;
      break;
    case BundleLinearSolver::kIterativeSchur:
      so.linear_solver_type = ceres::ITERATIVE_SCHUR;
      so.preconditioner_type = ceres::SCHUR_JACOBI;
      break;
    case BundleLinearSolver::kSparseNormalCholesky:
      so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
      break;
  }
  if (opt.solver != BundleLinearSolver::kSparseNormalCholesky) so.linear_solver_ordering = ordering;
  ceres::Solver::Summary sum;
  ceres::Solve(so, &problem, &sum);
  pass.iterations = static_cast<int>(sum.iterations.size());
  pass.converged = sum.termination_type == ceres::CONVERGENCE;
  pass.message = sum.message;
  for (int c = 0; c < C; ++c) {
    if (!cam_used[c]) continue;
    p->cameras[c].pose.rvec = Eigen::Vector3d(poses[c][0], poses[c][1], poses[c][2]);
    p->cameras[c].pose.tvec = Eigen::Vector3d(poses[c][3], poses[c][4], poses[c][5]);
    if (opt.refine_intrinsics) UnpackIntr(intr[c], &p->cameras[c].intrinsics);
  }
  return pass;
}

// Marks observations whose worst marker error exceeds k robust sigmas; returns how many.
int MarkOutliers(double k, WandBundleProblem* p) {
  std::vector<double> norms;
  for (const WandObservation& o : p->obs) {
    if (!o.inlier || !p->frame_used[o.frame]) continue;
    for (int i = 0; i < o.n; ++i) norms.push_back(WandMarkerError(*p, o, i).norm());
  }
  if (norms.empty()) return 0;
  std::nth_element(norms.begin(), norms.begin() + norms.size() / 2, norms.end());
  // The median of a 2D Gaussian error's norm is sigma * sqrt(2 ln 2).
  const double sigma = norms[norms.size() / 2] / std::sqrt(2 * std::log(2.0));
  const double thr = k * std::max(sigma, 1e-6);
  int dropped = 0;
  for (WandObservation& o : p->obs) {
    if (!o.inlier || !p->frame_used[o.frame]) continue;
    for (int i = 0; i < o.n; ++i) {
      if (WandMarkerError(*p, o, i).norm() > thr) {
        o.inlier = false;
        ++dropped;
        break;
      }
    }
  }
  return dropped;
}

// A frame keeps its wand only while two cameras see it.
void UpdateFramesUsed(WandBundleProblem* p) {
  std::vector<int> count(p->wands.size(), 0);
  for (const WandObservation& o : p->obs)
    if (o.inlier) ++count[o.frame];
  for (size_t f = 0; f < p->wands.size(); ++f) p->frame_used[f] = p->frame_used[f] && count[f] >= 2;
}

}  // namespace

Eigen::Vector3d WandMarker(const WandBundleProblem& p, int frame, int i) {
  Eigen::Vector3d X;
  WandPoint(static_cast<int>(p.offsets.size()), p.offsets.data(), p.wands[frame].data(), i,
            X.data());
  return X;
}

Eigen::Vector2d WandMarkerError(const WandBundleProblem& p, const WandObservation& o, int i) {
  const Camera& cam = p.cameras[o.camera];
  const Eigen::Vector3d pc = cam.pose.CamFromWorld(WandMarker(p, o.frame, i));
  Eigen::Vector2d px;
  if (!cam.intrinsics.ProjectCam(pc, &px)) return Eigen::Vector2d(1e6, 1e6);
  return px - o.Px(i);
}

BundleSummary RunWandBundle(const BundleOptions& opt, WandBundleProblem* p) {
  const auto t0 = std::chrono::steady_clock::now();
  BundleSummary s;
  if (p->frame_used.size() != p->wands.size()) p->frame_used.assign(p->wands.size(), true);
  UpdateFramesUsed(p);
  s.initial_rms_px = Rms(*p, true);
  Pass pass = Solve(opt, /*robust=*/opt.robust_loss_px > 0, p);
  s.iterations += pass.iterations;
  if (opt.outlier_sigmas > 0) {
    // Up to three rounds: drop, re-solve without the robust loss so that the final
    // residuals are plain least squares on the inliers.
    for (int round = 0; round < 3; ++round) {
      const int dropped = MarkOutliers(opt.outlier_sigmas, p);
      s.outliers += dropped;
      if (dropped == 0 && round > 0) break;
      UpdateFramesUsed(p);
      pass = Solve(opt, /*robust=*/false, p);
      s.iterations += pass.iterations;
    }
  }
  s.converged = pass.converged;
  s.message = pass.message;
  s.residuals = pass.residuals;
  s.parameters = pass.parameters;
  s.rms_px = Rms(*p, true);
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

}  // namespace mocap::calib
