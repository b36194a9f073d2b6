// Camera models: intrinsics, lens distortion (OpenCV's conventions), projection with
// analytic Jacobians, and unprojection. x_cam = R(rvec) * x_world + tvec.
// Pixel (0,0) is the centre of the top-left pixel, as in OpenCV.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <string>

namespace mocap {

enum class LensModel {
  kPinholeRadtan,  // OpenCV k1 k2 p1 p2 k3
  kFisheyeKB,      // OpenCV fisheye k1 k2 k3 k4 (Kannala-Brandt)
};

std::string LensModelName(LensModel m);                 // "pinhole-radtan" | "fisheye-kb"
bool ParseLensModel(const std::string& s, LensModel* m);  // false if unknown

struct Intrinsics {
  int width = 0;
  int height = 0;
  LensModel model = LensModel::kPinholeRadtan;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> dist{0, 0, 0, 0, 0};  // radtan: k1 k2 p1 p2 k3; fisheye: k1..k4, 0

  int NumDist() const { return model == LensModel::kPinholeRadtan ? 5 : 4; }
  // Normalized image coordinates (x/z, y/z) to distorted normalized coordinates.
  template <typename T>
  void Distort(const T& x, const T& y, T* xd, T* yd) const {
    DistortWith(model, dist.data(), x, y, xd, yd);
  }
  // Distortion with the coefficients given separately (so that they can be optimised).
  template <typename T, typename D>
  static void DistortWith(LensModel model, const D* k, const T& x, const T& y, T* xd, T* yd);

  // Point in the camera frame to pixel; false when behind the camera.
  bool ProjectCam(const Eigen::Vector3d& p_cam, Eigen::Vector2d* px,
                  Eigen::Matrix<double, 2, 3>* d_px_d_pcam = nullptr) const;
  // Distorted pixel to undistorted normalized coordinates (Newton iterations).
  Eigen::Vector2d Undistort(const Eigen::Vector2d& px) const;
  // d(pixel)/d(normalized undistorted) at a normalized point.
  Eigen::Matrix2d DistortJacobian(const Eigen::Vector2d& xn) const;
};

struct CameraPose {
  Eigen::Vector3d rvec = Eigen::Vector3d::Zero();  // Rodrigues, cam_from_world
  Eigen::Vector3d tvec = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R() const;
  Eigen::Vector3d CentreInWorld() const { return -(R().transpose() * tvec); }
  Eigen::Vector3d CamFromWorld(const Eigen::Vector3d& p) const { return R() * p + tvec; }
  static CameraPose FromRt(const Eigen::Matrix3d& R_cam_from_world, const Eigen::Vector3d& t);
};

struct Camera {
  std::string name;
  std::string serial;
  Intrinsics intrinsics;
  CameraPose pose;
  bool has_pose = true;

  // World point to pixel; false if behind the camera.
  bool Project(const Eigen::Vector3d& p_world, Eigen::Vector2d* px) const {
    return intrinsics.ProjectCam(pose.CamFromWorld(p_world), px);
  }
  bool InImage(const Eigen::Vector2d& px, double margin = 0) const {
    return px.x() >= -0.5 + margin && px.y() >= -0.5 + margin &&
           px.x() <= intrinsics.width - 0.5 - margin && px.y() <= intrinsics.height - 0.5 - margin;
  }
  // Ray through a distorted pixel: origin (camera centre) and unit direction, in the world.
  void Ray(const Eigen::Vector2d& px, Eigen::Vector3d* origin, Eigen::Vector3d* dir) const;
};

// ---- implementation of the templates ----
template <typename T, typename D>
void Intrinsics::DistortWith(LensModel model, const D* k, const T& x, const T& y, T* xd, T* yd) {
  using std::atan;
  using std::sqrt;
  if (model == LensModel::kPinholeRadtan) {
    const T r2 = x * x + y * y;
    const T radial = T(1.0) + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
    const T xy2 = T(2.0) * x * y;
    *xd = x * radial + k[2] * xy2 + k[3] * (r2 + T(2.0) * x * x);
    *yd = y * radial + k[2] * (r2 + T(2.0) * y * y) + k[3] * xy2;
  } else {
    const T r2 = x * x + y * y;
    if (r2 < T(1e-18)) {
      *xd = x;
      *yd = y;
      return;
    }
    const T r = sqrt(r2);
    const T th = atan(r);
    const T th2 = th * th;
    const T thd = th * (T(1.0) + th2 * (k[0] + th2 * (k[1] + th2 * (k[2] + th2 * k[3]))));
    const T s = thd / r;
    *xd = x * s;
    *yd = y * s;
  }
}

}  // namespace mocap
