// Run-based connected components with union-find over runs: rows are scanned eight
// pixels at a time for any value over the threshold (most of an IR frame is dark),
// runs of bright pixels are linked to the overlapping runs of the row above
// (8-connectivity), and each run carries its weighted moments.
#include "reconstruct/detect.h"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>

namespace mocap {

bool DetectOptions::IsValid(std::string* e) const {
  if (threshold < 1 || threshold > 65535) return *e = "threshold must be 1..65535", false;
  if (significant_bits < 8 || significant_bits > 16) return *e = "significant bits must be 8..16", false;
  if (min_area < 1 || max_area < min_area) return *e = "need 1 <= min_area <= max_area", false;
  if (!(max_elongation == 0 || max_elongation >= 1)) return *e = "max elongation must be 0 (off) or >= 1", false;
  if (shape_min_area < 0 || coarse_shape_min_area < 0) return *e = "shape min areas must be >= 0", false;
  if (!(split_max_rms > 0)) return *e = "split max RMS must be > 0", false;
  if (!(split_min_separation >= 0)) return *e = "split min separation must be >= 0", false;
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
  bool rim = false;  // moments re-measured with the blob's faint rim (see below)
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

// ---------------------------------------------------------------------------------------
// Splitting a blob of two touching markers.
//
// A retro-reflective sphere lit by the camera's ring light images as a disc brightest at
// its centre and falling to its rim, b * sqrt(1 - r^2 / R^2); where two discs overlap the
// nearer hides the farther. Each pixel integrates the light over its area. Two such discs
// (centre, radius and brightness each) are fitted to the blob's pixels by Levenberg-
// Marquardt, started from the blob's two brightest separate peaks (or, with one peak,
// from either end of its long axis).

// One pixel the fit uses: its position and its level above the background.
struct FitPixel {
  double x, y, v;
};

// Parameters of the two discs: cx, cy, R, b for the first, then the second.
using Params = Eigen::Matrix<double, 8, 1>;

constexpr int kFitSubsamples = 4;       // per pixel along each axis (pixel-area integration)
constexpr int kFitIterations = 30;
constexpr double kMinFitRadius = 0.5;   // pixels: a smaller disc is not a marker

// Model level of pixel (x, y), and its derivatives with respect to the parameters;
// `near` is the disc in front.
double ModelPixel(const Params& p, int near, double x, double y, Params* J) {
  constexpr int S = kFitSubsamples;
  constexpr double kMinQ = 1e-3;  // keeps the derivative finite at the rim
  double v = 0;
  J->setZero();
  const int order[2] = {near, 1 - near};
  for (int sy = 0; sy < S; ++sy) {
    const double qy = y - 0.5 + (sy + 0.5) / S;
    for (int sx = 0; sx < S; ++sx) {
      const double qx = x - 0.5 + (sx + 0.5) / S;
      for (int d : order) {
        const double cx = p[4 * d], cy = p[4 * d + 1], R = p[4 * d + 2], b = p[4 * d + 3];
        const double dx = qx - cx, dy = qy - cy, r2 = dx * dx + dy * dy, R2 = R * R;
        if (r2 >= R2) continue;
        const double q = 1 - r2 / R2, s = std::sqrt(q), ds = 1 / (2 * std::sqrt(std::max(q, kMinQ)));
        v += b * s;
        (*J)[4 * d] += b * ds * 2 * dx / R2;
        (*J)[4 * d + 1] += b * ds * 2 * dy / R2;
        (*J)[4 * d + 2] += b * ds * 2 * r2 / (R2 * R);
        (*J)[4 * d + 3] += s;
        break;  // the nearer disc hides the farther
      }
    }
  }
  *J /= S * S;
  return v / (S * S);
}

double FitCost(const Params& p, int near, const std::vector<FitPixel>& px) {
  double c = 0;
  Params J;
  for (const FitPixel& f : px) {
    const double r = ModelPixel(p, near, f.x, f.y, &J) - f.v;
    c += r * r;
  }
  return c;
}

bool SaneParams(const Params& p, double max_radius) {
  for (int d = 0; d < 2; ++d)
    if (!(p[4 * d + 2] >= kMinFitRadius && p[4 * d + 2] <= max_radius && p[4 * d + 3] > 0)) return false;
  return p.allFinite();
}

// Levenberg-Marquardt from `p`; returns the final sum of squared residuals.
double FitTwoDiscs(Params* p, int near, const std::vector<FitPixel>& px, double max_radius) {
  double cost = FitCost(*p, near, px), lambda = 1e-3;
  for (int it = 0; it < kFitIterations; ++it) {
    Eigen::Matrix<double, 8, 8> A = Eigen::Matrix<double, 8, 8>::Zero();
    Params g = Params::Zero(), J;
    for (const FitPixel& f : px) {
      const double r = ModelPixel(*p, near, f.x, f.y, &J) - f.v;
      A.selfadjointView<Eigen::Lower>().rankUpdate(J);
      g += r * J;
    }
    A = A.selfadjointView<Eigen::Lower>();
    bool improved = false;
    for (int tries = 0; tries < 6 && !improved; ++tries) {
      Eigen::Matrix<double, 8, 8> M = A;
      M.diagonal() += lambda * (A.diagonal().array() + 1e-9).matrix();
      const Params step = M.ldlt().solve(-g);
      const Params q = *p + step;
      if (!SaneParams(q, max_radius)) {
        lambda *= 10;
        continue;
      }
      const double c = FitCost(q, near, px);
      if (c < cost) {
        const double moved = std::max(step.segment<2>(0).norm(), step.segment<2>(4).norm());
        *p = q;
        improved = true;
        lambda = std::max(1e-7, lambda / 3);
        if (cost - c < 1e-9 * cost || moved < 1e-5) return c;
        cost = c;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  return cost;
}

// Tries to split the blob `root` (bounding box x0..x1, y0..y1, all its runs in `runs`,
// sorted by row) into two markers. On success, writes them to `out` and returns true.
template <typename P>
bool SplitBlob(const Image& img, const P* data, int bg, const DetectOptions& o, std::vector<Moments>& mom,
               const std::vector<Run>& runs, int root, double max_rms, Centroid out[2]) {
  const Moments& m = mom[root];
  const int W = img.width, H = img.height;
  const int x0 = std::max(0, m.x0 - 1), x1 = std::min(W - 1, m.x1 + 1);
  const int y0 = std::max(0, m.y0 - 1), y1 = std::min(H - 1, m.y1 + 1);
  const int bw = x1 - x0 + 1, bh = y1 - y0 + 1;
  // Which pixels of the box are the blob's (other blobs' pixels are left out of the fit).
  std::vector<uint8_t> mine(size_t(bw) * bh, 0);
  auto first = std::lower_bound(runs.begin(), runs.end(), m.y0, [](const Run& r, int y) { return r.y < y; });
  for (auto r = first; r != runs.end() && r->y <= m.y1; ++r)
    if (r->x1 >= m.x0 && r->x0 <= m.x1 && Root(mom, r->label) == root)
      std::fill(mine.begin() + (r->y - y0) * bw + (r->x0 - x0), mine.begin() + (r->y - y0) * bw + (r->x1 - x0) + 1, 1);
  const int saturated = sizeof(P) == 1 ? 255 : 65535;
  std::vector<FitPixel> px;
  std::vector<double> level(size_t(bw) * bh, 0);
  for (int y = y0; y <= y1; ++y) {
    const P* row = data + size_t(y) * W;
    for (int x = x0; x <= x1; ++x) {
      const size_t i = size_t(y - y0) * bw + (x - x0);
      level[i] = static_cast<double>(row[x]) - bg;
      if (!mine[i] && row[x] >= o.threshold) continue;  // another blob
      if (row[x] >= saturated) continue;                // clipped: its level is a bound only
      px.push_back({double(x), double(y), level[i]});
    }
  }
  if (px.size() < 9) return false;  // fewer pixels than unknowns and then some
  // Peaks: the blob's pixels at least as bright as their eight neighbours.
  struct Peak {
    int x, y;
    double v;
  };
  std::vector<Peak> peaks;
  for (int y = 0; y < bh; ++y)
    for (int x = 0; x < bw; ++x) {
      const size_t i = size_t(y) * bw + x;
      if (!mine[i]) continue;
      bool top = true;
      for (int dy = -1; dy <= 1 && top; ++dy)
        for (int dx = -1; dx <= 1 && top; ++dx) {
          const int u = x + dx, w = y + dy;
          if ((dx == 0 && dy == 0) || u < 0 || w < 0 || u >= bw || w >= bh) continue;
          const size_t j = size_t(w) * bw + u;
          // Of two equal neighbours only the first in raster order is a peak.
          if (mine[j] && (level[j] > level[i] || (level[j] == level[i] && j < i))) top = false;
        }
      if (top) peaks.push_back({x + x0, y + y0, level[i]});
    }
  std::sort(peaks.begin(), peaks.end(), [](const Peak& a, const Peak& b) { return a.v > b.v; });
  const double cx = m.wx / m.w, cy = m.wy / m.w;
  const double sxx = m.wxx / m.w - cx * cx, syy = m.wyy / m.w - cy * cy, sxy = m.wxy / m.w - cx * cy;
  Params p;
  const double max_radius = 0.75 * std::max(bw, bh);
  bool two_peaks = peaks.size() >= 2;
  if (two_peaks) {
    // The second peak must stand above the valley towards the first, or it is noise on
    // one marker's dome.
    const Peak &a = peaks[0], &b = peaks[1];
    double valley = b.v;
    const int steps = 2 * std::max(std::abs(a.x - b.x), std::abs(a.y - b.y));
    for (int k = 1; k < steps; ++k) {
      const int x = static_cast<int>(std::lround(a.x + (b.x - a.x) * double(k) / steps));
      const int y = static_cast<int>(std::lround(a.y + (b.y - a.y) * double(k) / steps));
      valley = std::min(valley, level[size_t(y - y0) * bw + (x - x0)]);
    }
    two_peaks = b.v - valley >= 0.1 * b.v;
  }
  if (two_peaks) {
    const double d = std::hypot(peaks[0].x - peaks[1].x, peaks[0].y - peaks[1].y);
    for (int k = 0; k < 2; ++k) p.segment<4>(4 * k) << peaks[k].x, peaks[k].y, std::max(1.0, 0.6 * d), 1.1 * peaks[k].v;
  } else {
    // One peak: start from the two ends of the long axis (two equal points at +-a along
    // an axis add a^2 to the second moment along it).
    const double half_tr = 0.5 * (sxx + syy);
    const double r = std::sqrt(std::max(0.0, 0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy));
    const double a = std::sqrt(std::max(0.0, 2 * r));
    const double ang = 0.5 * std::atan2(2 * sxy, sxx - syy);
    const double ux = std::cos(ang), uy = std::sin(ang);
    const double rad = std::max(1.0, std::sqrt(std::max(0.0, 5 * (half_tr - r))));
    const double peak = peaks.empty() ? 0 : peaks[0].v;
    p.segment<4>(0) << cx + a * ux, cy + a * uy, rad, 1.1 * peak;
    p.segment<4>(4) << cx - a * ux, cy - a * uy, rad, 1.1 * peak;
  }
  // The brighter disc is taken to be the nearer one.
  const int near = p[3] * p[2] >= p[7] * p[6] ? 0 : 1;
  const double cost = FitTwoDiscs(&p, near, px, max_radius);
  const double rms = std::sqrt(cost / px.size());
  if (!SaneParams(p, max_radius) || !(rms <= max_rms)) return false;
  const double sep = std::hypot(p[0] - p[4], p[1] - p[5]);
  if (sep < o.split_min_separation * (p[2] + p[6])) return false;
  for (int d = 0; d < 2; ++d)
    if (p[4 * d] < x0 || p[4 * d] > x1 || p[4 * d + 1] < y0 || p[4 * d + 1] > y1) return false;
  // Each of the blob's pixels goes to the disc it lies deeper in, for area and intensity.
  for (int d = 0; d < 2; ++d) {
    out[d] = Centroid{};
    out[d].x = p[4 * d];
    out[d].y = p[4 * d + 1];
  }
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const size_t i = size_t(y - y0) * bw + (x - x0);
      if (!mine[i]) continue;
      const double r0 = std::hypot(x - p[0], y - p[1]) / p[2], r1 = std::hypot(x - p[4], y - p[5]) / p[6];
      Centroid& c = out[r0 <= r1 ? 0 : 1];
      c.area += 1;
      c.intensity += static_cast<float>(level[i]);
    }
  return out[0].area > 0 && out[1].area > 0;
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
  std::vector<Run> prev, cur, runs;  // runs: every run of the frame, row by row
  mom.reserve(256);
  runs.reserve(1024);
  const bool split = o.split_merged && o.max_elongation > 0;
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
    runs.insert(runs.end(), cur.begin(), cur.end());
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
  // counting every pixel above the noise floor. When another blob is that close, its
  // pixels and the faint pixels touching them are left out.
  const int floor_level = bg + o.rim_margin;
  std::vector<int8_t> owner;  // crowded blobs: 1 the blob's pixel, 2 another blob's, 0 neither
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
    // Owners over the box grown by one more pixel, so that every pixel measured has its
    // eight neighbours there.
    const int ox0 = std::max(0, x0 - 1), ox1 = std::min(W - 1, x1 + 1);
    const int oy0 = std::max(0, y0 - 1), oy1 = std::min(H - 1, y1 + 1);
    const int ow = ox1 - ox0 + 1;
    if (crowded) {
      owner.assign(size_t(ow) * (oy1 - oy0 + 1), 0);
      auto r = std::lower_bound(runs.begin(), runs.end(), oy0, [](const Run& q, int y) { return q.y < y; });
      for (; r != runs.end() && r->y <= oy1; ++r) {
        if (r->x1 < ox0 || r->x0 > ox1) continue;
        const int8_t who = Root(mom, r->label) == roots[a] ? 1 : 2;
        for (int x = std::max(r->x0, ox0); x <= std::min(r->x1, ox1); ++x) owner[size_t(r->y - oy0) * ow + (x - ox0)] = who;
      }
    }
    auto near_other = [&](int x, int y) {
      for (int v = std::max(oy0, y - 1); v <= std::min(oy1, y + 1); ++v)
        for (int u = std::max(ox0, x - 1); u <= std::min(ox1, x + 1); ++u)
          if (owner[size_t(v - oy0) * ow + (u - ox0)] == 2) return true;
      return false;
    };
    double w = 0, wx = 0, wy = 0, wxx = 0, wyy = 0, wxy = 0;
    for (int y = y0; y <= y1; ++y) {
      const P* row = data + size_t(y) * W;
      for (int x = x0; x <= x1; ++x) {
        if (row[x] <= floor_level) continue;
        if (crowded) {
          const int8_t who = owner[size_t(y - oy0) * ow + (x - ox0)];
          if (who == 2 || (who == 0 && near_other(x, y))) continue;
        }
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
      m.rim = true;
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
    // Moments of the thresholded pixels alone are coarse: judge those from a larger area.
    const int shape_area = m.rim ? o.shape_min_area : o.coarse_shape_min_area;
    if (o.max_elongation > 0 && m.area >= shape_area && Elongation(m) > o.max_elongation) {
      Centroid two[2];
      if (split && SplitBlob(img, data, bg, o, mom, runs, static_cast<int>(i), o.split_max_rms, two)) {
        ++s.split;
        out.push_back(two[0]);
        out.push_back(two[1]);
      } else {
        ++s.rejected_shape;
      }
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
    const int scale = 1 << (o.significant_bits - 8);
    o16.threshold = o.threshold * scale;
    if (o.rim_margin > 0) o16.rim_margin = o.rim_margin * scale;
    if (o.background >= 0) o16.background = o.background * scale;
    o16.split_max_rms = o.split_max_rms * scale;
    return Detect(img, reinterpret_cast<const uint16_t*>(img.data.data()), o16, st);
  }
  return Detect(img, img.data.data(), o, st);
}

}  // namespace mocap
