// `mocap edit filter|msp|warp|blend|resample IN... --out OUT`: motion editing. Each
// command reads the motion, calls the editing library (retarget/edit_*.h) and writes a
// BVH in the input's units and axes; marker files (TRC, C3D) can be filtered and
// resampled too.
#include <iostream>
#include <sstream>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "core/warn.h"
#include "formats/c3d.h"
#include "formats/convert.h"
#include "formats/resample.h"
#include "formats/trc.h"
#include "retarget/edit_blend.h"
#include "retarget/edit_filter.h"
#include "retarget/edit_io.h"
#include "retarget/edit_msp.h"
#include "retarget/edit_resample.h"
#include "retarget/edit_warp.h"
#include "retarget/graph_clips.h"

namespace mocap::cli {
namespace {

// File options shared by every edit command.
struct FileArgs {
  std::string units = "cm", up = "native", skeleton, report;
  double amc_fps = 120.0;
  void Add(CLI::App* app, bool floor_matters) {
    app->add_option("--units", units, "BVH length unit: mm, cm, m, in or units per metre")->capture_default_str();
    if (floor_matters) {
      up = "Y";
      app->add_option("--up", up, "up axis of the files: Y or Z (the floor matters here)")->capture_default_str();
    }
    app->add_option("--skeleton", skeleton, "the ASF skeleton of an AMC input");
    app->add_option("--amc-fps", amc_fps, "frame rate of an AMC input")->capture_default_str();
    app->add_option("--report", report, "write the figures as JSON here");
  }
  edit::MotionFileOptions Options() const {
    edit::MotionFileOptions o;
    o.units_per_metre = ParseUnitsPerMetre(units);
    // Per-channel edits do not depend on the up axis: keep the file's axes (and its
    // channel names) exactly.
    if (up == "native" || up == "Z" || up == "z") o.up = 'Z';
    else if (up == "Y" || up == "y") o.up = 'Y';
    else throw UsageError("--up must be Y or Z");
    o.skeleton = skeleton;
    RequireRate(amc_fps, "--amc-fps");
    o.amc_fps = amc_fps;
    return o;
  }
};

bool IsMarkerFile(const std::string& p) { return IsMarkerKind(KindOfPath(p)); }


void Finish(Report& rep, const std::string& out, const std::string& report) {
  EmitReport(rep, report);
  std::cout << "wrote " << out << "\n";
}

Runner SetupFilter(CLI::App* app) {
  struct Args {
    std::string in, out;
    edit::FilterOptions f;
    bool no_rot = false, no_pos = false;
    FileArgs files;
  };
  auto a = std::make_shared<Args>();
  app->add_option("IN", a->in, "motion (.bvh, .amc) or markers (.trc, .c3d)")->required();
  app->add_option("--out", a->out, "output file (same kind as IN)")->required();
  app->add_option("--kind", a->f.kind, "butterworth (zero-phase low-pass), gaussian, or unroll (Euler unrolling only)")
      ->capture_default_str();
  app->add_option("--cutoff", a->f.cutoff_hz, "Butterworth cutoff, Hz (zero-phase gain 1/2)")->capture_default_str();
  app->add_option("--order", a->f.order, "Butterworth order of one pass")->capture_default_str();
  app->add_option("--sigma", a->f.sigma_seconds, "Gaussian standard deviation, seconds")->capture_default_str();
  app->add_flag("--no-rotations", a->no_rot, "leave rotation channels alone");
  app->add_flag("--no-positions", a->no_pos, "leave position channels alone");
  a->files.Add(app, false);
  return [a] {
    RequireFile(a->in, "input");
    RequireOutput(a->out);
    RequireNotAnInput(a->out, {a->in, a->files.skeleton});
    RequireNotAnInput(a->files.report, {a->in, a->files.skeleton});
    edit::FilterOptions f = a->f;
    f.rotations = !a->no_rot;
    f.positions = !a->no_pos;
    Report rep;
    if (f.kind == "unroll") {
      if (IsMarkerFile(a->in)) throw UsageError("unroll applies to motions, not markers");
      const auto opt = a->files.Options();
      edit::MotionFile m = edit::ReadMotionFile(a->in, opt);
      const edit::UnrollSummary s = edit::UnrollEuler(m.skeleton, &m.motion);
      edit::WriteMotionFile(a->out, m.skeleton, m.motion, opt, m.asf.get());
      rep.Add("unroll", "joint values rewritten", s.values_changed, "count");
      rep.Add("unroll", "largest jump removed", Rad2Deg(s.largest_jump_removed), "deg");
      Finish(rep, a->out, a->files.report);
      return 0;
    }
    Validate(f, "filter");
    if (IsMarkerFile(a->in)) {
      // What the file carries besides the trajectories (a C3D's analog channels,
      // descriptions, first frame) goes through unchanged: filtering keeps the timing.
      C3dFile m = ReadMarkerFile(a->in);
      NamingFile(a->in, [&] { m.markers = edit::FilterMarkers(m.markers, f); });
      WriteMarkerFile(a->out, m);
      rep.Add("filter", "markers", m.markers.num_markers(), "count");
      rep.Add("filter", "frames", m.markers.num_frames, "count");
    } else {
      const auto opt = a->files.Options();
      const edit::MotionFile m = edit::ReadMotionFile(a->in, opt);
      Motion out;
      NamingFile(a->in, [&] { out = edit::FilterMotion(m.skeleton, m.motion, f); });
      edit::WriteMotionFile(a->out, m.skeleton, out, opt, m.asf.get());
      rep.Add("filter", "frames", m.motion.num_frames, "count");
      rep.Add("filter", "channels", m.motion.num_channels, "count");
    }
    Finish(rep, a->out, a->files.report);
    return 0;
  };
}

Runner SetupResample(CLI::App* app) {
  struct Args {
    std::string in, out;
    double fps = 0;
    edit::ResampleOptions r;
    FileArgs files;
  };
  auto a = std::make_shared<Args>();
  app->add_option("IN", a->in, "motion (.bvh, .amc) or markers (.trc, .c3d)")->required();
  app->add_option("--out", a->out, "output file (same kind as IN)")->required();
  app->add_option("--fps", a->fps, "the new frame rate")->required();
  app->add_option("--interp", a->r.interpolation, "linear (slerp) or cubic (Catmull-Rom on the sphere)")
      ->capture_default_str();
  a->files.Add(app, false);
  return [a] {
    RequireFile(a->in, "input");
    RequireOutput(a->out);
    RequireNotAnInput(a->out, {a->in, a->files.skeleton});
    RequireNotAnInput(a->files.report, {a->in, a->files.skeleton});
    RequireRate(a->fps, "--fps");
    Validate(a->r, "resample");
    Report rep;
    if (IsMarkerFile(a->in)) {
      C3dFile m = ReadMarkerFile(a->in);
      const int frames_in = m.markers.num_frames;
      if (ResampleMarkerFile(&m, a->fps))
        Warn(a->in + ": its analog channels are not resampled and are left out of " + a->out);
      WriteMarkerFile(a->out, m);
      rep.Add("resample", "frames in", frames_in, "count");
      rep.Add("resample", "frames out", m.markers.num_frames, "count");
    } else {
      const auto opt = a->files.Options();
      const edit::MotionFile m = edit::ReadMotionFile(a->in, opt);
      const Motion o = edit::ResampleMotionTo(m.skeleton, m.motion, a->fps, a->r);
      edit::WriteMotionFile(a->out, m.skeleton, o, opt, m.asf.get());
      rep.Add("resample", "frames in", m.motion.num_frames, "count");
      rep.Add("resample", "frames out", o.num_frames, "count");
    }
    Finish(rep, a->out, a->files.report);
    return 0;
  };
}

std::vector<double> ParseList(const std::string& s, const char* flag) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw UsageError(std::string(flag) + ": not a number list: " + s);
    }
  }
  return v;
}

