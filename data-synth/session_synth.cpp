// Synthetic session generation and truth I/O.
#include "data-synth/session_synth.h"

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <thread>

#include "core/body_model.h"
#include "core/error.h"
#include "core/fileio.h"
#include "core/parallel.h"
#include "formats/bvh.h"
#include "formats/image_io.h"
#include "formats/markerset_json.h"
#include "formats/rig_json.h"
#include "formats/session.h"
#include "formats/text.h"
#include "formats/trc.h"

namespace mocap::synth {

namespace fs = std::filesystem;

bool SynthSessionOptions::IsValid(std::string* e) const {
  if (!rig.IsValid(e) || !performance.IsValid(e) || !render.IsValid(e)) return false;
  if (frame_ext != "png" && frame_ext != "pgm") return *e = "frame format must be png or pgm", false;
  if (png_compression < 0 || png_compression > 9) return *e = "png compression must be 0..9", false;
  return true;
}

SynthTruth MakeSynthTruth(const SynthSessionOptions& o) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError(err);
  SynthTruth t;
  t.rig = MakeStudioRig(o.rig);
  t.skeleton = BuiltinSkeleton();
  t.markerset = BuiltinMarkerSet();
  t.motion = MakePerformance(t.skeleton, o.performance);
  t.markers = MarkerTrajectoriesOf(t.skeleton, t.markerset, t.motion);
  const auto caps = BuiltinCapsules();
  const int F = t.motion.num_frames;
  t.views.resize(F);
  t.body.resize(F);
  for (int f = 0; f < F; ++f) {
    t.body[f] = CapsulesInWorld(t.skeleton, caps, t.motion.frame(f));
    std::vector<Eigen::Vector3d> pts(t.markers.num_markers());
    for (int k = 0; k < t.markers.num_markers(); ++k) pts[k] = t.markers.at(f, k);
    t.views[f].resize(t.rig.cameras.size());
    for (size_t c = 0; c < t.rig.cameras.size(); ++c)
      t.views[f][c] = ViewMarkers(t.rig.cameras[c], pts, t.body[f], o.render);
  }
  return t;
}

Image RenderTruthFrame(const SynthTruth& t, const RenderOptions& o, int f, int c) {
  std::vector<Eigen::Vector3d> pts(t.markers.num_markers());
  for (int k = 0; k < t.markers.num_markers(); ++k) pts[k] = t.markers.at(f, k);
  return RenderFrame(t.rig.cameras[c], pts, t.views[f][c], o, c, f);
}

void WriteTruthFrames(const std::string& dir, const SynthTruth& t, const RenderOptions& render,
                      const std::string& frame_ext, int png_compression, int threads,
                      const SynthProgress& progress) {
  const int F = t.markers.num_frames, C = t.rig.size();
  for (const Camera& c : t.rig.cameras) fs::create_directories(fs::path(dir) / "frames" / c.name);
  std::atomic<long> done{0};
  std::mutex mu;
  const long total = long(F) * C;
  ParallelFor(F * C, threads, [&](int i) {
    const int f = i / C, c = i % C;
    const Image img = RenderTruthFrame(t, render, f, c);
    WriteImage(FramePath(dir, t.rig.cameras[c].name, f, frame_ext), img, png_compression);
    const long d = ++done;
    if (progress && d % 50 == 0) {
      std::lock_guard<std::mutex> l(mu);
      progress(d, total);
    }
  });
  if (progress) progress(total, total);
}

void WriteMarkerTruth(const std::string& dir, const SynthTruth& t, const std::vector<std::string>& labels) {
  const int F = int(t.views.size());
  TrcWriteOptions to;
  to.precision = 6;
  WriteTrc((fs::path(dir) / "truth" / "markers.trc").string(), t.markers, to);
  WriteMarkerSetJson((fs::path(dir) / "truth" / "markerset.json").string(), t.markerset);
  std::string csv = "frame,camera,marker,x,y,depth,radius_px,in_front,occluded,merged\n";
  char buf[200];
  for (int f = 0; f < F; ++f)
    for (size_t c = 0; c < t.views[f].size(); ++c)
      for (size_t k = 0; k < t.views[f][c].size(); ++k) {
        const MarkerView& v = t.views[f][c][k];
        if (!v.in_front) continue;
        const int n = std::snprintf(buf, sizeof(buf), "%d,%s,%s,%.6f,%.6f,%.5f,%.4f,%d,%d,%d\n", f,
                                    t.rig.cameras[c].name.c_str(), labels.at(k).c_str(), v.px.x(),
                                    v.px.y(), v.depth, v.radius_px, 1, v.occluded ? 1 : 0,
                                    v.merged ? 1 : 0);
        csv.append(buf, n);
      }
  WriteFileAtomic((fs::path(dir) / "truth" / "views.csv").string(), csv);
}

