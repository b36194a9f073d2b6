// Static bright spots in a camera's view, found over a take and masked.
#include "core/static_mask.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>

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

}  // namespace mocap
