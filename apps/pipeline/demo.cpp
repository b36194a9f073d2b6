// The demo pipeline.
#include "apps/pipeline/demo.h"

#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>

#include "apps/pipeline/evaluate.h"
#include "apps/pipeline/html_report.h"
#include "core/error.h"
#include "core/parallel.h"
#include "formats/bvh.h"
#include "formats/c3d.h"
#include "formats/convert.h"
#include "formats/markers_csv.h"
#include "formats/session.h"
#include "formats/trc.h"

namespace mocap {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

bool DemoOptions::IsValid(std::string* e) const {
  if (!synth.IsValid(e) || !detect.IsValid(e) || !reconstruct.IsValid(e) || !ik.IsValid(e)) return false;
  if (out_dir.empty()) return *e = "no output folder", false;
  if (!(dropout >= 0 && dropout < 1)) return *e = "dropout must be in [0, 1)", false;
  return true;
}


void WriteMarkers(const std::string& path, const MarkerTrajectories& m) {
  const std::string e = LowerExtension(path);
  if (e == ".c3d") return WriteC3d(path, m);
  if (e == ".trc") return WriteTrc(path, m);
  if (e == ".csv") return WriteMarkersCsv(path, m);
  throw Error(path + ": unsupported marker file type '" + e + "' (.c3d, .trc or .csv)");
}

MarkerTrajectories ReadMarkers(const std::string& path) {
  const std::string e = LowerExtension(path);
  if (e == ".c3d") return ReadC3d(path);
  if (e == ".trc") return ReadTrc(path);
  if (e == ".csv") return ReadMarkersCsv(path);
  throw Error(path + ": unsupported marker file type '" + e + "' (.c3d, .trc or .csv)");
}

void ApplyDropouts(synth::SynthTruth* t, double fraction, uint64_t seed) {
  if (!(fraction > 0)) return;
  // A hash of (seed, frame, camera, marker) to [0, 1): independent of thread order.
  auto uniform = [seed](uint64_t f, uint64_t c, uint64_t k) {
    uint64_t z = seed * 0x9E3779B97F4A7C15ull ^ (f << 32) ^ (c << 20) ^ k;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (z >> 11) * (1.0 / 9007199254740992.0);
  };
  for (size_t f = 0; f < t->views.size(); ++f)
    for (size_t c = 0; c < t->views[f].size(); ++c) {
      auto& v = t->views[f][c];
      for (size_t k = 0; k < v.size(); ++k)
        if (v[k].in_front && !v[k].occluded && uniform(f, c, k) < fraction) v[k].occluded = true;
      synth::MarkMergedViews(&v);
    }
}

Detections DetectSynthetic(const synth::SynthTruth& t, const synth::RenderOptions& render,
                           const DetectOptions& detect, int threads, double* render_s, double* detect_s,
                           const std::function<void(long, long)>& progress) {
  const int F = t.motion.num_frames, C = t.rig.size();
  Detections det;
  det.Resize(F, C);
  std::atomic<long> done{0};
  std::mutex mu;
  double rs = 0, ds = 0;
  ParallelFor(F * C, threads, [&](int i) {
    const int f = i / C, c = i % C;
    const auto a = Clock::now();
    const Image img = synth::RenderTruthFrame(t, render, f, c);
    const auto b = Clock::now();
    det.frames[f][c] = DetectMarkers(img, detect);
    const auto e = Clock::now();
    std::lock_guard<std::mutex> l(mu);
    rs += std::chrono::duration<double>(b - a).count();
    ds += std::chrono::duration<double>(e - b).count();
    const long d = ++done;
    if (progress && (d % 200 == 0 || d == long(F) * C)) progress(d, long(F) * C);
  });
  if (render_s) *render_s = rs;
  if (detect_s) *detect_s = ds;
  return det;
}

DemoResult RunDemo(const DemoOptions& o, const StageProgress& progress) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("demo: " + err);
  DemoResult r;
  Report& rep = r.report;
  fs::create_directories(o.out_dir);
  r.session_dir = (fs::path(o.out_dir) / "session").string();
  r.markers_path = (fs::path(o.out_dir) / "markers.c3d").string();
  r.motion_path = (fs::path(o.out_dir) / "motion.bvh").string();

