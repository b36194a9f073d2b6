// Replay of a recorded session through CameraSource.
#include "capture/replay_source.h"

#include <chrono>
#include <cmath>
#include <thread>

#include "capture/session_frames.h"
#include "core/error.h"
#include "formats/json_text.h"

namespace mocap::capture {

namespace {

// Replays running at once share one time base: a frame without a recorded host time
// (PNG/PGM frames) is stamped at its index's instant on it, so that frame k of every
// camera has one timestamp however fast each is read.
SharedTimeBase& SharedClock() {
  static SharedTimeBase c;
  return c;
}

class ReplaySource : public CameraSource {
 public:
  ReplaySource(const std::string& dir, const std::string& camera, bool realtime)
      : frames_(dir), realtime_(realtime) {
    for (size_t i = 0; i < frames_.cameras().size(); ++i)
      if (frames_.cameras()[i] == camera) cam_ = int(i);
    if (cam_ < 0) throw Error(dir + ": no camera named '" + camera + "' in session.json");
    fps_ = recorded_fps_ = frames_.info().fps;
    info_.interface = "replay";
    info_.id = "replay:" + dir + ":" + camera;
    info_.address = dir;
    info_.model = "recorded " + camera;
    info_.protocol = "session";
    auto cap = frames_.info().extra.find("capture");
    if (cap != frames_.info().extra.end() && cap->contains("cameras")) {
      for (const auto& c : (*cap)["cameras"])
        if (StringOr(c, "name") == camera) info_.serial = StringOr(c, "serial");
    }
  }
  CameraInfo info() const override { return info_; }
  std::vector<Feature> Features() override {
    return {{"AcquisitionFrameRate", "float", std::to_string(fps_), false},
            {"FrameCount", "integer", std::to_string(frames_.frame_count()), false}};
  }
  void SetExposure(double) override { throw Error(info_.id + ": a recording has fixed exposure"); }
  void SetGain(double) override { throw Error(info_.id + ": a recording has fixed gain"); }
  void SetFrameRate(double fps) override {
    if (!(fps > 0)) throw Error(info_.id + ": frame rate must be positive");
    fps_ = fps;  // changes the playback pace only
  }
  double FrameRate() override { return fps_; }
  void SetRegion(int, int, int, int) override {
    throw Error(info_.id + ": a recording has a fixed region");
  }
  void SetPixelFormat(const std::string&) override {
    throw Error(info_.id + ": a recording has a fixed pixel format");
  }
  // Unless real time, a replay delivers each frame as soon as it is asked for: the
  // recorder then holds it once warm, as an unpaced synthetic camera, so that it keeps
  // step with the other cameras.
  bool Paced() const override { return realtime_; }
  bool HasTrigger(TriggerMode m) override { return m == TriggerMode::kFreeRun; }
  void SetTrigger(TriggerMode m, const std::string&) override {
    if (m != TriggerMode::kFreeRun) throw Error(info_.id + ": a recording cannot be triggered");
  }
  void SoftwareTrigger() override {}
  void Start() override {
    if (!running_) start_host_ns_ = SharedClock().Join().host_ns;
    next_ = 0;
    start_ = std::chrono::steady_clock::now();
    running_ = true;
  }
  void Stop() override {
    if (!running_) return;
    running_ = false;
    SharedClock().Leave();
  }
  ~ReplaySource() override { Stop(); }
  GrabStatus Grab(Frame* f, int timeout_ms, std::string* error) override {
    if (!running_) return GrabStatus::kEnd;
    // Frames the recording lacks (dropped) are skipped; their ids show the gap.
    while (next_ < frames_.frame_count() && !frames_.Has(cam_, next_)) ++next_;
    if (next_ >= frames_.frame_count()) return GrabStatus::kEnd;
    if (realtime_) {
      const auto due = start_ + std::chrono::nanoseconds(int64_t(next_ * 1e9 / fps_));
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
      if (due > deadline) {
        std::this_thread::sleep_until(deadline);
        return GrabStatus::kTimeout;
      }
      std::this_thread::sleep_until(due);
    }
    FrameMeta m;
    try {
      f->image = frames_.Read(cam_, next_, &m);
    } catch (const Error& e) {
      if (error) *error = e.what();
      ++next_;
      return GrabStatus::kError;
    }
    // PNG frames carry no timestamps: the nominal time of their index stands in.
    f->frame_id = m.frame_id;
    f->device_time_ns = m.device_time_ns ? Paced(m.device_time_ns, &device_ref_) : uint64_t(next_ * 1e9 / fps_);
    f->host_time_ns = m.host_time_ns ? Paced(m.host_time_ns, &HostRef())
                                     : start_host_ns_ + uint64_t(std::llround(next_ * 1e9 / fps_));
    ++next_;
    return GrabStatus::kFrame;
  }

 private:
  // A recorded time at the playback pace: its distance from `ref` (set by the first time
  // given, when unset) scaled by the recorded rate over the playback rate. Unchanged at
  // the recorded rate.
  uint64_t Paced(uint64_t t, uint64_t* ref) const {
    if (fps_ == recorded_fps_ || !(recorded_fps_ > 0)) return t;
    if (*ref == 0) *ref = t;
    const double d = (double(int64_t(t - *ref))) * (recorded_fps_ / fps_);
    return uint64_t(int64_t(*ref) + std::llround(d));
  }
  // The host times of every camera of the session are paced about one instant, the
  // recorded host time of the first frame of its first camera that has one, so that
  // simultaneous frames stay simultaneous.
  uint64_t& HostRef() {
    if (host_ref_ == 0) {
      for (int c = 0; c < int(frames_.cameras().size()) && host_ref_ == 0; ++c)
        for (int k = 0; k < frames_.frame_count(); ++k) {
          if (!frames_.Has(c, k)) continue;
          FrameMeta m;
          try {
            frames_.Read(c, k, &m);
          } catch (const Error&) {
            continue;
          }
          host_ref_ = m.host_time_ns;
          break;
        }
    }
    return host_ref_;
  }

  SessionFrames frames_;
  bool realtime_;
  int cam_ = -1;
  double fps_ = 0, recorded_fps_ = 0;
  uint64_t device_ref_ = 0, host_ref_ = 0, start_host_ns_ = 0;
  CameraInfo info_;
  int next_ = 0;
  std::chrono::steady_clock::time_point start_;
  bool running_ = false;
};

}  // namespace

std::unique_ptr<CameraSource> OpenReplayCamera(const std::string& dir, const std::string& camera,
                                               bool realtime) {
  return std::make_unique<ReplaySource>(dir, camera, realtime);
}

}  // namespace mocap::capture
