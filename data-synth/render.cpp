// Synthetic IR frames: per-pixel noise from a fast generator through a Gaussian table,
// markers as spheres intersected with each subsample's ray (distortion linearised at
// the marker, exact to second order over its few pixels), body occlusion by capsules.
#include "data-synth/render.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace mocap::synth {

namespace {

// splitmix64: a small, fast, well-mixed generator; deterministic per (seed, camera, frame).
struct SplitMix {
  uint64_t s;
  uint64_t Next() {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform() { return (Next() >> 11) * (1.0 / 9007199254740992.0); }
};

double InvNormal(double p) {
  // Acklam's rational approximation; accurate to ~1e-9, ample for a noise table.
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                             1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  const double pl = 0.02425;
  if (p < pl) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - pl) return -InvNormal(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

// Squared distance between segments [p0,p1] and [q0,q1].
double SegmentDistance2(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
                        const Eigen::Vector3d& q0, const Eigen::Vector3d& q1) {
  const Eigen::Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s, t;
  if (a < 1e-18 && e < 1e-18) return r.squaredNorm();
  if (a < 1e-18) {
    s = 0;
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e < 1e-18) {
      t = 0;
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), den = a * e - b * b;
      s = den > 1e-18 ? std::clamp((b * f - c * e) / den, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return (p0 + d1 * s - (q0 + d2 * t)).squaredNorm();
}

double Brightness(const RenderOptions& o, double depth) {
  // Ring-light illumination falls with distance; exposure is set for the volume, so
  // the fall is softened (a far marker is still well above the threshold).
  const double f = std::clamp(4.0 / depth, 0.6, 1.15);
  return o.peak * (0.5 + 0.5 * f * f);
}

}  // namespace

bool RenderOptions::IsValid(std::string* e) const {
  if (!(marker_diameter > 0.001 && marker_diameter < 0.2)) return *e = "marker diameter must be 1..200 mm", false;
  if (!(noise_sigma >= 0 && noise_sigma < 50)) return *e = "noise sigma must be 0..50", false;
  if (black_level < 0 || black_level > 200) return *e = "black level must be 0..200", false;
  if (!(peak > 0 && peak <= 255)) return *e = "peak must be in (0, 255]", false;
  if (!(flicker >= 0 && flicker < 1)) return *e = "flicker must be in [0, 1)", false;
  if (reflections < 0 || reflections > 1000) return *e = "reflections must be 0..1000", false;
  if (supersample < 1 || supersample > 16) return *e = "supersample must be 1..16", false;
  return true;
}

void MarkMergedViews(std::vector<MarkerView>* views) {
  std::vector<MarkerView>& v = *views;
  for (MarkerView& m : v) m.merged = false;
  for (size_t i = 0; i < v.size(); ++i) {
    if (!v[i].in_front || v[i].occluded) continue;
    for (size_t j = i + 1; j < v.size(); ++j) {
      if (!v[j].in_front || v[j].occluded) continue;
      const double lim = v[i].radius_px + v[j].radius_px + 1.0;
      if ((v[i].px - v[j].px).squaredNorm() < lim * lim) v[i].merged = v[j].merged = true;
    }
  }
}

std::vector<MarkerView> ViewMarkers(const Camera& cam, const std::vector<Eigen::Vector3d>& markers,
                                    const std::vector<WorldCapsule>& body, const RenderOptions& o) {
  const double R = o.marker_diameter / 2;
  std::vector<MarkerView> v(markers.size());
  const Eigen::Vector3d centre = cam.pose.CentreInWorld();
  const Eigen::Matrix3d Rcw = cam.pose.R();
  for (size_t i = 0; i < markers.size(); ++i) {
    MarkerView& m = v[i];
    if (std::isnan(markers[i].x())) continue;
    const Eigen::Vector3d pc = Rcw * markers[i] + cam.pose.tvec;
    m.depth = pc.z();
    if (pc.z() < 0.1) continue;
    if (!cam.intrinsics.ProjectCam(pc, &m.px)) continue;
    const Eigen::Matrix2d J = cam.intrinsics.DistortJacobian(pc.head<2>() / pc.z());
    m.radius_px = std::sqrt(std::abs(J.determinant())) * R / pc.norm();
    m.in_front = cam.InImage(m.px, m.radius_px + 1.0);
    if (!m.in_front) continue;
    // The ray from the camera to the near side of the marker, against every capsule.
    const Eigen::Vector3d to = markers[i] + (centre - markers[i]).normalized() * R;
    for (const WorldCapsule& c : body) {
      if (SegmentDistance2(centre, to, c.a, c.b) < c.radius * c.radius) {
        m.occluded = true;
        break;
      }
    }
  }
  MarkMergedViews(&v);
  return v;
}

Image RenderFrame(const Camera& cam, const std::vector<Eigen::Vector3d>& markers,
                  const std::vector<MarkerView>& views, const RenderOptions& o, int camera_index,
                  int frame) {
  const int W = cam.intrinsics.width, H = cam.intrinsics.height;
  Image img(W, H, 8);
  // Background: black level plus Gaussian noise, one table look-up per pixel.
  uint8_t table[256];
  for (int k = 0; k < 256; ++k) {
    const double g = o.black_level + o.noise_sigma * InvNormal((k + 0.5) / 256.0);
    table[k] = static_cast<uint8_t>(std::clamp(std::lround(g), 0L, 255L));
  }
  SplitMix rng{o.seed * 0x100000001B3ull ^ (uint64_t(camera_index) << 40) ^ uint64_t(frame) * 0x9E37ull};
  uint8_t* p = img.data.data();
  const size_t n = img.data.size();
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    uint64_t r = rng.Next();
    for (int b = 0; b < 8; ++b, r >>= 8) p[i + b] = table[r & 0xFF];
  }
  for (; i < n; ++i) p[i] = table[rng.Next() & 0xFF];

  // Light is accumulated in floats per marker footprint, then added to the noise.
  auto add_light = [&](int x, int y, double value) {
    if (x < 0 || y < 0 || x >= W || y >= H) return;
    uint8_t& px = img.row8(y)[x];
    px = static_cast<uint8_t>(std::min(255.0, px + value + 0.5));
  };

  // Static reflections: fixed soft spots per camera (same every frame).
  SplitMix refl{o.seed * 7919 + uint64_t(camera_index) * 104729 + 17};
  for (int k = 0; k < o.reflections; ++k) {
    const double cx = refl.Uniform() * (W - 20) + 10, cy = refl.Uniform() * (H - 20) + 10;
    const double rr = 1.5 + refl.Uniform() * 2.5, val = 120 + refl.Uniform() * 120;
    for (int y = int(cy - rr - 1); y <= int(cy + rr + 1); ++y)
      for (int x = int(cx - rr - 1); x <= int(cx + rr + 1); ++x) {
        const double d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
        if (d2 < rr * rr) add_light(x, y, val * (1 - d2 / (rr * rr)));
      }
  }

  const double R = o.marker_diameter / 2;
  const Eigen::Matrix3d Rcw = cam.pose.R();
  const int S = o.supersample;
  SplitMix flick{o.seed ^ (uint64_t(frame) << 20) ^ (uint64_t(camera_index) << 50) ^ 0xF11C};
  // Nearer markers hide farther ones where their discs overlap: test them per subsample.
  std::vector<int> order;
  for (size_t m = 0; m < views.size(); ++m)
    if (views[m].in_front && !views[m].occluded) order.push_back(static_cast<int>(m));
  std::vector<Eigen::Vector3d> pcs(views.size());
  for (int m : order) pcs[m] = Rcw * markers[m] + cam.pose.tvec;
  for (int m : order) {
    const MarkerView& v = views[m];
    const Eigen::Vector3d& c = pcs[m];
    const Eigen::Vector2d n0 = c.head<2>() / c.z();
    const Eigen::Matrix2d Jinv = cam.intrinsics.DistortJacobian(n0).inverse();
    double bright = Brightness(o, c.z());
    if (o.flicker > 0) bright *= 1.0 + o.flicker * (2 * flick.Uniform() - 1);
    std::vector<int> nearer;
    for (int q : order)
      if (q != m && pcs[q].z() < c.z() &&
          (views[q].px - v.px).norm() < views[q].radius_px + v.radius_px + 2)
        nearer.push_back(q);
    const int x0 = static_cast<int>(std::floor(v.px.x() - v.radius_px - 1));
    const int x1 = static_cast<int>(std::ceil(v.px.x() + v.radius_px + 1));
    const int y0 = static_cast<int>(std::floor(v.px.y() - v.radius_px - 1));
    const int y1 = static_cast<int>(std::ceil(v.px.y() + v.radius_px + 1));
    const double c2 = c.squaredNorm();
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        double acc = 0;
        for (int sy = 0; sy < S; ++sy) {
          for (int sx = 0; sx < S; ++sx) {
            const Eigen::Vector2d q(x - 0.5 + (sx + 0.5) / S, y - 0.5 + (sy + 0.5) / S);
            const Eigen::Vector2d nn = n0 + Jinv * (q - v.px);
            const Eigen::Vector3d d = Eigen::Vector3d(nn.x(), nn.y(), 1.0).normalized();
            const double t = c.dot(d);
            const double perp2 = c2 - t * t;
            if (perp2 >= R * R) continue;
            bool hidden = false;
            for (int k : nearer) {
              const double tk = pcs[k].dot(d);
              if (pcs[k].squaredNorm() - tk * tk < R * R) {
                hidden = true;
                break;
              }
            }
            if (hidden) continue;
            // A retro-reflective sphere is brightest at its centre, falling to its rim.
            acc += std::sqrt(1.0 - perp2 / (R * R));
          }
        }
        if (acc > 0) add_light(x, y, bright * acc / (S * S));
      }
    }
  }
  return img;
}

}  // namespace mocap::synth
