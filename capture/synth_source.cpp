// Synthetic camera source: data-synth's performer and renderer behind CameraSource.
#include "capture/synth_source.h"

#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <thread>
#include <tuple>

#include "core/body_model.h"
#include "core/error.h"
#include "data-synth/performer.h"
#include "data-synth/render.h"
#include "data-synth/rig.h"

namespace mocap::capture {

namespace {

// Marker positions and body capsules of every frame of one performance, shared by all
// cameras of a recording (computing it per camera would repeat the same work).
struct Scene {
  std::vector<std::vector<Eigen::Vector3d>> markers;
  std::vector<std::vector<synth::WorldCapsule>> body;
};

std::shared_ptr<const Scene> GetScene(uint64_t seed, double fps, double seconds) {
  static std::mutex m;
  static std::map<std::tuple<uint64_t, double, double>, std::weak_ptr<const Scene>> cache;
  std::lock_guard<std::mutex> lock(m);
  auto key = std::make_tuple(seed, fps, seconds);
  if (auto s = cache[key].lock()) return s;
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  const auto capsules = BuiltinCapsules();
  synth::PerformanceOptions po;
  po.kind = "walk";
  po.seconds = seconds;
  po.fps = fps;
  po.seed = seed;
  std::string why;
  if (!po.IsValid(&why)) throw Error("synthetic camera: " + why);
  const Motion motion = synth::MakePerformance(skel, po);
  auto scene = std::make_shared<Scene>();
  for (int f = 0; f < motion.num_frames; ++f) {
    scene->markers.push_back(synth::MarkerPositions(skel, ms, motion.frame(f)));
    scene->body.push_back(synth::CapsulesInWorld(skel, capsules, motion.frame(f)));
  }
  if (scene->markers.empty()) throw Error("synthetic camera: empty performance");
  cache[key] = scene;
  return scene;
}

// The synthetic studio's cameras are genlocked: every source running at once shares one
// time base.
SharedTimeBase& Clock() {
  static SharedTimeBase c;
  return c;
}

class SynthSource : public CameraSource {
 public:
  SynthSource(const SynthSourceOptions& opt, Rig rig) : opt_(opt), rig_(std::move(rig)) {
    if (opt.camera < 0 || opt.camera >= rig_.size())
      throw Error("synth:" + std::to_string(opt.camera) + ": the rig '" + opt.rig + "' has " +
                  std::to_string(rig_.size()) + " cameras");
    cam_ = rig_.cameras[size_t(opt.camera)];
    roi_w_ = cam_.intrinsics.width;
    roi_h_ = cam_.intrinsics.height;
    info_.interface = "synthetic";
    info_.id = "synth:" + std::to_string(opt.camera);
    info_.serial = "SYNTH-" + std::to_string(opt.camera);
    info_.vendor = "mocap";
    info_.model = "synthetic " + opt.rig + " " + cam_.name;
    info_.address = opt.rig;
    info_.protocol = "synthetic";
  }

  CameraInfo info() const override { return info_; }
  std::vector<Feature> Features() override {
    return {{"Width", "integer", std::to_string(roi_w_), true},
            {"Height", "integer", std::to_string(roi_h_), true},
            {"OffsetX", "integer", std::to_string(roi_x_), true},
            {"OffsetY", "integer", std::to_string(roi_y_), true},
            {"PixelFormat", "enum", bits_ == 16 ? "Mono16" : "Mono8", true},
            {"AcquisitionFrameRate", "float", std::to_string(fps_), true},
            {"ExposureTime", "float", std::to_string(exposure_us_), true},
            {"Gain", "float", std::to_string(gain_db_), true},
            {"TriggerMode", "enum", trigger_ == TriggerMode::kSoftware ? "On" : "Off", true},
            {"TriggerSoftware", "command", "", true}};
  }
  // Exposure and gain scale the markers' brightness as on a real sensor (1000 us, 0 dB
  // give data-synth's defaults).
  void SetExposure(double us) override {
    if (!(us > 0)) throw Error(info_.id + ": exposure must be positive");
    exposure_us_ = us;
  }
  void SetGain(double db) override { gain_db_ = db; }
  void SetFrameRate(double fps) override {
    if (!(fps > 0 && fps <= 10000)) throw Error(info_.id + ": frame rate out of range");
    fps_ = fps;
  }
  double FrameRate() override { return fps_; }
  void SetRegion(int x, int y, int w, int h) override {
    if (x < 0 || y < 0 || w <= 0 || h <= 0 || x + w > cam_.intrinsics.width ||
        y + h > cam_.intrinsics.height)
      throw Error(info_.id + ": region outside the " + std::to_string(cam_.intrinsics.width) +
                  "x" + std::to_string(cam_.intrinsics.height) + " sensor");
    roi_x_ = x;
    roi_y_ = y;
    roi_w_ = w;
    roi_h_ = h;
  }
  void SetPixelFormat(const std::string& f) override {
    if (f == "Mono8") bits_ = 8;
    else if (f == "Mono16") bits_ = 16;
    else throw Error(info_.id + ": pixel format must be Mono8 or Mono16");
  }
  bool HasTrigger(TriggerMode m) override { return m != TriggerMode::kHardware; }
  void SetTrigger(TriggerMode m, const std::string&) override {
    if (m == TriggerMode::kHardware) throw Error(info_.id + ": no trigger input");
    trigger_ = m;
  }
  bool Paced() const override { return opt_.realtime || trigger_ == TriggerMode::kSoftware; }
  void SoftwareTrigger() override {
    std::lock_guard<std::mutex> lock(mu_);
    ++triggers_;
  }
  void Start() override {
    scene_ = GetScene(opt_.seed, fps_, opt_.seconds);
    ropt_ = synth::RenderOptions();
    ropt_.seed = opt_.seed;
    ropt_.peak *= exposure_us_ / 1000.0 * std::pow(10.0, gain_db_ / 20.0);
    if (running_) return;
    const SharedTimeBase::Start t0 = Clock().Join();
    start_ = t0.steady;
    start_host_ns_ = t0.host_ns;
    next_ = 0;
    running_ = true;
  }
  void Stop() override {
    if (!running_) return;
    running_ = false;
    Clock().Leave();
  }
  ~SynthSource() override { Stop(); }

