// Levenberg-Marquardt for one frame (see frame_solver.h). The robust loss enters as
// IRLS weights (Cauchy: rho'(u) = 1 / (1 + u / s^2)); the cost that accepts or
// rejects a step is the true robust cost, so a bad marker cannot make a step look good.
#include "retarget/frame_solver.h"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>

namespace mocap {

bool FrameSolveOptions::IsValid(std::string* e) const {
  if (!(robust_scale >= 0)) return *e = "robust scale must be >= 0", false;
  if (!(prior_weight >= 0)) return *e = "prior weight must be >= 0", false;
  if (max_iterations < 1) return *e = "max iterations must be >= 1", false;
  if (!(step_tolerance > 0)) return *e = "step tolerance must be positive", false;
  if (!(max_step > 0)) return *e = "max step must be positive", false;
  return true;
}

FrameSolver::FrameSolver(const KinematicModel& m) : model_(m) {
  const int n = m.num_channels();
  free_.assign(n, 1);
  lo_.assign(n, -std::numeric_limits<double>::infinity());
  hi_.assign(n, std::numeric_limits<double>::infinity());
  for (const Joint& j : m.skeleton().joints)
    for (size_t c = 0; c < j.limits.size(); ++c) {
      lo_[j.first_channel + c] = j.limits[c].first;
      hi_[j.first_channel + c] = j.limits[c].second;
    }
  H_.resize(n, n);
  g_.resize(n);
  step_.resize(n);
  xnew_.resize(n);
}

void FrameSolver::SetFreeChannels(const std::vector<char>& f) {
  free_ = f;
  free_.resize(model_.num_channels(), 0);
}

namespace {
inline double Rho(double u, double s2) { return s2 > 0 ? s2 * std::log1p(u / s2) : u; }
inline double RhoPrime(double u, double s2) { return s2 > 0 ? 1.0 / (1.0 + u / s2) : 1.0; }
}  // namespace

double FrameSolver::Cost(const std::vector<PointTarget>& t, const double* prior, const double* x) {
  model_.Evaluate(x, &state_);
  double c = 0;
  dist_.resize(t.size());
  for (size_t k = 0; k < t.size(); ++k) {
    const double u = (model_.Position(state_, t[k].point) - t[k].target).squaredNorm();
    dist_[k] = std::sqrt(u);
    c += t[k].weight * Rho(u, s2_);
  }
  if (prior)
    for (int i = 0; i < model_.num_channels(); ++i)
      if (free_[i] && w2_[i] > 0) c += w2_[i] * (x[i] - prior[i]) * (x[i] - prior[i]);
  return c;
}

const std::vector<double>& FrameSolver::Evaluate(const std::vector<PointTarget>& t, const double* x) {
  s2_ = 0;
  Cost(t, nullptr, x);
  return dist_;
}

FrameSolveSummary FrameSolver::Solve(const std::vector<PointTarget>& t, const double* prior,
                                     const FrameSolveOptions& o, double* x) {
  return Solve(t, prior, nullptr, o, x);
}

FrameSolveSummary FrameSolver::Solve(const std::vector<PointTarget>& t, const double* prior,
                                     const double* prior_weights, const FrameSolveOptions& o, double* x) {
  const int n = model_.num_channels();
  FrameSolveSummary sum;
  if (o.use_limits)
    for (int i = 0; i < n; ++i)
      if (free_[i]) x[i] = std::clamp(x[i], lo_[i], hi_[i]);
  const double s2 = o.robust_scale * o.robust_scale;
  s2_ = s2;
  w2_.assign(n, 0.0);
  if (prior) {
    if (prior_weights) {
      for (int i = 0; i < n; ++i) w2_[i] = prior_weights[i] > 0 ? prior_weights[i] * prior_weights[i] : 0.0;
    } else if (o.prior_weight > 0) {
      std::fill(w2_.begin(), w2_.end(), o.prior_weight * o.prior_weight);
    }
  }
  double cost = Cost(t, prior, x);  // leaves state_ at x
  double mu = 1e-6;
  for (int it = 0; it < o.max_iterations; ++it) {
    sum.iterations = it + 1;
    H_.setZero();
    g_.setZero();
    for (size_t k = 0; k < t.size(); ++k) {
      const Eigen::Vector3d p = model_.Position(state_, t[k].point);
      const Eigen::Vector3d r = p - t[k].target;
      const double w = t[k].weight * RhoPrime(r.squaredNorm(), s2);
      if (w <= 0) continue;
      model_.PointJacobian(state_, t[k].point, p, &J_);
      const std::vector<int>& ch = model_.ChainChannels(t[k].point.joint);
      const int m = static_cast<int>(ch.size());
      for (int a = 0; a < m; ++a) {
        const Eigen::Vector3d wa = w * J_.col(a);
        g_[ch[a]] += wa.dot(r);
        for (int b = a; b < m; ++b) H_(ch[a], ch[b]) += wa.dot(J_.col(b));
      }
    }
    for (int i = 0; i < n; ++i) {
      if (w2_[i] > 0) {
        H_(i, i) += w2_[i];
        g_[i] += w2_[i] * (x[i] - prior[i]);
      }
    }
    // Active set: a channel on a limit whose gradient pushes it outward stays there.
    std::vector<char> active(free_);
    if (o.use_limits)
      for (int i = 0; i < n; ++i)
        if (active[i] && ((x[i] <= lo_[i] && g_[i] > 0) || (x[i] >= hi_[i] && g_[i] < 0))) active[i] = 0;
    for (int i = 0; i < n; ++i) {
      if (!active[i]) {
        H_.row(i).setZero();
        H_.col(i).setZero();
        H_(i, i) = 1;
        g_[i] = 0;
      }
    }
    const Eigen::VectorXd diag = H_.diagonal();
    bool accepted = false;
    for (int tries = 0; tries < 12 && !accepted; ++tries) {
      Eigen::MatrixXd A = H_.selfadjointView<Eigen::Upper>();
      for (int i = 0; i < n; ++i) A(i, i) += mu * diag[i] + 1e-12;
      step_ = A.ldlt().solve(-g_);
      const double largest = step_.cwiseAbs().maxCoeff();
      if (largest > o.max_step) step_ *= o.max_step / largest;
      for (int i = 0; i < n; ++i) {
        xnew_[i] = active[i] ? x[i] + step_[i] : x[i];
        if (o.use_limits) xnew_[i] = std::clamp(xnew_[i], lo_[i], hi_[i]);
      }
      const double c1 = Cost(t, prior, xnew_.data());
      if (c1 <= cost) {
        accepted = true;
        const double decrease = cost - c1;
        double max_step = 0;
        for (int i = 0; i < n; ++i) max_step = std::max(max_step, std::abs(xnew_[i] - x[i]));
        std::copy(xnew_.data(), xnew_.data() + n, x);
        cost = c1;
        mu = std::max(mu * 0.3, 1e-9);
        if (max_step < o.step_tolerance || decrease <= 1e-14 * (cost + 1e-300)) sum.converged = true;
      } else {
        mu *= 10;
      }
    }
    if (!accepted) {
      sum.converged = true;  // no step lowers the cost: a minimum to machine precision
      break;
    }
    if (sum.converged) break;
  }
  sum.cost = Cost(t, prior, x);
  double sq = 0;
  for (double d : dist_) sq += d * d;
  sum.rms = dist_.empty() ? 0 : std::sqrt(sq / dist_.size());
  return sum;
}

}  // namespace mocap
