// `mocap capture list` and `mocap capture record`: cameras through Aravis (GigE Vision,
// USB3 Vision), V4L2 and the synthetic studio, recorded into a session.
#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "apps/pipeline/live.h"
#include "capture/recorder.h"
#include "capture/source.h"
#include "capture/synth_source.h"
#include "core/body_model.h"
#include "core/fileio.h"
#include "formats/c3d.h"
#include "formats/markerset_json.h"
#include "formats/rig_json.h"
#include "formats/session.h"

namespace mocap::cli {
namespace {

using namespace mocap::capture;

std::atomic<bool> g_stop{false};
extern "C" void OnSignal(int) { g_stop = true; }

std::vector<std::string> SplitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

Runner SetupList(CLI::App* app) {
  auto json_out = std::make_shared<bool>(false);
  auto no_synth = std::make_shared<bool>(false);
  auto rig = std::make_shared<std::string>("studio-8");
  app->add_flag("--json", *json_out, "print the list as JSON");
  app->add_flag("--no-synthetic", *no_synth, "leave out the synthetic studio's cameras");
  app->add_option("--synth-rig", *rig, "rig of the synthetic cameras listed")->capture_default_str();
  return [=] {
    ListOptions lo;
    lo.synthetic = !*no_synth;
    lo.synth_rig = *rig;
    std::vector<std::string> notes;
    const auto cams = ListCameras(lo, &notes);
    for (const auto& n : notes) std::cerr << "note: " << n << "\n";
    if (*json_out) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& c : cams)
        j.push_back({{"interface", c.interface}, {"id", c.id}, {"serial", c.serial},
                     {"vendor", c.vendor}, {"model", c.model}, {"address", c.address},
                     {"protocol", c.protocol}});
      std::cout << j.dump(2) << "\n";
      return 0;
    }
    int real = 0;
    std::printf("%-10s %-34s %-16s %-16s %s\n", "INTERFACE", "ID", "SERIAL", "ADDRESS", "MODEL");
    for (const auto& c : cams) {
      if (c.interface != "synthetic") ++real;
      std::printf("%-10s %-34s %-16s %-16s %s %s\n", c.interface.c_str(), c.id.c_str(),
                  c.serial.empty() ? "-" : c.serial.c_str(), c.address.c_str(), c.vendor.c_str(),
                  c.model.c_str());
    }
    std::printf("%d camera%s attached%s\n", real, real == 1 ? "" : "s",
                lo.synthetic ? " (plus the synthetic studio)" : "");
    return 0;
  };
}

struct RecordArgs {
  RecordOptions o;
  std::string cameras = "all", out, trigger = "free", roi, names, report, synth_rig = "studio-8";
  uint64_t synth_seed = 1;
  bool synth_fast = false;
  double queue_mb = 512;
  // Live mode.
  bool live = false, no_frames = false;
  std::string rig, osc, markerset = "cmu-41", live_out;
  LiveOptions lo;
};

// The rig camera of each recorded camera: by serial number, else by session name, else
// (same count) by position.
Rig RigForCameras(const std::string& rig_path, const std::vector<std::unique_ptr<CameraSource>>& cams,
                  const std::vector<std::string>& names) {
  RequireFile(rig_path, "rig");
  const Rig full = ReadRigJson(rig_path).rig;
  Rig out;
  for (size_t i = 0; i < cams.size(); ++i) {
    const std::string serial = cams[i]->info().serial;
    const Camera* hit = nullptr;
    for (const Camera& c : full.cameras)
      if (!serial.empty() && c.serial == serial) hit = &c;
    if (!hit)
      for (const Camera& c : full.cameras)
        if (c.name == names[i]) hit = &c;
    if (!hit && full.size() == int(cams.size())) hit = &full.cameras[i];
    if (!hit)
      throw Error(rig_path + ": no camera for " + names[i] + " (" + cams[i]->info().id +
                  "): match by serial, by name (--names) or give one camera per recorded camera");
    out.cameras.push_back(*hit);
  }
  return out;
}

