// Rotations: Euler angles in all six orders, Rodrigues vectors, quaternions.
// Order "ZXY" means R = Rz(a0) * Rx(a1) * Ry(a2): the angles apply in the order they
// are listed, as BVH channel lists and ASF axis orders read (intrinsic rotations).
// Angles are radians.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <string>

namespace mocap {

enum class EulerOrder { kXYZ, kXZY, kYXZ, kYZX, kZXY, kZYX };

std::string EulerOrderName(EulerOrder o);
bool ParseEulerOrder(const std::string& s, EulerOrder* o);  // case-insensitive "ZXY"
std::array<int, 3> EulerAxes(EulerOrder o);                  // axis index 0..2 per position
bool EulerOrderFromAxes(int a0, int a1, int a2, EulerOrder* o);

// Elementary rotation about axis 0 (x), 1 (y) or 2 (z).
template <typename T>
Eigen::Matrix<T, 3, 3> AxisRotation(int axis, const T& angle) {
  using std::cos;
  using std::sin;
  const T c = cos(angle), s = sin(angle);
  Eigen::Matrix<T, 3, 3> R;
  const T z(0), o(1);
  switch (axis) {
    case 0: R << o, z, z, z, c, -s, z, s, c; break;
    case 1: R << c, z, s, z, o, z, -s, z, c; break;
    default: R << c, -s, z, s, c, z, z, z, o; break;
  }
  return R;
}

template <typename T>
Eigen::Matrix<T, 3, 3> EulerToMatrix(const T* angles, EulerOrder order) {
  const auto ax = EulerAxes(order);
  return AxisRotation(ax[0], angles[0]) * AxisRotation(ax[1], angles[1]) *
         AxisRotation(ax[2], angles[2]);
}
inline Eigen::Matrix3d EulerToMatrix(const Eigen::Vector3d& a, EulerOrder order) {
  return EulerToMatrix(a.data(), order);
}
// Inverse of EulerToMatrix; the middle angle lies in [-pi/2, pi/2] (Tait-Bryan).
// At gimbal lock the first angle takes the whole rotation about the shared axis.
Eigen::Vector3d MatrixToEuler(const Eigen::Matrix3d& R, EulerOrder order);
// The same, choosing among the two equivalent solutions (and 2*pi shifts) the one
// closest to `near` (continuity across frames: no 359 -> 0 jumps).
Eigen::Vector3d MatrixToEulerNear(const Eigen::Matrix3d& R, EulerOrder order,
                                  const Eigen::Vector3d& near);

Eigen::Matrix3d RodriguesToMatrix(const Eigen::Vector3d& rvec);
Eigen::Vector3d MatrixToRodrigues(const Eigen::Matrix3d& R);

// Geodesic angle between two rotations, radians in [0, pi].
double RotationAngle(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B);

constexpr double kPi = 3.14159265358979323846;
inline double Deg2Rad(double d) { return d * kPi / 180.0; }
inline double Rad2Deg(double r) { return r * 180.0 / kPi; }

}  // namespace mocap
