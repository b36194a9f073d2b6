// Per-frame inverse kinematics: all joint angles of a frame from all of its markers at
// once, by weighted least squares of marker residuals (Ceres), warm-started from the
// previous frame. Bone lengths are the skeleton's, constant by construction.
#pragma once
#include <functional>
#include <string>

#include "core/markers.h"
#include "core/markerset.h"
#include "core/skeleton.h"

namespace mocap {

struct IKOptions {
  double robust_scale = 0.02;   // metres: residuals beyond this are down-weighted (Cauchy)
  double smoothness = 1e-3;     // weight of (value - previous frame's value), per rad or m
  int max_iterations = 50;      // per frame
  int min_markers = 4;          // frames with fewer labelled markers are left at the previous pose
  bool IsValid(std::string* error) const;
};

struct IKSummary {
  int frames = 0;
  int skipped_frames = 0;           // too few markers
  double rms_residual_m = 0;        // marker residual over all solved frames
  double mean_markers = 0;          // markers used per frame
  double seconds = 0;
};

Motion SolveIK(const Skeleton& skel, const MarkerSet& ms, const MarkerTrajectories& markers,
               const IKOptions& opt, IKSummary* summary,
               const std::function<void(long, long)>& progress = {});

}  // namespace mocap
