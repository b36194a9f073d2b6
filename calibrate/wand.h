// Rig calibration from a wand wave: a wand of 1, 2 or 3 collinear markers of known
// spacing waved through the volume, seen as unlabelled 2D centroids by every camera.
//
//   1. Per camera and frame, the wand's markers are picked out of the centroids (the
//      right count, collinear, plausible spacing ratio) and ordered along the line.
//   2. Poses are initialised from the pair of cameras sharing the most views (essential
//      matrix with RANSAC, scale from the wand length), then camera by camera: PnP
//      against the wand points triangulated so far, or, for a camera that never sees a
//      point together with two calibrated cameras, the essential matrix with the
//      calibrated camera it shares most views with.
//   3. Bundle adjustment (Ceres) over all poses and every frame's wand (a point and a
//      unit direction, so the spacing is a hard constraint), optionally intrinsics,
//      first with a robust loss, then without it on the inliers.
#pragma once
#include <string>
#include <vector>

#include "core/detections.h"
#include "core/rig.h"
#include "core/static_mask.h"

namespace mocap::calib {

struct WandSpec {
  std::vector<double> spacings{0.5};  // metres between consecutive markers from one end; {0}: one LED
  int NumMarkers() const;
  double Length() const;              // end to end, metres (0 for one LED)
  std::vector<double> Offsets() const;  // of each marker from end 0 along the wand
  // "0.5", "0.2,0.3" or "0"; throws UsageError on a bad list.
  static WandSpec Parse(const std::string& text);
  bool IsValid(std::string* error) const;
};

struct WandOptions {
  WandSpec wand;                     // the wand's geometry
  double collinear_tol_px = 3.0;     // a 3-marker wand's middle marker may lie this far off the line
  double ratio_tol = 0.25;           // tolerated change of the middle marker's position ratio in the image
  int min_views_per_camera = 30;     // frames in which each camera must see the wand
  int min_shared_views = 15;         // for a camera pair to be used in the initialisation
  double init_threshold_px = 6.0;    // RANSAC inlier threshold of the initialisation
  double robust_loss_px = 1.0;       // scale of the Cauchy loss in the first adjustment
  double outlier_sigmas = 5.0;       // observations beyond this many robust sigmas are dropped
  bool refine_intrinsics = false;    // also adjust fx, fy, cx, cy and the first two distortion terms
  bool refine_existing = false;      // start from the poses of the rig given (a bumped camera is re-posed)
  double bumped_threshold_px = 4.0;  // refining: a camera whose pairs' wand error exceeds this is re-posed
                                     // (and one far above the rig's typical pair error, see wand.cpp)
  int max_iterations = 100;          // per adjustment
  int threads = 2;                   // Ceres threads
  bool upright = true;               // rotate the result so that Z points up (cameras mounted upright)
  // Static spots (reflections, lamps, other cameras' strobes) are masked before the wand
  // is looked for; the wave's frame rate gives the mask its minimum duration.
  StaticMaskOptions mask;
  double fps = 120;
  // After the first adjustment, a camera's frame left out for stray centroids is taken
  // back when the wand the other cameras see picks its markers out of them.
  bool recover_stray_frames = true;
  bool IsValid(std::string* error) const;
};

// Figures of one camera after the adjustment.
struct CameraQuality {
  std::string name;
  int views = 0;                // frames with the wand used
  int points = 0;               // marker observations used
  int outliers = 0;             // observations dropped as outliers
  double rms_px = 0;            // sqrt(mean squared 2D reprojection error)
  double ray_residual_mm = 0;   // mean distance of the 3D marker to the observation's ray
  int static_spots = 0;         // static spots masked in this camera's view
  int recovered_views = 0;      // frames with stray centroids taken back from the other cameras' wand
  double coverage = 0;          // fraction of a 8 x 8 grid of image cells holding points
  bool poor_coverage = false;
  std::string warning;          // empty when nothing to say
};

// One observation and its residual, for plots and reports.
struct Residual {
  int camera = 0;
  Eigen::Vector2d px{0, 0};     // observed
  Eigen::Vector2d error{0, 0};  // projected minus observed
};

struct WandSummary {
  bool converged = false;
  std::string message;          // why the solver stopped
  int frames_used = 0;
  int static_spots = 0;         // masked, over all cameras
  long masked_detections = 0;   // the detections removed with them
  int recovered_views = 0;      // camera frames with stray centroids taken back, over all cameras
  int observations = 0;         // 2D marker observations in the adjustment
  int parameters = 0;           // free parameters (gauge removed)
  int iterations = 0;
  double initial_rms_px = 0;    // after the initialisation
  double rms_px = 0;            // final, all cameras
  // Wand length per frame with the final rig, over the frames with the wand seen by two
  // cameras or more. Never the adjustment's own wands: those have the nominal length.
  int wand_length_frames = 0;
  // Free triangulation: each end marker on its own.
  double wand_length_mean_mm = 0;
  double wand_length_std_mm = 0;
  double wand_length_noise_std_mm = 0;  // what the residual noise alone gives that std (first order)
  // Joint triangulation: the frame's markers collinear at the known spacing ratios, the
  // length free (for a 2-marker wand the same as free triangulation).
  double wand_length_joint_mean_mm = 0;
  double wand_length_joint_std_mm = 0;
  double wand_length_joint_noise_std_mm = 0;  // first order, as above
  double seconds = 0;           // the whole calibration
  double bundle_seconds = 0;    // of which the bundle adjustment
  std::vector<CameraQuality> cameras;
  std::vector<Residual> residuals;
  std::vector<std::string> warnings;
};

// Calibrates the poses of `rig` (intrinsics given; names and sizes used for messages)
// from the detections of a wand wave. On return rig->cameras have poses. Throws Error
// naming the camera when the data cannot calibrate it.
WandSummary CalibrateRigFromWand(const Detections& detections, const WandOptions& options,
                                 Rig* rig);

}  // namespace mocap::calib
