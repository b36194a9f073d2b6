// Pipeline glue with timings.
#include "reconstruct/reconstruct.h"

#include <atomic>
#include <exception>
#include <mutex>
#include <chrono>
#include <cmath>
#include <thread>

namespace mocap {

bool ReconstructOptions::IsValid(std::string* e) const {
  return correspond.IsValid(e) && track.IsValid(e) && label.IsValid(e) && fill.IsValid(e) &&
         filter.IsValid(e);
}

void ParallelFor(int n, int threads, const std::function<void(int)>& fn) {
  if (threads <= 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = std::min(threads, std::max(1, n));
  if (threads == 1) {
    for (int i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<int> next{0};
  std::vector<std::thread> pool;
  std::exception_ptr err;
  std::mutex mu;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&] {
      try {
        for (int i; (i = next.fetch_add(1)) < n;) fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> l(mu);
        if (!err) err = std::current_exception();
        next = n;
      }
    });
  for (auto& th : pool) th.join();
  if (err) std::rethrow_exception(err);
}

std::vector<std::vector<Point3D>> TriangulateFrames(const Rig& rig, const Detections& det,
                                                    const CorrespondOptions& opt, int threads,
                                                    const ProgressFn& progress) {
  const int n = det.num_frames();
  std::vector<std::vector<Point3D>> out(n);
  std::atomic<long> done{0};
  std::mutex mu;
  ParallelFor(n, threads, [&](int f) {
    const auto obs = PrepareObservations(rig, det.frames[f]);
    out[f] = CorrespondFrame(rig, obs, opt);
    const long d = ++done;
    if (progress && (d % 64 == 0 || d == n)) {
      std::lock_guard<std::mutex> l(mu);
      progress(d, n);
    }
  });
  return out;
}

MarkerTrajectories Reconstruct(const Rig& rig, const Detections& det, double fps, const MarkerSet& ms,
                               const Skeleton& skel, const ReconstructOptions& o,
                               ReconstructSummary* summary, const ProgressFn& progress) {
  using Clock = std::chrono::steady_clock;
  ReconstructSummary s;
  s.frames = det.num_frames();
  auto t0 = Clock::now();
  const auto pts = TriangulateFrames(rig, det, o.correspond, o.threads, progress);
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
  std::vector<Track> tracks = TrackPoints(pts, o.track);
  auto t2 = Clock::now();
  s.tracks = static_cast<int>(tracks.size());
  MarkerTrajectories m = LabelTracks(&tracks, s.frames, fps, ms, skel, o.label, &s.label);
  auto t3 = Clock::now();
  FillGaps(&m, o.fill, &s.fill);
  FilterTrajectories(&m, o.filter, &s.spikes_removed);
  s.seconds_fill = std::chrono::duration<double>(Clock::now() - t3).count();
  s.seconds_correspond = std::chrono::duration<double>(t1 - t0).count();
  s.seconds_track = std::chrono::duration<double>(t2 - t1).count();
  s.seconds_label = std::chrono::duration<double>(t3 - t2).count();
  if (summary) *summary = s;
  return m;
}

}  // namespace mocap
