// Frame matching across cameras by timestamp. Frame index k of a session is the instant
// t0 + k / fps on the host clock, t0 being the first frame of the recording. Each
// camera's frames are placed relative to its previous frame (so that a camera running
// half a period out of phase does not alternate between two indices): by the camera's
// own clock when it has one (device timestamps do not jitter with the host's load, so a
// frame that reaches the host late still lands on its index), by the host clock
// otherwise or when the two disagree by more than `kMaxHostLagS`. Triggered cameras
// answer each trigger with one frame, in order, after a latency that may vary from
// frame to frame: their frame counter places them, the counter's step being the
// triggers answered, while that stays within `kMaxCountLagPeriods` of the host clock's
// index (a trigger the camera missed puts the host a period ahead, and the host clock
// then rules). Every frame
// farther than the tolerance from its index's instant is flagged out of sync. Two
// frames of one camera falling on one index make the later one a duplicate.
// AnalyzeSync then says, once the frames are placed, which of them are out of sync with
// the other cameras' frames of the same index.
#pragma once
#include <cstdint>
#include <mutex>
#include <vector>

namespace mocap::capture {

class FrameMatcher {
 public:
  // `triggered`: every camera takes a frame per trigger (software or hardware), one
  // trigger per period.
  FrameMatcher(int cameras, double fps, double tolerance_s, bool triggered = false);

  struct Match {
    int64_t frame = -1;      // the session frame index (negative: before the recording)
    double deviation_s = 0;  // frame time minus its index's instant
    bool out_of_sync = false;
    bool duplicate = false;  // this camera already has a frame at this index
  };
  // Sets the instant of frame 0 (host clock). Without it the first frame assigned sets it.
  void SetStart(uint64_t t0_ns);
  // Thread-safe; call in each camera's arrival order. `device_time_ns` is the camera's
  // own timestamp in nanoseconds (0: none); `frame_id` its frame counter (negative:
  // none), followed only when triggered.
  Match Assign(int camera, uint64_t time_ns, uint64_t device_time_ns = 0, int64_t frame_id = -1);

  // A camera's clock is followed while the index it gives stays within this of the
  // host clock's (a frame may reach the host this late); beyond it the host clock rules.
  static constexpr double kMaxHostLagS = 0.25;
  // A triggered camera's counter is followed while the index it gives is within this
  // many periods of the host clock's: its trigger latency may vary by up to that much,
  // and a missed trigger puts the host clock a whole period ahead.
  static constexpr double kMaxCountLagPeriods = 0.75;

  double period_s() const { return period_; }
  double tolerance_s() const { return tol_; }

 private:
  std::mutex mu_;
  double period_, tol_;
  bool triggered_;
  bool have_t0_ = false;
  uint64_t t0_ = 0;
  struct Cam {
    bool any = false;
    uint64_t last_t = 0;
    uint64_t last_device = 0;
    int64_t last_id = -1;
    int64_t last_frame = 0;
  };
  std::vector<Cam> cams_;
};

// Out-of-sync figures of a recording. times[c][k] is camera c's host timestamp of frame
// k (0: no frame). A frame is out of sync when it is farther than `tolerance_s` from the
// median of the other cameras' frames of its index; frames no other camera has are not
// judged.
struct SyncStats {
  std::vector<int64_t> out_of_sync;     // per camera
  std::vector<double> max_deviation_ms; // per camera, from the others' median
};
SyncStats AnalyzeSync(const std::vector<std::vector<uint64_t>>& times, double tolerance_s);

}  // namespace mocap::capture