Runner SetupMsp(CLI::App* app) {
  struct Args {
    std::string in, out, gains, joints;
    edit::MspOptions m;
    bool no_rot = false, no_pos = false;
    FileArgs files;
  };
  auto a = std::make_shared<Args>();
  app->add_option("IN", a->in, "motion (.bvh, .amc)")->required();
  app->add_option("--out", a->out, "output .bvh")->required();
  app->add_option("--gains", a->gains, "band gains, finest band first, e.g. 1,1,1.5,1.5 (missing: 1)");
  app->add_option("--dc-gain", a->m.dc_gain, "gain of the lowest band")->capture_default_str();
  app->add_option("--levels", a->m.levels, "number of bands (0: as many as the length allows)")->capture_default_str();
  app->add_option("--boundary", a->m.boundary, "signal ends: reflect or hold")->capture_default_str();
  app->add_option("--joints", a->joints, "only these joints, comma separated");
  app->add_flag("--no-rotations", a->no_rot, "leave rotation channels alone");
  app->add_flag("--no-positions", a->no_pos, "leave position channels alone");
  a->files.Add(app, false);
  return [a] {
    RequireFile(a->in, "input");
    RequireOutput(a->out);
    RequireNotAnInput(a->out, {a->in, a->files.skeleton});
    RequireNotAnInput(a->files.report, {a->in, a->files.skeleton});
    edit::MspOptions m = a->m;
    if (!a->gains.empty()) m.gains = ParseList(a->gains, "--gains");
    std::stringstream js(a->joints);
    for (std::string j; std::getline(js, j, ',');)
      if (!j.empty()) m.joints.push_back(j);
    m.rotations = !a->no_rot;
    m.positions = !a->no_pos;
    Validate(m, "msp");
    const auto opt = a->files.Options();
    const edit::MotionFile f = edit::ReadMotionFile(a->in, opt);
    edit::MspSummary s;
    Motion out = edit::MultiresolutionFilter(f.skeleton, f.motion, m, &s);
    // No gains: the identity by definition (CONTRACT.md), so the file's values pass as read.
    if (a->gains.empty() && m.dc_gain == 1.0) out = f.motion;
    edit::WriteMotionFile(a->out, f.skeleton, out, opt, f.asf.get());
    Report rep;
    rep.Add("msp", "bands", s.levels, "count");
    for (size_t k = 0; k < s.band_rms.size(); ++k)
      rep.Add("msp", k + 1 == s.band_rms.size() ? std::string("band DC RMS") : "band " + std::to_string(k) + " RMS",
              s.band_rms[k], "rad|m");
    Finish(rep, a->out, a->files.report);
    return 0;
  };
}

