// Recording synthetic cameras: an 8-camera record and replay is bit-identical; faults
// (a camera that stops, a full disk, a slow live consumer) end or degrade the recording
// as documented, with every loss counted.
#include <sys/mount.h>
#include <unistd.h>

#include <filesystem>
#include <map>
#include <mutex>
#include <thread>

#include "capture/crc32c.h"
#include "capture/recorder.h"
#include "capture/replay_source.h"
#include "capture/session_frames.h"
#include "capture/source.h"
#include "capture/synth_source.h"
#include "formats/image_io.h"
#include "formats/session.h"
#include "process_util.h"
#include "test_util.h"

namespace mocap::capture {
namespace {

namespace fs = std::filesystem;
using mocap::testing::TempDir;

constexpr char kRig8[] = "ring:8:320x256";
constexpr double kSynthFps = 60;

std::vector<std::unique_ptr<CameraSource>> SynthCameras(int n, bool realtime, const char* rig = kRig8) {
  OpenOptions oo;
  oo.synth_rig = rig;
  oo.synth_realtime = realtime;
  oo.synth_seconds = 2;
  std::vector<std::unique_ptr<CameraSource>> cams;
  for (int i = 0; i < n; ++i) cams.push_back(OpenCamera("synth:" + std::to_string(i), oo));
  return cams;
}

TEST(RecordSynth, EightCamerasRecordAndReplayBitIdentical) {
  TempDir d("rec8");
  const std::string session = d / "take";
  auto cams = SynthCameras(8, /*realtime=*/false);
  RecordOptions o;
  o.fps = kSynthFps;
  o.seconds = 0.5;
  // The live tap sees exactly what goes to the disk queue: keep a checksum of each frame.
  std::mutex mu;
  std::map<std::pair<int, int64_t>, std::pair<uint32_t, int64_t>> seen;
  o.live = [&](int cam, int64_t frame, const Frame& f) {
    std::lock_guard<std::mutex> lock(mu);
    seen[{cam, frame}] = {Crc32c(f.image.data.data(), f.image.data.size()), f.frame_id};
  };
  o.live_queue_frames = 1000;
  const RecordSummary s = Record(session, cams, o);
  ASSERT_EQ(s.ended, "complete") << s.message;
  const int frames = int(std::llround(o.seconds * o.fps));
  ASSERT_EQ(s.frame_count, frames);
  for (const CameraReport& c : s.cameras) {
    EXPECT_EQ(c.status, "ok") << c.name;
    EXPECT_EQ(c.written, frames) << c.name;
    EXPECT_EQ(c.missing + c.dropped_queue + c.duplicates + c.out_of_sync + c.device_gaps, 0)
        << c.name;
  }
  const SessionInfo info = ReadSessionInfo(session);
  EXPECT_EQ(info.frame_count, frames);
  EXPECT_EQ(info.cameras.size(), 8u);
  EXPECT_EQ(info.extra["capture"]["state"], "complete");
  ASSERT_EQ(seen.size(), size_t(8 * frames));

  // Replay every camera and compare with what was recorded and with a fresh rendering.
  for (int c = 0; c < 8; ++c) {
    auto replay = OpenReplayCamera(session, info.cameras[size_t(c)]);
    SynthSourceOptions so;
    so.rig = kRig8;
    so.camera = c;
    so.seconds = 2;
    so.realtime = false;
    auto fresh = OpenSynthCamera(so);
    fresh->SetFrameRate(kSynthFps);
    replay->Start();
    fresh->Start();
    Frame rf, ff;
    int64_t next_fresh = -1;
    for (int k = 0; k < frames; ++k) {
      ASSERT_EQ(replay->Grab(&rf, 1000), GrabStatus::kFrame) << c << " " << k;
      const auto it = seen.find({c, k});
      ASSERT_NE(it, seen.end());
      EXPECT_EQ(Crc32c(rf.image.data.data(), rf.image.data.size()), it->second.first);
      EXPECT_EQ(rf.frame_id, it->second.second);
      // The synthetic camera renders frame id N the same way every time.
      while (next_fresh < rf.frame_id) {
        ASSERT_EQ(fresh->Grab(&ff, 1000), GrabStatus::kFrame);
        next_fresh = ff.frame_id;
      }
      ASSERT_EQ(ff.image.data, rf.image.data) << "camera " << c << " frame " << k;
    }
    EXPECT_EQ(replay->Grab(&rf, 10), GrabStatus::kEnd);
  }
}

// A camera that stops answering once it has delivered frame id `last_id`.
class StallingSource : public CameraSource {
 public:
  StallingSource(std::unique_ptr<CameraSource> inner, int64_t last_id)
      : inner_(std::move(inner)), last_id_(last_id) {}
  CameraInfo info() const override { return inner_->info(); }
  std::vector<Feature> Features() override { return inner_->Features(); }
  void SetExposure(double v) override { inner_->SetExposure(v); }
  void SetGain(double v) override { inner_->SetGain(v); }
  void SetFrameRate(double v) override { inner_->SetFrameRate(v); }
  double FrameRate() override { return inner_->FrameRate(); }
  void SetRegion(int x, int y, int w, int h) override { inner_->SetRegion(x, y, w, h); }
  void SetPixelFormat(const std::string& f) override { inner_->SetPixelFormat(f); }
  void SetTrigger(TriggerMode m, const std::string& l) override { inner_->SetTrigger(m, l); }
  bool HasTrigger(TriggerMode m) override { return inner_->HasTrigger(m); }
  void SoftwareTrigger() override { inner_->SoftwareTrigger(); }
  void Start() override { inner_->Start(); }
  void Stop() override { inner_->Stop(); }
  GrabStatus Grab(Frame* f, int timeout_ms, std::string* e) override {
    if (stopped_) {
      usleep(useconds_t(timeout_ms) * 1000);
      return GrabStatus::kTimeout;
    }
    const GrabStatus g = inner_->Grab(f, timeout_ms, e);
    if (g == GrabStatus::kFrame && f->frame_id >= last_id_) stopped_ = true;
    return g;
  }

