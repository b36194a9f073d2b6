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

bool StaticMaskOptions::IsValid(std::string* e) const {
  if (!(radius_px > 0 && radius_px < 10)) return *e = "static mask radius must be in (0, 10) px", false;
  if (!(min_fraction > 0 && min_fraction <= 1)) return *e = "static mask fraction must be in (0, 1]", false;
  if (!(min_seconds >= 0)) return *e = "static mask seconds must be >= 0", false;
  return true;
}

std::vector<StaticSpot> MaskStaticDetections(Detections* det, double fps, const StaticMaskOptions& o,
                                             long* removed) {
  if (removed) *removed = 0;
  std::vector<StaticSpot> spots;
  const int F = det->num_frames();
  if (!o.enabled || F == 0 || !(fps > 0) || F < o.min_seconds * fps) return spots;
  const double need = o.min_fraction * F;
  auto key = [](long cx, long cy) { return (cy << 32) ^ (cx & 0xFFFFFFFFl); };
  // A frame may list fewer cameras than the take (bad input): those frames have none.
  auto at = [&](int f, int c) -> std::vector<Centroid>* {
    auto& fr = det->frames[f];
    return c < static_cast<int>(fr.size()) ? &fr[c] : nullptr;
  };
  static const std::vector<Centroid> kNone;
  auto cam = [&](int f, int c) -> const std::vector<Centroid>& {
    const auto* v = at(f, c);
    return v ? *v : kNone;
  };
  for (int c = 0; c < det->num_cameras; ++c) {
    // Detections per one-pixel cell over the take; a static spot fills the 3x3 block
    // around its cell in nearly every frame, a moving marker only briefly.
    std::unordered_map<long, int> count;
    for (int f = 0; f < F; ++f)
      for (const Centroid& p : cam(f, c))
        if (std::isfinite(p.x) && std::isfinite(p.y))
          ++count[key(std::lround(std::floor(p.x)), std::lround(std::floor(p.y)))];
    std::vector<std::pair<long, long>> candidates;
    for (const auto& [k, n] : count) {
      const long cx = static_cast<int32_t>(k & 0xFFFFFFFFl), cy = k >> 32;
      long block = 0;
      for (long dy = -1; dy <= 1; ++dy)
        for (long dx = -1; dx <= 1; ++dx) {
          const auto it = count.find(key(cx + dx, cy + dy));
          if (it != count.end()) block += it->second;
        }
      if (block >= need) candidates.push_back({cx, cy});
    }
    std::vector<StaticSpot> mine;
    for (const auto& [cx, cy] : candidates) {
      // The mean of the detections near the cell, then the frames with one close to it.
      double sx = 0, sy = 0;
      long n = 0;
      for (int f = 0; f < F; ++f)
        for (const Centroid& p : cam(f, c))
          if (std::abs(p.x - (cx + 0.5)) < 1.5 && std::abs(p.y - (cy + 0.5)) < 1.5) {
            sx += p.x;
            sy += p.y;
            ++n;
          }
      if (n == 0) continue;
      StaticSpot s{c, sx / n, sy / n, 0};
      bool known = false;
      for (const StaticSpot& q : mine) known |= std::hypot(q.x - s.x, q.y - s.y) < 2 * o.radius_px;
      if (known) continue;
      for (int f = 0; f < F; ++f)
        for (const Centroid& p : cam(f, c))
          if (std::hypot(p.x - s.x, p.y - s.y) < o.radius_px) {
            ++s.frames;
            break;
          }
      if (s.frames >= need) mine.push_back(s);
    }
    if (mine.empty()) continue;
    for (int f = 0; f < F; ++f) {
      std::vector<Centroid>* pv = at(f, c);
      if (!pv) continue;
      auto& v = *pv;
      const size_t before = v.size();
      v.erase(std::remove_if(v.begin(), v.end(),
                             [&](const Centroid& p) {
                               for (const StaticSpot& s : mine)
                                 if (std::hypot(p.x - s.x, p.y - s.y) < o.radius_px) return true;
                               return false;
                             }),
              v.end());
      if (removed) *removed += static_cast<long>(before - v.size());
    }
    spots.insert(spots.end(), mine.begin(), mine.end());
  }
  return spots;
}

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