void WriteSynthSession(const std::string& dir, const SynthSessionOptions& o, const SynthTruth& t,
                       const SynthProgress& progress) {
  fs::create_directories(fs::path(dir) / "truth");
  const int F = t.motion.num_frames;
  SessionInfo info;
  info.fps = t.fps();
  info.frame_count = F;
  for (const Camera& c : t.rig.cameras) info.cameras.push_back(c.name);
  info.extra["synthetic"] = {{"performance", o.performance.kind},
                             {"seed", o.performance.seed},
                             {"marker_diameter", o.render.marker_diameter},
                             {"noise_sigma", o.render.noise_sigma},
                             {"reflections", o.render.reflections},
                             {"flicker", o.render.flicker}};
  if (o.write_frames) WriteTruthFrames(dir, t, o.render, o.frame_ext, o.png_compression, o.threads, progress);
  WriteRigJson((fs::path(dir) / "rig.json").string(), t.rig);
  WriteRigJson((fs::path(dir) / "truth" / "rig.json").string(), t.rig);
  BvhWriteOptions bo;
  bo.precision = 10;
  WriteBvh((fs::path(dir) / "truth" / "motion.bvh").string(), t.skeleton, t.motion, bo);
  WriteMarkerTruth(dir, t, t.markerset.Labels());
  WriteSessionInfo(dir, info);
}

SynthTruth ReadSynthTruth(const std::string& dir) {
  const fs::path td = fs::path(dir) / "truth";
  if (!fs::is_directory(td)) throw Error(dir + ": no truth/ folder (not a synthetic session)");
  SynthTruth t;
  t.rig = ReadRigJson((td / "rig.json").string()).rig;
  // A session rendered from recorded trajectories (data-synth/recorded.h) has no motion.
  if (fs::exists(td / "motion.bvh")) {
    BvhFile b = ReadBvh((td / "motion.bvh").string());
    t.skeleton = b.skeleton;
    t.motion = b.motion;
  }
  t.markers = ReadTrc((td / "markers.trc").string());
  t.markerset = ReadMarkerSetJson((td / "markerset.json").string());
  const int F = t.markers.num_frames, C = t.rig.size(), K = t.markers.num_markers();
  t.views.assign(F, std::vector<std::vector<MarkerView>>(C, std::vector<MarkerView>(K)));
  const std::string path = (td / "views.csv").string();
  const std::string text = ReadFile(path);
  LineReader lr(text);
  std::string_view line;
  long ln;
  std::vector<std::string_view> f;
  lr.Next(&line, &ln);
  while (lr.Next(&line, &ln)) {
    if (Trim(line).empty()) continue;
    SplitFields(line, ',', &f);
    long fr, a, b2, c2;
    double x, y, d, r;
    if (f.size() != 10 || !ParseInt(f[0], &fr) || !ParseDouble(f[3], &x) || !ParseDouble(f[4], &y) ||
        !ParseDouble(f[5], &d) || !ParseDouble(f[6], &r) || !ParseInt(f[7], &a) ||
        !ParseInt(f[8], &b2) || !ParseInt(f[9], &c2) || fr < 0 || fr >= F)
      throw Error(AtLine(path, ln) + "bad row");
    const int cam = t.rig.Find(std::string(f[1]));
    const int mk = t.markers.Find(std::string(f[2]));
    if (cam < 0 || mk < 0) throw Error(AtLine(path, ln) + "unknown camera or marker");
    MarkerView& v = t.views[fr][cam][mk];
    v.px = {x, y};
    v.depth = d;
    v.radius_px = r;
    v.in_front = a != 0;
    v.occluded = b2 != 0;
    v.merged = c2 != 0;
  }
  return t;
}

}  // namespace mocap::synth
