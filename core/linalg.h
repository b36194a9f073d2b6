// Closed forms for the small symmetric problems that would otherwise pull a whole
// Eigen decomposition into a translation unit (they dominate compile time there).
#pragma once
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace mocap {

// The smaller eigenvalue of a symmetric 2x2 matrix (for a covariance: the variance
// along its minor axis), clamped at 0.
inline double MinorEigenvalueSym2(const Eigen::Matrix2d& m) {
  const double mean = 0.5 * (m(0, 0) + m(1, 1));
  const double half_diff = 0.5 * (m(0, 0) - m(1, 1));
  const double off = 0.5 * (m(0, 1) + m(1, 0));
  return std::max(0.0, mean - std::hypot(half_diff, off));
}

}  // namespace mocap
