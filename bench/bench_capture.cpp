// Recording throughput: the whole recorder (capture threads, bounded queue, disk thread,
// checksummed frame store) against a plain sequential write() of the same bytes, in the
// same run. Frames come from an in-memory camera so that rendering or the network do not
// count. Set MOCAP_BENCH_DIR to put the files on the disk to be measured (default: the
// current folder). Counters: MB/s, frames/s and the ratio plain / recorder.
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <cstdlib>
#include <filesystem>

#include "capture/crc32c.h"
#include "capture/frame_store.h"
#include "capture/recorder.h"
#include "capture/source.h"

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

// Cameras that hand out a prepared frame at once, on a shared virtual clock at kFps that
// runs as fast as the slowest of them takes frames (so no camera runs ahead of the
// others, as genlocked cameras do not).
struct VirtualClock {
  std::mutex mu;
  std::condition_variable cv;
  std::vector<int64_t> taken;  // frames each camera has taken
  int64_t Slowest() const { return *std::min_element(taken.begin(), taken.end()); }
};

class MemoryCamera : public CameraSource {
 public:
  MemoryCamera(int index, const Image* frame, VirtualClock* clock)
      : index_(index), frame_(frame), clock_(clock) {}
  CameraInfo info() const override { return {"memory", "memory:" + std::to_string(index_)}; }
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
      if (!clock_->cv.wait_for(lock, std::chrono::milliseconds(timeout_ms),
                               [&] { return k <= clock_->Slowest(); }))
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
  for (auto _ : state) {
    VirtualClock clock;
    clock.taken.assign(kCameras, 0);
    std::vector<std::unique_ptr<CameraSource>> cams;
    for (int c = 0; c < kCameras; ++c)
      cams.push_back(std::make_unique<MemoryCamera>(c, &frame, &clock));
    RecordOptions o;
    o.fps = kFps;
    o.seconds = kFramesPerCamera / kFps;
    o.store.sync_interval_s = 0;  // flushed once at the end, like the plain write
    const std::string session = dir + "/take";
    fs::remove_all(session);
    const auto t = std::chrono::steady_clock::now();
    const RecordSummary s = Record(session, cams, o);
    rec_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    for (const auto& c : s.cameras) lost += c.missing;
    plain_s += PlainWriteSeconds(dir, copies);
  }
  fs::remove_all(dir);
  const double n = double(state.iterations());
  state.counters["record_MBps"] = mb * n / rec_s;
  state.counters["plain_MBps"] = mb * n / plain_s;
  state.counters["record_fps"] = double(frames) * n / rec_s;
  state.counters["ratio_record_over_plain"] = rec_s / plain_s;
  state.counters["frames_lost"] = double(lost);
}
BENCHMARK(BM_RecordVsPlainWrite)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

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
}
BENCHMARK(BM_StoreAppendVsPlainWrite)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

void BM_Crc32c(benchmark::State& state) {
  const Image frame = TestFrame(3);
  for (auto _ : state) benchmark::DoNotOptimize(Crc32c(frame.data.data(), frame.data.size()));
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(frame.data.size()));
}
BENCHMARK(BM_Crc32c);

}  // namespace

BENCHMARK_MAIN();