// "Joint.Channel" or a channel index.
int FindChannel(const Skeleton& skel, const std::string& spec) {
  const auto dot = spec.rfind('.');
  if (dot != std::string::npos) {
    const int j = skel.Find(spec.substr(0, dot));
    Channel c;
    if (j >= 0 && ParseChannelName(spec.substr(dot + 1), &c)) {
      const Joint& J = skel.joints[j];
      for (size_t k = 0; k < J.channels.size(); ++k)
        if (J.channels[k] == c) return J.first_channel + static_cast<int>(k);
    }
    throw UsageError("--key: no channel " + spec + " in the skeleton");
  }
  try {
    return std::stoi(spec);
  } catch (const std::exception&) {
    throw UsageError("--key: channel must be JOINT.CHANNEL or an index, not " + spec);
  }
}

Runner SetupWarp(CLI::App* app) {
  struct Args {
    std::vector<std::string> keys, times;
    std::string in, out;
    edit::WarpOptions w;
    FileArgs files;
  };
  auto a = std::make_shared<Args>();
  app->add_option("IN", a->in, "motion (.bvh, .amc)")->required();
  app->add_option("--out", a->out, "output .bvh")->required();
  app->add_option("--key", a->keys,
                  "key constraint JOINT.CHANNEL:FRAME:VALUE (output frame; degrees, or file length units)");
  app->add_option("--time", a->times, "time constraint SOURCE:TARGET (frames, may be fractional)");
  app->add_option("--mode", a->w.mode, "keys set an offset (a = 1) or a scale (b = 0)")->capture_default_str();
  app->add_option("--falloff", a->w.falloff_frames, "frames over which a warp returns to identity outside its keys (0: held)")
      ->capture_default_str();
  app->add_option("--interp", a->w.interpolation, "sampling under a time warp: linear or cubic")->capture_default_str();
  a->files.Add(app, false);
  return [a] {
    RequireFile(a->in, "input");
    RequireOutput(a->out);
    RequireNotAnInput(a->out, {a->in, a->files.skeleton});
    RequireNotAnInput(a->files.report, {a->in, a->files.skeleton});
    const auto opt = a->files.Options();
    const edit::MotionFile f = edit::ReadMotionFile(a->in, opt);
    edit::WarpOptions w = a->w;
    for (const std::string& k : a->keys) {
      const auto c2 = k.rfind(':'), c1 = c2 == std::string::npos ? c2 : k.rfind(':', c2 - 1);
      if (c1 == std::string::npos) throw UsageError("--key must be JOINT.CHANNEL:FRAME:VALUE, not " + k);
      edit::KeyConstraint kc;
      kc.channel = FindChannel(f.skeleton, k.substr(0, c1));
      const auto fv = ParseList(k.substr(c1 + 1, c2 - c1 - 1) + "," + k.substr(c2 + 1), "--key");
      kc.frame = static_cast<int>(fv[0]);
      if (kc.frame != fv[0]) throw UsageError("--key: the frame must be a whole number: " + k);
      if (kc.channel >= f.motion.num_channels) throw UsageError("--key: no channel " + k.substr(0, c1));
      // Which joint channel is it: rotations in degrees, positions in file units.
      bool rotation = false;
      for (const Joint& J : f.skeleton.joints)
        if (kc.channel >= J.first_channel && kc.channel < J.first_channel + int(J.channels.size()))
          rotation = IsRotation(J.channels[kc.channel - J.first_channel]);
      kc.value = rotation ? Deg2Rad(fv[1]) : fv[1] / opt.units_per_metre;
      w.keys.push_back(kc);
    }
    for (const std::string& t : a->times) {
      const auto v = ParseList(t.find(':') == std::string::npos ? t : std::string(t).replace(t.find(':'), 1, ","), "--time");
      if (v.size() != 2) throw UsageError("--time must be SOURCE:TARGET, not " + t);
      w.times.push_back({v[0], v[1]});
    }
    Validate(w, "warp");
    edit::WarpSummary s;
    const Motion out = edit::WarpMotion(f.skeleton, f.motion, w, &s);
    edit::WriteMotionFile(a->out, f.skeleton, out, opt, f.asf.get());
    Report rep;
    rep.Add("warp", "frames in", s.frames_in, "count");
    rep.Add("warp", "frames out", s.frames_out, "count");
    rep.Add("warp", "key constraints", s.keys, "count");
    rep.Add("warp", "time constraints", s.time_constraints, "count");
    rep.Add("warp", "largest key error", s.max_key_error, "rad|m", "< 1e-6");
    Finish(rep, a->out, a->files.report);
    return 0;
  };
}