Runner SetupRecord(CLI::App* app) {
  auto a = std::make_shared<RecordArgs>();
  app->add_option("--cameras", a->cameras,
                  "all, or ids/serials separated by commas (aravis:..., v4l2:/dev/videoN, synth:N, "
                  "replay:SESSION:CAM); all = every attached camera, or the synthetic studio "
                  "when none is attached")
      ->capture_default_str();
  app->add_option("--seconds", a->o.seconds, "length of the recording")->capture_default_str();
  app->add_option("--out", a->out, "session folder to create")->required();
  app->add_option("--fps", a->o.fps, "frame rate")->capture_default_str();
  app->add_option("--trigger", a->trigger,
                  "free (timestamp matching), software (the recorder triggers every camera), "
                  "hardware[:LINE] (a sync box on LINE, default Line1)")
      ->capture_default_str();
  app->add_option("--sync-tolerance-ms", a->o.sync_tolerance_ms,
                  "frames farther than this from their instant count as out of sync "
                  "(default a quarter frame period)");
  app->add_option("--exposure-us", a->o.exposure_us, "exposure time, microseconds (0: leave)");
  app->add_option("--gain-db", a->o.gain_db, "gain, dB (V4L2: device units)");
  app->add_option("--roi", a->roi, "region of interest x,y,width,height");
  app->add_option("--pixel-format", a->o.pixel_format, "Mono8 or Mono16");
  app->add_option("--names", a->names, "session camera names, comma separated (default cam0,...)");
  app->add_option("--stall-timeout", a->o.stall_timeout_s,
                  "seconds without frames before a camera is reported lost")->capture_default_str();
  app->add_option("--sync-interval", a->o.store.sync_interval_s,
                  "flush to the disk at least this often, seconds (0: leave it to the OS)")
      ->capture_default_str();
  app->add_option("--queue-mb", a->queue_mb, "memory for frames waiting for the disk, MB")
      ->capture_default_str();
  app->add_option("--synth-rig", a->synth_rig, "rig of synthetic cameras")->capture_default_str();
  app->add_option("--synth-seed", a->synth_seed, "seed of synthetic cameras")->capture_default_str();
  app->add_flag("--synth-fast", a->synth_fast,
               "render synthetic frames as fast as the CPU allows, on a virtual clock (every "
               "frame is recorded however long rendering takes)");
  app->add_option("--report", a->report, "write the recording's figures as JSON");
  app->add_flag("--live", a->live,
                "detect, reconstruct and label markers while recording (needs --rig); "
                "centroids go to SESSION/detections.csv, markers to --live-out");
  app->add_option("--rig", a->rig, "live: the rig the cameras are calibrated in (rig.json)");
  app->add_option("--osc", a->lo.osc, "live: stream labelled markers over OSC to HOST:PORT");
  app->add_flag("--no-frames", a->no_frames, "live: store centroids only, no frames");
  app->add_option("--markerset", a->markerset, "live: cmu-41 (built in) or a marker set file")
      ->capture_default_str();
  app->add_option("--live-out", a->live_out, "live: labelled markers (.c3d); default SESSION/live.c3d");
  app->add_option("--live-threads", a->o.live_threads, "live: detection threads")->capture_default_str();
  app->add_option("--live-queue", a->o.live_queue_frames,
                  "live: frames waiting for detection before frames are dropped")
      ->capture_default_str();
  app->add_option("--threshold", a->lo.detect.threshold, "live: detection threshold (8-bit grey)")
      ->capture_default_str();
  app->add_option("--tpose-seconds", a->lo.label.search_seconds,
                  "live: the take's start searched for the T-pose (labelled markers stream "
                  "this much later)")
      ->capture_default_str();
  return [a] {
    RecordOptions o = a->o;
    if (a->trigger == "free") {
      o.trigger = TriggerMode::kFreeRun;
    } else if (a->trigger == "software") {
      o.trigger = TriggerMode::kSoftware;
    } else if (a->trigger.rfind("hardware", 0) == 0) {
      o.trigger = TriggerMode::kHardware;
      if (a->trigger.size() > 9 && a->trigger[8] == ':') o.trigger_line = a->trigger.substr(9);
      else if (a->trigger != "hardware") throw UsageError("--trigger: hardware or hardware:LINE");
    } else {
      throw UsageError("--trigger must be free, software or hardware[:LINE]");
    }
    if (!a->roi.empty()) {
      for (const std::string& v : SplitList(a->roi)) {
        try {
          o.region.push_back(std::stoi(v));
        } catch (const std::exception&) {
          throw UsageError("--roi: '" + v + "' is not a whole number");
        }
      }
      if (o.region.size() != 4) throw UsageError("--roi is x,y,width,height");
    }
    o.names = SplitList(a->names);
    if (!(a->queue_mb >= 1 && a->queue_mb <= 1e6)) throw UsageError("--queue-mb must be from 1 to 1e6");
    o.queue_bytes = size_t(a->queue_mb * 1048576.0);
    if (!a->live && (a->no_frames || !a->rig.empty() || !a->lo.osc.empty() || !a->live_out.empty()))
      throw UsageError("--rig, --osc, --no-frames and --live-out go with --live");
    if (a->live && a->rig.empty()) throw UsageError("--live needs --rig RIG.json");
    if (a->live) Validate(a->lo, "capture record --live");
    o.store_frames = !a->no_frames;
    if (!a->live) Validate(o, "capture record");  // with --live, once its consumer is set

    std::vector<std::string> ids;
    if (a->cameras == "all") {
      ListOptions lo;
      lo.synthetic = false;
      std::vector<std::string> notes;
      for (const auto& c : ListCameras(lo, &notes)) ids.push_back(c.id);
      for (const auto& n : notes) std::cerr << "note: " << n << "\n";
      std::sort(ids.begin(), ids.end());
      if (ids.empty()) {
        const int nsynth = SynthRig(a->synth_rig).size();
        for (int i = 0; i < nsynth; ++i) ids.push_back("synth:" + std::to_string(i));
        std::cerr << "note: no camera attached; recording the synthetic studio (" << a->synth_rig
                  << ", " << nsynth << " cameras)\n";
      }
    } else {
      ids = SplitList(a->cameras);
      if (ids.empty()) throw UsageError("--cameras: give 'all' or camera ids");
      for (size_t i = 0; i < ids.size(); ++i)
        for (size_t k = 0; k < i; ++k)
          if (ids[k] == ids[i]) throw UsageError("--cameras: '" + ids[i] + "' is given twice");
    }
    if (!o.names.empty() && o.names.size() != ids.size())
      throw UsageError("--names gives " + std::to_string(o.names.size()) + " names for " +
                       std::to_string(ids.size()) + " cameras");
    OpenOptions oo;
    oo.synth_rig = a->synth_rig;
    oo.synth_seed = a->synth_seed;
    // Longer than the take: the warm-up frames come first, and a performance that loops
    // would jump back to its start inside the recording.
    oo.synth_seconds = std::max(o.seconds, 1.0) + 2.0;
    oo.synth_realtime = !a->synth_fast;
    std::vector<std::unique_ptr<CameraSource>> cams;
    for (const std::string& id : ids) cams.push_back(OpenCamera(id, oo));

    bool all_synth = true;
    for (const auto& c : cams) all_synth = all_synth && c->info().interface == "synthetic";

    std::unique_ptr<LivePipeline> live;
    size_t markerset_size = 0;
    if (a->live) {
      std::vector<std::string> names = o.names;
      for (size_t i = names.size(); i < cams.size(); ++i) names.push_back("cam" + std::to_string(i));
      const Rig rig = RigForCameras(a->rig, cams, names);
      MarkerSet ms;
      Skeleton skeleton;
      LoadBody(a->markerset, "", &ms, &skeleton, " (live labelling uses the built-in skeleton)");
      markerset_size = ms.markers.size();
      LiveOptions lo = a->lo;
      // Unpaced cameras (synthetic ones with --synth-fast, replays) deliver at their own
      // speed and drift apart; waiting for all of them costs no recording time.
      if (std::any_of(cams.begin(), cams.end(), [](const auto& c) { return !c->Paced(); })) lo.reorder_frames = 10000;
      live = std::make_unique<LivePipeline>(rig, o.fps, ms, skeleton, lo);
      o.live = live->Callback();
      Validate(o, "capture record");
      if (!a->live_out.empty()) RequireOutput(a->live_out);
    }

    g_stop = false;
    o.stop = &g_stop;
    auto old_int = std::signal(SIGINT, OnSignal);
    auto old_term = std::signal(SIGTERM, OnSignal);
    const int64_t total = std::llround(o.seconds * o.fps) * int64_t(cams.size());
    Progress progress("recording " + std::to_string(cams.size()) + " cameras", long(total));
    o.progress = [&](int64_t done, int64_t) { progress.Update(long(done)); };
    std::cerr << "recording " << cams.size() << " camera(s) for " << o.seconds << " s at "
              << o.fps << " fps into " << a->out << " (Ctrl-C stops)\n";
    RecordSummary s = Record(a->out, cams, o);
    std::signal(SIGINT, old_int);
    std::signal(SIGTERM, old_term);
    progress.Done();

    if (live) {
      live->Finish();
      SessionInfo info = ReadSessionInfo(a->out);
      WriteDetectionsCsv(a->out + "/detections.csv", live->detections(s.frame_count), info);
      const std::string markers = a->live_out.empty() ? a->out + "/live.c3d" : a->live_out;
      WriteC3d(markers, live->markers(s.frame_count));
      const LiveSummary ls = live->summary();
      info.extra["capture"]["live"] = ls.ToJson();
      info.extra["capture"]["live"]["markers"] = markers;
      WriteSessionInfo(a->out, info);
      const std::string tpose =
          ls.start.tpose_frame >= 0 ? "T-pose at frame " + std::to_string(ls.start.tpose_frame) : "no T-pose found";
      std::printf("live: %lld frames reconstructed (%lld without every camera), %lld labelled "
                  "samples, %lld OSC bundles; %s; detection %.2f s CPU, "
                  "reconstruction %.2f s; latency median %.1f ms, max %.1f ms -> %s\n",
                  (long long)ls.frames_reconstructed, (long long)ls.frames_incomplete,
                  (long long)ls.labelled, (long long)ls.osc_bundles, tpose.c_str(),
                  ls.detect_seconds, ls.reconstruct_seconds, ls.latency_ms_median,
                  ls.latency_ms_max, markers.c_str());
      // Nothing labelled is said, with why, not left to a count of zero.
      if (ls.frames_reconstructed == 0) {
        std::cerr << "warning: live: no frame was reconstructed (no camera frame reached the live path)\n";
      } else if (ls.points == 0) {
        std::cerr << "warning: live: no marker was triangulated: check --threshold and that --rig is "
                     "the cameras' calibration\n";
      } else if (ls.labelled == 0) {
        char fit[96] = "";
        if (ls.start.fit_fraction > 0)
          std::snprintf(fit, sizeof(fit), " (%.0f %% of its markers found, %.1f mm RMS)", 100 * ls.start.fit_fraction,
                        1000 * ls.start.tpose_fit_rms);
        char seen[96];
        std::snprintf(seen, sizeof(seen), "; %.1f points a frame were triangulated, for a set of %zu markers",
                      double(ls.points) / double(ls.frames_reconstructed), markerset_size);
        std::cerr << "warning: live: no marker was labelled: the first " << a->lo.label.search_seconds
                  << " s held no pose the marker set fits" << fit << seen << "; " << markers
                  << " holds no labelled marker, and the session's detections.csv keeps the centroids for "
                     "`mocap reconstruct`\n";
      }
    }

    if (all_synth) {
      // The rig the frames were rendered with, named as in the session.
      const Rig full = SynthRig(a->synth_rig);
      Rig rig;
      for (size_t i = 0; i < cams.size(); ++i) {
        const int k = std::stoi(cams[i]->info().id.substr(6));
        Camera c = full.cameras[size_t(k)];
        c.name = s.cameras[i].name;
        c.serial = s.cameras[i].serial;
        rig.cameras.push_back(c);
      }
      WriteRigJson(a->out + "/rig.json", rig);
    }

    std::printf("%s: %d frames x %zu cameras, %.1f MB in %.2f s (%.1f MB/s)\n", a->out.c_str(),
                s.frame_count, s.cameras.size(), s.bytes / 1e6, s.seconds,
                s.seconds > 0 ? s.bytes / 1e6 / s.seconds : 0.0);
    std::printf("%-8s %-30s %-7s %8s %8s %8s %8s %8s %8s %8s %8s\n", "CAMERA", "ID", "STATUS",
                "WRITTEN", "MISSING", "QUEUE", "DUPL", "OFFSYNC", "INCOMPL", "DEVGAPS", "LIVEDROP");
    bool fault = false;
    for (const CameraReport& c : s.cameras) {
      std::printf("%-8s %-30s %-7s %8lld %8lld %8lld %8lld %8lld %8lld %8lld %8lld\n",
                  c.name.c_str(), c.id.c_str(), c.status.c_str(), (long long)c.written,
                  (long long)c.missing, (long long)c.dropped_queue, (long long)c.duplicates,
                  (long long)c.out_of_sync, (long long)c.incomplete, (long long)c.device_gaps,
                  (long long)c.live_dropped);
      if (c.late_triggers > 0)
        std::cerr << "warning: camera " << c.name << ": " << c.late_triggers
                  << " software trigger(s) sent later than the sync tolerance (the host was busy); "
                     "their frames may be missing or out of sync\n";
      if (c.status != "ok") {
        fault = true;
        std::cerr << "warning: camera " << c.name << " (" << c.id << ") " << c.status << ": "
                  << c.message << "\n";
      }
    }
    if (!s.message.empty() && s.ended == "complete") std::cerr << "warning: " << s.message << "\n";
    if (!a->report.empty()) {
      nlohmann::json j = s.ToJson();
      if (live) j["live"] = live->summary().ToJson();
      j["session"] = a->out;
      j["frame_count"] = s.frame_count;
      WriteFileAtomic(a->report, j.dump(2) + "\n");
    }
    if (s.ended == "disk-full")
      throw Error(s.message + "; the recording ended there and " + a->out +
                  " holds every frame written so far");
    if (s.ended == "write-error" || s.ended == "no-frames") throw Error(a->out + ": " + s.message);
    if (fault) {
      const int64_t requested = std::llround(a->o.seconds * a->o.fps);
      // Every camera's source ended (replays shorter than the take asked for): one
      // message, with what was recorded, not "the others".
      if (s.ended == "sources-ended")
        throw Error("every camera's source ended before the take did: " + a->out + " holds " +
                    std::to_string(s.frame_count) + " of the " + std::to_string(requested) +
                    " frames asked for (the warm-up takes a replay's first " + std::to_string(kWarmupFrames - 1) + ")");
      throw Error("not every camera recorded to the end (see the warnings); " + a->out +
                  " holds the frames of the others");
    }
    return 0;
  };
}

Registrar list("capture", "list", "list attached cameras (Aravis, V4L2) and the synthetic studio",
               SetupList);
Registrar record("capture", "record", "record a synchronised session from cameras", SetupRecord);

}  // namespace
}  // namespace mocap::cli
