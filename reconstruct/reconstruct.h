// The reconstruction pipeline from 2D centroids to labelled 3D trajectories:
// correspondence + triangulation per frame, tracking, labelling.
#pragma once
#include <functional>
#include <string>

#include "core/detections.h"
#include "core/markers.h"
#include "core/markerset.h"
#include "core/parallel.h"  // ParallelFor, for the callers that spread frames over threads
#include "core/rig.h"
#include "core/static_mask.h"
#include "core/skeleton.h"
#include "reconstruct/detect.h"
#include "reconstruct/fill.h"
#include "reconstruct/filter.h"
#include "reconstruct/label.h"
#include "reconstruct/track.h"
#include "reconstruct/triangulate.h"

namespace mocap {

struct ReconstructOptions {
  StaticMaskOptions mask;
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
  int static_spots = 0;          // masked static spots over all cameras
  long masked_detections = 0;    // detections removed with them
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

// Per-frame 3D points from 2D centroids (FrameMatcher). Frames are matched in runs of
// kMatchRunFrames, the runs in parallel on `threads` threads (0: one per core), each run
// frame after frame: its first frame all-pairs, every later one seeded from the
// predictions of a tracker over the run's frames so far (CorrespondOptions::seed).
// The result does not depend on the number of threads.
constexpr int kMatchRunFrames = 1024;  // 8.5 s at 120 fps
std::vector<std::vector<Point3D>> TriangulateFrames(const Rig& rig, const Detections& det,
                                                    const CorrespondOptions& opt, int threads,
                                                    const ProgressFn& progress = {});

// TriangulateFrames followed by TrackPoints, without keeping the frames' points unless
// `points` is given: a take of one run is tracked by the tracker that seeds it.
// `seconds_track` (if given) receives the time spent tracking.
std::vector<Track> TriangulateAndTrack(const Rig& rig, const Detections& det, const CorrespondOptions& copt,
                                       const TrackOptions& topt, int threads,
                                       std::vector<std::vector<Point3D>>* points = nullptr,
                                       const ProgressFn& progress = {}, double* seconds_track = nullptr);

MarkerTrajectories Reconstruct(const Rig& rig, const Detections& det, double fps, const MarkerSet& ms,
                               const Skeleton& skel, const ReconstructOptions& opt,
                               ReconstructSummary* summary, const ProgressFn& progress = {});

}  // namespace mocap
