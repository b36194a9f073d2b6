// `mocap detect`, `mocap reconstruct` and `mocap solve`: the pipeline's stages on files.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <tuple>
#include <optional>
#include <iostream>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "apps/pipeline/demo.h"
#include "apps/pipeline/html_report.h"
#include "capture/session_frames.h"
#include "core/body_model.h"
#include "core/parallel.h"
#include "core/warn.h"
#include "formats/bvh.h"
#include "formats/convert.h"
#include "formats/image_io.h"
#include "formats/markerset_json.h"
#include "formats/rig_json.h"
#include "formats/session.h"
#include "reconstruct/reconstruct.h"
#include "retarget/foot.h"
#include "retarget/ik.h"
#include "retarget/motion_io.h"
#include "retarget/subject.h"

namespace mocap::cli {

void LoadBody(const std::string& markerset, const std::string& skeleton, MarkerSet* ms, Skeleton* sk,
              const std::string& skeleton_hint) {
  *ms = BuiltinMarkerSet();
  *sk = BuiltinSkeleton();
  if (!markerset.empty() && markerset != "cmu-41" && markerset != "cmu") {
    RequireFile(markerset, "marker set");
    *ms = ReadMarkerSetJson(markerset);
  }
  if (!skeleton.empty()) {
    RequireFile(skeleton, "skeleton");
    *sk = ReadBvh(skeleton).skeleton;
  }
  // A marker on a segment the skeleton lacks would be left out of the labelling and
  // the solve without a word.
  for (const MarkerDef& m : ms->markers)
    if (!m.segment.empty() && sk->Find(m.segment) < 0)
      throw Error((markerset.empty() ? std::string("the built-in marker set") : markerset) + ": marker '" + m.name +
                  "' is on segment '" + m.segment + "', which " +
                  (skeleton.empty() ? std::string("the built-in skeleton") : skeleton) +
                  " does not have" + skeleton_hint);
}

namespace {

namespace fs = std::filesystem;

void AddDetectOptions(CLI::App* app, DetectOptions* o) {
  app->add_option("--threshold", o->threshold, "grey level a marker pixel reaches (8-bit scale)")
      ->capture_default_str();
  app->add_option("--min-area", o->min_area, "smallest blob, pixels")->capture_default_str();
  app->add_option("--max-area", o->max_area, "largest blob, pixels")->capture_default_str();
  app->add_option("--max-elongation", o->max_elongation,
                  "split (touching markers) or drop blobs more elongated than this (second-moment ratio; 0: keep all)")
      ->capture_default_str();
  app->add_option("--bits", o->significant_bits,
                  "significant bits of 16-bit frames (12 for 12-bit data in the low bits, values 0..4095)")
      ->capture_default_str();
}

// Centroids of one camera (camera -1: of all) over every frame.
size_t CountCentroids(const Detections& det, int camera = -1) {
  size_t n = 0;
  for (const auto& f : det.frames)
    for (int c = 0; c < det.num_cameras; ++c)
      if (camera < 0 || c == camera) n += f[size_t(c)].size();
  return n;
}

// A camera that gave no centroid at all is named: a wrong threshold, a lens cap, or
// 16-bit frames holding 12-bit values (`peak` is each camera's brightest pixel seen).
void WarnCamerasWithoutDetections(const Detections& det, const SessionInfo& info,
                                  const std::vector<std::pair<int, int>>& peak, const DetectOptions& o) {
  for (int c = 0; c < det.num_cameras; ++c) {
    if (CountCentroids(det, c) > 0) continue;
    std::string w = "camera '" + info.cameras[size_t(c)] + "' gave no detections in any frame";
    if (size_t(c) < peak.size() && peak[size_t(c)].second > 0) {
      const auto [value, bits] = peak[size_t(c)];
      w += " (brightest pixel " + std::to_string(value) + " of " + std::to_string((1 << bits) - 1);
      const int threshold = bits == 16 ? o.threshold << (o.significant_bits - 8) : o.threshold;
      w += ", threshold " + std::to_string(threshold) + ")";
      if (bits == 16 && value < 4096 && o.significant_bits == 16)
        w += "; its 16-bit frames hold values below 4096: 12-bit data? give --bits 12";
    }
    Warn(w);
  }
}

// Frames in frames/<camera>/ or in the recorder's frame store.
bool SessionHasAnyFrames(const std::string& dir, const SessionInfo& info) {
  return SessionHasFrames(dir, info) || capture::FrameStoreReader::Exists(dir);
}

// Detects markers in every frame of a session's frames/ folder or frame store. With a rig, every
// frame must have its camera's size there (centroids from a cropped or binned image
// would be wrong in every pixel).
Detections DetectSessionFrames(const std::string& dir, const SessionInfo& info, const DetectOptions& o,
                               int threads, const Rig* rig = nullptr, const std::string& rig_path = "") {
  const int F = info.frame_count, C = static_cast<int>(info.cameras.size());
  // The recorder's frame store or frames/<camera>/ files, whichever the session has.
  const capture::SessionFrames frames(dir);
  if (frames.layout() == capture::FrameLayout::kFiles)
    for (const auto& cam : info.cameras)
      if (!fs::is_directory(fs::path(dir) / "frames" / cam))
        throw Error(dir + ": frames/" + cam + " is missing (session.json lists camera '" + cam + "')");
  Detections det;
  det.Resize(F, C);
  Progress p("detecting", long(F) * C);
  std::atomic<long> done{0};
  std::mutex mu;
  std::vector<std::string> warnings;
  std::vector<const Camera*> cams(size_t(C), nullptr);
  if (rig)
    for (int c = 0; c < C; ++c)
      if (const int k = rig->Find(info.cameras[c]); k >= 0) cams[c] = &rig->cameras[k];
  std::string size_error;
  std::vector<std::tuple<int, int, int>> sizes(size_t(C), {0, 0, -1});  // width, height, frame seen first
  std::vector<std::pair<int, int>> peak(size_t(C), {0, 0});              // brightest pixel, bits
  ParallelFor(F * C, threads, [&](int i) {
    const int f = i / C, c = i % C;
    if (!frames.Has(c, f)) {
      std::lock_guard<std::mutex> l(mu);
      warnings.push_back("frame " + std::to_string(f) + " of " + info.cameras[c] + " is missing");
      return;
    }
    {
      std::lock_guard<std::mutex> l(mu);
      if (!size_error.empty()) return;
    }
    const Image img = frames.Read(c, f);
    // Where the frame came from, for a message.
    auto where = [&] {
      const std::string file = FindFrame(dir, info.cameras[c], f);
      return file.empty() ? dir + ": frame " + std::to_string(f) + " of " + info.cameras[c] + " (frame store)" : file;
    };
    if (const Camera* k = cams[c]; k && (img.width != k->intrinsics.width || img.height != k->intrinsics.height)) {
      std::lock_guard<std::mutex> l(mu);
      if (size_error.empty())
        size_error = where() + ": the image is " + std::to_string(img.width) + "x" + std::to_string(img.height) + ", but " +
                     rig_path + " calibrates camera '" + k->name + "' at " + std::to_string(k->intrinsics.width) + "x" +
                     std::to_string(k->intrinsics.height);
      return;
    }
    if (!img.empty()) {  // without a calibration, one camera's frames must still share one size
      std::lock_guard<std::mutex> l(mu);
      auto& [w, h, first] = sizes[size_t(c)];
      if (first < 0) {
        w = img.width, h = img.height, first = f;
      } else if (img.width != w || img.height != h) {
        if (size_error.empty())
          size_error = where() + ": the image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                       ", but frame " + std::to_string(first) + " of camera '" + info.cameras[c] + "' is " +
                       std::to_string(w) + "x" + std::to_string(h) + " (one camera's frames have one size)";
        return;
      }
    }
    DetectStats st;
    det.frames[f][c] = DetectMarkers(img, o, &st);
    int brightest = 0;
    if (det.frames[f][c].empty() && !img.empty()) {  // only needed to explain a camera that sees nothing
      if (img.bits == 16)
        for (size_t k = 0; k + 1 < img.data.size(); k += 2) brightest = std::max(brightest, img.data[k] | img.data[k + 1] << 8);
      else
        for (const uint8_t v : img.data) brightest = std::max(brightest, int(v));
    }
    std::lock_guard<std::mutex> l(mu);
    if (!img.empty()) {
      auto& [value, bits] = peak[size_t(c)];
      value = std::max(value, brightest);
      bits = img.bits;
    }
    if (st.rejected_large > 0 && st.blobs == st.rejected_large && img.width * img.height > 0)
      warnings.push_back(where() + ": only oversized blobs (a white or saturated frame?)");
    p.Update(++done);
  });
  p.Done();
  if (!size_error.empty()) throw Error(size_error);
  const size_t shown = std::min<size_t>(warnings.size(), 10);
  for (size_t k = 0; k < shown; ++k) std::cerr << "warning: " << warnings[k] << "\n";
  if (warnings.size() > shown) std::cerr << "warning: ... and " << warnings.size() - shown << " more\n";
  WarnCamerasWithoutDetections(det, info, peak, o);
  return det;
}

struct DetectArgs {
  std::string session, report;
  DetectOptions o;
  int threads = 0;
};

Runner SetupDetect(CLI::App* app) {
  auto a = std::make_shared<DetectArgs>();
  app->add_option("session", a->session, "session folder")->required();
  AddDetectOptions(app, &a->o);
  app->add_option("--threads", a->threads, "worker threads (0: one per core)");
  app->add_option("--report", a->report, "write the figures as JSON");
  return [a] {
    Validate(a->o, "detect");
    RequireDir(a->session, "session");
    if (!a->report.empty()) RequireOutputOutsideSession(a->report, a->session);
    const SessionInfo info = ReadSessionInfo(a->session);
    if (!SessionHasAnyFrames(a->session, info))
      throw Error(a->session + ": the session has no frames to detect in (no frames/ and no frame store)");
    // The session's calibration, when it has one, checks the frames' sizes.
    const std::string rig_path = (fs::path(a->session) / "rig.json").string();
    std::optional<Rig> rig;
    if (fs::is_regular_file(rig_path)) rig = ReadRigJson(rig_path).rig;
    const Detections det = DetectSessionFrames(a->session, info, a->o, a->threads, rig ? &*rig : nullptr, rig_path);
    WriteDetectionsCsv((fs::path(a->session) / "detections.csv").string(), det, info);
    Report rep;
    long n = 0;
    for (const auto& f : det.frames)
      for (const auto& c : f) n += static_cast<long>(c.size());
    rep.Add("detect", "centroids", static_cast<double>(n), "count");
    rep.Add("detect", "centroids per camera frame", det.num_frames() ? double(n) / (det.num_frames() * std::max(1, det.num_cameras)) : 0, "count");
    EmitReport(rep, a->report);
    return 0;
  };
}

// A camera with detections of which none made a 3D point is named: its calibration
// (rig.json) is most likely not the one the session was taken with. Cameras beyond the
// 32 the samples' camera masks hold are not judged.
void WarnCamerasOutsideTheResult(const Detections& det, const MarkerTrajectories& m, const SessionInfo& info,
                                 const std::string& rig_path) {
  for (int c = 0; c < det.num_cameras && c < 32; ++c) {
    const size_t seen = CountCentroids(det, c);
    if (seen < 20) continue;
    const bool used = std::any_of(m.cameras.begin(), m.cameras.end(), [&](uint32_t mask) { return (mask >> c) & 1u; });
    if (!used)
      Warn("camera '" + info.cameras[size_t(c)] + "': none of its " + std::to_string(seen) +
           " detections is in a reconstructed marker; is its calibration in " + rig_path + " the session's?");
  }
}

// The marker set and skeleton a take is labelled and solved with.
struct ReconArgs {
  std::string session, rig, out, markerset, skeleton, report, report_html;
  ReconstructOptions o;
  DetectOptions d;
};

Runner SetupReconstruct(CLI::App* app) {
  auto a = std::make_shared<ReconArgs>();
  app->add_option("session", a->session, "session folder")->required();
  app->add_option("--rig", a->rig, "calibration (rig.json); default: the session's")->capture_default_str();
  app->add_option("--out", a->out, "marker trajectories to write (.c3d, .trc or .csv)")->required();
  app->add_option("--markerset", a->markerset, "cmu-41 (built in) or a marker set file (.json)");
  app->add_option("--skeleton", a->skeleton,
                  "the skeleton the marker set's segments belong to (.bvh; default: the built-in one); "
                  "with --markerset, a subject calibrated by `mocap solve --calibrate`");
  app->add_option("--max-ray-distance", a->o.correspond.max_ray_distance, "metres")->capture_default_str();
  app->add_option("--max-reprojection", a->o.correspond.max_reprojection, "pixels")->capture_default_str();
  app->add_option("--min-rays", a->o.correspond.min_rays, "fewest cameras per point")->capture_default_str();
  app->add_option("--outlier-px", a->o.correspond.outlier_px,
                  "drop a ray this far from the point of the others (pixels; 0: never)")
      ->capture_default_str();
  app->add_option("--outlier-ratio", a->o.correspond.outlier_ratio,
                  "... and this many times the others' RMS residual")
      ->capture_default_str();
  app->add_option("--static-mask", a->o.mask.enabled, "mask static spots (reflections) before matching")
      ->capture_default_str();
  app->add_option("--track-gate", a->o.track.gate, "metres")->capture_default_str();
  app->add_option("--threads", a->o.threads, "worker threads (0: one per core)");
  AddDetectOptions(app, &a->d);
  app->add_option("--report-html", a->report_html, "write a visual reconstruction report (HTML)");
  app->add_option("--report", a->report, "write the figures as JSON");
  return [a] {
    Validate(a->o, "reconstruct");
    RequireDir(a->session, "session");
    const std::string rig_path = a->rig.empty() ? (fs::path(a->session) / "rig.json").string() : a->rig;
    for (const std::string* o : {&a->out, &a->report, &a->report_html}) {
      if (o->empty() && o != &a->out) continue;  // --out is required: empty is a usage error
      RequireOutput(*o);
      RequireOutputOutsideSession(*o, a->session);
      if (SamePath(*o, rig_path)) throw UsageError(*o + ": the output would replace the calibration it reads");
      if (!a->markerset.empty() && SamePath(*o, a->markerset))
        throw UsageError(*o + ": the output would replace the marker set it reads");
    }
    const SessionInfo info = ReadSessionInfo(a->session);
    RequireFile(rig_path, "rig");
    const Rig file_rig = ReadRigJson(rig_path).rig;
    // The rig in the session's camera order; every camera must be calibrated.
    Rig rig;
    for (const auto& name : info.cameras) {
      const int k = file_rig.Find(name);
      if (k < 0) throw Error(rig_path + ": no camera '" + name + "' (the session records it)");
      if (!file_rig.cameras[k].has_pose) throw Error(rig_path + ": camera '" + name + "' has no pose");
      rig.cameras.push_back(file_rig.cameras[k]);
    }
    const std::string dpath = (fs::path(a->session) / "detections.csv").string();
    Detections det;
    if (fs::exists(dpath)) {
      det = ReadDetectionsCsv(dpath, info);
      WarnCamerasWithoutDetections(det, info, {}, a->d);
    } else {
      if (!SessionHasAnyFrames(a->session, info))
        throw Error(a->session + ": no detections.csv, no frames/ and no frame store");
      det = DetectSessionFrames(a->session, info, a->d, a->o.threads, &rig, rig_path);
      WriteDetectionsCsv(dpath, det, info);
    }
    if (CountCentroids(det) == 0)
      throw Error((fs::exists(dpath) ? dpath : a->session) + ": no marker detected in any frame of any camera; nothing to reconstruct");
    MarkerSet ms;
    Skeleton sk;
    LoadBody(a->markerset, a->skeleton, &ms, &sk);
    ReconstructSummary s;
    Progress p("reconstructing", info.frame_count);
    const MarkerTrajectories m = Reconstruct(rig, det, info.fps, ms, sk, a->o, &s, [&](long d, long) { p.Update(d); });
    p.Done();
    WarnCamerasOutsideTheResult(det, m, info, rig_path);
    if (s.label.labelled_tracks + s.label.relabelled_tracks == 0 && !ms.markers.empty() && s.tracks > 0) {
      // Why: a fit that was made and missed, or none possible (the fit needs 4 points).
      std::string why;
      if (ms.markers.size() < 4)
        why = "a set of " + std::to_string(ms.markers.size()) + " markers is too small to fit; it needs 4 or more";
      else if (s.label.fit_fraction > 0)
        why = "its T-pose fit found " + FormatNumber(std::round(100 * s.label.fit_fraction)) + "% of " +
              std::to_string(ms.markers.size()) + " markers, " +
              FormatNumber(std::round(10000 * s.label.tpose_fit_rms) / 10) + " mm RMS";
      else
        why = "no frame of the take's start held 4 points to fit it to";
      std::cerr << "warning: " << a->session << ": no trajectory matched the marker set '" << ms.name << "' (" << why
                << "): the markers are written unlabelled; is it the marker set worn?\n";
    }
    WriteMarkers(a->out, m);
    Report rep;
    rep.Add("reconstruct", "frames", s.frames, "count");
    rep.Add("reconstruct", "3D points", static_cast<double>(s.points), "count");
    rep.Add("reconstruct", "cameras per point", s.mean_rays, "count");
    rep.Add("reconstruct", "reprojection residual RMS", s.rms_residual_px, "px");
    rep.Add("track", "trajectories", s.tracks, "count");
    rep.Add("label", "labelled at the T-pose", s.label.labelled_tracks, "count");
    rep.Add("label", "labelled later", s.label.relabelled_tracks, "count");
    rep.Add("label", "unlabelled kept", s.label.unlabelled_tracks, "count");
    rep.Add("label", "T-pose fit RMS", 1000 * s.label.tpose_fit_rms, "mm");
    EmitReport(rep, a->report);
    if (!a->report_html.empty()) WriteReconstructionReportHtml(a->report_html, m, &rep, a->session);
    return 0;
  };
}

// A solve whose marker residual exceeds this, or with more than this share of outlier
// samples, gets a warning: a matched subject fits within a few millimetres.
constexpr double kPoorFitRmsM = 0.02;
constexpr double kPoorFitOutlierShare = 0.05;

// The take's markers for one subject: the one --subject names, or the only one there is.
MarkerTrajectories ReadSubjectMarkers(const std::string& path, const MarkerSet& ms, const std::string& subject) {
  const MarkerTrajectories m = ReadMarkers(path);
  const std::vector<std::string> subjects = SubjectsOf(m, ms);
  auto list = [&] {
    std::string s;
    for (const std::string& n : subjects) s += (s.empty() ? "" : ", ") + (n.empty() ? "(no prefix)" : "'" + n + "'");
    return s;
  };
  if (!subject.empty()) {
    if (std::find(subjects.begin(), subjects.end(), subject) == subjects.end())
      throw Error(path + ": no markers of subject '" + subject + "'" +
                  (subjects.empty() ? std::string() : " (subjects there: " + list() + ")"));
    return SelectSubject(m, subject);
  }
  if (subjects.size() > 1)
    throw Error(path + ": it holds the markers of " + std::to_string(subjects.size()) + " subjects (" + list() +
                "); choose one with --subject");
  return m;
}

struct SolveArgs {
  std::string in, out, skeleton, markerset, report, calibrate, subject_bvh, subject_markers, subject_name;
  std::string solver = "analytic", units = "cm", order;
  char up = 'Y';
  bool lock_feet = false;
  IKOptions o;
  SubjectOptions subject;
  FootOptions feet;
};

Runner SetupSolve(CLI::App* app) {
  auto a = std::make_shared<SolveArgs>();
  app->add_option("markers", a->in, "labelled marker trajectories (.c3d, .trc, .csv)")->required();
  app->add_option("--out", a->out, "motion to write (.bvh, or .amc with its .asf beside)")->required();
  app->add_option("--skeleton", a->skeleton, "skeleton (.bvh); default: the built-in one");
  app->add_option("--markerset", a->markerset, "marker set (.json); default: cmu-41");
  app->add_option("--subject", a->subject_name,
                  "the subject to solve when the file holds several (its label prefix, as in Jane:LFWT)");
  app->add_option("--calibrate", a->calibrate,
                  "range-of-motion trial (starting in a T-pose) to calibrate the subject from first");
  app->add_option("--tpose-seconds", a->subject.tpose_seconds, "length of the trial's opening T-pose")
      ->capture_default_str();
  app->add_option("--subject-bvh", a->subject_bvh, "write the calibrated skeleton (.bvh, rest pose)");
  app->add_option("--subject-markers", a->subject_markers, "write the calibrated marker set (.json)");
  app->add_option("--solver", a->solver, "analytic (fast) or ceres (reference)")->capture_default_str();
  app->add_option("--smoothness", a->o.smoothness, "weight of frame-to-frame change")->capture_default_str();
  app->add_option("--robust-scale", a->o.robust_scale, "metres: Cauchy loss scale")->capture_default_str();
  app->add_option("--max-iterations", a->o.max_iterations, "per frame")->capture_default_str();
  app->add_option("--gap-prior", a->o.gap_prior,
                  "weight holding the channels whose markers are missing at their value interpolated across the gap "
                  "(per rad or m; 0: the smoothness term alone)")
      ->capture_default_str();
  app->add_flag("--lock-feet", a->lock_feet, "detect foot plants, lock the feet, keep them above the floor");
  app->add_option("--floor", a->feet.floor_z, "floor height, metres")->capture_default_str();
  app->add_option("--units", a->units, "BVH length unit: mm, cm, m, in or units per metre")->capture_default_str();
  app->add_option("--up", a->up, "BVH up axis: Y or Z")->capture_default_str();
  app->add_option("--order", a->order, "re-express every rotation in this Euler order (e.g. ZXY)");
  app->add_option("--report", a->report, "write the figures as JSON");
  return [a] {
    if (a->solver != "analytic" && a->solver != "ceres") throw UsageError("solve: --solver must be analytic or ceres");
    a->o.solver = a->solver == "ceres" ? IKSolver::kCeres : IKSolver::kAnalytic;
    Validate(a->o, "solve");
    Validate(a->subject, "solve");
    Validate(a->feet, "solve");
    RequireFile(a->in, "marker file");
    RequireOutput(a->out);
    {
      const std::vector<std::string> inputs = {a->in, a->calibrate, a->skeleton, a->markerset};
      for (const std::string* o : {&a->out, &a->report, &a->subject_bvh, &a->subject_markers}) RequireNotAnInput(*o, inputs);
    }
    for (const std::string& o : {a->out, a->subject_bvh}) {  // checked before the solve
      const std::string e = LowerExtension(o);
      if (!o.empty() && e != ".bvh" && e != ".amc")
        throw UsageError(o + ": unsupported motion file type '" + e + "' (.bvh or .amc)");
    }
    MotionWriteOptions wo = ParseMotionWriteOptions(a->units, a->up, a->order);
    MarkerSet ms;
    Skeleton sk;
    LoadBody(a->markerset, a->skeleton, &ms, &sk);
    Report rep;
    if (!a->calibrate.empty()) {
      RequireFile(a->calibrate, "range-of-motion trial");
      const MarkerTrajectories rom = ReadSubjectMarkers(a->calibrate, ms, a->subject_name);
      SubjectSummary ss;
      Subject subj;
      NamingFile(a->calibrate, [&] { subj = CalibrateSubject(sk, ms, rom, a->subject, &ss); });
      sk = subj.skeleton;
      ms = subj.markerset;
      rep.Add("calibrate", "template scale", ss.template_scale, "ratio");
      rep.Add("calibrate", "frames used", ss.frames_used, "count");
      rep.Add("calibrate", "fit residual RMS", 1000 * ss.rms_residual_m, "mm");
      rep.Add("calibrate", "functional joint centres", static_cast<double>(ss.functional.size()), "count");
      rep.Add("calibrate", "joints at their anatomical place", static_cast<double>(ss.anatomical.size()), "count");
      rep.extra()["anatomical_joints"] = ss.anatomical;
      rep.Add("calibrate", "time", ss.seconds, "s");
      nlohmann::json bones = nlohmann::json::object();
      for (const auto& [name, len] : BoneLengths(sk)) bones[name] = len;
      rep.extra()["bone_lengths_m"] = bones;
      if (!a->subject_bvh.empty()) {
        Motion rest;
        rest.Resize(1, sk.num_channels());
        WriteMotion(a->subject_bvh, sk, rest, wo);
      }
      if (!a->subject_markers.empty()) WriteMarkerSetJson(a->subject_markers, ms);
    }
    const MarkerTrajectories m = ReadSubjectMarkers(a->in, ms, a->subject_name);
    IKSummary s;
    Progress p("solving", m.num_frames);
    Motion motion;
    NamingFile(a->in, [&] {
      // Without a calibrated subject a poor first fit places the markers on this take's
      // body and fits the bone lengths (along the skeleton's bone directions); the
      // motion is written with that skeleton.
      Skeleton fitted;
      motion = SolveIK(sk, ms, m, a->o, &s, [&](long d, long) { p.Update(d); }, a->calibrate.empty() ? &fitted : nullptr);
      if (s.bones_fitted) sk = fitted;
    });
    p.Done();
    if (s.frames > 0 && s.skipped_frames == s.frames)
      throw Error(a->in + ": no frame has enough of the marker set's markers to solve (all " +
                  std::to_string(s.frames) + " skipped)");
    {
      // A fit this poor means the skeleton or the marker set does not match the subject.
      const double samples = s.mean_markers * (s.frames - s.skipped_frames);
      const double outlier_share = samples > 0 ? s.outlier_samples / samples : 0;
      if (s.rms_residual_m > kPoorFitRmsM || outlier_share > kPoorFitOutlierShare)
        std::cerr << "warning: " << a->in << ": the skeleton fits the markers poorly (residual "
                  << FormatNumber(std::round(1000 * s.rms_residual_m * 10) / 10) << " mm RMS, "
                  << FormatNumber(std::round(1000 * outlier_share) / 10) << "% of the samples further than "
                  << FormatNumber(1000 * a->o.outlier_distance)
                  << " mm): the skeleton or marker set may not match the subject (see --calibrate)\n";
    }
    rep.Add("solve", "frames", s.frames, "count");
    rep.Add("solve", "frames skipped (too few markers)", s.skipped_frames, "count");
    rep.Add("solve", "markers per frame", s.mean_markers, "count");
    rep.Add("solve", "marker residual RMS", 1000 * s.rms_residual_m, "mm");
    rep.Add("solve", "marker residual RMS, outliers left out", 1000 * s.inlier_rms_residual_m, "mm");
    rep.Add("solve", "outlier marker samples", static_cast<double>(s.outlier_samples), "count");
    rep.Add("solve", "iterations per frame", s.mean_iterations, "count");
    rep.Add("solve", "frames with markers missing (gap prior)", static_cast<double>(s.gap_frames), "count");
    rep.Add("solve", "frames held back from a leap (branch guard)", static_cast<double>(s.branch_frames), "count");
    if (s.markers_placed) {
      rep.Add("solve", "first pass marker residual RMS", 1000 * s.first_pass_rms_residual_m, "mm");
      rep.Add("solve", "first pass outlier marker samples", static_cast<double>(s.first_pass_outlier_samples), "count");
      rep.Add("solve", "markers placed on the take, shift RMS", 1000 * s.marker_shift_rms_m, "mm");
      rep.Add("solve", "markers placed on the take, largest shift", 1000 * s.marker_shift_max_m, "mm");
      rep.Add("solve", "bone lengths fitted to the take", s.bones_fitted ? 1.0 : 0.0, "count");
      rep.Add("solve", "marker placement rounds", s.place_markers_rounds, "count");
    }
    rep.Add("solve", "speed", s.seconds > 0 ? s.frames / s.seconds : 0, "fps");
    if (a->lock_feet) {
      FootLockSummary fs;
      motion = LockFeet(sk, motion, a->feet, &fs);
      rep.Add("feet", "plants", fs.plants, "count");
      rep.Add("feet", "skate before locking", 1000 * fs.before.mean_speed_mps, "mm/s");
      rep.Add("feet", "skate after locking", 1000 * fs.after.mean_speed_mps, "mm/s");
      rep.Add("feet", "largest slide in a plant", 1000 * fs.after.max_slide_m, "mm");
      rep.Add("feet", "frames below the floor", fs.after.frames_below_floor, "count");
    }
    WriteMotion(a->out, sk, motion, wo);
    EmitReport(rep, a->report);
    return 0;
  };
}

Registrar detect("detect", "find 2D marker centroids in a session's frames (writes detections.csv)",
                 SetupDetect);
Registrar reconstruct("reconstruct", "2D detections to labelled 3D marker trajectories", SetupReconstruct);
Registrar solve("solve", "fit the skeleton to labelled markers: per-frame joint angles (BVH)", SetupSolve);

}  // namespace
}  // namespace mocap::cli
