// One camera's intrinsics from views of a calibration target: OpenCV's calibrateCamera
// (pinhole-radtan) or an equidistant-lens focal search and a Ceres refinement (fisheye-kb),
// with views that fit badly dropped and reported, single misplaced corners left out, and
// the parameters' standard deviations from the Jacobian at the optimum.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "calibrate/target.h"
#include "core/camera.h"

namespace mocap::calib {

struct IntrinsicsOptions {
  LensModel model = LensModel::kPinholeRadtan;  // lens model to fit
  int min_points_per_view = 6;        // fewer detected points: the view is not used
  int min_views = 3;                  // fewer usable views: an error
  double outlier_view_factor = 3.0;   // a view whose RMS exceeds this x the median is dropped...
  double outlier_view_min_px = 2.0;   // ...if it also exceeds this (a misdetected board, not a blurred one)
  // Single misplaced corners: a point further off than outlier_point_sigmas robust sds
  // and than outlier_point_min_px is left out. kAuto: for fisheye-kb only, so that
  // pinhole-radtan gives calibrateCamera's result on the same points.
  enum class PointRejection { kAuto, kOff, kOn };
  PointRejection reject_points = PointRejection::kAuto;
  double outlier_point_sigmas = 5.0;
  double outlier_point_min_px = 0.5;
  bool fix_k3 = false;                // radtan: hold k3 at zero (narrow lenses)
  bool IsValid(std::string* error) const;
};

struct ViewQuality {
  std::string name;
  int points = 0;             // detected
  int points_rejected = 0;    // of them, left out as outliers
  double rms_px = 0;          // of this view with the final intrinsics (also when dropped)
  bool used = true;
  std::string reason;         // why it was dropped
  Eigen::Vector3d rvec{0, 0, 0}, tvec{0, 0, 0};  // board pose (cam_from_board)
};

struct IntrinsicsSummary {
  Intrinsics intrinsics;
  double rms_px = 0;                  // over the used views: sqrt(mean |error|^2), OpenCV's figure
  int views_used = 0;
  int points_used = 0;
  std::vector<ViewQuality> views;
  // Standard deviations of fx fy cx cy and the distortion terms (as Intrinsics::dist).
  std::array<double, 4> std_fxfycxcy{0, 0, 0, 0};
  std::array<double, 5> std_dist{0, 0, 0, 0, 0};
  double coverage = 0;                // fraction of an 8 x 8 grid of image cells holding points
  std::vector<std::string> warnings;
};

// `views` must all come from one camera of the given image size. Throws Error (naming
// the views) when too few are usable.
IntrinsicsSummary CalibrateIntrinsics(const std::vector<BoardView>& views, const TargetSpec& target,
                                      int width, int height, const IntrinsicsOptions& options);

}  // namespace mocap::calib
