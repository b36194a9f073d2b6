// Wand waves and static marker captures for calibration tests and demos.
#include "data-synth/wand.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fileio.h"
#include "core/rotation.h"
#include "formats/rig_json.h"
#include "formats/session.h"

namespace mocap::synth {

bool WandWaveOptions::IsValid(std::string* e) const {
  if (frames < 1 || frames > 10000000) return *e = "frames must be 1..1e7", false;
  if (!(fps > 0 && fps <= 1e6)) return *e = "fps must be in (0, 1e6]", false;
  if (spacings.empty() || spacings.size() > 2) return *e = "a wand has 1 to 3 markers", false;
  if (!(noise_px >= 0 && noise_px < 50)) return *e = "noise_px must be 0..50", false;
  if (!(missing_fraction >= 0 && missing_fraction < 1)) return *e = "missing_fraction must be in [0, 1)", false;
  if (!(outlier_fraction >= 0 && outlier_fraction < 1)) return *e = "outlier_fraction must be in [0, 1)", false;
  if (!(spurious_per_frame >= 0 && spurious_per_frame <= 1000)) return *e = "spurious_per_frame must be 0..1000", false;
  if (reflections < 0 || reflections > 1000) return *e = "reflections must be 0..1000", false;
  if (!(volume_max.array() > volume_min.array()).all()) return *e = "volume_max must exceed volume_min", false;
  return true;
}

bool StaticMarkersOptions::IsValid(std::string* e) const {
  if (frames < 1 || frames > 1000000) return *e = "frames must be 1..1e6", false;
  if (!(noise_px >= 0 && noise_px < 50)) return *e = "noise_px must be 0..50", false;
  return true;
}

namespace {

// Offsets of the markers from the wand's centre.
std::vector<double> CentredOffsets(const std::vector<double>& spacings) {
  std::vector<double> o{0.0};
  if (!(spacings.size() == 1 && spacings[0] == 0))
    for (double s : spacings) o.push_back(o.back() + s);
  const double half = o.back() / 2;
  for (double& v : o) v -= half;
  return o;
}

// Visible, unmerged, noisy, shuffled centroids of `pts` in one camera.
void Observe(const Camera& cam, const std::vector<Eigen::Vector3d>& pts, double noise,
             double missing, double outliers, double merge_px, std::mt19937_64& rng,
             std::vector<Centroid>* out) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector2d> px(pts.size());
  std::vector<bool> ok(pts.size(), false);
  for (size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector3d pc = cam.pose.CamFromWorld(pts[i]);
    ok[i] = pc.z() > 0.2 && cam.intrinsics.ProjectCam(pc, &px[i]) && cam.InImage(px[i], 2.0);
  }
  for (size_t i = 0; i < pts.size(); ++i)
    for (size_t j = i + 1; j < pts.size(); ++j)
      if (ok[i] && ok[j] && (px[i] - px[j]).norm() < merge_px) ok[i] = ok[j] = false;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!ok[i] || u(rng) < missing) continue;
    Eigen::Vector2d p = px[i] + noise * Eigen::Vector2d(g(rng), g(rng));
    if (u(rng) < outliers) {
      const double a = 2 * kPi * u(rng), r = 3 + 27 * u(rng);
      p += r * Eigen::Vector2d(std::cos(a), std::sin(a));
    }
    Centroid c;
    c.x = p.x();
    c.y = p.y();
    c.area = 20;
    c.intensity = 2000;
    out->push_back(c);
  }
}

}  // namespace

