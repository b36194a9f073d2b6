// Rig calibration from views of a board seen by several cameras at once (the approach
// of MC-Calib):
//
//   1. Per camera and view, the board's pose from PnP on its detected points (given
//      intrinsics); a view that PnP cannot fit within `max_view_rms_px` is dropped.
//   2. Cameras are posed one by one over the camera graph: first the camera that shares
//      most views with others (it fixes the frame), then always the unposed camera that
//      shares most views with the posed ones, from the one of those shared views whose
//      relative pose fits all of them best (median reprojection error).
//   3. Ceres bundle adjustment over camera poses and board poses (optionally each
//      camera's intrinsics), first with a Cauchy loss, then without it on the inliers.
//   4. World frame as the wand path leaves it: Z up from the cameras' mean "up", X the
//      first camera's view direction levelled, the origin under the boards' centroid at
//      the height of the lowest board point (set it properly with `calibrate floor`).
#pragma once
#include <string>
#include <vector>

#include "calibrate/target.h"
#include "calibrate/wand.h"
#include "core/rig.h"

namespace mocap::calib {

struct BoardRigOptions {
  int min_points_per_view = 8;      // fewer detected points: the camera's view is not used
  int min_views_per_camera = 3;     // views used per camera, else an error naming it
  double max_view_rms_px = 3.0;     // a camera's view PnP fits worse than this: dropped (misdetected)
  double robust_loss_px = 1.0;      // scale of the Cauchy loss in the first adjustment
  double outlier_sigmas = 5.0;      // observations beyond this many robust sigmas are dropped
  bool refine_intrinsics = false;   // also adjust fx, fy, cx, cy and the distortion terms
  bool upright = true;              // rotate the result so that Z points up
  int max_iterations = 100;
  int threads = 2;
  bool IsValid(std::string* error) const;
};

// views[c][v]: camera c's detections of the board in view v (empty ids: not seen).
struct BoardRigSummary {
  bool converged = false;
  std::string message;           // why the solver stopped
  int views_used = 0;            // board poses in the adjustment
  int observations = 0;          // 2D points in the final adjustment
  double initial_rms_px = 0;     // after the initialisation
  double rms_px = 0;             // final, all cameras
  double seconds = 0;
  std::vector<int> order;        // the order in which cameras were posed
  std::vector<CameraQuality> cameras;  // views, points, outliers, rms, coverage
  std::vector<std::string> dropped;    // "camera view: reason" for views not used
  std::vector<Residual> residuals;
  std::vector<CameraPose> world_from_board;  // per view (zero where not used)
  std::vector<bool> view_used;
  std::vector<std::string> warnings;
};

// Poses (and, if asked, intrinsics) of `rig`'s cameras from board views; rig->cameras
// hold the intrinsics on entry and get their poses. Throws Error naming the camera when
// it saw the board too rarely or shares no view with the others.
BoardRigSummary CalibrateRigFromBoards(const std::vector<std::vector<BoardView>>& views,
                                       const TargetSpec& target, const BoardRigOptions& options, Rig* rig);

}  // namespace mocap::calib
