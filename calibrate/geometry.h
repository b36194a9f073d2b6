// Multi-view geometry helpers shared by the calibration stages: linear triangulation
// from several cameras, rigid and similarity alignment of point sets (Umeyama), and
// applying a change of world frame to a rig.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "core/rig.h"

namespace mocap::calib {

// Linear (DLT) triangulation from normalized undistorted image points and the
// cam_from_world poses that saw them. Returns false with fewer than two views or when
// the system is degenerate.
bool TriangulateNormalized(const std::vector<CameraPose>& poses,
                           const std::vector<Eigen::Vector2d>& xn, Eigen::Vector3d* point);

// Maximum-likelihood triangulation from distorted pixels: the linear solution refined by
// Gauss-Newton on the reprojection error. False with fewer than two usable views.
bool TriangulatePixels(const std::vector<const Camera*>& cams, const std::vector<Eigen::Vector2d>& px,
                       Eigen::Vector3d* point);

// Distance in metres from `point` to the ray of `cam` through the distorted pixel `px`.
double RayDistance(const Camera& cam, const Eigen::Vector2d& px, const Eigen::Vector3d& point);

// b ~ s * R * a + t, least squares over corresponding columns (Umeyama 1991).
struct Similarity {
  double scale = 1;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d operator()(const Eigen::Vector3d& a) const { return scale * (R * a) + t; }
};
// with_scale=false gives the rigid (Kabsch) fit. Needs >= 3 non-collinear points.
Similarity AlignPoints(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b,
                       bool with_scale);

// Re-expresses every camera pose in a new world frame: new_from_old maps old world
// coordinates to new ones (rotation + translation + scale; scale changes the units).
void TransformRig(const Similarity& new_from_old, Rig* rig);

}  // namespace mocap::calib

namespace mocap::calib {

// A calibrated rig against the truth (cameras in the same order), after the rigid (or
// similarity) alignment of the camera centres that best maps the estimate onto the
// truth; when the centres do not span a plane (two cameras, or all in a row), points
// along each camera's axes join them, so that the turn about their line is fixed too.
struct RigComparison {
  double scale = 1;                     // of the alignment (1 when rigid)
  double rms_centre_error_m = 0;
  double max_centre_error_m = 0;
  double max_angle_error_rad = 0;       // camera orientations after the alignment
  std::vector<double> centre_error_m;   // per camera
  std::vector<double> angle_error_rad;  // per camera
};
RigComparison CompareRigs(const Rig& estimate, const Rig& truth, bool with_scale);

}  // namespace mocap::calib