Runner SetupBlend(CLI::App* app) {
  struct Args {
    std::vector<std::string> in;
    std::string out;
    double window_seconds = 0;
    edit::BlendOptions b;
    bool no_align = false;
    FileArgs files;
  };
  auto a = std::make_shared<Args>();
  app->add_option("IN", a->in, "two motions (.bvh, .amc), A then B (B on another skeleton is retargeted onto A's)")->required()->expected(2);
  app->add_option("--out", a->out, "output .bvh")->required();
  app->add_option("--window", a->b.window, "blend window, frames")->capture_default_str();
  CLI::Option* window_seconds =
      app->add_option("--window-seconds", a->window_seconds, "blend window in seconds (overrides --window)");
  app->add_flag("--no-align", a->no_align, "keep B where it is (no floor alignment of its root)");
  app->add_flag("--time-align", a->b.time_align, "time-align the window (dynamic time warping) before blending");
  app->add_option("--ease", a->b.ease, "smooth (C1) or linear")->capture_default_str();
  a->files.Add(app, true);
  return [a, window_seconds] {
    const bool by_seconds = window_seconds->count() > 0;
    if (by_seconds && !(std::isfinite(a->window_seconds) && a->window_seconds > 0))
      throw UsageError("blend: --window-seconds must be a positive number of seconds");
    for (const auto& p : a->in) RequireFile(p, "input");
    RequireOutput(a->out);
    RequireNotAnInput(a->out, {a->in[0], a->in[1], a->files.skeleton});
    RequireNotAnInput(a->files.report, {a->in[0], a->in[1], a->files.skeleton});
    const auto opt = a->files.Options();
    const edit::MotionFile A = edit::ReadMotionFile(a->in[0], opt);
    edit::MotionFile B = edit::ReadMotionFile(a->in[1], opt);
    if (!SameFrameTime(B.motion.frame_time, A.motion.frame_time))
      throw Error(a->in[1] + ": its frame rate (" + FormatNumber(1 / B.motion.frame_time) + " Hz) differs from " +
                  a->in[0] + "'s (" + FormatNumber(1 / A.motion.frame_time) +
                  " Hz); resample it first: mocap edit resample");
    edit::BlendOptions b = a->b;
    b.align_root = !a->no_align;
    if (by_seconds) b.window = std::max(1, static_cast<int>(std::lround(a->window_seconds / A.motion.frame_time)));
    Validate(b, "blend");
    // B on another skeleton (other bone lengths, joints, rest pose) is retargeted onto
    // A's first, joints paired by name, as `graph build` does with its clips.
    graph::OntoSkeletonSummary os;
    B.motion = graph::OntoGraphSkeleton(A.skeleton, B.skeleton, B.motion, {}, a->in[1], &os);
    if (os.retargeted)
      std::cout << "retargeted " << a->in[1] << " onto " << a->in[0] << "'s skeleton (" << os.mapped_joints
                << " joints mapped by name, root path x " << FormatNumber(os.root_scale)
                << "; for other names: mocap retarget --map)\n";
    edit::BlendSummary s;
    const Motion out = edit::BlendMotions(A.skeleton, A.motion, B.motion, b, &s);
    edit::WriteMotionFile(a->out, A.skeleton, out, opt, A.asf.get());
    Report rep;
    rep.Add("blend", "window", s.window, "frames");
    rep.Add("blend", "frames out", s.frames_out, "count");
    rep.Add("blend", "heading change applied to B", Rad2Deg(s.moved.yaw), "deg");
    rep.Add("blend", "shift applied to B", s.moved.shift.norm(), "m");
    rep.Add("blend", "window similarity (sum over DOFs)", s.similarity.sum, "rad+m");
    rep.Add("blend", "mean joint rotation difference", s.similarity.mean_rotation_deg, "deg");
    if (b.time_align) rep.Add("blend", "time-warp path", s.warp_path_length, "steps");
    Finish(rep, a->out, a->files.report);
    return 0;
  };
}

const Registrar kFilter("edit", "filter", "zero-phase Butterworth or Gaussian smoothing (rotations on the sphere), or Euler unrolling",
                        SetupFilter);
const Registrar kResample("edit", "resample", "change the frame rate (quaternion slerp or spherical Catmull-Rom)",
                          SetupResample);
const Registrar kMsp("edit", "msp", "multiresolution filtering: per-band gains (Bruderlin and Williams)", SetupMsp);
const Registrar kWarp("edit", "warp", "motion warping: key and time constraints (Witkin and Popovic)", SetupWarp);
const Registrar kBlend("edit", "blend", "join two clips over a window, roots aligned on the floor", SetupBlend);

}  // namespace
}  // namespace mocap::cli