WandWave SynthesizeWandWave(const Rig& rig, const WandWaveOptions& opt) {
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("wand wave: " + err);
  std::mt19937_64 rng(opt.seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  // The centre follows a sum of incommensurate sinusoids per axis (a Lissajous-like
  // sweep that fills the box); the direction likewise, so that every orientation occurs.
  struct Wave {
    double a[3], w[3], ph[3];
  };
  Wave pos[3], dir[3];
  for (int k = 0; k < 3; ++k) {
    for (int h = 0; h < 3; ++h) {
      pos[k].a[h] = h == 0 ? 0.6 : (h == 1 ? 0.3 : 0.1);
      pos[k].w[h] = opt.speed * (0.11 + 0.07 * k + 0.23 * h + 0.05 * u(rng)) * 2 * kPi;
      pos[k].ph[h] = 2 * kPi * u(rng);
      dir[k].a[h] = h == 0 ? 1.0 : 0.5;
      dir[k].w[h] = opt.speed * (0.19 + 0.13 * k + 0.31 * h + 0.05 * u(rng)) * 2 * kPi;
      dir[k].ph[h] = 2 * kPi * u(rng);
    }
  }
  const Eigen::Vector3d mid = 0.5 * (opt.volume_min + opt.volume_max);
  const Eigen::Vector3d half = 0.5 * (opt.volume_max - opt.volume_min);
  const std::vector<double> off = CentredOffsets(opt.spacings);
  WandWave w;
  w.detections.Resize(opt.frames, rig.size());
  w.markers.resize(opt.frames);
  std::poisson_distribution<int> spurious(opt.spurious_per_frame > 0 ? opt.spurious_per_frame : 1.0);
  // Static spots: their own generator, so that a wave with them is the same wave.
  std::vector<std::vector<Eigen::Vector2d>> spots(rig.size());
  std::mt19937_64 spot_rng(opt.seed ^ 0x5f0a7e11u);
  for (int ci = 0; ci < rig.size(); ++ci)
    for (int s = 0; s < opt.reflections; ++s)
      spots[ci].emplace_back(u(spot_rng) * (rig.cameras[ci].intrinsics.width - 1),
                             u(spot_rng) * (rig.cameras[ci].intrinsics.height - 1));
  std::normal_distribution<double> spot_noise(0.0, 1.0);
  for (int f = 0; f < opt.frames; ++f) {
    const double t = f / opt.fps;
    Eigen::Vector3d c, d;
    for (int k = 0; k < 3; ++k) {
      double s = 0, q = 0;
      for (int h = 0; h < 3; ++h) {
        s += pos[k].a[h] * std::sin(pos[k].w[h] * t + pos[k].ph[h]);
        q += dir[k].a[h] * std::sin(dir[k].w[h] * t + dir[k].ph[h]);
      }
      c(k) = mid(k) + half(k) * s / 1.0;  // amplitudes sum to 1
      d(k) = q;
    }
    if (d.norm() < 1e-6) d = Eigen::Vector3d::UnitX();
    d.normalize();
    for (double o : off) w.markers[f].push_back(c + o * d);
    for (int ci = 0; ci < rig.size(); ++ci) {
      auto& cs = w.detections.frames[f][ci];
      Observe(rig.cameras[ci], w.markers[f], opt.noise_px, opt.missing_fraction,
              opt.outlier_fraction, opt.merge_px, rng, &cs);
      if (opt.spurious_per_frame > 0) {
        const int k = spurious(rng);
        for (int s = 0; s < k; ++s) {
          Centroid b;
          b.x = u(rng) * (rig.cameras[ci].intrinsics.width - 1);
          b.y = u(rng) * (rig.cameras[ci].intrinsics.height - 1);
          b.area = 6;
          b.intensity = 500;
          cs.push_back(b);
        }
      }
      std::shuffle(cs.begin(), cs.end(), rng);
      // A spot merges with a marker passing over it: the blob is taken for the marker.
      const size_t markers = cs.size();
      for (const Eigen::Vector2d& s : spots[ci]) {
        bool merged = false;
        for (size_t k = 0; k < markers; ++k) merged |= std::hypot(cs[k].x - s.x(), cs[k].y - s.y()) < opt.merge_px;
        if (merged) continue;
        Centroid b;
        b.x = s.x() + opt.noise_px * spot_noise(spot_rng);
        b.y = s.y() + opt.noise_px * spot_noise(spot_rng);
        b.area = 9;
        b.intensity = 900;
        const size_t at = static_cast<size_t>(u(spot_rng) * static_cast<double>(cs.size() + 1));
        cs.insert(cs.begin() + static_cast<long>(std::min(at, cs.size())), b);
      }
    }
  }
  return w;
}

void WriteWandSession(const std::string& dir, const Rig& rig, const WandWave& wave,
                      const WandWaveOptions& opt) {
  namespace fs = std::filesystem;
  fs::create_directories(fs::path(dir) / "truth");
  SessionInfo info;
  info.fps = opt.fps;
  info.frame_count = wave.detections.num_frames();
  for (const Camera& c : rig.cameras) info.cameras.push_back(c.name);
  info.extra["kind"] = "wand";
  info.extra["wand_spacings"] = opt.spacings;
  WriteDetectionsCsv((fs::path(dir) / "detections.csv").string(), wave.detections, info);
  Rig intr = rig;
  for (Camera& c : intr.cameras) c.has_pose = false;
  WriteRigJson((fs::path(dir) / "intrinsics.json").string(), intr);
  WriteRigJson((fs::path(dir) / "truth" / "rig.json").string(), rig);
  std::string csv = "frame,marker,x,y,z\n";
  char buf[160];
  for (size_t f = 0; f < wave.markers.size(); ++f)
    for (size_t i = 0; i < wave.markers[f].size(); ++i) {
      const auto& p = wave.markers[f][i];
      std::snprintf(buf, sizeof(buf), "%zu,%zu,%.9f,%.9f,%.9f\n", f, i, p.x(), p.y(), p.z());
      csv += buf;
    }
  WriteFileAtomic((fs::path(dir) / "truth" / "wand.csv").string(), csv);
  nlohmann::json j = {{"spacings", opt.spacings},   {"noise_px", opt.noise_px},
                      {"missing_fraction", opt.missing_fraction},
                      {"outlier_fraction", opt.outlier_fraction},
                      {"spurious_per_frame", opt.spurious_per_frame},
                      {"reflections", opt.reflections}, {"seed", opt.seed}};
  WriteFileAtomic((fs::path(dir) / "truth" / "wand.json").string(), j.dump(2) + "\n");
  // session.json last: a reader never sees a session without its detections.
  WriteSessionInfo(dir, info);
}

Detections SynthesizeStaticMarkers(const Rig& rig, const std::vector<Eigen::Vector3d>& pts,
                                   const StaticMarkersOptions& opt) {
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("static markers: " + err);
  std::mt19937_64 rng(opt.seed);
  Detections d;
  d.Resize(opt.frames, rig.size());
  for (int f = 0; f < opt.frames; ++f)
    for (int c = 0; c < rig.size(); ++c) {
      Observe(rig.cameras[c], pts, opt.noise_px, 0, 0, 3.0, rng, &d.frames[f][c]);
      std::shuffle(d.frames[f][c].begin(), d.frames[f][c].end(), rng);
    }
  return d;
}

}  // namespace mocap::synth
