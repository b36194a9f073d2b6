// The reconstruction pipeline from 2D centroids to labelled 3D trajectories:
// correspondence + triangulation per frame, tracking, labelling.
#pragma once
#include <functional>
#include <string>

#include "core/detections.h"
#include "core/markers.h"
#include "core/markerset.h"
#include "core/rig.h"
#include "core/skeleton.h"
#include "reconstruct/detect.h"
#include "reconstruct/fill.h"
#include "reconstruct/filter.h"
#include "reconstruct/label.h"
#include "reconstruct/track.h"
#include "reconstruct/triangulate.h"

namespace mocap {

struct ReconstructOptions {
  CorrespondOptions correspond;
  TrackOptions track;
  LabelOptions label;
  FillOptions fill;
  FilterOptions filter;
  int threads = 0;  // 0: one per core
  bool IsValid(std::string* error) const;
};

struct ReconstructSummary {
  int frames = 0;
  long points = 0;               // 3D points triangulated over all frames
  double mean_rays = 0;          // cameras per point
  double rms_residual_px = 0;    // over all points
  int tracks = 0;
  LabelSummary label;
  FillSummary fill;
  int spikes_removed = 0;
  double seconds_correspond = 0, seconds_track = 0, seconds_label = 0, seconds_fill = 0;
};

using ProgressFn = std::function<void(long done, long total)>;

// Per-frame 3D points from 2D centroids (parallel over frames).
std::vector<std::vector<Point3D>> TriangulateFrames(const Rig& rig, const Detections& det,
                                                    const CorrespondOptions& opt, int threads,
                                                    const ProgressFn& progress = {});

MarkerTrajectories Reconstruct(const Rig& rig, const Detections& det, double fps, const MarkerSet& ms,
                               const Skeleton& skel, const ReconstructOptions& opt,
                               ReconstructSummary* summary, const ProgressFn& progress = {});

// Runs `fn(i)` for i in [0, n) on `threads` threads (0: one per core).
void ParallelFor(int n, int threads, const std::function<void(int)>& fn);

}  // namespace mocap
