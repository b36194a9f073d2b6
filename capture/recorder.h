// The recorder: frames from several cameras into one session (session.json + the frame
// store), synchronised by hardware/software trigger where the cameras have it and by
// timestamp matching otherwise. Each camera has its own capture thread; frames pass
// through a bounded queue to one disk thread (and optionally a second bounded queue to a
// live consumer); when the disk or the consumer falls behind, frames are dropped and
// counted. A camera that stops answering is reported and the others go on; a full disk
// ends the recording cleanly with everything written so far readable.
#pragma once
#include <atomic>
#include <cmath>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "capture/frame_store.h"
#include "capture/source.h"

namespace mocap::capture {

// Frames each camera delivers before the recording starts; the last of them is the
// session's frame 0 (so a replay's first kWarmupFrames - 1 frames are not recorded).
constexpr int kWarmupFrames = 3;

struct RecordOptions {
  double fps = 30.0;               // frame rate set on every camera, frames per second
  double seconds = 5.0;            // length; the session gets round(seconds * fps) frames
  TriggerMode trigger = TriggerMode::kFreeRun;
  std::string trigger_line = "Line1";   // hardware trigger input
  double sync_tolerance_ms = -1;   // out of sync beyond this (< 0: a quarter frame period)
  double stall_timeout_s = 2.0;    // a camera silent this long is reported lost
  double warmup_timeout_s = 5.0;   // how long to wait for every camera's first frame
  size_t queue_bytes = 512u << 20; // bound of the capture -> disk queue
  size_t queue_frames = 256;       // and in frames
  double exposure_us = 0;          // 0: leave the camera's setting
  double gain_db = NAN;            // NaN: leave it
  std::string pixel_format;        // "" leave, "Mono8", "Mono16"
  std::vector<int> region;         // {} or {x, y, width, height}
  std::vector<std::string> names;  // session camera names; default cam0, cam1, ...
  StoreWriterOptions store;
  // Live consumer, called on `live_threads` threads with frames in arrival order (with
  // more than one thread, calls overlap and may finish out of order); its queue holds
  // `live_queue_frames` and drops (counted as live_dropped) beyond.
  std::function<void(int camera, int64_t frame, const Frame&)> live;
  size_t live_queue_frames = 16;
  int live_threads = 1;
  // false: no frame store; the live consumer is the recording (it keeps what it needs,
  // e.g. centroids), so frames_written counts the frames it was given and a frame its
  // queue refused is missing (live_dropped). Needs `live`.
  bool store_frames = true;
  std::atomic<bool>* stop = nullptr;  // set to end the recording early (Ctrl-C)
  std::function<void(int64_t written, int64_t total)> progress;  // on the disk thread
  nlohmann::json extra = nlohmann::json::object();  // added to session.json as is
  bool IsValid(std::string* error) const;
};

// What happened to one camera's frames. Every frame index of the session without a
// frame of this camera is counted once in `missing`, and the other counters say why.
struct CameraReport {
  std::string name, id, serial, interface;
  int width = 0, height = 0, bits = 0;
  std::string status = "ok";  // ok | lost | ended | failed
  std::string message;        // what went wrong, for humans
  int64_t written = 0;        // frames in the store
  int64_t missing = 0;        // session frame indices without a frame from this camera
  int64_t dropped_queue = 0;  // refused by the full disk queue (disk or CPU too slow)
  int64_t dropped_disk = 0;   // not written because the disk filled up
  int64_t duplicates = 0;     // a second frame for one index (dropped)
  int64_t out_of_sync = 0;    // written, but farther than the tolerance from the others' frames
  int64_t incomplete = 0;     // damaged on the way (missing packets) and dropped
  int64_t device_gaps = 0;    // frame ids the camera skipped (lost before the host)
  int64_t driver_drops = 0;   // frames the driver reported lost (buffer underruns)
  int64_t live_dropped = 0;   // refused by the full live queue (not a recording loss)
  int64_t late_triggers = 0;  // software triggers sent later than the tolerance (host busy)
  double max_deviation_ms = 0;  // largest distance from the other cameras' frames
  nlohmann::json ToJson() const;
};

struct RecordSummary {
  int frame_count = 0;  // frames per camera in the session (the last index + 1)
  std::vector<CameraReport> cameras;
  bool disk_full = false;
  std::string ended;    // "complete" | "stopped" | "sources-ended" | "disk-full" | "write-error" | "no-frames"
  std::string message;  // why it ended early
  double seconds = 0;   // wall time of the recording
  int64_t bytes = 0;    // bytes of frame data written
  size_t queue_peak = 0;
  nlohmann::json ToJson() const;
};

// Records into `session_dir` (created; must not hold a session). session.json is written
// at once ("state": "recording") and again at the end with the figures; in between the
// session is readable through SessionFrames. Throws Error when recording cannot start;
// faults during the recording are in the summary.
RecordSummary Record(const std::string& session_dir,
                     std::vector<std::unique_ptr<CameraSource>>& cameras,
                     const RecordOptions& opt);

// Completes a session whose recorder died (kill, crash, power loss): cuts the torn tail
// of the store, rebuilds the index and rewrites session.json with what is there.
struct RecoverReport {
  RecoverSummary store;
  int frame_count = 0;
  std::vector<int64_t> frames_per_camera;
  std::string previous_state;  // session.json's capture.state before
};
RecoverReport RecoverSession(const std::string& session_dir);

// Writes frames/<camera>/<index>.png for every frame of the store (already written
// files are kept); returns how many it wrote.
int64_t ExportPng(const std::string& session_dir, int png_compression = 1,
                  const std::function<void(int64_t done, int64_t total)>& progress = {});

}  // namespace mocap::capture
