// `mocap synth wand|lframe|board`: synthetic calibration captures with ground truth.
#include <filesystem>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "calibrate/floor.h"
#include "calibrate/geometry.h"
#include "calibrate/target.h"
#include "calibrate/wand.h"
#include "core/rotation.h"
#include "data-synth/board.h"
#include "data-synth/rig.h"
#include "data-synth/wand.h"
#include "formats/convert.h"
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
  app->add_option("--reflections", a->opt.reflections, "static bright spots per camera (reflections, lamps)");
  app->add_option("--seed", a->opt.seed, "random seed");
  return [a] {
    RequireNewSessionFolder(a->out);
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
    RequireNewSessionFolder(a->out);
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

struct BoardArgs {
  std::string out, rig = "studio-8", target;
  int threads = 0;
  synth::BoardViewsOptions views;
  synth::BoardRenderOptions render;
};

synth::BoardPattern PatternFor(const calib::TargetSpec& t) {
  switch (t.type) {
    case calib::TargetType::kChessboard: return synth::BoardPattern::Chessboard(t.cols, t.rows, t.square);
    case calib::TargetType::kCharuco:
      return synth::BoardPattern::Charuco(t.cols, t.rows, t.square, t.marker, calib::ArucoDictionaryId(t.dictionary));
    default: return synth::BoardPattern::AprilGrid(t.cols, t.rows, t.square, t.spacing, t.dictionary);
  }
}

// A rig spec (studio-8, ring:N...) or a rig.json; a single camera without a pose (an
// intrinsics file) is put at the origin looking along +Y.
Rig BoardRig(const std::string& spec) {
  if (!fs::is_regular_file(spec)) {
    if (LowerExtension(spec) == ".json") throw Error(spec + ": rig file not found");
    return synth::MakeStudioRig(synth::ParseRigSpec(spec));
  }
  Rig rig = ReadRigJson(spec).rig;
  if (rig.cameras.empty()) throw Error(spec + ": no cameras");
  // The names become folders under frames/, and the frames are rendered in memory.
  for (const Camera& c : rig.cameras) {
    if (const std::string why = CameraNameProblem(c.name); !why.empty()) throw Error(spec + ": " + why);
    if (double(c.intrinsics.width) * c.intrinsics.height > double(1 << 26))
      throw Error(spec + ": camera '" + c.name + "' is " + std::to_string(c.intrinsics.width) + "x" +
                  std::to_string(c.intrinsics.height) + ", over the 64 megapixels a rendered view may have");
  }
  if (rig.cameras.size() > 1)
    for (const Camera& c : rig.cameras)
      if (!c.has_pose)
        throw UsageError(spec + ": camera '" + c.name + "' has no pose; the views of a rig of " +
                         std::to_string(rig.cameras.size()) + " cameras need every camera posed");
  for (Camera& c : rig.cameras)
    if (!c.has_pose) {
      c.pose = synth::LookAt(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 1, 1));
      c.has_pose = true;
    }
  return rig;
}

Runner SetupBoard(CLI::App* app) {
  auto a = std::make_shared<BoardArgs>();
  app->add_option("--out", a->out, "session folder to write")->required();
  app->add_option("--rig", a->rig, "studio-8, studio-N, ring:N[:WxH][:fisheye] or a rig.json");
  app->add_option("--target", a->target, "chessboard:COLSxROWS:SQUARE, charuco:..., aprilgrid:... (docs/calibration.md)")
      ->required();
  app->add_option("--views", a->views.views, "board poses");
  app->add_option("--tilt", a->views.tilt_max_deg, "largest tilt of the board away from its camera, degrees");
  app->add_option("--fill", a->views.fill_max, "one camera: largest fraction of the image width the board fills");
  app->add_option("--volume", a->views.volume_radius_m, "several cameras: board centres within this of the aim point, m");
  app->add_option("--noise", a->render.noise_sigma, "sensor noise, grey levels");
  app->add_option("--blur", a->render.blur_sigma, "optical blur, pixels");
  app->add_option("--supersample", a->render.supersample, "subsamples per pixel along each axis");
  app->add_option("--seed", a->views.seed, "random seed");
  app->add_option("--threads", a->threads, "rendering threads (0: one per core)");
  return [a] {
    RequireNewSessionFolder(a->out);
    const calib::TargetSpec spec = calib::TargetSpec::Parse(a->target);
    Validate(a->views, "synth board");
    Validate(a->render, "synth board");
    a->render.seed = a->views.seed;
    const Rig rig = BoardRig(a->rig);
    const synth::BoardPattern board = PatternFor(spec);
    const std::vector<CameraPose> poses = synth::MakeBoardPoses(rig, board, a->views);
    Progress prog("rendering", static_cast<long>(poses.size()) * rig.size());
    synth::WriteBoardSession(a->out, rig, board, a->target, poses, a->render, a->threads,
                             [&](long done, long) { prog.Update(done); });
    prog.Done();
    long seen = 0;
    for (const CameraPose& p : poses)
      for (const Camera& c : rig.cameras) seen += !synth::TrueBoardPoints(c, board, p).empty();
    std::printf("wrote %s: %d cameras, %zu board views, %ld camera views with board points\n", a->out.c_str(),
                rig.size(), poses.size(), seen);
    return 0;
  };
}

Registrar wand("synth", "wand", "a wand wave (unlabelled 2D detections) with ground truth", SetupWand);
Registrar lframe("synth", "lframe", "a static L-frame or floor markers seen by a rig, with ground truth", SetupLFrame);
Registrar board("synth", "board", "rendered calibration-board views (chessboard, ChArUco, AprilGrid) with ground truth",
                SetupBoard);

}  // namespace
}  // namespace mocap::cli
