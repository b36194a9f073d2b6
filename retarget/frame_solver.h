// One frame's joint angles from point targets (markers, locked feet, retargeting
// goals) by a small dense Levenberg-Marquardt on the analytic Jacobian:
//   min  sum_k w_k rho(|p_k(x) - target_k|^2) + sum_i prior_i^2 (x_i - x_prior,i)^2   s.t. lo <= x <= hi
// rho is Cauchy's loss (iteratively reweighted), the bounds are joint limits kept by
// projection with an active set. The normal equations are only as big as the channel
// count (46 for the built-in skeleton), which is what makes a frame cost tens of
// microseconds instead of a Ceres problem's setup.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "retarget/kinematics.h"

namespace mocap {

struct PointTarget {
  BodyPoint point;
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  double weight = 1.0;
};

struct FrameSolveOptions {
  double robust_scale = 0.02;   // metres: Cauchy scale; 0 turns the robust loss off
  double prior_weight = 0.0;    // weight of (x - prior) per radian or metre
  int max_iterations = 30;      // LM iterations
  double step_tolerance = 1e-9; // stop when the step's largest component is below this
  bool use_limits = true;       // keep channels within Joint::limits where set
  double max_step = 0.5;        // largest change of one channel per iteration (rad or m):
                                // keeps weakly observed channels from spinning by 2 pi
  bool IsValid(std::string* error) const;
};

struct FrameSolveSummary {
  int iterations = 0;
  double cost = 0;        // final objective
  double rms = 0;         // RMS target distance (metres) at the solution, unweighted
  bool converged = false;
};

class FrameSolver {
 public:
  explicit FrameSolver(const KinematicModel& model);

  // Channels the solver may change (default all); the others keep their value in x.
  void SetFreeChannels(const std::vector<char>& free);
  // Solves in place. `prior` (may be null) is the pose the prior term pulls towards,
  // every channel with FrameSolveOptions::prior_weight.
  FrameSolveSummary Solve(const std::vector<PointTarget>& targets, const double* prior,
                          const FrameSolveOptions& opt, double* x);
  // The same with one prior weight per channel (`prior_weights`, num_channels() of
  // them, per radian or metre) instead of FrameSolveOptions::prior_weight.
  FrameSolveSummary Solve(const std::vector<PointTarget>& targets, const double* prior,
                          const double* prior_weights, const FrameSolveOptions& opt, double* x);
  // Distances of the targets at pose x (no solve); also what distances() returns then.
  const std::vector<double>& Evaluate(const std::vector<PointTarget>& targets, const double* x);
  // Residual distance of each target at the last solution (or Evaluate).
  const std::vector<double>& distances() const { return dist_; }

 private:
  double Cost(const std::vector<PointTarget>& t, const double* prior, const double* x);

  const KinematicModel& model_;
  std::vector<char> free_;
  std::vector<double> lo_, hi_;
  PoseState state_;
  Eigen::MatrixXd H_;
  Eigen::VectorXd g_, step_, xnew_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> J_;
  std::vector<double> dist_;
  std::vector<double> w2_;  // squared prior weight per channel in the current solve
  double s2_ = 0;           // squared robust scale in the current solve
};

}  // namespace mocap
