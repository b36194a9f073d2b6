// Motion sampling between frames and frame-rate conversion.
#include "retarget/edit_resample.h"

#include <algorithm>
#include <cassert>
#include <cmath>

#include "core/error.h"

namespace mocap::edit {

bool ResampleOptions::IsValid(std::string* e) const {
  if (interpolation != "linear" && interpolation != "cubic")
    return *e = "interpolation must be linear or cubic", false;
  return true;
}

MotionSampler::MotionSampler(const Skeleton& skel, const Motion& motion, bool cubic)
    : s_(ToSignals(skel, motion)), m_(motion), cubic_(cubic) {}

void MotionSampler::Sample(double u, const double* near, double* out) const {
  const int n = m_.num_frames;
  assert(n > 0);
  u = std::clamp(u, 0.0, double(n - 1));
  int i = std::min(static_cast<int>(std::floor(u)), std::max(0, n - 2));
  if (n == 1) i = 0;
  const double t = n == 1 ? 0.0 : u - i;
  const int nearest = std::min(n - 1, static_cast<int>(std::lround(u)));
  std::copy(m_.frame(nearest), m_.frame(nearest) + m_.num_channels, out);
  if (near == nullptr) near = m_.frame(nearest);
  const Eigen::MatrixXd& x = s_.x;
  // Signal row at u: lerp, or Catmull-Rom with ends reflected (x_-1 = 2 x_0 - x_1).
  auto row = [&](int k) -> Eigen::RowVectorXd {
    if (k < 0) return 2 * x.row(0) - x.row(std::min(1, n - 1));
    if (k > n - 1) return 2 * x.row(n - 1) - x.row(std::max(0, n - 2));
    return x.row(k);
  };
  Eigen::RowVectorXd y;
  if (t == 0.0 || n == 1) {
    y = x.row(i);
  } else if (!cubic_) {
    y = (1 - t) * x.row(i) + t * x.row(i + 1);
  } else {
    const double t2 = t * t, t3 = t2 * t;
    const double w0 = -0.5 * t3 + t2 - 0.5 * t, w1 = 1.5 * t3 - 2.5 * t2 + 1;
    const double w2 = -1.5 * t3 + 2 * t2 + 0.5 * t, w3 = 0.5 * t3 - 0.5 * t2;
    y = w0 * row(i - 1) + w1 * x.row(i) + w2 * x.row(i + 1) + w3 * row(i + 2);
  }
  const ChannelLayout& L = s_.layout;
  const int ns = static_cast<int>(L.scalars.size());
  for (int c = 0; c < ns; ++c) out[L.scalars[c]] = y[c];
  for (size_t r = 0; r < L.rotations.size(); ++r) {
    const int col = ns + 3 * static_cast<int>(r);
    // q_i exp(W(u) - W_i): for linear interpolation this is slerp(q_i, q_i+1, t).
    const Eigen::Vector3d d = (y.segment<3>(col) - x.row(i).segment<3>(col)).transpose();
    SetJointQuat(L.rotations[r], s_.quat(i, static_cast<int>(r)) * QuatExp(d), near, out);
  }
}

int ResampledFrames(int n, double fps_in, double fps_out) {
  if (!(fps_out > 0) || !std::isfinite(fps_out) || fps_out > 1e6) throw Error("resample: bad target frame rate");
  if (!(fps_in > 0) || !std::isfinite(fps_in)) throw Error("resample: the input has no frame rate");
  // A rate read from a rounded frame time (0.0083333) must not lose the last frame.
  const double frames = ResampledFrameCount(n, fps_in, fps_out);
  if (frames > 1e8) throw Error("resample: too many output frames");
  return static_cast<int>(frames);
}

Motion ResampleMotionTo(const Skeleton& skel, const Motion& motion, double fps,
                        const ResampleOptions& opt) {
  std::string err;
  if (!opt.IsValid(&err)) throw Error("resample: " + err);
  const double fps_in = 1.0 / motion.frame_time;
  const int n = ResampledFrames(motion.num_frames, fps_in, fps);
  Motion out;
  out.frame_time = 1.0 / fps;
  out.Resize(n, motion.num_channels);
  if (n == 0) return out;
  const MotionSampler sampler(skel, motion, opt.interpolation == "cubic");
  for (int i = 0; i < n; ++i) {
    double u = i * NominalRate(fps_in) / NominalRate(fps);
    if (std::abs(u - std::round(u)) < 1e-9) u = std::round(u);  // land on input frames exactly
    sampler.Sample(u, i > 0 ? out.frame(i - 1) : nullptr, out.frame(i));
  }
  return out;
}

}  // namespace mocap::edit
