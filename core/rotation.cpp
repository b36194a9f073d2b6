// Euler decomposition for all six Tait-Bryan orders and the Rodrigues conversions.
#include "core/rotation.h"

#include <algorithm>
#include <cctype>

namespace mocap {

namespace {
constexpr std::array<const char*, 6> kNames = {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"};
}

std::string EulerOrderName(EulerOrder o) { return kNames[static_cast<int>(o)]; }

bool ParseEulerOrder(const std::string& s, EulerOrder* o) {
  std::string u = s;
  for (char& c : u) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  for (int i = 0; i < 6; ++i) {
    if (u == kNames[i]) {
      *o = static_cast<EulerOrder>(i);
      return true;
    }
  }
  return false;
}

std::array<int, 3> EulerAxes(EulerOrder o) {
  const char* n = kNames[static_cast<int>(o)];
  return {n[0] - 'X', n[1] - 'X', n[2] - 'X'};
}

bool EulerOrderFromAxes(int a0, int a1, int a2, EulerOrder* o) {
  for (int i = 0; i < 6; ++i) {
    const auto ax = EulerAxes(static_cast<EulerOrder>(i));
    if (ax[0] == a0 && ax[1] == a1 && ax[2] == a2) {
      *o = static_cast<EulerOrder>(i);
      return true;
    }
  }
  return false;
}

Eigen::Vector3d MatrixToEuler(const Eigen::Matrix3d& R, EulerOrder order) {
  // R = R_i(a) R_j(b) R_k(c) with (i,j,k) a permutation. With sign s = +1 for an even
  // permutation (XYZ, YZX, ZXY) and -1 for odd, the entry R(i,k) = s*sin(b).
  const auto ax = EulerAxes(order);
  const int i = ax[0], j = ax[1], k = ax[2];
  const bool even = (j == (i + 1) % 3);
  const double s = even ? 1.0 : -1.0;
  const double sb = std::clamp(s * R(i, k), -1.0, 1.0);
  const double b = std::asin(sb);
  double a, c;
  if (std::abs(sb) < 1.0 - 1e-12) {
    a = std::atan2(-s * R(j, k), R(k, k));
    c = std::atan2(-s * R(i, j), R(i, i));
  } else {
    // Gimbal lock: c = 0, a takes everything.
    c = 0.0;
    a = std::atan2(s * R(k, j), R(j, j));
  }
  return Eigen::Vector3d(a, b, c);
}

namespace {
double Wrap(double x, double ref) {
  const double d = x - ref;
  return x - 2 * kPi * std::round(d / (2 * kPi));
}
}  // namespace

Eigen::Vector3d MatrixToEulerNear(const Eigen::Matrix3d& R, EulerOrder order,
                                  const Eigen::Vector3d& near) {
  const Eigen::Vector3d e1 = MatrixToEuler(R, order);
  // The other solution: (a + pi, pi - b, c + pi).
  const Eigen::Vector3d e2(e1[0] + kPi, kPi - e1[1], e1[2] + kPi);
  Eigen::Vector3d best;
  double best_d = 1e300;
  for (const Eigen::Vector3d& e : {e1, e2}) {
    Eigen::Vector3d w(Wrap(e[0], near[0]), Wrap(e[1], near[1]), Wrap(e[2], near[2]));
    const double d = (w - near).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = w;
    }
  }
  return best;
}

Eigen::Matrix3d RodriguesToMatrix(const Eigen::Vector3d& r) {
  const double th = r.norm();
  if (th < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(th, r / th).toRotationMatrix();
}

Eigen::Vector3d MatrixToRodrigues(const Eigen::Matrix3d& R) {
  Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

double RotationAngle(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  // acos of the trace is ill-conditioned near 0; the quaternion form is not.
  const Eigen::Quaterniond q(Eigen::Matrix3d(A.transpose() * B));
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w()));
}

}  // namespace mocap
