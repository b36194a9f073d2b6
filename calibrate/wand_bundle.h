// The bundle adjustment behind the wand calibration, exposed on its own so that the
// benchmark and the tests can run it on a problem they build. A frame's wand is one
// parameter block: the point of marker 0 and a unit direction (R^3 x S^2), so the
// marker spacing holds exactly; a single LED is a point (R^3) and the scale gauge is
// held by keeping the distance between the first two cameras.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "core/camera.h"

namespace mocap::calib {

struct WandObservation {
  int frame = 0;
  int camera = 0;
  int n = 0;                                // markers in the observation: 1, 2 or 3
  std::array<Eigen::Vector2d, 3> px{};      // distorted pixels, ordered along the image line
  std::array<Eigen::Vector2d, 3> xn{};      // the same, undistorted normalized coordinates
  bool flipped = false;                     // px[0] is the wand's last marker, not its first
  bool inlier = true;                       // used by the adjustment
  // Pixel of wand marker i (the flip applied).
  const Eigen::Vector2d& Px(int i) const { return px[flipped ? n - 1 - i : i]; }
  const Eigen::Vector2d& Xn(int i) const { return xn[flipped ? n - 1 - i : i]; }
};

struct WandBundleProblem {
  std::vector<double> offsets;               // marker positions along the wand, metres ({0} for one LED)
  std::vector<Camera> cameras;               // intrinsics and cam_from_world poses (updated)
  std::vector<std::array<double, 6>> wands;  // per frame: marker-0 point and unit direction
  std::vector<bool> frame_used;              // frames with a wand in the adjustment
  std::vector<WandObservation> obs;
  int fixed_camera = 0;                      // holds the gauge: its pose is constant
  int scale_camera = 1;                      // one LED only: its distance to fixed_camera is kept
};

// How the residuals are differentiated (calibrate/wand_cost.h).
enum class WandDerivatives { kAnalytic, kAutomatic, kNumeric };

// Linear solvers of the adjustment's steps. All but the last eliminate the wand blocks
// (Schur complement) and solve the reduced camera system; SPARSE_SCHUR was the fastest
// in bench/bench_calibrate.cpp even for 8 cameras (docs/calibration.md).
enum class BundleLinearSolver {
  kSparseSchur,            // reduced camera system factored as a sparse matrix
  kDenseSchur,             // the same, as a dense matrix
  kIterativeSchur,         // conjugate gradients on the implicit Schur complement, SCHUR_JACOBI
  kSparseNormalCholesky,   // no elimination: Ceres' default
};

struct BundleOptions {
  double robust_loss_px = 1.0;     // Cauchy scale of the first pass; <= 0 for none
  double outlier_sigmas = 5.0;     // after the robust pass, drop observations beyond this; <= 0: no second pass
  bool refine_intrinsics = false;  // fx, fy, cx, cy and the first two distortion terms per camera
  int max_iterations = 100;
  int threads = 2;
  // Defaults are the fast setup; the others exist for the benchmark's comparisons.
  WandDerivatives derivatives = WandDerivatives::kAnalytic;
  BundleLinearSolver solver = BundleLinearSolver::kSparseSchur;
  // Ceres' function tolerance: stop when the cost changes by less than this fraction of
  // itself. At 1e-10 the parameters are within about sqrt(1e-10 x residuals) standard
  // deviations of the optimum (0.004 for the 141,768 residuals of studio-8 x 3000 frames).
  double function_tolerance = 1e-10;
};

struct BundleSummary {
  bool converged = false;
  std::string message;
  int iterations = 0;
  int residuals = 0;         // scalar residuals of the last pass
  int parameters = 0;        // free parameters of the last pass (gauge removed)
  int outliers = 0;          // observations dropped
  double initial_rms_px = 0;
  double rms_px = 0;         // sqrt(mean over marker observations of |error|^2)
  double seconds = 0;
};

BundleSummary RunWandBundle(const BundleOptions& options, WandBundleProblem* problem);

// Projected-minus-observed pixel error of wand marker i in one observation.
Eigen::Vector2d WandMarkerError(const WandBundleProblem& p, const WandObservation& o, int i);
// World position of wand marker i of a frame.
Eigen::Vector3d WandMarker(const WandBundleProblem& p, int frame, int i);

}  // namespace mocap::calib