  // A previous demo's session in the same folder is replaced whole (its frames, say,
  // must not outlive it); any other folder there is left alone.
  if (fs::exists(r.session_dir)) {
    bool ours = false;
    try {
      const SessionInfo old = ReadSessionInfo(r.session_dir);
      ours = old.extra.contains("synthetic") && fs::is_directory(fs::path(r.session_dir) / "truth");
    } catch (const Error&) {
    }
    if (!ours)
      throw Error(r.session_dir + ": exists and is not a session an earlier demo wrote; choose another --out");
    fs::remove_all(r.session_dir);
  }

  // 1. Synthesize the session and its truth.
  auto t0 = Clock::now();
  synth::SynthSessionOptions so = o.synth;
  so.write_frames = o.save_frames;
  so.threads = o.threads;
  synth::SynthTruth truth = synth::MakeSynthTruth(so);
  ApplyDropouts(&truth, o.dropout, so.render.seed);
  synth::WriteSynthSession(r.session_dir, so, truth, [&](long d, long n) {
    if (progress) progress("write frames", d, n);
  });
  const double synth_s = std::chrono::duration<double>(Clock::now() - t0).count();

  // 2. Render and detect.
  double render_s = 0, detect_s = 0;
  const Detections det = DetectSynthetic(truth, so.render, o.detect, o.threads, &render_s, &detect_s,
                                         [&](long d, long n) {
                                           if (progress) progress("render + detect", d, n);
                                         });
  SessionInfo info = ReadSessionInfo(r.session_dir);
  WriteDetectionsCsv((fs::path(r.session_dir) / "detections.csv").string(), det, info);

  // 3. Reconstruct and label.
  ReconstructSummary rs;
  const MarkerTrajectories markers =
      Reconstruct(truth.rig, det, truth.fps(), truth.markerset, truth.skeleton, o.reconstruct, &rs,
                  [&](long d, long n) {
                    if (progress) progress("reconstruct", d, n);
                  });
  WriteMarkers(r.markers_path, markers);

  // 4. Solve the skeleton.
  IKSummary is;
  const Motion motion = SolveIK(truth.skeleton, truth.markerset, markers, o.ik, &is, [&](long d, long n) {
    if (progress) progress("solve", d, n);
  });
  WriteBvh(r.motion_path, truth.skeleton, motion);

  // 5. Measure.
  EvalOptions eo;
  EvaluateDetections(truth, det, eo, &rep);
  EvaluateMarkers(truth, markers, eo, &rep);
  EvaluateTrueCorrespondences(truth, det, eo, &rep);
  rep.Add("reconstruct", "static spots masked", rs.static_spots, "count");
  rep.Add("reconstruct", "cameras per point", rs.mean_rays, "count");
  rep.Add("label", "trajectories labelled at the T-pose", rs.label.labelled_tracks, "count");
  rep.Add("label", "trajectories labelled later", rs.label.relabelled_tracks, "count");
  rep.Add("label", "unlabelled trajectories kept", rs.label.unlabelled_tracks, "count");
  rep.Add("fill", "gaps filled", rs.fill.gaps_filled, "count");
  rep.Add("fill", "gaps left open", rs.fill.left_open, "count");
  EvaluateMotion(truth, truth.skeleton, motion, &rep);
  rep.Add("solve", "marker residual RMS", is.frames > is.skipped_frames ? 1000 * is.rms_residual_m : NAN, "mm");
  const double frames = truth.motion.num_frames, cams = truth.rig.size();
  rep.Add("time", "synthesize (truth, files)", synth_s, "s");
  rep.Add("time", "render (CPU)", render_s, "s");
  rep.Add("time", "detect (CPU)", detect_s, "s");
  rep.Add("time", "detect per frame", 1000 * detect_s / (frames * cams), "ms");
  rep.Add("time", "correspond + triangulate", rs.seconds_correspond, "s");
  rep.Add("time", "track + label", rs.seconds_track + rs.seconds_label, "s");
  rep.Add("time", "fill + filter", rs.seconds_fill, "s");
  rep.Add("time", "solve", is.seconds, "s");
  rep.extra()["session"] = r.session_dir;
  rep.extra()["markers"] = r.markers_path;
  rep.extra()["motion"] = r.motion_path;
  rep.extra()["frames"] = truth.motion.num_frames;
  rep.extra()["cameras"] = truth.rig.size();
  if (!o.report_html.empty()) WriteReconstructionReportHtml(o.report_html, markers, &rep, r.session_dir);
  return r;
}

}  // namespace mocap
