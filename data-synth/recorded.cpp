// Recorded trajectories placed in the studio and rendered through a rig.
#include "data-synth/recorded.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <set>
#include <thread>

#include "core/body_model.h"
#include "core/error.h"
#include "core/fileio.h"
#include "formats/image_io.h"
#include "formats/rig_json.h"
#include "formats/session.h"

namespace mocap::synth {

namespace fs = std::filesystem;

bool PlacementOptions::IsValid(std::string* e) const {
  if (up != "z" && up != "y" && up != "Z" && up != "Y") return *e = "up axis must be z or y", false;
  if (!(floor_clearance >= 0 && floor_clearance < 1)) return *e = "floor clearance must be 0..1 m", false;
  if (!(start_seconds >= 0)) return *e = "excerpt start must be >= 0", false;
  if (!(seconds >= 0)) return *e = "excerpt length must be >= 0", false;
  return true;
}

bool RecordedSessionOptions::IsValid(std::string* e) const {
  if (!rig.IsValid(e) || !render.IsValid(e) || !placement.IsValid(e)) return false;
  if (frame_ext != "png" && frame_ext != "pgm") return *e = "frame format must be png or pgm", false;
  if (png_compression < 0 || png_compression > 9) return *e = "png compression must be 0..9", false;
  return true;
}

MarkerTrajectories PlaceInStudio(const MarkerTrajectories& m, const PlacementOptions& o,
                                 const std::string& source) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError(err);
  if (!(m.fps > 0 && std::isfinite(m.fps))) throw Error(source + ": bad frame rate");
  if (m.num_frames <= 0 || m.num_markers() == 0) throw Error(source + ": no frames or no markers");
  const int first = static_cast<int>(std::lround(o.start_seconds * m.fps));
  if (first >= m.num_frames)
    throw Error(source + ": the excerpt starts at frame " + std::to_string(first) + ", the take has " +
                std::to_string(m.num_frames));
  int count = m.num_frames - first;
  if (o.seconds > 0) count = std::min(count, std::max(1, static_cast<int>(std::lround(o.seconds * m.fps))));

  // Labels without subject prefixes, if that keeps them unique.
  std::vector<std::string> labels;
  std::set<std::string> seen;
  bool unique = true;
  for (const std::string& l : m.labels) {
    labels.push_back(StripSubjectPrefix(l));
    unique = unique && seen.insert(labels.back()).second;
  }
  if (!unique) labels = m.labels;

  MarkerTrajectories out;
  out.fps = m.fps;
  out.Resize(count, labels);
  const bool yup = o.up == "y" || o.up == "Y";
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  long samples = 0;
  for (int f = 0; f < count; ++f)
    for (int k = 0; k < m.num_markers(); ++k) {
      const Eigen::Vector3d& p = m.at(first + f, k);
      if (!p.allFinite()) continue;
      // Y up (x, y, z) becomes Z up (x, -z, y): a rotation about X, right-handed kept.
      const Eigen::Vector3d q = yup ? Eigen::Vector3d(p.x(), -p.z(), p.y()) : p;
      out.at(f, k) = q;
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
      ++samples;
    }
  if (samples == 0) throw Error(source + ": no marker sample in the excerpt");
  Eigen::Vector3d shift = Eigen::Vector3d::Zero();
  if (o.centre) shift.head<2>() = -0.5 * (lo + hi).head<2>();
  if (lo.z() < o.floor_clearance) shift.z() = o.floor_clearance - lo.z();
  for (int f = 0; f < count; ++f)
    for (int k = 0; k < out.num_markers(); ++k) {
      const size_t i = out.index(f, k);
      if (!out.valid(f, k)) continue;
      out.points[i] += shift;
      out.residual[i] = 0.0f;  // true positions: no measurement residual
    }
  return out;
}

MarkerSet MarkerSetForLabels(const std::vector<std::string>& labels) {
  const MarkerSet cmu = BuiltinMarkerSet();
  MarkerSet ms;
  bool all = !labels.empty();
  for (const std::string& l : labels) all = all && cmu.Find(l) >= 0;
  ms.name = all ? cmu.name : "recorded";
  for (const std::string& l : labels) {
    if (all) {
      ms.markers.push_back(cmu.markers[cmu.Find(l)]);
    } else {
      MarkerDef d;
      d.name = l;
      ms.markers.push_back(d);
    }
  }
  return ms;
}

SynthTruth MakeRecordedTruth(const MarkerTrajectories& placed, const RecordedSessionOptions& o) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError(err);
  SynthTruth t;
  t.rig = MakeStudioRig(o.rig);
  t.markers = placed;
  t.markerset = MarkerSetForLabels(placed.labels);
  const int F = placed.num_frames, K = placed.num_markers();
  t.views.resize(F);
  t.body.assign(F, {});
  for (int f = 0; f < F; ++f) {
    std::vector<Eigen::Vector3d> pts(K);
    for (int k = 0; k < K; ++k) pts[k] = placed.at(f, k);
    t.views[f].resize(t.rig.cameras.size());
    for (size_t c = 0; c < t.rig.cameras.size(); ++c)
      t.views[f][c] = ViewMarkers(t.rig.cameras[c], pts, t.body[f], o.render);
  }
  return t;
}

void WriteRecordedSession(const std::string& dir, const RecordedSessionOptions& o, const SynthTruth& t,
                          const std::string& source, const SynthProgress& progress) {
  fs::create_directories(fs::path(dir) / "truth");
  const int F = t.markers.num_frames;
  SessionInfo info;
  info.fps = t.fps();
  info.frame_count = F;
  for (const Camera& c : t.rig.cameras) info.cameras.push_back(c.name);
  info.extra["synthetic"] = {{"recording", source},
                             {"start_seconds", o.placement.start_seconds},
                             {"marker_diameter", o.render.marker_diameter},
                             {"noise_sigma", o.render.noise_sigma},
                             {"reflections", o.render.reflections},
                             {"flicker", o.render.flicker},
                             {"body_occlusion", false}};
  if (o.write_frames) WriteTruthFrames(dir, t, o.render, o.frame_ext, o.png_compression, o.threads, progress);
  WriteRigJson((fs::path(dir) / "rig.json").string(), t.rig);
  WriteRigJson((fs::path(dir) / "truth" / "rig.json").string(), t.rig);
  WriteMarkerTruth(dir, t, t.markers.labels);
  WriteSessionInfo(dir, info);
}

}  // namespace mocap::synth
