// Per-frame inverse kinematics: all joint angles of a frame from all of its markers at
// once, by weighted least squares of marker residuals with a robust (Cauchy) loss,
// joint limits, a warm start from the previous frames and a temporal smoothness term.
// Bone lengths are the skeleton's, constant by construction. Missing markers (NaN
// samples) are left out of their frame.
//
// Two solvers give the same answer: the analytic-Jacobian Levenberg-Marquardt of
// retarget/frame_solver.h (the default, thousands of frames per second) and a generic
// Ceres problem per frame with automatic differentiation (the reference it is checked
// and benchmarked against).
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "core/markers.h"
#include "core/markerset.h"
#include "core/skeleton.h"

namespace mocap {

enum class IKSolver { kAnalytic, kCeres };

struct IKOptions {
  IKSolver solver = IKSolver::kAnalytic;  // analytic LM (fast) or Ceres autodiff (reference)
  double robust_scale = 0.02;   // metres: residuals beyond this are down-weighted (Cauchy)
  double smoothness = 1e-3;     // weight of (value - previous frame's value), per rad or m
  int max_iterations = 50;      // per frame
  int min_markers = 4;          // frames with fewer labelled markers are left at the previous pose
  bool use_limits = true;       // keep channels within the skeleton's joint limits (where set)
  bool predict = true;          // warm start from a constant-velocity prediction, not the last pose
  // A frame whose solution leaps (a joint moving far more than any marker: the solve
  // took another branch, such as an arm turned about its axis the other way) is solved
  // again held closer to the previous pose, and that is kept when it fits as well.
  bool branch_guard = true;
  double outlier_distance = 0.03;  // metres: a solved marker this far off counts as an outlier
  // Per-take marker placement: when the first pass leaves more than this share of the
  // samples beyond outlier_distance (the marker set is not where this subject wears its
  // markers), every marker's offset in its segment is re-estimated from the solved poses
  // of up to place_markers_frames frames spread over the take, alternating with
  // re-solving those frames place_markers_rounds times, and the take is solved again
  // (kept if it fits better). 0 rounds: never.
  double place_markers_outlier_share = 0.05;
  int place_markers_rounds = 30;
  int place_markers_frames = 120;
  double place_markers_prior_m = 0.05;  // how far the offsets move freely from the marker set's
  // Gaps: a channel that moves markers missing from a frame (the thigh's, the knee's...
  // when the leg's markers are lost) is pulled towards a reference with weight
  // gap_prior (per rad or m) times the square of the share of its markers that are
  // missing (the root, which moves every marker, is barely touched by a lost leg),
  // instead of the smoothness weight alone: first towards its previous frame's value
  // (held), then, when gap_interpolation is on, the take's frames with missing markers
  // are solved again towards the channel interpolated across the gap from the frames on
  // both sides where all of its markers are seen (a cubic meeting their values and,
  // on short gaps, their velocities). The remaining markers still decide what they see;
  // the prior holds what they do not. 0: no gap prior (the smoothness term alone).
  // Frames with every marker are solved as without it.
  double gap_prior = 0.01;
  double gap_edge_prior = 1.0;  // the same beside the gap's sides, fading to gap_prior within 0.1 s
  bool gap_interpolation = true;
  bool IsValid(std::string* error) const;
};

struct IKSummary {
  int frames = 0;
  int skipped_frames = 0;           // too few markers
  double rms_residual_m = 0;        // marker residual over all solved frames (outliers included)
  double inlier_rms_residual_m = 0; // the same without the outlier samples
  long outlier_samples = 0;         // marker samples left further than outlier_distance
  double mean_markers = 0;          // markers used per frame
  double mean_iterations = 0;       // solver iterations per solved frame (both gap passes)
  long gap_frames = 0;              // frames solved with a gap prior (some marker missing)
  long branch_frames = 0;           // frames whose leap the branch guard held back
  double seconds = 0;
  // Per-take marker placement (IKOptions::place_markers_*): whether it ran, the first
  // pass's figures, and how far the markers moved (RMS and largest).
  bool markers_placed = false;
  bool bones_fitted = false;        // ... with the bone lengths (SolveIK's `fitted`)
  double first_pass_rms_residual_m = 0;
  long first_pass_outlier_samples = 0;
  double marker_shift_rms_m = 0;
  double marker_shift_max_m = 0;
  int place_markers_rounds = 0;     // rounds it took (it stops when a round gains under 1 %)
};

// `fitted`, when given, lets the per-take marker placement fit the bone lengths too
// (along the skeleton's bone directions): it receives the skeleton the motion is for,
// `skel` itself when the placement did not run or changed nothing. Without it the
// skeleton is kept and only the markers are placed.
Motion SolveIK(const Skeleton& skel, const MarkerSet& ms, const MarkerTrajectories& markers,
               const IKOptions& opt, IKSummary* summary,
               const std::function<void(long, long)>& progress = {}, Skeleton* fitted = nullptr);

// Pairs the marker set with the trajectories: for each marker set entry that has both a
// trajectory column and a segment in the skeleton, its column, joint and offset.
struct MarkerBinding {
  int column = 0;     // in MarkerTrajectories
  int marker = 0;     // in MarkerSet
  int joint = 0;      // in Skeleton
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};
std::vector<MarkerBinding> BindMarkers(const Skeleton& skel, const MarkerSet& ms,
                                       const MarkerTrajectories& markers);

// Root channels from a rigid fit of the rest-pose marker positions to observed ones
// (the other channels of `values` are left as they are).
void InitialiseRootFromMarkers(const Skeleton& skel, const std::vector<int>& joint,
                               const std::vector<Eigen::Vector3d>& offset,
                               const std::vector<Eigen::Vector3d>& observed, double* values);

namespace internal {
Motion SolveIKCeres(const Skeleton& skel, const std::vector<MarkerBinding>& bind,
                    const MarkerTrajectories& markers, const IKOptions& opt, IKSummary* summary,
                    const std::function<void(long, long)>& progress);
}  // namespace internal

}  // namespace mocap
