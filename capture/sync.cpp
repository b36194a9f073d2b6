// FrameMatcher: timestamp-based assignment of frames to session frame indices.
#include "capture/sync.h"

#include <algorithm>
#include <cmath>

namespace mocap::capture {

FrameMatcher::FrameMatcher(int cameras, double fps, double tolerance_s, bool triggered)
    : period_(1.0 / fps), tol_(tolerance_s), triggered_(triggered), cams_(size_t(cameras)) {}

void FrameMatcher::SetStart(uint64_t t0) {
  std::lock_guard<std::mutex> lock(mu_);
  have_t0_ = true;
  t0_ = t0;
}

FrameMatcher::Match FrameMatcher::Assign(int camera, uint64_t t, uint64_t device_t, int64_t frame_id) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!have_t0_) {
    have_t0_ = true;
    t0_ = t;
  }
  Cam& c = cams_[size_t(camera)];
  Match m;
  const double since_t0 = (double(t) - double(t0_)) * 1e-9;
  if (!c.any) {
    m.frame = std::llround(since_t0 / period_);
  } else {
    const double since_last = (double(t) - double(c.last_t)) * 1e-9;
    m.frame = c.last_frame + std::llround(since_last / period_);
    if (device_t > 0 && c.last_device > 0 && device_t > c.last_device) {
      // The camera's clock says how many periods passed; a step under half a period is
      // not a frame of this rate (a clock in other units), so the host's placement stays.
      const double step = (double(device_t) - double(c.last_device)) * 1e-9 / period_;
      const int64_t by_device = c.last_frame + std::llround(step);
      const double host_index = since_t0 / period_;
      if (step >= 0.5 && std::fabs(double(by_device) - host_index) <= kMaxHostLagS / period_ + 0.5)
        m.frame = by_device;
    }
    if (triggered_ && frame_id >= 0 && c.last_id >= 0 && frame_id > c.last_id) {
      // One frame per trigger: the counter's step is the triggers answered. Only while
      // the host clock agrees: a missed trigger leaves the placement above.
      const int64_t by_count = c.last_frame + (frame_id - c.last_id);
      if (std::fabs(double(by_count) - since_t0 / period_) <= kMaxCountLagPeriods) m.frame = by_count;
    }
    if (m.frame <= c.last_frame) {
      m.frame = c.last_frame;
      m.duplicate = true;
    }
  }
  m.deviation_s = since_t0 - double(m.frame) * period_;
  m.out_of_sync = std::fabs(m.deviation_s) > tol_;
  if (!m.duplicate && m.frame >= 0) {
    c.any = true;
    c.last_t = t;
    c.last_device = device_t;
    c.last_id = frame_id;
    c.last_frame = m.frame;
  }
  return m;
}

SyncStats AnalyzeSync(const std::vector<std::vector<uint64_t>>& times, double tol) {
  const size_t n = times.size();
  SyncStats s;
  s.out_of_sync.assign(n, 0);
  s.max_deviation_ms.assign(n, 0.0);
  size_t frames = 0;
  for (const auto& t : times) frames = std::max(frames, t.size());
  std::vector<double> others;
  for (size_t k = 0; k < frames; ++k) {
    for (size_t c = 0; c < n; ++c) {
      if (k >= times[c].size() || times[c][k] == 0) continue;
      others.clear();
      for (size_t o = 0; o < n; ++o)
        if (o != c && k < times[o].size() && times[o][k] != 0) others.push_back(double(times[o][k]));
      if (others.empty()) continue;
      std::sort(others.begin(), others.end());
      const size_t m = others.size();
      const double median = m % 2 ? others[m / 2] : 0.5 * (others[m / 2 - 1] + others[m / 2]);
      const double dev = std::fabs(double(times[c][k]) - median) * 1e-9;
      if (dev > tol) ++s.out_of_sync[c];
      s.max_deviation_ms[c] = std::max(s.max_deviation_ms[c], dev * 1e3);
    }
  }
  return s;
}

}  // namespace mocap::capture
