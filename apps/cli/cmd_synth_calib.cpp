// `mocap synth wand|lframe`: synthetic calibration captures with ground truth.
#include <filesystem>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "calibrate/floor.h"
#include "calibrate/geometry.h"
#include "calibrate/wand.h"
#include "core/rotation.h"
#include "data-synth/rig.h"
#include "data-synth/wand.h"
#include "formats/rig_json.h"
#include "formats/session.h"

namespace mocap::cli {
namespace {

namespace fs = std::filesystem;

struct WandArgs {
  std::string out, rig = "studio-8", wand = "0.5";
  synth::WandWaveOptions opt;
};

Runner SetupWand(CLI::App* app) {
  auto a = std::make_shared<WandArgs>();
  app->add_option("--out", a->out, "session folder to write")->required();
  app->add_option("--rig", a->rig, "studio-8, studio-N or ring:N[:WxH][:fisheye]");
  app->add_option("--wand", a->wand, "wand spacings in metres: 0.5 | 0.2,0.3 | 0 (one LED)");
  app->add_option("--frames", a->opt.frames, "frames of the wave");
  app->add_option("--fps", a->opt.fps, "frame rate");
  app->add_option("--noise", a->opt.noise_px, "centroid noise per axis, pixels");
  app->add_option("--missing", a->opt.missing_fraction, "fraction of detections dropped");
  app->add_option("--outliers", a->opt.outlier_fraction, "fraction of detections moved by 3..30 px");
  app->add_option("--spurious", a->opt.spurious_per_frame, "mean extra blobs per camera and frame");
  app->add_option("--seed", a->opt.seed, "random seed");
  return [a] {
    a->opt.spacings = calib::WandSpec::Parse(a->wand).spacings;
    Validate(a->opt, "synth wand");
    const Rig rig = synth::MakeStudioRig(synth::ParseRigSpec(a->rig));
    const synth::WandWave w = synth::SynthesizeWandWave(rig, a->opt);
    synth::WriteWandSession(a->out, rig, w, a->opt);
    long n = 0;
    for (const auto& f : w.detections.frames)
      for (const auto& c : f) n += static_cast<long>(c.size());
    std::printf("wrote %s: %d cameras, %d frames, %ld detections\n", a->out.c_str(), rig.size(),
                a->opt.frames, n);
    return 0;
  };
}

struct LFrameArgs {
  std::string out, rig = "studio-8", lframe = "cs200";
  bool floor_markers = false;
  synth::StaticMarkersOptions opt;
};

Runner SetupLFrame(CLI::App* app) {
  auto a = std::make_shared<LFrameArgs>();
  app->add_option("--out", a->out, "session folder to write")->required();
  app->add_option("--rig", a->rig, "studio-8, studio-N or ring:N[:WxH][:fisheye]");
  app->add_option("--lframe", a->lframe, "cs200, lframe4 or x,y,z;x,y,z;x,y,z");
  app->add_flag("--floor-markers", a->floor_markers, "four markers lying on the floor instead of an L-frame");
  app->add_option("--frames", a->opt.frames, "frames of the capture");
  app->add_option("--noise", a->opt.noise_px, "centroid noise per axis, pixels");
  app->add_option("--seed", a->opt.seed, "random seed");
  return [a] {
    Validate(a->opt, "synth lframe");
    const Rig truth = synth::MakeStudioRig(synth::ParseRigSpec(a->rig));
    const calib::LFrameLayout layout = calib::LFrameLayout::Parse(a->lframe);
    const std::vector<Eigen::Vector3d> pts =
        a->floor_markers ? std::vector<Eigen::Vector3d>{{-0.5, -0.4, 0.007}, {0.6, -0.3, 0.007}, {0.2, 0.7, 0.007}, {-0.4, 0.5, 0.007}}
                         : layout.markers;
    const Detections det = synth::SynthesizeStaticMarkers(truth, pts, a->opt);
    fs::create_directories(fs::path(a->out) / "truth");
    SessionInfo info;
    info.fps = a->opt.fps;
    info.frame_count = a->opt.frames;
    for (const Camera& c : truth.cameras) info.cameras.push_back(c.name);
    info.extra["kind"] = a->floor_markers ? "floor-markers" : "lframe";
    info.extra["lframe"] = a->lframe;
    WriteDetectionsCsv((fs::path(a->out) / "detections.csv").string(), det, info);
    WriteRigJson((fs::path(a->out) / "truth" / "rig.json").string(), truth);
    // rig.json: the same rig in an arbitrary frame, as a wand calibration leaves it.
    Rig moved = truth;
    calib::Similarity s;
    s.R = RodriguesToMatrix(Eigen::Vector3d(0.05, -0.03, 0.8));
    s.t = Eigen::Vector3d(0.3, -0.5, -1.1);
    calib::TransformRig(s, &moved);
    WriteRigJson((fs::path(a->out) / "rig.json").string(), moved);
    WriteSessionInfo(a->out, info);
    std::printf("wrote %s: %zu static markers, %d frames\n", a->out.c_str(), pts.size(), a->opt.frames);
    return 0;
  };
}

Registrar wand("synth", "wand", "a wand wave (unlabelled 2D detections) with ground truth", SetupWand);
Registrar lframe("synth", "lframe", "a static L-frame or floor markers seen by a rig, with ground truth", SetupLFrame);

}  // namespace
}  // namespace mocap::cli