 private:
  std::unique_ptr<CameraSource> inner_;
  int64_t last_id_;
  bool stopped_ = false;
};

// A recorded session recorded again from its replay, at its own rate, twice it and half
// it: each replayed camera is held once warm (it plays as fast as asked for), so every
// frame the recording asks for is there, in order, none missing, doubled or out of sync;
// its timestamps are paced at the new rate.
TEST(RecordSynth, AReplayIsRecordedWholeAtAnyFrameRate) {
  TempDir d("replay-rate");
  const std::string take = d / "take";
  {
    auto cams = SynthCameras(3, /*realtime=*/false);
    RecordOptions o;
    o.fps = 30;
    o.seconds = 1;
    ASSERT_EQ(Record(take, cams, o).ended, "complete");
  }
  const SessionInfo recorded = ReadSessionInfo(take);
  for (const double fps : {30.0, 60.0, 15.0}) {
    SCOPED_TRACE(fps);
    const std::string again = d / ("again-" + std::to_string(int(fps)));
    std::vector<std::unique_ptr<CameraSource>> cams;
    for (const std::string& c : recorded.cameras) cams.push_back(OpenReplayCamera(take, c, /*realtime=*/false));
    RecordOptions o;
    o.fps = fps;
    o.seconds = 20 / fps;  // 20 frames of the 30 recorded, whatever the rate
    const RecordSummary s = Record(again, cams, o);
    ASSERT_EQ(s.ended, "complete") << s.message;
    ASSERT_EQ(s.frame_count, 20);
    for (const CameraReport& c : s.cameras) {
      EXPECT_EQ(c.status, "ok") << c.name;
      EXPECT_EQ(c.written, 20) << c.name;
      EXPECT_EQ(c.missing + c.duplicates + c.out_of_sync + c.device_gaps, 0) << c.name;
    }
    // Consecutive recorded frames, the same ones for every camera, at the new pace.
    const SessionFrames frames(again);
    for (int c = 0; c < int(recorded.cameras.size()); ++c) {
      FrameMeta first, m, prev;
      frames.Read(c, 0, &first);
      for (int k = 0; k < 20; ++k) {
        frames.Read(c, k, &m);
        EXPECT_EQ(m.frame_id, first.frame_id + k) << c << " " << k;
        if (k > 0) {
          EXPECT_NEAR(double(m.device_time_ns - prev.device_time_ns) * 1e-9, 1 / fps, 1e-6) << c << " " << k;
        }
        prev = m;
      }
      FrameMeta cam0;
      frames.Read(0, 0, &cam0);
      EXPECT_EQ(first.frame_id, cam0.frame_id) << c;
    }
  }
}

// The same from PNG frames, which carry no timestamps: replays stamp them at their
// index's instant on one time base, so however fast each camera is read its frames keep
// their places (before, stamped on arrival, about half were missing or misplaced).
TEST(RecordSynth, APngSessionReplayIsRecordedWholeAtAnyFrameRate) {
  TempDir d("replay-png");
  const std::string take = d / "take";
  SessionInfo info;
  info.fps = 120;
  info.frame_count = 40;
  info.cameras = {"cam0", "cam1", "cam2"};
  fs::create_directories(take);
  WriteSessionInfo(take, info);
  for (const std::string& c : info.cameras)
    for (int k = 0; k < info.frame_count; ++k) {
      fs::create_directories(fs::path(FramePath(take, c, k, "png")).parent_path());
      Image img(16, 8, 8);
      std::fill(img.data.begin(), img.data.end(), uint8_t(k));  // the frame's index, as grey
      WriteImage(FramePath(take, c, k, "png"), img);
    }
  for (const double fps : {120.0, 47.0, 10.0}) {
    SCOPED_TRACE(fps);
    const std::string again = d / ("again-" + std::to_string(int(fps)));
    std::vector<std::unique_ptr<CameraSource>> cams;
    for (const std::string& c : info.cameras) cams.push_back(OpenReplayCamera(take, c, /*realtime=*/false));
    RecordOptions o;
    o.fps = fps;
    o.seconds = 30 / fps;
    const RecordSummary s = Record(again, cams, o);
    ASSERT_EQ(s.ended, "complete") << s.message;
    for (const CameraReport& c : s.cameras) {
      EXPECT_EQ(c.written, 30) << c.name;
      EXPECT_EQ(c.missing + c.duplicates + c.out_of_sync, 0) << c.name;
    }
    const SessionFrames frames(again);
    for (int c = 0; c < 3; ++c) {
      const int first = frames.Read(0, 0).data[0];
      for (int k = 0; k < 30; ++k) EXPECT_EQ(frames.Read(c, k).data[0], first + k) << c << " " << k;
    }
  }
}

TEST(RecordSynth, CameraThatStopsIsReportedAndTheOthersGoOn) {
  TempDir d("rec-stall");
  const std::string session = d / "take";
  auto cams = SynthCameras(3, /*realtime=*/true, "ring:3:160x128");
  cams[1] = std::make_unique<StallingSource>(std::move(cams[1]), 29);
  RecordOptions o;
  o.fps = 50;
  o.seconds = 1.5;
  o.stall_timeout_s = 0.4;
  const RecordSummary s = Record(session, cams, o);
  ASSERT_EQ(s.ended, "complete") << s.message;
  EXPECT_EQ(s.frame_count, 75);
  EXPECT_EQ(s.cameras[0].status, "ok");
  EXPECT_EQ(s.cameras[2].status, "ok");
  EXPECT_EQ(s.cameras[1].status, "lost");
  EXPECT_NE(s.cameras[1].message.find("stopped answering"), std::string::npos);
  // Every frame it delivered in the recording is there, up to its last (id 29).
  {
    FrameStoreReader store(session);
    std::vector<int64_t> ids;
    for (const StoreEntry& e : store.entries())
      if (e.meta.camera == 1) ids.push_back(e.meta.frame_id);
    ASSERT_FALSE(ids.empty());
    EXPECT_EQ(ids.back(), 29);
    for (size_t i = 1; i < ids.size(); ++i) EXPECT_EQ(ids[i], ids[i - 1] + 1);
    EXPECT_EQ(int64_t(ids.size()), s.cameras[1].written);
    EXPECT_GT(s.cameras[1].written, 15);
  }
  EXPECT_EQ(s.cameras[1].missing, 75 - s.cameras[1].written);
  for (int c : {0, 2}) {
    EXPECT_EQ(s.cameras[size_t(c)].written + s.cameras[size_t(c)].device_gaps, 75);
  }
  const SessionInfo info = ReadSessionInfo(session);
  EXPECT_EQ(info.extra["capture"]["cameras"][1]["status"], "lost");
  SessionFrames frames(session);
  int have = 0;
  for (int k = 0; k < frames.frame_count(); ++k) have += frames.Has(0, k);
  EXPECT_EQ(have, s.cameras[0].written);
}

// A 100 fps take whose live consumer spends `sleep_us` on each frame, behind a live
// queue of 2 frames; `got` counts the frames it was given.
RecordOptions SlowLiveTake(double seconds, int sleep_us, std::atomic<int>* got) {
  RecordOptions o;
  o.fps = 100;
  o.seconds = seconds;
  o.live_queue_frames = 2;
  o.live = [sleep_us, got](int, int64_t, const Frame&) {
    usleep(useconds_t(sleep_us));
    ++*got;
  };
  return o;
}

TEST(RecordSynth, SlowLiveConsumerDropsAreCountedAndTheRecordingIsWhole) {
  TempDir d("rec-live");
  auto cams = SynthCameras(2, /*realtime=*/true, "ring:2:160x128");
  std::atomic<int> got{0};
  const RecordOptions o = SlowLiveTake(0.5, 30000, &got);  // far slower than 200 frames/s
  const RecordSummary s = Record(d / "take", cams, o);
  ASSERT_EQ(s.ended, "complete");
  int64_t live_dropped = 0;
  for (const CameraReport& c : s.cameras) {
    live_dropped += c.live_dropped;
    EXPECT_EQ(c.written + c.device_gaps, 50) << c.name;
    EXPECT_EQ(c.dropped_queue, 0);
  }
  EXPECT_GT(live_dropped, 0);
  EXPECT_EQ(got + live_dropped, 100 - s.cameras[0].device_gaps - s.cameras[1].device_gaps);
}

// The same slow consumer behind cameras on a virtual clock (unpaced): they wait for the
// live path instead of having their frames refused, so it is given every frame.
TEST(RecordSynth, SlowLiveConsumerBehindUnpacedCamerasIsGivenEveryFrame) {
  TempDir d("rec-live-unpaced");
  auto cams = SynthCameras(2, /*realtime=*/false, "ring:2:160x128");
  std::atomic<int> got{0};
  const RecordOptions o = SlowLiveTake(0.2, 5000, &got);
  const RecordSummary s = Record(d / "take", cams, o);
  ASSERT_EQ(s.ended, "complete") << s.message;
  for (const CameraReport& c : s.cameras) {
    EXPECT_EQ(c.written, 20) << c.name;
    EXPECT_EQ(c.live_dropped, 0) << c.name;
  }
  EXPECT_EQ(got, 40);
}

// Interrupted (Ctrl-C) while recording cameras on a virtual clock: each runs on to the
// furthest index any has written, so every camera ends on the same frame, none missing
// (before, the tail was ragged: 82, 74 and 77 frames, the gaps counted missing).
TEST(RecordSynth, AnInterruptedTakeOfUnpacedCamerasEndsOnOneFrame) {
  for (int run = 0; run < 3; ++run) {
    SCOPED_TRACE(run);
    TempDir d("rec-interrupt");
    auto cams = SynthCameras(3, /*realtime=*/false, "ring:3:160x128");
    RecordOptions o;
    o.fps = 100;
    o.seconds = 60;
    std::atomic<bool> stop{false};
    o.stop = &stop;
    std::thread interrupt([&] {
      std::this_thread::sleep_for(std::chrono::milliseconds(300 + 100 * run));
      stop = true;
    });
    const RecordSummary s = Record(d / "take", cams, o);
    interrupt.join();
    ASSERT_GT(s.frame_count, 0);
    ASSERT_LT(s.frame_count, 6000);
    for (const CameraReport& c : s.cameras) {
      EXPECT_EQ(c.written, s.frame_count) << c.name;
      EXPECT_EQ(c.missing, 0) << c.name;
    }
  }
}

TEST(RecordSynth, FullDiskEndsTheRecordingWithASession) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to mount a small tmpfs";
  TempDir d("rec-full");
  const std::string mnt = d / "mnt";
  fs::create_directories(mnt);
  if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=4m") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here";
  struct Unmount {
    std::string p;
    ~Unmount() { ::umount2(p.c_str(), MNT_DETACH); }
  } unmount{mnt};
  auto cams = SynthCameras(2, /*realtime=*/false, "ring:2:320x256");
  RecordOptions o;
  o.fps = 60;
  o.seconds = 5;  // 600 frames of 80 kB: far more than 4 MB
  const RecordSummary s = Record(mnt + "/take", cams, o);
  EXPECT_EQ(s.ended, "disk-full");
  EXPECT_TRUE(s.disk_full);
  EXPECT_NE(s.message.find("disk full"), std::string::npos) << s.message;
  const SessionInfo info = ReadSessionInfo(mnt + "/take");
  EXPECT_EQ(info.extra["capture"]["state"], "disk-full");
  EXPECT_EQ(info.frame_count, s.frame_count);
  EXPECT_GT(s.frame_count, 5);
  SessionFrames frames(mnt + "/take");
  int64_t readable = 0;
  for (int c = 0; c < 2; ++c)
    for (int k = 0; k < frames.frame_count(); ++k)
      if (frames.Has(c, k)) {
        EXPECT_FALSE(frames.Read(c, k).empty());
        ++readable;
      }
  EXPECT_EQ(readable, s.cameras[0].written + s.cameras[1].written);
  EXPECT_GT(s.cameras[0].dropped_disk + s.cameras[1].dropped_disk, 0);
}

TEST(RecordSynth, ARecordedStoreIsDetectedWithoutPngFrames) {
  // The store is the session's only copy of its frames: `mocap detect` reads it.
  TempDir d("rec-detect");
  auto cams = SynthCameras(2, false, "ring:2:320x256");
  RecordOptions o;
  o.seconds = 0.1;
  o.fps = 60;
  ASSERT_EQ(Record(d / "take", cams, o).ended, "complete");
  ASSERT_FALSE(fs::exists(fs::path(d / "take") / "frames"));
  const mocap::testing::CommandResult r = mocap::testing::RunShell(std::string(MOCAP_CLI) + " detect " + (d / "take"));
  ASSERT_EQ(r.status, 0) << r.output;
  const SessionInfo info = ReadSessionInfo(d / "take");
  const Detections det = ReadDetectionsCsv(d / "take/detections.csv", info);
  long n = 0;
  for (const auto& f : det.frames)
    for (const auto& c : f) n += long(c.size());
  EXPECT_GT(n, 0);
}

TEST(RecordSynth, RefusesAnExistingSessionAndBadOptions) {
  TempDir d("rec-bad");
  auto cams = SynthCameras(1, false, "ring:1:64x64");
  RecordOptions o;
  o.seconds = 0.05;
  o.fps = 100;
  ASSERT_EQ(Record(d / "take", cams, o).ended, "complete");
  auto again = SynthCameras(1, false, "ring:1:64x64");
  EXPECT_THROW(Record(d / "take", again, o), Error);
  o.fps = -1;
  EXPECT_THROW(Record(d / "other", again, o), UsageError);
  o.fps = 100;
  o.exposure_us = -5;
  EXPECT_THROW(Record(d / "other", again, o), UsageError);
  o.exposure_us = 0;
  o.store.sync_interval_s = -1;
  EXPECT_THROW(Record(d / "other", again, o), UsageError);
  o.store.sync_interval_s = 1;
  // Too short for one frame, a queue of no memory, a name given twice.
  o.seconds = 0.004;
  EXPECT_THROW(Record(d / "other", again, o), UsageError);
  o.seconds = 0.05;
  o.queue_bytes = 0;
  EXPECT_THROW(Record(d / "other", again, o), UsageError);
  o.queue_bytes = size_t(64) << 20;
  o.names = {"a", "a"};
  EXPECT_THROW(Record(d / "other", again, o), UsageError);
  o.names.clear();
  EXPECT_FALSE(fs::exists(d / "other"));
  // A region the camera refuses: an error, and no session folder left behind.
  o.region = {2000, 0, 10, 10};
  EXPECT_THROW(Record(d / "roi", again, o), Error);
  EXPECT_FALSE(fs::exists(d / "roi"));
}

}  // namespace
}  // namespace mocap::capture
