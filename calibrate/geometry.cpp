// Triangulation and point-set alignment.
#include "calibrate/geometry.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>

#include "core/rotation.h"

namespace mocap::calib {

bool TriangulateNormalized(const std::vector<CameraPose>& poses,
                           const std::vector<Eigen::Vector2d>& xn, Eigen::Vector3d* point) {
  const int n = static_cast<int>(poses.size());
  if (n < 2 || xn.size() != poses.size()) return false;
  // Each view gives two rows of A [X;1] = 0 from x * P3 - P1 and y * P3 - P2.
  Eigen::MatrixXd A(2 * n, 4);
  for (int i = 0; i < n; ++i) {
    Eigen::Matrix<double, 3, 4> P;
    P.leftCols<3>() = poses[i].R();
    P.col(3) = poses[i].tvec;
    A.row(2 * i) = xn[i].x() * P.row(2) - P.row(0);
    A.row(2 * i + 1) = xn[i].y() * P.row(2) - P.row(1);
  }
  // Row scaling keeps distant views from dominating.
  for (int r = 0; r < A.rows(); ++r) {
    const double s = A.row(r).norm();
    if (s > 0) A.row(r) /= s;
  }
  // The null vector of A: the least eigenvector of the 4x4 normal matrix (rows scaled
  // to unit norm keep it well conditioned; the refinement below polishes the point).
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(A.transpose() * A);
  const Eigen::Vector4d X = eig.eigenvectors().col(0);
  if (std::abs(X(3)) < 1e-12) return false;
  *point = X.head<3>() / X(3);
  if (!point->allFinite()) return false;
  return true;
}

bool TriangulatePixels(const std::vector<const Camera*>& cams, const std::vector<Eigen::Vector2d>& px,
                       Eigen::Vector3d* point) {
  std::vector<CameraPose> poses;
  std::vector<Eigen::Vector2d> xn;
  for (size_t i = 0; i < cams.size(); ++i) {
    poses.push_back(cams[i]->pose);
    xn.push_back(cams[i]->intrinsics.Undistort(px[i]));
  }
  Eigen::Vector3d X;
  if (!TriangulateNormalized(poses, xn, &X)) return false;
  for (int it = 0; it < 5; ++it) {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < cams.size(); ++i) {
      Eigen::Vector2d p;
      Eigen::Matrix<double, 2, 3> J;
      if (!cams[i]->intrinsics.ProjectCam(cams[i]->pose.CamFromWorld(X), &p, &J)) return false;
      const Eigen::Matrix<double, 2, 3> Jw = J * cams[i]->pose.R();
      H += Jw.transpose() * Jw;
      g += Jw.transpose() * (p - px[i]);
    }
    const Eigen::Vector3d dx = H.ldlt().solve(-g);
    if (!dx.allFinite()) return false;
    X += dx;
    if (dx.norm() < 1e-10) break;
  }
  *point = X;
  return X.allFinite();
}

double RayDistance(const Camera& cam, const Eigen::Vector2d& px, const Eigen::Vector3d& point) {
  Eigen::Vector3d o, d;
  cam.Ray(px, &o, &d);
  const Eigen::Vector3d v = point - o;
  return (v - d * d.dot(v)).norm();
}

Similarity AlignPoints(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b,
                       bool with_scale) {
  const int n = static_cast<int>(a.size());
  Eigen::Vector3d ma = Eigen::Vector3d::Zero(), mb = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= n;
  mb /= n;
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  double va = 0;
  for (int i = 0; i < n; ++i) {
    S += (b[i] - mb) * (a[i] - ma).transpose();
    va += (a[i] - ma).squaredNorm();
  }
  S /= n;
  va /= n;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
  Similarity s;
  s.R = svd.matrixU() * D * svd.matrixV().transpose();
  s.scale = with_scale && va > 0 ? (svd.singularValues().asDiagonal() * D).trace() / va : 1.0;
  s.t = mb - s.scale * s.R * ma;
  return s;
}

void TransformRig(const Similarity& new_from_old, Rig* rig) {
  // x_cam = R x_old + t and x_old = R_s^T (x_new - t_s) / s; a scaled rig keeps
  // x_cam up to the scale, so the camera translation scales too.
  for (Camera& c : rig->cameras) {
    if (!c.has_pose) continue;
    const Eigen::Matrix3d R = c.pose.R();
    const Eigen::Matrix3d Rn = R * new_from_old.R.transpose();
    const Eigen::Vector3d tn = new_from_old.scale * c.pose.tvec - Rn * new_from_old.t;
    c.pose = CameraPose::FromRt(Rn, tn);
  }
}

}  // namespace mocap::calib

namespace mocap::calib {

RigComparison CompareRigs(const Rig& est, const Rig& truth, bool with_scale) {
  std::vector<Eigen::Vector3d> a, b;
  for (int i = 0; i < est.size(); ++i) {
    a.push_back(est.cameras[i].pose.CentreInWorld());
    b.push_back(truth.cameras[i].pose.CentreInWorld());
  }
  // Centres that do not span a plane (two cameras, or all in a row) leave the turn about
  // their line free: then each camera's axes, a rig's width out, take part as well.
  std::vector<Eigen::Vector3d> fa = a, fb = b;
  auto spread = [](const std::vector<Eigen::Vector3d>& pts) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : pts) mean += p / double(pts.size());
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    for (const auto& p : pts) S += (p - mean) * (p - mean).transpose();
    return Eigen::Vector3d(Eigen::JacobiSVD<Eigen::Matrix3d>(S).singularValues());
  };
  if (!b.empty()) {
    const Eigen::Vector3d sv = spread(b), sva = spread(a);
    if (b.size() < 3 || sv(1) < 1e-6 * sv(0)) {
      // Axis lengths in each rig's own scale, so that a similarity still fits.
      const double L = sv(0) > 0 ? std::sqrt(sv(0)) : 1.0;
      const double la = with_scale && sv(0) > 0 ? std::sqrt(sva(0)) : L;
      for (int i = 0; i < est.size(); ++i)
        for (int k = 0; k < 3; ++k) {
          fa.push_back(a[i] + la * est.cameras[i].pose.R().row(k).transpose());
          fb.push_back(b[i] + L * truth.cameras[i].pose.R().row(k).transpose());
        }
    }
  }
  const Similarity s = AlignPoints(fa, fb, with_scale);
  RigComparison r;
  r.scale = s.scale;
  double sum = 0;
  for (int i = 0; i < est.size(); ++i) {
    const double e = (s(a[i]) - b[i]).norm();
    // Orientation in the truth's frame: R_cam_from_truth = R_cam_from_est * R_s^T.
    const double ang =
        RotationAngle(est.cameras[i].pose.R() * s.R.transpose(), truth.cameras[i].pose.R());
    r.centre_error_m.push_back(e);
    r.angle_error_rad.push_back(ang);
    sum += e * e;
    r.max_centre_error_m = std::max(r.max_centre_error_m, e);
    r.max_angle_error_rad = std::max(r.max_angle_error_rad, ang);
  }
  r.rms_centre_error_m = est.size() ? std::sqrt(sum / est.size()) : 0;
  return r;
}

}  // namespace mocap::calib
