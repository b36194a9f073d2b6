// The live pipeline: what `mocap capture record --live` runs while it records. Frames
// from the recorder's live path (RecordOptions::live, called from several threads) are
// detected at once; the centroids of one session frame index are gathered over all
// cameras, then a reconstruction thread corresponds and triangulates them with the
// rig (FrameMatcher, seeded from a PointTracker's predictions and restarted every
// kMatchRunFrames as `mocap reconstruct` does, so both match a frame alike), labels the points online (LiveLabeller) and streams the labelled markers over
// OSC (liblo; message layout in docs/capture.md). At the end it hands back the
// detections (for detections.csv) and the labelled trajectories.
#pragma once
#include <Eigen/Core>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "apps/pipeline/live_label.h"
#include "capture/source.h"
#include "core/detections.h"
#include "core/markers.h"
#include "core/markerset.h"
#include "core/rig.h"
#include "core/skeleton.h"
#include "reconstruct/detect.h"
#include "reconstruct/track.h"
#include "reconstruct/triangulate.h"

namespace mocap {

struct LiveOptions {
  DetectOptions detect;
  CorrespondOptions correspond;
  TrackOptions track;  // how labels follow their markers from frame to frame
  // The T-pose start (search_seconds of buffering: the first frames stream that much
  // later) and re-acquisition.
  LabelOptions label = [] {
    LabelOptions l;
    l.search_seconds = 0.5;
    return l;
  }();
  // "HOST:PORT" to stream labelled markers to over OSC/UDP; "" for none.
  std::string osc;
  // A frame index is reconstructed once every camera has delivered it, or once some
  // camera is this many frames ahead (a camera that dropped or lost the frame).
  int reorder_frames = 8;
  bool keep_points = true;  // keep every frame's labelled markers for markers()
  bool IsValid(std::string* error) const;
};

struct LiveSummary {
  int64_t frames_detected = 0;     // camera frames detected
  int64_t frames_reconstructed = 0;  // session frame indices reconstructed
  int64_t frames_incomplete = 0;   // of those, reconstructed without every camera's frame
  int64_t frames_late = 0;         // camera frames that came after their index was done
  int64_t points = 0;              // 3D points triangulated
  int64_t labelled = 0;            // labelled marker samples
  int64_t osc_bundles = 0;         // bundles sent
  int64_t osc_errors = 0;          // sends that failed
  double detect_seconds = 0;       // CPU time in detection, summed over threads
  double reconstruct_seconds = 0;  // correspondence + triangulation + labelling
  double latency_ms_median = 0;    // the recorder taking the frame to OSC send (host clock)
  double latency_ms_max = 0;
  LabelSummary start;              // the labelled start (T-pose fit)
  nlohmann::json ToJson() const;
};

class LivePipeline {
 public:
  // `rig` holds one camera per session camera, in session order (frame size checked
  // against it). Throws Error when the OSC address cannot be used.
  LivePipeline(const Rig& rig, double fps, const MarkerSet& ms, const Skeleton& skel,
               const LiveOptions& opt);
  ~LivePipeline();
  LivePipeline(const LivePipeline&) = delete;
  LivePipeline& operator=(const LivePipeline&) = delete;

  // The recorder's live callback: detects and queues. Thread-safe. Throws Error when a
  // frame does not match the rig's image size.
  void OnFrame(int camera, int64_t frame, const capture::Frame& f);
  // A callback for RecordOptions::live bound to this pipeline.
  std::function<void(int, int64_t, const capture::Frame&)> Callback();
  // Reconstructs what is still pending and stops the reconstruction thread. Call once
  // the recording has ended.
  void Finish();
  // Called on the reconstruction thread with every labelled frame, in frame order
  // (set before the first frame).
  std::function<void(const LabelledFrame&)> on_frame;

  // After Finish: the centroids of every frame (frame_count x cameras) and the labelled
  // trajectories (the marker set's labels; frames never reconstructed are gaps).
  Detections detections(int frame_count) const;
  MarkerTrajectories markers(int frame_count) const;
  LiveSummary summary() const;

 private:
  struct Pending {
    std::vector<std::vector<Centroid>> centroids;
    std::vector<char> have;
    int count = 0;
    uint64_t host_time_ns = 0;  // latest of the cameras' host times
    uint64_t received_ns = 0;   // latest of the times the recorder took them (real clock)
  };
  void ReconstructLoop();
  void Process(int64_t frame, Pending&& p);
  struct Times {
    uint64_t host_time_ns = 0, received_ns = 0;
  };
  void Send(const LabelledFrame& lf, Times t);

  Rig rig_;
  double fps_;
  MarkerSet ms_;
  LiveOptions opt_;
  int ncam_;
  LiveLabeller labeller_;

  mutable std::mutex mu_;  // pending_, ready_, detections_, counters below
  std::condition_variable cv_;
  std::map<int64_t, Pending> pending_;
  std::vector<std::pair<int64_t, Pending>> ready_;  // in frame order
  int64_t next_ = 0;       // frames below this index are done
  int64_t max_seen_ = -1;  // highest index any camera delivered
  bool finishing_ = false, stopped_ = false;
  std::vector<std::vector<std::vector<Centroid>>> det_;  // [frame][camera]
  LiveSummary sum_;
  std::atomic<int64_t> detect_ns_{0};

  // Reconstruction-thread state.
  FrameMatcher matcher_;
  PointTracker tracker_;  // seeds the matcher; a new one every kMatchRunFrames frames
  int64_t run_ = -1;      // the run of kMatchRunFrames the tracker is in
  std::vector<Eigen::Vector3d> predictions_;
  std::vector<LabelledFrame> frames_;
  std::map<int64_t, Times> host_times_;  // frames waiting in the labeller's buffer
  std::vector<double> latencies_ms_;
  void* osc_ = nullptr;  // lo_address
  std::thread thread_;
};

}  // namespace mocap
