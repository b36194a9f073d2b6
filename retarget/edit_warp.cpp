// Motion warping: monotone time warp, then per-channel value warps through key constraints.
#include "retarget/edit_warp.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/error.h"
#include "retarget/edit_resample.h"

namespace mocap::edit {

bool WarpOptions::IsValid(std::string* e) const {
  if (mode != "offset" && mode != "scale") return *e = "warp mode must be offset or scale", false;
  if (!(falloff_frames >= 0) || !std::isfinite(falloff_frames)) return *e = "falloff must be >= 0 frames", false;
  if (interpolation != "linear" && interpolation != "cubic")
    return *e = "interpolation must be linear or cubic", false;
  for (const KeyConstraint& k : keys)
    if (!std::isfinite(k.value) || k.channel < 0 || k.frame < 0) return *e = "a key constraint is out of range", false;
  for (const TimeConstraint& t : times)
    if (!(t.source_frame >= 0 && t.target_frame >= 0) || !std::isfinite(t.source_frame + t.target_frame))
      return *e = "time constraints must be finite, >= 0 frames", false;
  return true;
}

namespace {

// Cubic Hermite on one interval of length h between values p0, p1 with slopes m0, m1.
double Hermite(double p0, double p1, double m0, double m1, double h, double s) {
  const double s2 = s * s, s3 = s2 * s;
  return (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * m0 + (-2 * s3 + 3 * s2) * p1 +
         (s3 - s2) * h * m1;
}

// Piecewise Hermite through knots (x increasing), held constant outside.
double EvalSpline(const std::vector<double>& x, const std::vector<double>& y,
                  const std::vector<double>& m, double t, bool extrapolate_linear) {
  const size_t n = x.size();
  if (t <= x.front()) return extrapolate_linear ? y.front() + m.front() * (t - x.front()) : y.front();
  if (t >= x.back()) return extrapolate_linear ? y.back() + m.back() * (t - x.back()) : y.back();
  const size_t k = std::upper_bound(x.begin(), x.end(), t) - x.begin() - 1;
  if (k + 1 >= n) return y.back();
  const double h = x[k + 1] - x[k];
  return Hermite(y[k], y[k + 1], m[k], m[k + 1], h, (t - x[k]) / h);
}

}  // namespace

double TimeWarp::operator()(double t) const { return EvalSpline(target, source, slope, t, true); }

TimeWarp MakeTimeWarp(const std::vector<TimeConstraint>& times_in, int n) {
  TimeWarp w;
  const double last = std::max(0, n - 1);
  std::vector<TimeConstraint> c = times_in;
  std::sort(c.begin(), c.end(), [](auto& a, auto& b) { return a.target_frame < b.target_frame; });
  for (size_t i = 0; i < c.size(); ++i) {
    if (c[i].source_frame > last)
      throw Error("warp: time constraint source frame " + std::to_string(c[i].source_frame) +
                  " is past the motion's last frame " + std::to_string(n - 1));
    if (i > 0 && !(c[i].target_frame > c[i - 1].target_frame && c[i].source_frame > c[i - 1].source_frame))
      throw Error("warp: time constraints must keep their order (a time warp is monotone)");
  }
  if (c.empty() || c.front().target_frame > 0) {
    w.target.push_back(0);
    w.source.push_back(0);
  }
  for (const TimeConstraint& t : c) {
    if (!w.target.empty() && t.target_frame == w.target.back()) continue;  // (0, 0) given
    w.target.push_back(t.target_frame);
    w.source.push_back(t.source_frame);
  }
  if (w.source.back() < last) {
    w.target.push_back(w.target.back() + (last - w.source.back()));
    w.source.push_back(last);
  }
  if (w.target.size() == 1) {  // a single knot: the motion has one frame
    w.slope = {1.0};
    w.output_frames = 1;
    return w;
  }
  // Fritsch-Carlson slopes: monotone, C1.
  const size_t K = w.target.size();
  std::vector<double> d(K - 1);
  for (size_t k = 0; k + 1 < K; ++k) d[k] = (w.source[k + 1] - w.source[k]) / (w.target[k + 1] - w.target[k]);
  w.slope.assign(K, 0.0);
  w.slope[0] = d[0];
  w.slope[K - 1] = d[K - 2];
  for (size_t k = 1; k + 1 < K; ++k) {
    if (d[k - 1] * d[k] <= 0) continue;
    double m = 0.5 * (d[k - 1] + d[k]);
    const double a = m / d[k - 1], b = m / d[k];
    if (a * a + b * b > 9) m *= 3 / std::sqrt(a * a + b * b);
    w.slope[k] = m;
  }
  w.output_frames = static_cast<int>(std::floor(w.target.back() + 1e-9)) + 1;
  return w;
}

Motion WarpMotion(const Skeleton& skel, const Motion& motion, const WarpOptions& opt,
                  WarpSummary* summary) {
  std::string err;
  if (!opt.IsValid(&err)) throw Error("warp: " + err);
  Motion out = motion;
  if (!opt.times.empty() && motion.num_frames > 0) {
    const TimeWarp g = MakeTimeWarp(opt.times, motion.num_frames);
    const MotionSampler sampler(skel, motion, opt.interpolation == "cubic");
    out.Resize(g.output_frames, motion.num_channels);
    out.frame_time = motion.frame_time;
    for (int i = 0; i < g.output_frames; ++i) {
      const double u = g(i);
      const long k = std::lround(u);
      // On an input frame: that frame's values as they are (not re-decomposed into the
      // other Euler solution), so that identity constraints return the input exactly.
      if (std::abs(u - double(k)) < 1e-9 && k >= 0 && k < motion.num_frames)
        std::copy(motion.frame(int(k)), motion.frame(int(k)) + motion.num_channels, out.frame(i));
      else
        sampler.Sample(u, i > 0 ? out.frame(i - 1) : nullptr, out.frame(i));
    }
  }
  // Keys grouped by channel, in frame order.
  std::map<int, std::vector<KeyConstraint>> by_channel;
  for (const KeyConstraint& k : opt.keys) {
    if (k.channel >= motion.num_channels)
      throw Error("warp: channel " + std::to_string(k.channel) + " does not exist (the motion has " +
                  std::to_string(motion.num_channels) + ")");
    if (k.frame >= out.num_frames)
      throw Error("warp: key frame " + std::to_string(k.frame) + " is past the warped motion's end (" +
                  std::to_string(out.num_frames) + " frames)");
    by_channel[k.channel].push_back(k);
  }
  const bool scale = opt.mode == "scale";
  const double identity = scale ? 1.0 : 0.0;
  for (auto& [ch, keys] : by_channel) {
    std::sort(keys.begin(), keys.end(), [](auto& a, auto& b) { return a.frame < b.frame; });
    std::vector<double> x, y;
    for (size_t i = 0; i < keys.size(); ++i) {
      if (i > 0 && keys[i].frame == keys[i - 1].frame)
        throw Error("warp: two keys for channel " + std::to_string(ch) + " at frame " + std::to_string(keys[i].frame));
      const double theta = out.frame(keys[i].frame)[ch];
      if (scale && std::abs(theta) < 1e-12)
        throw Error("warp: cannot scale channel " + std::to_string(ch) + " at frame " +
                    std::to_string(keys[i].frame) + ", its value is 0 (use mode offset)");
      x.push_back(keys[i].frame);
      y.push_back(scale ? keys[i].value / theta : keys[i].value - theta);
    }
    if (opt.falloff_frames > 0) {
      x.insert(x.begin(), x.front() - opt.falloff_frames);
      y.insert(y.begin(), identity);
      x.push_back(x.back() + opt.falloff_frames);
      y.push_back(identity);
    }
    // Cardinal (Catmull-Rom) slopes on the non-uniform knots, flat at the ends.
    std::vector<double> m(x.size(), 0.0);
    for (size_t k = 1; k + 1 < x.size(); ++k) m[k] = (y[k + 1] - y[k - 1]) / (x[k + 1] - x[k - 1]);
    for (int f = 0; f < out.num_frames; ++f) {
      const double p = EvalSpline(x, y, m, f, false);
      double& v = out.frame(f)[ch];
      v = scale ? p * v : v + p;
    }
  }
  if (summary) {
    summary->frames_in = motion.num_frames;
    summary->frames_out = out.num_frames;
    summary->keys = static_cast<int>(opt.keys.size());
    summary->time_constraints = static_cast<int>(opt.times.size());
    summary->max_key_error = 0;
    for (const KeyConstraint& k : opt.keys)
      summary->max_key_error = std::max(summary->max_key_error, std::abs(out.frame(k.frame)[k.channel] - k.value));
  }
  return out;
}

}  // namespace mocap::edit
