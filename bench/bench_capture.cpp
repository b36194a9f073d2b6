// Recording throughput: the whole recorder (capture threads, bounded queue, disk thread,
// checksummed frame store) against a plain sequential write() of the same bytes, in the
// same run. Frames come from an in-memory camera so that rendering or the network do not
// count. Set MOCAP_BENCH_DIR to put the files on the disk to be measured (default: the
// current folder). Counters: MB/s, frames/s and the ratio plain / recorder.
//
// Live mode: the highest frame rate at which 8 synthetic 1280x1024 cameras, paced on the
// real clock, are detected, reconstructed and labelled live with nothing dropped.
// Every figure comes with the load average of the machine while it was measured.
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <cstdlib>
#include <filesystem>

#include <cstdlib>
#include <thread>

#include "apps/pipeline/live.h"
#include "capture/crc32c.h"
#include "capture/frame_store.h"
#include "capture/recorder.h"
#include "capture/source.h"
#include "capture/synth_source.h"
#include "core/body_model.h"

namespace {

namespace fs = std::filesystem;
using namespace mocap;
using namespace mocap::capture;

constexpr int kWidth = 1280, kHeight = 1024;  // the studio cameras' sensor
constexpr int kCameras = 8;
constexpr int kFramesPerCamera = 60;
constexpr double kFps = 120;

std::string BenchDir(const std::string& tag) {
  const char* env = std::getenv("MOCAP_BENCH_DIR");
  const fs::path d = fs::path(env ? env : ".") / ("bench-capture-" + tag);
  fs::remove_all(d);
  fs::create_directories(d);
  return d.string();
}

Image TestFrame(int seed) {
  Image img(kWidth, kHeight, 8);
  uint32_t x = 2463534242u + uint32_t(seed);
  for (auto& b : img.data) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    b = uint8_t(x);
  }
  return img;
}

double LoadAverage() {
  double l[1] = {0};
  return getloadavg(l, 1) == 1 ? l[0] : -1;
}

// Cameras that hand out a prepared frame at once, on a shared virtual clock at kFps that
// runs as fast as the slowest of them takes frames (so no camera runs ahead of the
// others, as genlocked cameras do not) and as fast as the recorder writes: a camera is
// at most kAheadFrames ahead of the frames written. So the recorder runs flat out with
// a short queue, as at the highest rate it sustains, instead of filling its whole queue
// (memory that real cameras at a fixed rate never need).
constexpr int64_t kAheadFrames = 8;
struct VirtualClock {
  std::mutex mu;
  std::condition_variable cv;
  std::vector<int64_t> taken;  // frames each camera has taken
  int64_t written = 0;         // frames the recorder has written (all cameras)
  int64_t Slowest() const { return *std::min_element(taken.begin(), taken.end()); }
};

class MemoryCamera : public CameraSource {
 public:
  MemoryCamera(int index, const Image* frame, VirtualClock* clock)
      : index_(index), frame_(frame), clock_(clock) {}
  CameraInfo info() const override {
    CameraInfo i;
    i.interface = "memory";
    i.id = "memory:" + std::to_string(index_);
    return i;
  }
  std::vector<Feature> Features() override { return {}; }
  void SetExposure(double) override {}
  void SetGain(double) override {}
  void SetFrameRate(double) override {}
  double FrameRate() override { return kFps; }
  void SetRegion(int, int, int, int) override {}
  void SetPixelFormat(const std::string&) override {}
  void SetTrigger(TriggerMode, const std::string&) override {}
  bool HasTrigger(TriggerMode m) override { return m == TriggerMode::kFreeRun; }
  void SoftwareTrigger() override {}
  void Start() override {}
  void Stop() override {}
  GrabStatus Grab(Frame* f, int timeout_ms, std::string*) override {
    int64_t k;
    {
      std::unique_lock<std::mutex> lock(clock_->mu);
      k = clock_->taken[size_t(index_)];
      if (!clock_->cv.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] {
            return k <= clock_->Slowest() &&
                   k < clock_->written / int64_t(clock_->taken.size()) + kAheadFrames;
          }))
        return GrabStatus::kTimeout;
      ++clock_->taken[size_t(index_)];
    }
    clock_->cv.notify_all();
    f->image = *frame_;
    f->frame_id = k;
    f->device_time_ns = uint64_t(double(k) * 1e9 / kFps);
    f->host_time_ns = kEpoch + f->device_time_ns;
    return GrabStatus::kFrame;
  }

 private:
  static constexpr uint64_t kEpoch = 1700000000000000000ull;
  int index_;
  const Image* frame_;
  VirtualClock* clock_;
};

