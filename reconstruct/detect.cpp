// Run-based connected components with union-find over runs: rows are scanned eight
// pixels at a time for any value over the threshold (most of an IR frame is dark),
// runs of bright pixels are linked to the overlapping runs of the row above
// (8-connectivity), and each run carries its weighted moments.
#include "reconstruct/detect.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace mocap {

bool DetectOptions::IsValid(std::string* e) const {
  if (threshold < 1 || threshold > 65535) return *e = "threshold must be 1..65535", false;
  if (min_area < 1 || max_area < min_area) return *e = "need 1 <= min_area <= max_area", false;
  if (!(max_elongation == 0 || max_elongation >= 1)) return *e = "max elongation must be 0 (off) or >= 1", false;
  if (shape_min_area < 0) return *e = "shape min area must be >= 0", false;
  return true;
}

namespace {

struct Run {
  int y, x0, x1;  // inclusive
  int label;
};

struct Moments {
  double w = 0, wx = 0, wy = 0, wxx = 0, wyy = 0, wxy = 0;
  int area = 0;
  int parent = -1;  // union-find; -1: a root
  int x0 = 1 << 30, x1 = -1, y0 = 1 << 30, y1 = -1;  // bounding box
};

int Root(std::vector<Moments>& m, int i) {
  while (m[i].parent >= 0) {
    if (m[m[i].parent].parent >= 0) m[i].parent = m[m[i].parent].parent;
    i = m[i].parent;
  }
  return i;
}

// Ratio of the principal second moments of a blob's weights about its centroid: 1 for
// a disc, about 5 for two equal discs that touch.
double Elongation(const Moments& m) {
  const double cx = m.wx / m.w, cy = m.wy / m.w;
  const double sxx = m.wxx / m.w - cx * cx, syy = m.wyy / m.w - cy * cy, sxy = m.wxy / m.w - cx * cy;
  const double half_tr = 0.5 * (sxx + syy);
  const double r = std::sqrt(std::max(0.0, 0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy));
  const double lo = half_tr - r, hi = half_tr + r;
  return lo > 1e-12 ? hi / lo : 1e9;
}

// Median of a sparse sample of pixels: the dark background's level.
template <typename P>
int EstimateBackground(const Image& img, const P* data) {
  constexpr int kLevels = sizeof(P) == 1 ? 256 : 65536;
  std::vector<int> hist(kLevels, 0);
  long n = 0;
  const size_t total = size_t(img.width) * img.height;
  for (size_t i = 0; i < total; i += 97) {
    hist[data[i]]++;
    ++n;
  }
  long acc = 0;
  for (int v = 0; v < kLevels; ++v) {
    acc += hist[v];
    if (acc * 2 >= n) return v;
  }
  return 0;
}

template <typename P>
std::vector<Centroid> Detect(const Image& img, const P* data, const DetectOptions& o,
                             DetectStats* st) {
  const int W = img.width, H = img.height;
  const int thr = o.threshold;
  const int bg = o.background >= 0 ? o.background : EstimateBackground(img, data);
  std::vector<Moments> mom;
  std::vector<Run> prev, cur;
  mom.reserve(256);
  for (int y = 0; y < H; ++y) {
    const P* row = data + size_t(y) * W;
    cur.clear();
    int x = 0;
    while (x < W) {
      if constexpr (sizeof(P) == 1) {
        // Skip eight dark pixels at a time: a byte >= thr (thr <= 128) sets its high bit
        // after adding 128 - thr; bytes >= 128 have it already.
        if (thr <= 128) {
          const uint64_t add = 0x0101010101010101ull * uint64_t(128 - thr);
          while (x + 8 <= W) {
            uint64_t v;
            std::memcpy(&v, row + x, 8);
            if (((v | (v + add)) & 0x8080808080808080ull) != 0) break;
            x += 8;
          }
        }
      }
      while (x < W && row[x] < thr) ++x;
      if (x >= W) break;
      Run r{y, x, x, -1};
      Moments m;
      while (x < W && row[x] >= thr) {
        const double w = static_cast<double>(row[x]) - bg;
        m.w += w;
        m.wx += w * x;
        m.wy += w * y;
        m.wxx += w * x * x;
        m.wyy += w * y * y;
        m.wxy += w * x * y;
        ++m.area;
        ++x;
      }
      r.x1 = x - 1;
      m.x0 = r.x0;
      m.x1 = r.x1;
      m.y0 = m.y1 = y;
      r.label = static_cast<int>(mom.size());
      mom.push_back(m);
      cur.push_back(r);
    }
    // Link to the previous row's runs that overlap (with diagonal neighbours).
    size_t p = 0;
    for (Run& r : cur) {
      while (p < prev.size() && prev[p].x1 < r.x0 - 1) ++p;
      for (size_t q = p; q < prev.size() && prev[q].x0 <= r.x1 + 1; ++q) {
        const int a = Root(mom, r.label), b = Root(mom, prev[q].label);
        if (a == b) continue;
        const int keep = std::min(a, b), drop = std::max(a, b);
        Moments& K = mom[keep];
        const Moments& D = mom[drop];
        K.w += D.w;
        K.wx += D.wx;
        K.wy += D.wy;
        K.wxx += D.wxx;
        K.wyy += D.wyy;
        K.wxy += D.wxy;
        K.area += D.area;
        K.x0 = std::min(K.x0, D.x0);
        K.x1 = std::max(K.x1, D.x1);
        K.y0 = std::min(K.y0, D.y0);
        K.y1 = std::max(K.y1, D.y1);
        mom[drop].parent = keep;
      }
    }
    std::swap(prev, cur);
  }
  std::vector<Centroid> out;
  DetectStats s;
  s.background = bg;
  std::vector<int> roots;
  for (size_t i = 0; i < mom.size(); ++i)
    if (mom[i].parent < 0) roots.push_back(static_cast<int>(i));
  // The threshold cuts off a spot's faint anti-aliased rim, which biases the centroid
  // by up to a tenth of a pixel. Re-measure each blob over its box grown by one pixel,
  // counting every pixel above the noise floor, unless another blob is that close.
  const int floor_level = bg + o.rim_margin;
  for (size_t a = 0; a < roots.size(); ++a) {
    Moments& m = mom[roots[a]];
    if (o.rim_margin < 0 || m.area < o.min_area || m.area > o.max_area) continue;
    const int x0 = std::max(0, m.x0 - 1), x1 = std::min(W - 1, m.x1 + 1);
    const int y0 = std::max(0, m.y0 - 1), y1 = std::min(H - 1, m.y1 + 1);
    bool crowded = false;
    for (size_t b = 0; b < roots.size() && !crowded; ++b) {
      if (b == a) continue;
      const Moments& n = mom[roots[b]];
      crowded = n.x1 >= x0 - 1 && n.x0 <= x1 + 1 && n.y1 >= y0 - 1 && n.y0 <= y1 + 1;
    }
    if (crowded) continue;
    double w = 0, wx = 0, wy = 0, wxx = 0, wyy = 0, wxy = 0;
    for (int y = y0; y <= y1; ++y) {
      const P* row = data + size_t(y) * W;
      for (int x = x0; x <= x1; ++x) {
        if (row[x] <= floor_level) continue;
        const double v = static_cast<double>(row[x]) - bg;
        w += v;
        wx += v * x;
        wy += v * y;
        wxx += v * x * x;
        wyy += v * y * y;
        wxy += v * x * y;
      }
    }
    if (w > 0) {
      m.w = w;
      m.wx = wx;
      m.wy = wy;
      m.wxx = wxx;
      m.wyy = wyy;
      m.wxy = wxy;
    }
  }
  for (size_t i = 0; i < mom.size(); ++i) {
    const Moments& m = mom[i];
    if (m.parent >= 0) continue;
    ++s.blobs;
    if (m.area < o.min_area) {
      ++s.rejected_small;
      continue;
    }
    if (m.area > o.max_area) {
      ++s.rejected_large;
      continue;
    }
    if (m.w <= 0) continue;
    if (o.max_elongation > 0 && m.area >= o.shape_min_area && Elongation(m) > o.max_elongation) {
      ++s.rejected_shape;
      continue;
    }
    Centroid c;
    c.x = m.wx / m.w;
    c.y = m.wy / m.w;
    c.area = static_cast<float>(m.area);
    c.intensity = static_cast<float>(m.w);
    out.push_back(c);
  }
  if (st) *st = s;
  return out;
}

}  // namespace

std::vector<Centroid> DetectMarkers(const Image& img, const DetectOptions& o, DetectStats* st) {
  if (img.empty()) return {};
  if (img.bits == 16) {
    DetectOptions o16 = o;  // thresholds are given on the 8-bit scale
    o16.threshold = o.threshold * 256;
    if (o.rim_margin > 0) o16.rim_margin = o.rim_margin * 256;
    if (o.background >= 0) o16.background = o.background * 256;
    return Detect(img, reinterpret_cast<const uint16_t*>(img.data.data()), o16, st);
  }
  return Detect(img, img.data.data(), o, st);
}

}  // namespace mocap
