// Pipeline glue with timings.
#include "reconstruct/reconstruct.h"

#include <atomic>
#include <exception>
#include <mutex>
#include <chrono>
#include <cmath>
#include <thread>
#include <unordered_map>
#include <algorithm>

namespace mocap {

bool ReconstructOptions::IsValid(std::string* e) const {
  return mask.IsValid(e) && correspond.IsValid(e) && track.IsValid(e) && label.IsValid(e) && fill.IsValid(e) &&
         filter.IsValid(e);
}

namespace {

using Clock = std::chrono::steady_clock;

// Matches frames [begin, end) in order, each seeded from `tracker`'s predictions, and
// adds them to it. `sink(f, points)` receives each frame's points.
template <typename Sink>
void MatchRun(FrameMatcher* matcher, PointTracker* tracker, const Detections& det, int begin, int end,
              bool seed, std::atomic<long>* done, std::mutex* mu, const ProgressFn& progress,
              double* seconds_track, Sink&& sink) {
  std::vector<Eigen::Vector3d> pred;
  std::vector<Point3D> pts;
  const long n = det.num_frames();
  for (int f = begin; f < end; ++f) {
    if (seed) tracker->Predict(f, &pred);
    matcher->Match(det.frames[f], pred, &pts);
    const auto t0 = Clock::now();
    tracker->Add(f, pts);
    *seconds_track += std::chrono::duration<double>(Clock::now() - t0).count();
    sink(f, pts);
    const long d = ++*done;
    if (progress && (d % 64 == 0 || d == n)) {
      std::lock_guard<std::mutex> l(*mu);
      progress(d, n);
    }
  }
}

}  // namespace

namespace {

// TriangulateFrames with the seeding trackers' options.
std::vector<std::vector<Point3D>> MatchRuns(const Rig& rig, const Detections& det, const CorrespondOptions& copt,
                                            const TrackOptions& topt, int threads, const ProgressFn& progress) {
  const int n = det.num_frames();
  std::vector<std::vector<Point3D>> out(n);
  const int runs = (n + kMatchRunFrames - 1) / kMatchRunFrames;
  std::atomic<long> done{0};
  std::mutex mu;
  ParallelFor(runs, threads, [&](int r) {
    FrameMatcher matcher(rig, copt);
    PointTracker tracker(topt);
    double ignored = 0;
    MatchRun(&matcher, &tracker, det, r * kMatchRunFrames, std::min(n, (r + 1) * kMatchRunFrames), copt.seed,
             &done, &mu, progress, &ignored, [&](int f, const std::vector<Point3D>& p) { out[f] = p; });
  });
  return out;
}

}  // namespace

std::vector<std::vector<Point3D>> TriangulateFrames(const Rig& rig, const Detections& det,
                                                    const CorrespondOptions& opt, int threads,
                                                    const ProgressFn& progress) {
  return MatchRuns(rig, det, opt, TrackOptions{}, threads, progress);
}

std::vector<Track> TriangulateAndTrack(const Rig& rig, const Detections& det, const CorrespondOptions& copt,
                                       const TrackOptions& topt, int threads,
                                       std::vector<std::vector<Point3D>>* points, const ProgressFn& progress,
                                       double* seconds_track) {
  const int n = det.num_frames();
  double track_s = 0;
  std::vector<Track> tracks;
  if (n <= kMatchRunFrames) {
    // One run: its tracker's trajectories are TrackPoints' over the whole take.
    if (points) points->assign(n, {});
    std::atomic<long> done{0};
    std::mutex mu;
    FrameMatcher matcher(rig, copt);
    PointTracker tracker(topt);
    MatchRun(&matcher, &tracker, det, 0, n, copt.seed, &done, &mu, progress, &track_s,
             [&](int f, const std::vector<Point3D>& p) {
               if (points) (*points)[f] = p;
             });
    tracks = tracker.Finish();
  } else {
    std::vector<std::vector<Point3D>> local;
    std::vector<std::vector<Point3D>>& pts = points ? *points : local;
    pts = MatchRuns(rig, det, copt, topt, threads, progress);
    const auto t0 = Clock::now();
    tracks = TrackPoints(pts, topt);
    track_s = std::chrono::duration<double>(Clock::now() - t0).count();
  }
  if (seconds_track) *seconds_track = track_s;
  return tracks;
}

MarkerTrajectories Reconstruct(const Rig& rig, const Detections& det, double fps, const MarkerSet& ms,
                               const Skeleton& skel, const ReconstructOptions& o,
                               ReconstructSummary* summary, const ProgressFn& progress) {
  ReconstructSummary s;
  s.frames = det.num_frames();
  auto t0 = Clock::now();
  Detections masked;
  const Detections* use = &det;
  if (o.mask.enabled) {
    masked = det;
    s.static_spots = static_cast<int>(MaskStaticDetections(&masked, fps, o.mask, &s.masked_detections).size());
    if (s.static_spots > 0) use = &masked;
  }
  std::vector<std::vector<Point3D>> pts;
  double track_s = 0;
  std::vector<Track> tracks = TriangulateAndTrack(rig, *use, o.correspond, o.track, o.threads, &pts, progress, &track_s);
  auto t1 = Clock::now();
  double sq = 0, rays = 0;
  for (const auto& f : pts)
    for (const Point3D& p : f) {
      ++s.points;
      sq += p.residual_px * p.residual_px;
      rays += p.rays;
    }
  if (s.points) {
    s.rms_residual_px = std::sqrt(sq / s.points);
    s.mean_rays = rays / s.points;
  }
  auto t2 = Clock::now();
  s.tracks = static_cast<int>(tracks.size());
  MarkerTrajectories m = LabelTracks(&tracks, s.frames, fps, ms, skel, o.label, &s.label);
  auto t3 = Clock::now();
  FillGaps(&m, o.fill, &s.fill);
  FilterTrajectories(&m, o.filter, &s.spikes_removed);
  s.seconds_fill = std::chrono::duration<double>(Clock::now() - t3).count();
  // Tracking runs inside TriangulateAndTrack; t1..t2 is the summary over the points.
  s.seconds_correspond = std::chrono::duration<double>(t1 - t0).count() - track_s;
  s.seconds_track = track_s + std::chrono::duration<double>(t2 - t1).count();
  s.seconds_label = std::chrono::duration<double>(t3 - t2).count();
  if (summary) *summary = s;
  return m;
}

}  // namespace mocap