// Plain sequential write() of the same bytes, one write per frame, each frame from its
// own buffer (as recorded frames are: a single hot buffer would flatter the baseline).
double PlainWriteSeconds(const std::string& dir, const std::vector<Image>& frames) {
  const std::string p = dir + "/plain.bin";
  const auto t = std::chrono::steady_clock::now();
  const int fd = ::open(p.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  for (const Image& f : frames)
    if (::write(fd, f.data.data(), f.data.size()) != ssize_t(f.data.size())) std::abort();
  ::fdatasync(fd);
  ::close(fd);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  fs::remove(p);
  return s;
}

void BM_RecordVsPlainWrite(benchmark::State& state) {
  const Image frame = TestFrame(1);
  const int64_t frames = int64_t(kCameras) * kFramesPerCamera;
  const double mb = double(frames) * double(frame.data.size()) / 1e6;
  double rec_s = 0, plain_s = 0;
  int64_t lost = 0;
  const std::string dir = BenchDir("record");
  const std::vector<Image> copies(size_t(frames), frame);
  int64_t iteration = 0;
  for (auto _ : state) {
    // Alternate which of the two goes first, so that neither always meets the other's
    // write-back.
    const bool plain_first = iteration++ % 2 == 1;
    if (plain_first) plain_s += PlainWriteSeconds(dir, copies);
    VirtualClock clock;
    clock.taken.assign(kCameras, 0);
    std::vector<std::unique_ptr<CameraSource>> cams;
    for (int c = 0; c < kCameras; ++c)
      cams.push_back(std::make_unique<MemoryCamera>(c, &frame, &clock));
    RecordOptions o;
    o.fps = kFps;
    o.seconds = kFramesPerCamera / kFps;
    o.store.sync_interval_s = 0;  // flushed once at the end, like the plain write
    o.progress = [&](int64_t written, int64_t) {
      {
        std::lock_guard<std::mutex> lock(clock.mu);
        clock.written = written;
      }
      clock.cv.notify_all();
    };
    const std::string session = dir + "/take";
    fs::remove_all(session);
    const auto t = std::chrono::steady_clock::now();
    const RecordSummary s = Record(session, cams, o);
    rec_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    for (const auto& c : s.cameras) lost += c.missing;
    if (!plain_first) plain_s += PlainWriteSeconds(dir, copies);
  }
  fs::remove_all(dir);
  const double n = double(state.iterations());
  state.counters["record_MBps"] = mb * n / rec_s;
  state.counters["plain_MBps"] = mb * n / plain_s;
  state.counters["record_fps"] = double(frames) * n / rec_s;
  state.counters["ratio_record_over_plain"] = rec_s / plain_s;
  state.counters["frames_lost"] = double(lost);
  state.counters["load_avg"] = LoadAverage();
}
BENCHMARK(BM_RecordVsPlainWrite)->Unit(benchmark::kMillisecond)->Iterations(4)->UseRealTime();

// The store alone (no threads): Append against write() of the same frames.
void BM_StoreAppendVsPlainWrite(benchmark::State& state) {
  const Image frame = TestFrame(2);
  const int64_t frames = 400;
  const double mb = double(frames) * double(frame.data.size()) / 1e6;
  double store_s = 0, plain_s = 0;
  const std::string dir = BenchDir("store");
  const std::vector<Image> copies(size_t(frames), frame);
  for (auto _ : state) {
    fs::remove_all(dir + "/take");
    fs::create_directories(dir + "/take");
    const auto t = std::chrono::steady_clock::now();
    {
      StoreWriterOptions o;
      o.sync_interval_s = 0;
      FrameStoreWriter w(dir + "/take", {"cam0"}, o);
      FrameMeta m;
      for (int64_t i = 0; i < frames; ++i) {
        m.frame = int(i);
        w.Append(m, copies[size_t(i)]);
      }
      w.Close();
    }
    store_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    plain_s += PlainWriteSeconds(dir, copies);
  }
  fs::remove_all(dir);
  const double n = double(state.iterations());
  state.counters["store_MBps"] = mb * n / store_s;
  state.counters["plain_MBps"] = mb * n / plain_s;
  state.counters["ratio_store_over_plain"] = store_s / plain_s;
  state.counters["load_avg"] = LoadAverage();
}
BENCHMARK(BM_StoreAppendVsPlainWrite)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

// ---------------------------------------------------------------- live

// Cameras playing pre-rendered frames of the synthetic studio on the real clock (frame
// k due at start + k / fps, all cameras on one clock), forwards then backwards so that
// the markers move continuously. Like a camera's driver, each holds up to
// kDriverBuffers frames for a host that is late (Aravis here keeps 32); a frame older
// than that is lost (a gap the recorder counts).
constexpr int64_t kDriverBuffers = 8;
struct LiveClip {
  std::vector<std::vector<Image>> frames;  // [camera][k]
};

class PacedCamera : public CameraSource {
 public:
  PacedCamera(int index, const LiveClip* clip, double fps,
              std::chrono::steady_clock::time_point start, uint64_t start_ns)
      : index_(index), clip_(clip), fps_(fps), start_(start), start_ns_(start_ns) {}
  CameraInfo info() const override {
    CameraInfo i;
    i.interface = "memory";
    i.id = "paced:" + std::to_string(index_);
    return i;
  }
  std::vector<Feature> Features() override { return {}; }
  void SetExposure(double) override {}
  void SetGain(double) override {}
  void SetFrameRate(double) override {}
  double FrameRate() override { return fps_; }
  void SetRegion(int, int, int, int) override {}
  void SetPixelFormat(const std::string&) override {}
  void SetTrigger(TriggerMode, const std::string&) override {}
  bool HasTrigger(TriggerMode m) override { return m == TriggerMode::kFreeRun; }
  void SoftwareTrigger() override {}
  void Start() override {}
  void Stop() override {}
  GrabStatus Grab(Frame* f, int timeout_ms, std::string*) override {
    const auto now = std::chrono::steady_clock::now();
    const double behind = std::chrono::duration<double>(now - start_).count() * fps_;
    if (behind > double(next_ + kDriverBuffers)) next_ = int64_t(behind) - kDriverBuffers + 1;
    const auto due = start_ + std::chrono::nanoseconds(int64_t(double(next_) * 1e9 / fps_));
    if (due > now + std::chrono::milliseconds(timeout_ms)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
      return GrabStatus::kTimeout;
    }
    std::this_thread::sleep_until(due);
    const auto& clip = clip_->frames[size_t(index_)];
    const int64_t n = int64_t(clip.size()), period = 2 * (n - 1);
    const int64_t p = next_ % period;
    f->image = clip[size_t(p < n ? p : period - p)];  // copies into the recycled buffer
    f->frame_id = next_;
    f->device_time_ns = uint64_t(double(next_) * 1e9 / fps_);
    f->host_time_ns = start_ns_ + f->device_time_ns;
    ++next_;
    return GrabStatus::kFrame;
  }

 private:
  int index_;
  const LiveClip* clip_;
  double fps_;
  std::chrono::steady_clock::time_point start_;
  uint64_t start_ns_;
  int64_t next_ = 0;
};

constexpr char kLiveRig[] = "studio-8";   // 8 cameras, 1280x1024
constexpr int kClipFrames = 48;           // pre-rendered frames per camera (0.4 s at 120 fps)
constexpr double kLiveSeconds = 3.0;      // length of each trial
constexpr int kLiveThreads = 2;           // detection threads (the machine has 2 cores)
constexpr size_t kLiveQueueFrames = 64;   // 8 frames per camera

const LiveClip& Clip() {
  static LiveClip clip = [] {
    LiveClip c;
    for (int i = 0; i < 8; ++i) {
      SynthSourceOptions so;
      so.rig = kLiveRig;
      so.camera = i;
      so.realtime = false;
      auto cam = OpenSynthCamera(so);
      cam->SetFrameRate(120);
      cam->Start();
      c.frames.emplace_back();
      Frame f;
      for (int k = 0; k < kClipFrames; ++k) {
        if (cam->Grab(&f, 1000) != GrabStatus::kFrame) std::abort();
        c.frames.back().push_back(f.image);
      }
      cam->Stop();
    }
    return c;
  }();
  return clip;
}

struct LiveTrial {
  bool clean = false;  // nothing dropped anywhere
  int64_t dropped = 0, gaps = 0, incomplete = 0;
  LiveSummary live;
  double load = 0;
  std::string ended;
};

LiveTrial RunLive(double fps, const std::string& dir) {
  const LiveClip& clip = Clip();
  LiveTrial t;
  t.load = LoadAverage();
  const auto start = std::chrono::steady_clock::now() + std::chrono::milliseconds(50);
  const uint64_t start_ns = HostNowNs() + 50000000ull;
  std::vector<std::unique_ptr<CameraSource>> cams;
  for (int i = 0; i < 8; ++i) cams.push_back(std::make_unique<PacedCamera>(i, &clip, fps, start, start_ns));
  const Rig rig = SynthRig(kLiveRig);
  LiveOptions lo;
  LivePipeline live(rig, fps, BuiltinMarkerSet(), BuiltinSkeleton(), lo);
  RecordOptions o;
  o.fps = fps;
  o.seconds = kLiveSeconds;
  o.store_frames = false;
  o.live = live.Callback();
  o.live_threads = kLiveThreads;
  o.live_queue_frames = kLiveQueueFrames;
  const std::string session = dir + "/live-" + std::to_string(int(fps));
  fs::remove_all(session);
  const RecordSummary s = Record(session, cams, o);
  live.Finish();
  fs::remove_all(session);
  for (const auto& c : s.cameras) {
    if (std::getenv("MOCAP_BENCH_VERBOSE"))
      std::fprintf(stderr, "  %s: written %lld missing %lld live_dropped %lld gaps %lld dup %lld\n",
                   c.name.c_str(), (long long)c.written, (long long)c.missing,
                   (long long)c.live_dropped, (long long)c.device_gaps, (long long)c.duplicates);
    t.dropped += c.live_dropped + c.dropped_queue + c.missing;
    t.gaps += c.device_gaps;
  }
  t.live = live.summary();
  t.incomplete = t.live.frames_incomplete;
  t.ended = s.ended + (s.message.empty() ? "" : ": " + s.message);
  t.clean = s.ended == "complete" && t.dropped == 0 && t.gaps == 0 && t.incomplete == 0;
  t.load = 0.5 * (t.load + LoadAverage());
  return t;
}

// Steps the frame rate up until a trial drops something; the highest clean rate is the
// one sustained. Counters at that rate: CPU per camera frame in detection, per session
// frame in reconstruction, and the latency from a frame's timestamp to its OSC-ready
// labelled markers.
void BM_LiveSustainedFps(benchmark::State& state) {
  const std::string dir = BenchDir("live");
  Clip();
  double best = 0;
  LiveTrial at_best;
  double first_fail = 0;
  LiveTrial failed;
  for (auto _ : state) {
    for (double fps : {30.0, 60.0, 90.0, 120.0, 150.0, 180.0, 240.0}) {
      const LiveTrial t = RunLive(fps, dir);
      std::fprintf(stderr,
                   "live %3.0f fps: %s (missing or dropped %lld, gaps %lld, incomplete %lld; %s), "
                   "load %.1f\n",
                   fps, t.clean ? "clean" : "DROPS", (long long)t.dropped, (long long)t.gaps,
                   (long long)t.incomplete, t.ended.c_str(), t.load);
      if (!t.clean) {
        first_fail = fps;
        failed = t;
        break;
      }
      best = fps;
      at_best = t;
    }
  }
  fs::remove_all(dir);
  state.counters["sustained_fps"] = best;
  state.counters["first_failing_fps"] = first_fail;
  state.counters["load_avg"] = at_best.load;
  // CPU per frame from the best clean trial, else from the first one (to show what the
  // work costs even when the machine could not give it the time).
  if (at_best.live.frames_detected == 0) at_best = failed;
  if (at_best.live.frames_detected > 0) {
    state.counters["detect_ms_per_frame"] =
        1e3 * at_best.live.detect_seconds / double(at_best.live.frames_detected);
    state.counters["reconstruct_ms_per_frame"] =
        1e3 * at_best.live.reconstruct_seconds / double(std::max<int64_t>(1, at_best.live.frames_reconstructed));
    state.counters["latency_ms_median"] = at_best.live.latency_ms_median;
    state.counters["latency_ms_max"] = at_best.live.latency_ms_max;
    state.counters["labelled_per_frame"] =
        double(at_best.live.labelled) / double(std::max<int64_t>(1, at_best.live.frames_reconstructed));
  }
  state.counters["fail_dropped"] = double(failed.dropped + failed.gaps);
}
BENCHMARK(BM_LiveSustainedFps)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

void BM_Crc32c(benchmark::State& state) {
  const Image frame = TestFrame(3);
  for (auto _ : state) benchmark::DoNotOptimize(Crc32c(frame.data.data(), frame.data.size()));
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(frame.data.size()));
}
BENCHMARK(BM_Crc32c);

}  // namespace

BENCHMARK_MAIN();
