// `mocap calibrate intrinsics|rig|floor`: parse options, read the inputs, call the
// calibrate library, write rig.json (atomically), print the quality figures and write
// them with --report.
#include <chrono>
#include <ctime>
#include <atomic>
#include <filesystem>
#include <mutex>
#include <thread>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "calibrate/floor.h"
#include "calibrate/geometry.h"
#include "calibrate/intrinsics.h"
#include "calibrate/quality.h"
#include "calibrate/rig_boards.h"
#include "calibrate/target.h"
#include "apps/pipeline/html_report.h"
#include "capture/session_frames.h"
#include "calibrate/wand.h"
#include "core/rotation.h"
#include "formats/image_io.h"
#include "formats/rig_json.h"
#include "formats/session.h"

namespace mocap::cli {
namespace {

namespace fs = std::filesystem;

std::string NowIso() {
  const std::time_t t = std::time(nullptr);
  char buf[64];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// A session's cameras with intrinsics from `file` (matched by name).
Rig SessionRig(const SessionInfo& info, const std::string& file) {
  const Rig src = ReadRigJson(file).rig;
  Rig rig;
  for (const std::string& name : info.cameras) {
    const int i = src.Find(name);
    if (i < 0) throw Error(file + ": no intrinsics for camera '" + name + "' of the session");
    rig.cameras.push_back(src.cameras[i]);
  }
  return rig;
}

Detections SessionDetections(const std::string& session, const SessionInfo& info) {
  const std::string path = (fs::path(session) / "detections.csv").string();
  if (!fs::is_regular_file(path))
    throw Error(path + ": not found (run `mocap detect " + session + "` first)");
  return ReadDetectionsCsv(path, info);
}

// Detections outside a camera's image mean that the image size (or the camera) in the
// intrinsics is not the one the session was taken with: said once per camera when more
// than kOutsideShare of them are (a stray reflection at the border is not).
constexpr double kOutsideShare = 0.01;
void WarnDetectionsOutsideImages(const Detections& det, const Rig& rig) {
  for (int c = 0; c < rig.size() && c < det.num_cameras; ++c) {
    const Intrinsics& K = rig.cameras[c].intrinsics;
    long outside = 0, all = 0;
    for (const auto& frame : det.frames)
      for (const Centroid& p : frame[c]) {
        ++all;
        outside += !(p.x >= -0.5 && p.y >= -0.5 && p.x <= K.width - 0.5 && p.y <= K.height - 0.5);
      }
    if (outside > kOutsideShare * all)
      std::fprintf(stderr, "warning: camera '%s': %ld of %ld detections lie outside its %dx%d image: is the image size in the intrinsics the camera's?\n",
                   rig.cameras[c].name.c_str(), outside, all, K.width, K.height);
  }
}

// Accuracy against a synthetic session's truth, when there is one.
void CompareWithTruth(const std::string& session, const Rig& rig, bool with_scale, Report* r) {
  const std::string truth = (fs::path(session) / "truth" / "rig.json").string();
  if (!fs::is_regular_file(truth)) return;
  const Rig all = ReadRigJson(truth).rig;
  // The truth's cameras in the calibration's order, matched by name.
  Rig t;
  for (const Camera& c : rig.cameras) {
    const int i = all.Find(c.name);
    if (i < 0) return;
    t.cameras.push_back(all.cameras[i]);
  }
  const calib::RigComparison c = calib::CompareRigs(rig, t, with_scale);
  r->Add("truth", "camera centre error max", 1000 * c.max_centre_error_m, "mm");
  r->Add("truth", "camera centre error rms", 1000 * c.rms_centre_error_m, "mm");
  r->Add("truth", "orientation error max", Rad2Deg(c.max_angle_error_rad), "deg");
}

// ---------------------------------------------------------------- intrinsics

struct IntrinsicsArgs {
  std::vector<std::string> images;
  std::string target, out, report, model = "pinhole-radtan", name = "cam0";
  calib::IntrinsicsOptions opt;
};

Runner SetupIntrinsics(CLI::App* app) {
  auto a = std::make_shared<IntrinsicsArgs>();
  app->add_option("--images", a->images, "board images (PNG, PGM, JPEG)")->required();
  app->add_option("--target", a->target, "chessboard:COLSxROWS:SQUARE, charuco:..., aprilgrid:...")->required();
  app->add_option("--out", a->out, "camera file to write (rig.json with one camera, no pose)")->required();
  app->add_option("--model", a->model, "pinhole-radtan or fisheye-kb");
  app->add_option("--name", a->name, "camera name in the file");
  app->add_option("--report", a->report, "write the quality figures as JSON");
  app->add_option("--drop-view-px", a->opt.outlier_view_min_px,
                  "drop views whose RMS exceeds this and 3x the median (default 2)");
  app->add_flag("--fix-k3", a->opt.fix_k3, "hold k3 at zero");
  return [a] {
    const calib::TargetSpec spec = calib::TargetSpec::Parse(a->target);
    if (!ParseLensModel(a->model, &a->opt.model)) throw UsageError("--model: unknown lens model '" + a->model + "'");
    // The name is what a session's camera folder and detections.csv call the camera.
    if (const std::string why = CameraNameProblem(a->name); !why.empty()) throw UsageError("--name: " + why);
    Validate(a->opt, "intrinsics");
    RequireOutput(a->out);
    RequireNotAnInput(a->out, a->images);
    if (!a->report.empty()) {
      RequireOutput(a->report);
      RequireNotAnInput(a->report, a->images);
      RequireNotAnInput(a->report, {a->out});
    }
    std::vector<calib::BoardView> views;
    int w = 0, h = 0;
    Progress prog("detecting", static_cast<long>(a->images.size()));
    for (size_t i = 0; i < a->images.size(); ++i) {
      RequireFile(a->images[i], "image");
      const Image img = ReadImage(a->images[i]);
      if (i == 0) w = img.width, h = img.height;
      calib::BoardView v;
      calib::DetectTarget(img, spec, &v);
      v.name = a->images[i];
      views.push_back(v);
      prog.Update(static_cast<long>(i + 1));
    }
    prog.Done();
    const calib::IntrinsicsSummary s = calib::CalibrateIntrinsics(views, spec, w, h, a->opt);
    Rig rig;
    Camera cam;
    cam.name = a->name;
    cam.intrinsics = s.intrinsics;
    cam.has_pose = false;
    rig.cameras.push_back(cam);
    nlohmann::json q = {{"method", "intrinsics"}, {"target", a->target}, {"time", NowIso()},
                        {"rms_px", s.rms_px}, {"views_used", s.views_used}, {"points_used", s.points_used},
                        {"std_fx_fy_cx_cy", s.std_fxfycxcy}, {"std_dist", s.std_dist}, {"coverage", s.coverage}};
    WriteRigJson(a->out, rig, {{"calibration", q}});
    Report r;
    r.Add("intrinsics", "rms", s.rms_px, "px");
    r.Add("intrinsics", "views used", s.views_used, "");
    r.Add("intrinsics", "fx", s.intrinsics.fx, "px");
    r.Add("intrinsics", "fy", s.intrinsics.fy, "px");
    r.Add("intrinsics", "cx", s.intrinsics.cx, "px");
    r.Add("intrinsics", "cy", s.intrinsics.cy, "px");
    r.Add("intrinsics", "sd fx", s.std_fxfycxcy[0], "px");
    r.Add("intrinsics", "sd fy", s.std_fxfycxcy[1], "px");
    r.Add("intrinsics", "sd cx", s.std_fxfycxcy[2], "px");
    r.Add("intrinsics", "sd cy", s.std_fxfycxcy[3], "px");
    r.Add("intrinsics", "coverage", 100 * s.coverage, "%");
    nlohmann::json jv = nlohmann::json::array();
    for (const auto& v : s.views) {
      jv.push_back({{"image", v.name}, {"points", v.points}, {"points_rejected", v.points_rejected},
                    {"rms_px", v.rms_px}, {"used", v.used}, {"reason", v.reason}});
      if (!v.used) std::fprintf(stderr, "dropped %s: %s\n", v.name.c_str(), v.reason.c_str());
    }
    r.extra()["views"] = jv;
    r.extra()["dist"] = std::vector<double>(s.intrinsics.dist.begin(), s.intrinsics.dist.begin() + s.intrinsics.NumDist());
    r.extra()["warnings"] = s.warnings;
    for (const auto& w : s.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    EmitReport(r, a->report);
    return 0;
  };
}

// ---------------------------------------------------------------- rig

struct RigArgs {
  std::string session, wand, target, intrinsics, init, out, report, plots, report_html;
  calib::WandOptions opt;
};

// Intrinsics for a session's cameras: --intrinsics, else SESSION/intrinsics.json, else
// SESSION/rig.json.
std::string IntrinsicsFile(const std::string& session, const std::string& given) {
  if (!given.empty()) {
    RequireFile(given, "intrinsics");
    return given;
  }
  for (const char* n : {"intrinsics.json", "rig.json"})
    if (fs::is_regular_file(fs::path(session) / n)) return (fs::path(session) / n).string();
  throw Error(session + ": no intrinsics (give --intrinsics RIG.json, or put intrinsics.json in the session)");
}

// Warnings of a rig calibration that cannot be trusted as it stands: an RMS far above
// the noise (`noise_and_question` says which noise and what to check), and intrinsics a
// refinement moved far (from `given`).
template <class Summary>
void WarnOfDoubtfulResult(const Rig& given, const Rig& rig, bool refined_intrinsics,
                          const std::string& noise_and_question, Summary* s) {
  std::vector<double> rms;
  for (const auto& q : s->cameras) rms.push_back(q.rms_px);
  if (refined_intrinsics)
    for (const std::string& w : calib::IntrinsicsShiftWarnings(given, rig, rms)) s->warnings.push_back(w);
  if (s->rms_px > calib::kHighRmsPx)
    s->warnings.push_back("the reprojection RMS, " + FormatNumber(s->rms_px) + " px, is far above " +
                          noise_and_question + ", and are the intrinsics this rig's?");
}

// `calibrate rig SESSION --target SPEC`: the board found in every camera's frames, then
// the rig from the views that several cameras share.
int RunBoardRig(const RigArgs& a) {
  const calib::TargetSpec spec = calib::TargetSpec::Parse(a.target);
  if (!a.init.empty()) throw UsageError("--init refines a wand calibration; it does not apply to --target");
  if (spec.type == calib::TargetType::kChessboard)  // before detecting anything
    throw UsageError("calibrate rig --target " + spec.text +
                     ": a chessboard's corners are numbered from whichever end the detector starts, so "
                     "cameras cannot agree on them; use a ChArUco board or an AprilGrid");
  calib::BoardRigOptions opt;
  opt.refine_intrinsics = a.opt.refine_intrinsics;
  opt.threads = std::max(1, a.opt.threads);
  Validate(opt, "calibrate rig");
  const SessionInfo info = ReadSessionInfo(a.session);
  Rig rig = SessionRig(info, IntrinsicsFile(a.session, a.intrinsics));
  const int C = rig.size(), V = info.frame_count;
  // The recorder's frame store or frames/<camera>/ files (rig cameras in session order).
  const capture::SessionFrames frames(a.session);
  if (frames.layout() == capture::FrameLayout::kNone)
    throw Error(a.session + ": no frames/ and no frame store to find the board in");
  // Detection, frames over the threads.
  std::vector<std::vector<calib::BoardView>> views(C, std::vector<calib::BoardView>(V));
  const long total = static_cast<long>(C) * V;
  std::atomic<long> next{0}, done{0};
  std::mutex mu;
  std::string failure;
  Progress prog("finding the board", total);
  auto work = [&] {
    for (long k; (k = next++) < total;) {
      const int c = static_cast<int>(k / V), v = static_cast<int>(k % V);
      calib::BoardView& bv = views[c][v];
      const std::string path = FindFrame(a.session, rig.cameras[c].name, v);
      bv.name = path.empty() ? FramePath(a.session, rig.cameras[c].name, v) : path;
      try {
        if (frames.Has(c, v)) {
          const Image img = frames.Read(c, v);
          const Intrinsics& K = rig.cameras[c].intrinsics;
          if (img.width != K.width || img.height != K.height)
            throw Error(path + ": image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                        ", camera '" + rig.cameras[c].name + "' is " + std::to_string(K.width) + "x" +
                        std::to_string(K.height));
          calib::DetectTarget(img, spec, &bv);
        }
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(mu);
        if (failure.empty()) failure = e.what();
      }
      const long d = ++done;
      std::lock_guard<std::mutex> lock(mu);
      prog.Update(d);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < opt.threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  prog.Done();
  if (!failure.empty()) throw Error(failure);
  const Rig given = rig;
  calib::BoardRigSummary s = calib::CalibrateRigFromBoards(views, spec, opt, &rig);
  WarnOfDoubtfulResult(given, rig, opt.refine_intrinsics,
                       "corner noise: is the target (" + a.target + ") the board that was filmed", &s);
  // Quality figures, in rig.json and in the report, as the wand path writes them.
  nlohmann::json cams = nlohmann::json::array();
  Report r;
  r.Add("calibrate", "rms", s.rms_px, "px");
  r.Add("calibrate", "initial rms", s.initial_rms_px, "px");
  r.Add("calibrate", "board views used", s.views_used, "");
  r.Add("calibrate", "camera views dropped", static_cast<double>(s.dropped.size()), "");
  r.Add("calibrate", "seconds", s.seconds, "s");
  for (const auto& q : s.cameras) {
    r.Add("camera " + q.name, "rms", q.rms_px, "px");
    r.Add("camera " + q.name, "views", q.views, "");
    r.Add("camera " + q.name, "points", q.points, "");
    cams.push_back({{"name", q.name}, {"rms_px", q.rms_px}, {"points", q.points}, {"views", q.views},
                    {"outliers", q.outliers}, {"coverage", q.coverage}, {"warning", q.warning}});
  }
  CompareWithTruth(a.session, rig, false, &r);
  nlohmann::json quality = {{"method", "boards"}, {"time", NowIso()}, {"target", a.target},
                            {"rms_px", s.rms_px}, {"views_used", s.views_used}, {"observations", s.observations},
                            {"refine_intrinsics", opt.refine_intrinsics}, {"cameras", cams},
                            {"dropped", s.dropped}, {"warnings", s.warnings}};
  WriteRigJson(a.out, rig, {{"calibration", quality}});
  if (!a.plots.empty()) {
    fs::create_directories(a.plots);
    for (int c = 0; c < rig.size(); ++c)
      calib::WriteResidualPlot((fs::path(a.plots) / (SafeFileName(rig.cameras[c].name) + "_residuals.png")).string(),
                               rig.cameras[c], c, s.residuals);
  }
  r.extra()["cameras"] = cams;
  r.extra()["dropped"] = s.dropped;
  r.extra()["warnings"] = s.warnings;
  r.extra()["solver"] = s.message;
  for (const auto& d : s.dropped) std::fprintf(stderr, "dropped %s\n", d.c_str());
  for (const auto& w : s.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
  EmitReport(r, a.report);
  return 0;
}

Runner SetupRig(CLI::App* app) {
  auto a = std::make_shared<RigArgs>();
  app->add_option("session", a->session, "session folder with detections.csv")->required();
  app->add_option("--wand", a->wand, "wand spacings in metres from one end: 0.5 | 0.2,0.3 | 0 (one LED)");
  app->add_option("--target", a->target, "board seen by several cameras (chessboard:..., charuco:..., aprilgrid:...)");
  app->add_option("--intrinsics", a->intrinsics,
                  "rig.json giving each camera's intrinsics by name (default: SESSION/intrinsics.json or SESSION/rig.json)");
  app->add_option("--init", a->init, "refine this existing calibration from the new wave (a bumped camera is re-posed)");
  app->add_option("--out", a->out, "rig.json to write")->required();
  app->add_option("--report", a->report, "write the quality figures as JSON");
  app->add_option("--plots", a->plots, "folder for a residual plot per camera (PNG)");
  app->add_option("--report-html", a->report_html,
                  "write a visual calibration report (HTML: residual maps, wand lengths, coverage)");
  app->add_flag("--refine-intrinsics", a->opt.refine_intrinsics, "also adjust fx, fy, cx, cy, k1, k2");
  app->add_option("--static-mask", a->opt.mask.enabled,
                  "wand: mask static spots (reflections, lamps, other cameras' strobes) before finding the wand")
      ->capture_default_str();
  app->add_option("--threads", a->opt.threads, "solver threads");
  return [a] {
    if (a->wand.empty() == a->target.empty()) throw UsageError("give one of --wand SPACINGS or --target SPEC");
    RequireDir(a->session, "session");
    // Every output is checked before the work, so that none is written when another fails.
    for (const std::string* o : {&a->out, &a->report, &a->report_html}) {
      if (o->empty() && o != &a->out) continue;  // --out is required: empty is a usage error
      RequireOutput(*o);
      RequireOutputOutsideSession(*o, a->session, o == &a->out);
    }
    // The intrinsics read are kept (a refined calibration may replace the --init rig it
    // refines, as the floor step may its rig).
    std::string implicit_intrinsics = (fs::path(a->session) / "intrinsics.json").string();
    for (const std::string* o : {&a->out, &a->report, &a->report_html})
      RequireNotAnInput(*o, {a->intrinsics, a->intrinsics.empty() && a->init.empty() ? implicit_intrinsics : ""});
    for (const std::string* o : {&a->report, &a->report_html}) RequireNotAnInput(*o, {a->init, a->out});
    if (!a->plots.empty()) RequireOutputFolder(a->plots);
    if (!a->target.empty() && !a->report_html.empty())
      throw UsageError("--report-html is written for wand calibrations only");
    if (!a->target.empty()) return RunBoardRig(*a);
    a->opt.wand = calib::WandSpec::Parse(a->wand);
    const SessionInfo info = ReadSessionInfo(a->session);
    a->opt.fps = info.fps;
    Validate(a->opt, "calibrate rig");
    std::string intr = a->intrinsics;
    if (!a->init.empty()) intr = a->init;
    if (intr.empty()) {
      for (const char* n : {"intrinsics.json", "rig.json"})
        if (fs::is_regular_file(fs::path(a->session) / n)) {
          intr = (fs::path(a->session) / n).string();
          break;
        }
      if (intr.empty())
        throw Error(a->session + ": no intrinsics (give --intrinsics RIG.json, or put intrinsics.json in the session)");
    }
    RequireFile(intr, "intrinsics");
    Rig rig = SessionRig(info, intr);
    a->opt.refine_existing = !a->init.empty();
    const Detections det = SessionDetections(a->session, info);
    WarnDetectionsOutsideImages(det, rig);
    const Rig given = rig;
    calib::WandSummary s = calib::CalibrateRigFromWand(det, a->opt, &rig);
    WarnOfDoubtfulResult(given, rig, a->opt.refine_intrinsics,
                         "centroid noise: are the wand spacings (--wand " + a->wand + ") the wand's", &s);
    // Quality figures, in rig.json and in the report.
    nlohmann::json cams = nlohmann::json::array();
    Report r;
    r.Add("calibrate", "rms", s.rms_px, "px");
    r.Add("calibrate", "initial rms", s.initial_rms_px, "px");
    r.Add("calibrate", "frames used", s.frames_used, "");
    if (s.static_spots > 0) r.Add("calibrate", "static spots masked", s.static_spots, "");
    if (s.recovered_views > 0) r.Add("calibrate", "views taken back from strays", s.recovered_views, "");
    if (a->opt.wand.NumMarkers() >= 2) {
      r.Add("calibrate", "wand length mean", s.wand_length_mean_mm, "mm", std::to_string(1000 * a->opt.wand.Length()));
      r.Add("calibrate", "wand length sd", s.wand_length_std_mm, "mm");
      r.Add("calibrate", "wand length sd from noise", s.wand_length_noise_std_mm, "mm");
      if (a->opt.wand.NumMarkers() >= 3) {
        // The frame's markers fitted together (collinear at the known ratios, length free).
        r.Add("calibrate", "wand length joint mean", s.wand_length_joint_mean_mm, "mm");
        r.Add("calibrate", "wand length joint sd", s.wand_length_joint_std_mm, "mm");
        r.Add("calibrate", "wand length joint sd from noise", s.wand_length_joint_noise_std_mm, "mm");
      }
    }
    r.Add("calibrate", "seconds", s.seconds, "s");
    r.Add("calibrate", "bundle adjustment seconds", s.bundle_seconds, "s");
    for (const auto& q : s.cameras) {
      r.Add("camera " + q.name, "rms", q.rms_px, "px");
      // One LED: the rig's lengths are in arbitrary units until the floor step scales it.
      r.Add("camera " + q.name, "ray residual", q.ray_residual_mm, a->opt.wand.NumMarkers() == 1 ? "units" : "mm");
      r.Add("camera " + q.name, "points", q.points, "");
      cams.push_back({{"name", q.name}, {"rms_px", q.rms_px}, {"ray_residual_mm", q.ray_residual_mm},
                      {"points", q.points}, {"views", q.views}, {"outliers", q.outliers},
                      {"static_spots", q.static_spots}, {"recovered_views", q.recovered_views},
                      {"coverage", q.coverage}, {"warning", q.warning}});
    }
    CompareWithTruth(a->session, rig, a->opt.wand.NumMarkers() == 1, &r);
    nlohmann::json quality = {{"method", a->init.empty() ? "wand" : "wand-refine"},
                              {"time", NowIso()},
                              {"wand_spacings", a->opt.wand.spacings},
                              {"rms_px", s.rms_px},
                              {"frames_used", s.frames_used},
                              {"static_spots", s.static_spots},
                              {"masked_detections", s.masked_detections},
                              {"recovered_views", s.recovered_views},
                              {"cameras", cams},
                              {"warnings", s.warnings}};
    if (a->opt.wand.NumMarkers() > 1) {
      quality["wand_length_mean_mm"] = s.wand_length_mean_mm;
      quality["wand_length_sd_mm"] = s.wand_length_std_mm;
      quality["wand_length_sd_from_noise_mm"] = s.wand_length_noise_std_mm;
      quality["wand_length_joint_mean_mm"] = s.wand_length_joint_mean_mm;
      quality["wand_length_joint_sd_mm"] = s.wand_length_joint_std_mm;
    } else {
      // One LED: no length to measure, and the rig's scale is arbitrary (so are its
      // ray residuals' millimetres) until `calibrate floor --scale` or an L-frame sets it.
      quality["scale"] = "arbitrary";
    }
    WriteRigJson(a->out, rig, {{"calibration", quality}});
    if (!a->plots.empty()) {
      fs::create_directories(a->plots);
      for (int c = 0; c < rig.size(); ++c)
        calib::WriteResidualPlot((fs::path(a->plots) / (SafeFileName(rig.cameras[c].name) + "_residuals.png")).string(),
                                 rig.cameras[c], c, s.residuals);
    }
    r.extra()["cameras"] = cams;
    r.extra()["warnings"] = s.warnings;
    r.extra()["solver"] = s.message;
    for (const auto& w : s.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    EmitReport(r, a->report);
    if (!a->report_html.empty())
      WriteCalibrationReportHtml(a->report_html, MakeCalibrationReportData(rig, det, s, a->opt.wand, a->opt.threads), &r);
    return 0;
  };
}

// ---------------------------------------------------------------- floor

struct FloorArgs {
  std::string session, rig, out, report, lframe = "cs200";
  bool floor_markers = false;
  calib::FloorOptions opt;
};

Runner SetupFloor(CLI::App* app) {
  auto a = std::make_shared<FloorArgs>();
  app->add_option("session", a->session, "session of the static L-frame (or floor markers)")->required();
  app->add_option("--rig", a->rig, "the calibrated rig")->required();
  app->add_option("--out", a->out, "rig.json to write (may be the same file)")->required();
  CLI::Option* lframe =
      app->add_option("--lframe", a->lframe, "cs200, lframe4 or x,y,z;x,y,z;x,y,z (see docs/calibration.md)");
  app->add_flag("--floor-markers", a->floor_markers, "markers resting on the floor: level the floor only")
      ->excludes(lframe);
  app->add_flag("--scale", a->opt.with_scale, "also set the rig's scale from the L-frame (one-LED rigs)");
  app->add_option("--report", a->report, "write the quality figures as JSON");
  return [a] {
    RequireDir(a->session, "session");
    RequireFile(a->rig, "rig");
    for (const std::string* o : {&a->out, &a->report}) {
      if (o->empty() && o != &a->out) continue;  // --out is required: empty is a usage error
      RequireOutput(*o);
      RequireOutputOutsideSession(*o, a->session, o == &a->out);
    }
    RequireNotAnInput(a->report, {a->rig, a->out});
    if (a->floor_markers && a->opt.with_scale)
      throw UsageError("--scale takes the scale from an L-frame's known distances; floor markers carry none");
    a->opt.layout = calib::LFrameLayout::Parse(a->lframe);
    Validate(a->opt, "calibrate floor");
    const SessionInfo info = ReadSessionInfo(a->session);
    RigFile rf = ReadRigJson(a->rig);
    Rig rig;
    for (const std::string& name : info.cameras) {
      const int i = rf.rig.Find(name);
      if (i < 0) throw Error(a->rig + ": no camera '" + name + "' of the session");
      if (!rf.rig.cameras[i].has_pose) throw Error(a->rig + ": camera '" + name + "' has no pose");
      rig.cameras.push_back(rf.rig.cameras[i]);
    }
    const Detections det = SessionDetections(a->session, info);
    WarnDetectionsOutsideImages(det, rig);
    const calib::FloorSummary s =
        a->floor_markers ? calib::SetFloorFromMarkers(det, a->opt, &rig) : calib::SetFloorFromLFrame(det, a->opt, &rig);
    // Cameras of the rig file that the session does not list move with the others.
    Rig all = rf.rig;
    calib::TransformRig(s.new_from_old, &all);
    for (const Camera& c : rig.cameras) all.cameras[all.Find(c.name)] = c;
    nlohmann::json extra = rf.extra;
    // A rig of arbitrary scale (one LED) given its scale by the L-frame: said in its
    // calibration block, whose lengths are rescaled; a later floor step keeps it.
    if (a->opt.with_scale && extra.contains("calibration") && extra["calibration"].is_object()) {
      nlohmann::json& cal = extra["calibration"];
      cal["scale"] = "L-frame";
      if (cal.contains("cameras") && cal["cameras"].is_array())
        for (nlohmann::json& c : cal["cameras"])
          if (c.is_object() && c.contains("ray_residual_mm") && c["ray_residual_mm"].is_number())
            c["ray_residual_mm"] = c["ray_residual_mm"].get<double>() * s.scale;
    }
    extra["floor"] = {{"method", s.method}, {"layout", a->floor_markers ? "floor-markers" : a->opt.layout.name},
                      {"fit_rms_mm", s.fit_rms_mm}, {"scale", s.scale}, {"time", NowIso()},
                      {"warnings", s.warnings}};
    WriteRigJson(a->out, all, extra);
    for (const auto& w : s.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    Report r;
    r.Add("floor", "fit rms", s.fit_rms_mm, "mm");
    r.Add("floor", "markers found", static_cast<double>(s.points.size()), "");
    r.Add("floor", "cameras", s.cameras, "");
    if (a->opt.with_scale) r.Add("floor", "scale", s.scale, "");
    // The floor fixes the world frame itself: compare without any alignment. Floor
    // markers fix only the floor (height and up; the origin on it and the turn about Z
    // are free), so only those are compared.
    const std::string truth = (fs::path(a->session) / "truth" / "rig.json").string();
    if (fs::is_regular_file(truth)) {
      const Rig t = ReadRigJson(truth).rig;
      double centre = 0, angle = 0;
      for (const Camera& c : rig.cameras) {
        const int i = t.Find(c.name);
        if (i < 0) continue;
        const Camera& tc = t.cameras[i];
        if (a->floor_markers) {
          centre = std::max(centre, std::abs(c.pose.CentreInWorld().z() - tc.pose.CentreInWorld().z()));
          const Eigen::Vector3d up = c.pose.R().col(2), true_up = tc.pose.R().col(2);  // world Z in the camera
          angle = std::max(angle, std::acos(std::clamp(up.dot(true_up), -1.0, 1.0)));
        } else {
          centre = std::max(centre, (c.pose.CentreInWorld() - tc.pose.CentreInWorld()).norm());
          angle = std::max(angle, RotationAngle(c.pose.R(), tc.pose.R()));
        }
      }
      r.Add("truth", a->floor_markers ? "camera height error max" : "camera centre error max", 1000 * centre, "mm");
      r.Add("truth", a->floor_markers ? "up direction error max" : "orientation error max", Rad2Deg(angle), "deg");
    }
    EmitReport(r, a->report);
    return 0;
  };
}

Registrar intrinsics("calibrate", "intrinsics", "one camera's intrinsics from board images", SetupIntrinsics);
Registrar rig("calibrate", "rig", "all cameras' poses from a wand wave (or board views)", SetupRig);
Registrar floor("calibrate", "floor", "origin, axes and floor from an L-frame or floor markers", SetupFloor);

}  // namespace
}  // namespace mocap::cli