  GrabStatus Grab(Frame* f, int timeout_ms, std::string*) override {
    if (!running_) return GrabStatus::kEnd;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    if (trigger_ == TriggerMode::kSoftware) {
      // One frame per trigger; wait for one.
      while (true) {
        {
          std::lock_guard<std::mutex> lock(mu_);
          if (triggers_ > 0) {
            --triggers_;
            break;
          }
        }
        if (std::chrono::steady_clock::now() >= deadline) return GrabStatus::kTimeout;
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      }
    } else if (opt_.realtime) {
      // Like a camera whose host is too slow: frames not taken in time are gone (their
      // ids are skipped, which the recorder counts).
      const double behind =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count() * fps_;
      if (behind > double(next_) + 1.0) next_ = int64_t(behind);
      const auto due = start_ + std::chrono::nanoseconds(int64_t(next_ * 1e9 / fps_));
      if (due > deadline) {
        std::this_thread::sleep_until(deadline);
        return GrabStatus::kTimeout;
      }
      std::this_thread::sleep_until(due);
    }
    Render(next_, &f->image);
    f->frame_id = next_;
    f->device_time_ns = uint64_t(std::llround(next_ * 1e9 / fps_));
    // Timestamped at the frame's nominal instant on the host clock (as a camera with a
    // synchronised clock would be), so rendering time does not look like sync error; when
    // triggered, at the trigger's arrival.
    f->host_time_ns = trigger_ == TriggerMode::kSoftware
                          ? HostNowNs()
                          : start_host_ns_ + uint64_t(std::llround(next_ * 1e9 / fps_));
    ++next_;
    return GrabStatus::kFrame;
  }

  // Frame k exactly as Grab delivers it (used by tests through RenderSynthFrame).
  void Render(int64_t k, Image* out) const {
    const size_t i = size_t(k % int64_t(scene_->markers.size()));
    const auto views = synth::ViewMarkers(cam_, scene_->markers[i], scene_->body[i], ropt_);
    const Image full = synth::RenderFrame(cam_, scene_->markers[i], views, ropt_, opt_.camera,
                                          int(k));
    Image img(roi_w_, roi_h_, bits_);
    for (int y = 0; y < roi_h_; ++y) {
      const uint8_t* s = full.row8(y + roi_y_) + roi_x_;
      if (bits_ == 8) {
        std::copy(s, s + roi_w_, img.row8(y));
      } else {
        uint16_t* d = img.row16(y);
        for (int x = 0; x < roi_w_; ++x) d[x] = uint16_t(s[x] * 257);  // full 16-bit range
      }
    }
    *out = std::move(img);
  }

 private:
  SynthSourceOptions opt_;
  Rig rig_;
  Camera cam_;
  CameraInfo info_;
  std::shared_ptr<const Scene> scene_;
  synth::RenderOptions ropt_;
  double fps_ = 120.0, exposure_us_ = 1000.0, gain_db_ = 0.0;
  int roi_x_ = 0, roi_y_ = 0, roi_w_ = 0, roi_h_ = 0, bits_ = 8;
  TriggerMode trigger_ = TriggerMode::kFreeRun;
  std::mutex mu_;
  int64_t triggers_ = 0;
  std::chrono::steady_clock::time_point start_;
  uint64_t start_host_ns_ = 0;
  int64_t next_ = 0;
  bool running_ = false;
};

}  // namespace

Rig SynthRig(const std::string& spec) { return synth::MakeStudioRig(synth::ParseRigSpec(spec)); }

std::unique_ptr<CameraSource> OpenSynthCamera(const SynthSourceOptions& opt) {
  return std::make_unique<SynthSource>(opt, SynthRig(opt.rig));
}

}  // namespace mocap::capture
