// Resampling of markers and motions.
#include "formats/resample.h"

#include <cmath>

#include "core/error.h"
#include "core/rate.h"

namespace mocap {

namespace {
int OutFrames(int n, double fps_in, double fps_out) {
  if (!(fps_out > 0) || !std::isfinite(fps_out) || fps_out > 1e6) throw Error("resample: bad target rate");
  if (!(fps_in > 0)) throw Error("resample: the input has no frame rate");
  // A rate read from a rounded frame time (0.0083333) must not lose the last frame.
  const double frames = ResampledFrameCount(n, fps_in, fps_out);
  if (frames > 1e8) throw Error("resample: too many output frames");
  return static_cast<int>(frames);
}
// Source frame and weight of output frame i.
void Where(int i, double fps_in, double fps_out, int n, int* f0, double* a) {
  const double u = i * NominalRate(fps_in) / NominalRate(fps_out);
  *f0 = std::min(static_cast<int>(std::floor(u + 1e-9)), n - 1);
  *a = std::clamp(u - *f0, 0.0, 1.0);
  if (*f0 == n - 1) *a = 0.0;
  if (*a < 1e-9) *a = 0.0;
}
}  // namespace

MarkerTrajectories ResampleMarkers(const MarkerTrajectories& m, double fps) {
  const int n = OutFrames(m.num_frames, m.fps, fps);
  MarkerTrajectories o;
  o.fps = fps;
  o.Resize(n, m.labels);
  for (int i = 0; i < n; ++i) {
    int f0;
    double a;
    Where(i, m.fps, fps, m.num_frames, &f0, &a);
    for (int k = 0; k < m.num_markers(); ++k) {
      const size_t s0 = m.index(f0, k), d = o.index(i, k);
      if (a == 0.0) {
        o.points[d] = m.points[s0];
        o.residual[d] = m.residual[s0];
        o.cameras[d] = m.cameras[s0];
        continue;
      }
      const size_t s1 = m.index(f0 + 1, k);
      if (!m.valid(f0, k) || !m.valid(f0 + 1, k)) continue;
      o.points[d] = (1 - a) * m.points[s0] + a * m.points[s1];
      o.residual[d] = 0.0f;  // an interpolated sample
      o.cameras[d] = 0;
    }
  }
  return o;
}

Motion ResampleMotion(const Skeleton& skel, const Motion& motion, double fps) {
  const double fps_in = 1.0 / motion.frame_time;
  const int n = OutFrames(motion.num_frames, fps_in, fps);
  Motion o;
  o.frame_time = 1.0 / fps;
  o.Resize(n, motion.num_channels);
  for (int i = 0; i < n; ++i) {
    int f0;
    double a;
    Where(i, fps_in, fps, motion.num_frames, &f0, &a);
    const double* v0 = motion.frame(f0);
    double* out = o.frame(i);
    if (a == 0.0) {
      std::copy(v0, v0 + motion.num_channels, out);
      continue;
    }
    const double* v1 = motion.frame(f0 + 1);
    for (const Joint& j : skel.joints) {
      std::vector<int> rot;
      for (size_t c = 0; c < j.channels.size(); ++c) {
        const int k = j.first_channel + static_cast<int>(c);
        if (IsRotation(j.channels[c])) rot.push_back(k);
        else out[k] = (1 - a) * v0[k] + a * v1[k];
      }
      EulerOrder order;
      const bool euler3 = rot.size() == 3 &&
                          EulerOrderFromAxes(ChannelAxis(j.channels[rot[0] - j.first_channel]),
                                             ChannelAxis(j.channels[rot[1] - j.first_channel]),
                                             ChannelAxis(j.channels[rot[2] - j.first_channel]), &order);
      if (!euler3) {
        for (int k : rot) out[k] = (1 - a) * v0[k] + a * v1[k];
        continue;
      }
      const Eigen::Vector3d e0(v0[rot[0]], v0[rot[1]], v0[rot[2]]);
      const Eigen::Vector3d e1(v1[rot[0]], v1[rot[1]], v1[rot[2]]);
      const Eigen::Quaterniond q0(EulerToMatrix(e0, order)), q1(EulerToMatrix(e1, order));
      const Eigen::Matrix3d R = q0.slerp(a, q1).toRotationMatrix();
      const Eigen::Vector3d e = MatrixToEulerNear(R, order, (1 - a) * e0 + a * e1);
      for (int t = 0; t < 3; ++t) out[rot[t]] = e[t];
    }
  }
  return o;
}

}  // namespace mocap
