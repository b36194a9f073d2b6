// Camera projection, its analytic Jacobian, and iterative undistortion.
#include "core/camera.h"

#include "core/rotation.h"

namespace mocap {

std::string LensModelName(LensModel m) {
  return m == LensModel::kPinholeRadtan ? "pinhole-radtan" : "fisheye-kb";
}

bool ParseLensModel(const std::string& s, LensModel* m) {
  if (s == "pinhole-radtan") {
    *m = LensModel::kPinholeRadtan;
  } else if (s == "fisheye-kb") {
    *m = LensModel::kFisheyeKB;
  } else {
    return false;
  }
  return true;
}

Eigen::Matrix3d CameraPose::R() const { return RodriguesToMatrix(rvec); }

CameraPose CameraPose::FromRt(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  CameraPose p;
  p.rvec = MatrixToRodrigues(R);
  p.tvec = t;
  return p;
}

Eigen::Matrix2d Intrinsics::DistortJacobian(const Eigen::Vector2d& xn) const {
  const double x = xn.x(), y = xn.y();
  const double* k = dist.data();
  Eigen::Matrix2d J;
  if (model == LensModel::kPinholeRadtan) {
    const double r2 = x * x + y * y;
    const double radial = 1 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
    const double dradial_dr2 = k[0] + r2 * (2 * k[1] + 3 * r2 * k[4]);
    // xd = x*radial + 2 p1 x y + p2 (r2 + 2x^2); yd = y*radial + p1 (r2 + 2y^2) + 2 p2 x y
    J(0, 0) = radial + x * dradial_dr2 * 2 * x + 2 * k[2] * y + k[3] * (2 * x + 4 * x);
    J(0, 1) = x * dradial_dr2 * 2 * y + 2 * k[2] * x + k[3] * 2 * y;
    J(1, 0) = y * dradial_dr2 * 2 * x + k[2] * 2 * x + 2 * k[3] * y;
    J(1, 1) = radial + y * dradial_dr2 * 2 * y + k[2] * (2 * y + 4 * y) + 2 * k[3] * x;
  } else {
    const double r2 = x * x + y * y;
    if (r2 < 1e-18) {
      J.setIdentity();
    } else {
      const double r = std::sqrt(r2);
      const double th = std::atan(r);
      const double th2 = th * th;
      const double poly = 1 + th2 * (k[0] + th2 * (k[1] + th2 * (k[2] + th2 * k[3])));
      const double thd = th * poly;
      const double dthd_dth =
          1 + th2 * (3 * k[0] + th2 * (5 * k[1] + th2 * (7 * k[2] + th2 * 9 * k[3])));
      const double dth_dr = 1.0 / (1.0 + r2);
      const double s = thd / r;
      const double ds_dr = (dthd_dth * dth_dr * r - thd) / r2;
      // xd = x s(r), dr/dx = x/r
      J(0, 0) = s + x * ds_dr * x / r;
      J(0, 1) = x * ds_dr * y / r;
      J(1, 0) = y * ds_dr * x / r;
      J(1, 1) = s + y * ds_dr * y / r;
    }
  }
  J.row(0) *= fx;
  J.row(1) *= fy;
  return J;
}

bool Intrinsics::ProjectCam(const Eigen::Vector3d& p, Eigen::Vector2d* px,
                            Eigen::Matrix<double, 2, 3>* d_px_d_pcam) const {
  if (p.z() <= 1e-12) return false;
  const double iz = 1.0 / p.z();
  const double x = p.x() * iz, y = p.y() * iz;
  double xd, yd;
  Distort(x, y, &xd, &yd);
  *px = Eigen::Vector2d(fx * xd + cx, fy * yd + cy);
  if (d_px_d_pcam) {
    Eigen::Matrix<double, 2, 3> dn;
    dn << iz, 0, -x * iz, 0, iz, -y * iz;
    *d_px_d_pcam = DistortJacobian(Eigen::Vector2d(x, y)) * dn;
  }
  return true;
}

Eigen::Vector2d Intrinsics::Undistort(const Eigen::Vector2d& px) const {
  const Eigen::Vector2d target((px.x() - cx) / fx, (px.y() - cy) / fy);
  Eigen::Vector2d xn = target;  // distortion is mild near the centre: a good start
  for (int it = 0; it < 20; ++it) {
    double xd, yd;
    Distort(xn.x(), xn.y(), &xd, &yd);
    const Eigen::Vector2d err(xd - target.x(), yd - target.y());
    if (err.squaredNorm() < 1e-24) break;
    Eigen::Matrix2d J = DistortJacobian(xn);
    J.row(0) /= fx;
    J.row(1) /= fy;
    const double det = J.determinant();
    if (std::abs(det) < 1e-12) break;
    xn -= J.inverse() * err;
  }
  return xn;
}

void Camera::Ray(const Eigen::Vector2d& px, Eigen::Vector3d* origin, Eigen::Vector3d* dir) const {
  const Eigen::Vector2d xn = intrinsics.Undistort(px);
  const Eigen::Matrix3d R = pose.R();
  *origin = -(R.transpose() * pose.tvec);
  *dir = (R.transpose() * Eigen::Vector3d(xn.x(), xn.y(), 1.0)).normalized();
}

}  // namespace mocap
