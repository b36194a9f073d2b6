// `mocap demo` and `mocap eval`.
#include <filesystem>
#include <iostream>
#include <memory>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "apps/pipeline/demo.h"
#include "apps/pipeline/evaluate.h"
#include "formats/bvh.h"
#include "formats/session.h"

namespace mocap::cli {
namespace {

namespace fs = std::filesystem;

struct DemoArgs {
  DemoOptions o;
  std::string report, rig = "studio-8";
  double seconds = 4.0;  // long enough for two strides after the T-pose
  uint64_t seed = 1;
};

Runner SetupDemo(CLI::App* app) {
  auto a = std::make_shared<DemoArgs>();
  a->o.out_dir = (fs::temp_directory_path() / "mocap-demo").string();
  app->add_option("--out", a->o.out_dir, "folder for the session and results")->capture_default_str();
  app->add_option("--seconds", a->seconds, "length of the take")->capture_default_str();
  app->add_option("--performance", a->o.synth.performance.kind, "walk or rom")->capture_default_str();
  app->add_option("--rig", a->rig, "studio-8, studio-N or ring:N[:WxH][:fisheye]")->capture_default_str();
  app->add_option("--seed", a->seed, "random seed of the take")->capture_default_str();
  app->add_option("--reflections", a->o.synth.render.reflections, "static reflections per camera")
      ->capture_default_str();
  app->add_option("--flicker", a->o.synth.render.flicker, "relative marker flicker")->capture_default_str();
  app->add_option("--dropout", a->o.dropout, "fraction of marker views hidden at random per camera and frame")
      ->capture_default_str();
  app->add_option("--max-elongation", a->o.detect.max_elongation,
                  "split (touching markers) or drop blobs more elongated than this (second-moment ratio; 0: keep all)")
      ->capture_default_str();
  app->add_option("--outlier-px", a->o.reconstruct.correspond.outlier_px,
                  "drop a ray this far from the point of the others (pixels; 0: never)")
      ->capture_default_str();
  app->add_option("--static-mask", a->o.reconstruct.mask.enabled, "mask static spots (reflections)")
      ->capture_default_str();
  app->add_flag("--save-frames", a->o.save_frames, "also write the rendered frames as PNG");
  app->add_option("--threads", a->o.threads, "worker threads (0: one per core)")->capture_default_str();
  app->add_option("--report", a->report, "write the figures as JSON");
  app->add_option("--report-html", a->o.report_html, "write a visual reconstruction report (HTML)");
  return [a] {
    DemoOptions o = a->o;
    const uint64_t seed = a->seed;
    o.synth.rig = synth::ParseRigSpec(a->rig);
    o.synth.performance.seconds = a->seconds;
    o.synth.performance.seed = seed;
    o.synth.render.seed = seed;
    Validate(o, "demo");
    if (o.out_dir.empty()) throw UsageError("--out must name a folder");
    // The reports must not land on what the demo writes: its session, markers and motion.
    const fs::path out(o.out_dir);
    for (const std::string* r : {&a->report, &o.report_html}) {
      if (r->empty()) continue;
      RequireOutput(*r);
      for (const char* own : {"markers.c3d", "motion.bvh"})
        if (SamePath(*r, (out / own).string()))
          throw UsageError(*r + ": the report would replace the demo's own " + (out / own).string());
      RequireOutputOutsideSession(*r, (out / "session").string(), false);
    }
    if (!a->report.empty() && SamePath(a->report, o.report_html))
      throw UsageError(a->report + ": --report and --report-html name the same file");
    std::cerr << "mocap demo: " << a->rig << ", " << o.synth.performance.kind << ", " << a->seconds
              << " s, into " << o.out_dir << "\n";
    std::string last;
    std::unique_ptr<Progress> bar;
    const DemoResult r = RunDemo(o, [&](const std::string& stage, long d, long n) {
      if (stage != last) {
        if (bar) bar->Done();
        bar = std::make_unique<Progress>("  " + stage, n);
        last = stage;
      }
      bar->Update(d);
    });
    if (bar) bar->Done();
    EmitReport(r.report, a->report);
    std::cout << "\nsession: " << r.session_dir << "\nmarkers: " << r.markers_path
              << "\nmotion:  " << r.motion_path << "\n";
    std::cout << "view:    mocap view " << r.session_dir << " " << r.markers_path << " " << r.motion_path
              << "\n";
    return 0;
  };
}

// Detections (in session.json's camera order) in the order of the truth's rig, matched by
// name: a session whose camera list was reordered or shortened is still compared camera
// for camera.
Detections InTruthCameraOrder(const Detections& det, const SessionInfo& info,
                              const synth::SynthTruth& truth, const std::string& path) {
  Detections out;
  out.Resize(det.num_frames(), truth.rig.size());
  for (int c = 0; c < det.num_cameras && c < int(info.cameras.size()); ++c) {
    int k = -1;
    for (int i = 0; i < truth.rig.size(); ++i)
      if (truth.rig.cameras[size_t(i)].name == info.cameras[size_t(c)]) k = i;
    if (k < 0)
      throw Error(path + ": camera '" + info.cameras[size_t(c)] + "' of session.json is not in the truth's rig");
    for (int f = 0; f < det.num_frames(); ++f) out.frames[size_t(f)][size_t(k)] = det.frames[size_t(f)][size_t(c)];
  }
  return out;
}

struct EvalArgs {
  std::string session, detections, markers, motion, report;
};

Runner SetupEval(CLI::App* app) {
  auto a = std::make_shared<EvalArgs>();
  app->add_option("session", a->session, "synthetic session folder (with truth/)")->required();
  app->add_option("--detections", a->detections, "2D detections CSV (default: the session's)");
  app->add_option("--markers", a->markers, "3D marker trajectories (.c3d, .trc or .csv)");
  app->add_option("--motion", a->motion, "solved motion (.bvh)");
  app->add_option("--report", a->report, "write the figures as JSON");
  return [a] {
    RequireDir(a->session, "session");
    if (!a->report.empty()) {
      RequireOutputOutsideSession(a->report, a->session, false);
      RequireNotAnInput(a->report, {a->detections, a->markers, a->motion});
      RequireOutput(a->report);
    }
    if (!fs::exists(fs::path(a->session) / "truth" / "markers.trc"))
      throw Error(a->session + ": no truth/markers.trc: eval compares marker sessions with their truth (a wand, "
                  "L-frame or board session's truth is compared by `mocap calibrate` itself)");
    const synth::SynthTruth truth = synth::ReadSynthTruth(a->session);
    Report rep;
    EvalOptions eo;
    const std::string dpath =
        a->detections.empty() ? (fs::path(a->session) / "detections.csv").string() : a->detections;
    bool any = false;
    if (fs::exists(dpath)) {
      const SessionInfo info = ReadSessionInfo(a->session);
      EvaluateDetections(truth, InTruthCameraOrder(ReadDetectionsCsv(dpath, info), info, truth, dpath),
                         eo, &rep);
      any = true;
    } else if (!a->detections.empty()) {
      throw Error(dpath + ": not found");
    }
    if (!a->markers.empty()) {
      RequireFile(a->markers, "marker file");
      EvaluateMarkers(truth, ReadMarkers(a->markers), eo, &rep);
      any = true;
    }
    if (!a->motion.empty()) {
      RequireFile(a->motion, "motion file");
      const BvhFile b = ReadBvh(a->motion);
      NamingFile(a->motion, [&] { EvaluateMotion(truth, b.skeleton, b.motion, &rep); });
      any = true;
    }
    if (!any) throw UsageError("eval: nothing to evaluate (give --markers, --motion or detections)");
    EmitReport(rep, a->report);
    return 0;
  };
}

Registrar demo("demo", "synthesize a session, run the whole pipeline, print each stage's accuracy",
               SetupDemo);
Registrar eval("eval", "compare results with a synthetic session's ground truth", SetupEval);

}  // namespace
}  // namespace mocap::cli
