// Recording from real GigE Vision cameras over the real protocol: two
// arv-fake-gv-camera-0.8 processes on 127.0.0.1 and 127.0.0.2 inside a network namespace
// of the test's own, recorded with `mocap capture record --cameras all`. Skips (saying
// why) where root, iproute2 or aravis-tools are missing.
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "capture/frame_store.h"
#include "capture/session_frames.h"
#include "formats/image_io.h"
#include "formats/session.h"
#include "process_util.h"
#include "test_util.h"

namespace mocap::capture {
namespace {

namespace fs = std::filesystem;
using mocap::testing::FakeCameraNet;
using mocap::testing::TempDir;
using nlohmann::json;

constexpr double kFps = 20;
constexpr double kPeriodS = 1.0 / kFps;
constexpr double kToleranceS = 0.25 * kPeriodS;  // the recorder's default
// Periods a fake camera's frame timer may slip over a 4 s recording on a loaded host:
// up to 7 seen at load average ~8 on 2 cores (docs/capture.md, "The 2-frame loss").
constexpr int kMaxTimerSlipFrames = 8;
// The real-time figures (frame timing, no packet or frame lost) are asserted only when
// this host woke a sleeping thread within the recorder's 12.5 ms tolerance all through
// the recording: a host later than that cannot hold any thread to the tolerance, and a
// loss then is the host's, not the recorder's. The idle 2-core virtual machine here
// peaks at 3-7 ms over 5 s; with load ~10 on its 2 cores it reached 18 ms.
constexpr double kMaxHostLatencyS = kToleranceS;
// Triggered, arv-fake-gv-camera-0.8 answers a trigger on the next tick of a 25 Hz clock
// of its own (CLOCK_MONOTONIC, so the same ticks in both processes), not at once as a
// real camera does: its latency varies by up to one tick from trigger to trigger. At 10
// fps that is 0.4 of a period, within what the recorder's frame counter placement
// takes (FrameMatcher::kMaxCountLagPeriods); two frames in a row then come 80 or 120 ms
// apart, within twice the tolerance of the period.
constexpr double kTriggerFps = 10;
constexpr double kTriggerPeriodS = 1.0 / kTriggerFps;
constexpr double kTriggerToleranceS = 0.25 * kTriggerPeriodS;
constexpr double kFakeTickS = 1.0 / 25;

// True if the host kept up; otherwise says why the real-time checks are left out.
// Built with AddressSanitizer: the recorder runs several times slower and its threads
// take the CPU from the fake cameras' processes, which then deliver frames late with no
// stall the probe (a thread of this process) sees. Timing is a property of the Release
// build; under the sanitizers only what holds under any load is checked.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif

bool HostKeptUp(mocap::testing::HostLatencyProbe& probe) {
  const double late = probe.Stop();
  if (kSanitized) {
    std::printf("built with the sanitizers: the real-time checks are left out of this run\n");
    return false;
  }
  if (late <= kMaxHostLatencyS) return true;
  std::printf("host woke a thread %.1f ms late (limit %.1f ms): too loaded for the real-time "
              "checks, which are left out of this run\n",
              1e3 * late, 1e3 * kMaxHostLatencyS);
  return false;
}

std::string ReadText(const std::string& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

class FakeGigE : public ::testing::Test {
 protected:
  void SetUp() override {
    net_ = std::make_unique<FakeCameraNet>();
    if (!net_->skip().empty()) GTEST_SKIP() << "fake GigE Vision cameras: " << net_->skip();
    dir_ = std::make_unique<TempDir>("gige");
    cam_pid_[0] = net_->StartCamera("127.0.0.1", "MOCAPGV01", *dir_ / "fake1.log");
    cam_pid_[1] = net_->StartCamera("127.0.0.2", "MOCAPGV02", *dir_ / "fake2.log");
    ASSERT_GT(cam_pid_[0], 0);
    ASSERT_GT(cam_pid_[1], 0);
    // Wait until discovery sees both (the fake cameras take a moment to bind).
    for (int i = 0; i < 20 && listed_.size() < 2; ++i) {
      const auto r = net_->RunInside(std::string(MOCAP_CLI) + " capture list --no-synthetic --json");
      listed_.clear();
      try {
        for (const auto& c : json::parse(r.output.substr(r.output.find('['))))
          if (c["serial"] == "MOCAPGV01" || c["serial"] == "MOCAPGV02") listed_.push_back(c);
      } catch (const std::exception&) {
      }
    }
    ASSERT_EQ(listed_.size(), 2u) << "fake cameras not discovered";
  }

  std::string Record(const std::string& args) {
    return std::string(MOCAP_CLI) + " capture record --cameras all " + args;
  }

  // Every camera's entries in frame order.
  static std::vector<std::vector<StoreEntry>> ByCamera(const FrameStoreReader& r) {
    std::vector<std::vector<StoreEntry>> out(r.cameras().size());
    for (const StoreEntry& e : r.entries()) out[size_t(e.meta.camera)].push_back(e);
    for (auto& v : out)
      std::sort(v.begin(), v.end(),
                [](const StoreEntry& a, const StoreEntry& b) { return a.meta.frame < b.meta.frame; });
    return out;
  }

  // How late the fake cameras' threads took their frames: a fake camera takes each frame
  // on a tick of its clock (this host's CLOCK_MONOTONIC, every `tick_s`) and stamps it
  // then, within some 0.1 ms on a host that runs it in time. A frame stamped later was
  // taken by a thread the host ran late, which the probe, in this process, cannot see.
  static double FakeCameraLateS(const std::vector<std::vector<StoreEntry>>& cams, double tick_s) {
    const auto tick_ns = uint64_t(std::llround(tick_s * 1e9));
    double worst = 0;
    for (const auto& v : cams)
      for (const StoreEntry& e : v) worst = std::max(worst, double(e.meta.device_time_ns % tick_ns) * 1e-9);
    return worst;
  }

  // Every camera's frames, for a failure's message.
  static void PrintStreams(const std::vector<std::vector<StoreEntry>>& cams) {
    for (size_t c = 0; c < cams.size(); ++c)
      for (const StoreEntry& e : cams[c])
        std::printf("cam%zu frame %3lld id %lld host %.3f ms device %.3f ms\n", c, (long long)e.meta.frame,
                    (long long)e.meta.frame_id, double(e.meta.host_time_ns % 1000000000000ull) * 1e-6,
                    double(e.meta.device_time_ns % 1000000000000ull) * 1e-6);
  }

  // Ids consecutive, timestamps increasing one period apart (within the tolerance).
  // On a host that did not keep up, frames may be missing: only the order is checked.
  static void CheckStream(const std::vector<StoreEntry>& v, int frames, bool realtime, int slip = 0,
                          double period_s = kPeriodS) {
    if (!realtime) {
      ASSERT_LE(int(v.size()), frames);
      for (size_t k = 1; k < v.size(); ++k) {
        EXPECT_GT(v[k].meta.frame, v[k - 1].meta.frame) << "entry " << k;
        EXPECT_GT(v[k].meta.frame_id, v[k - 1].meta.frame_id) << "entry " << k;
        EXPECT_GT(v[k].meta.device_time_ns, v[k - 1].meta.device_time_ns) << "entry " << k;
      }
      return;
    }
    // A free-running fake camera's timer runs a little slow (38 frames in 40 periods
    // seen on an idle host), so it may make up to `slip` frames fewer than the periods;
    // the index it skips is missing, and every frame it made must be there, in order.
    // Two frames in a row then arrive as many periods apart as their indices are, each
    // within the tolerance.
    ASSERT_LE(int(v.size()), frames);
    ASSERT_GE(int(v.size()), frames - slip);
    int skipped = 0;
    for (size_t k = 0; k < v.size(); ++k) {
      if (slip == 0) {
        EXPECT_EQ(v[k].meta.frame, int(k));
      }
      if (k == 0) continue;
      const FrameMeta &a = v[k - 1].meta, &b = v[k].meta;
      EXPECT_GT(b.frame, a.frame) << "entry " << k;
      EXPECT_EQ(b.frame_id, a.frame_id + 1) << "entry " << k;
      EXPECT_GT(b.device_time_ns, a.device_time_ns) << "entry " << k;
      const int periods = int(b.frame - a.frame);
      skipped += periods - 1;
      const double dt = double(b.host_time_ns - a.host_time_ns) * 1e-9;
      EXPECT_NEAR(dt, periods * period_s, 2 * 0.25 * period_s) << "entry " << k << ", " << periods << " periods";
    }
    EXPECT_LE(skipped, slip);
  }

  std::unique_ptr<FakeCameraNet> net_;
  std::unique_ptr<TempDir> dir_;
  pid_t cam_pid_[2] = {-1, -1};
  std::vector<json> listed_;
};

TEST_F(FakeGigE, ListShowsBothCamerasWithIdAndSerial) {
  std::sort(listed_.begin(), listed_.end(),
            [](const json& a, const json& b) { return a["serial"] < b["serial"]; });
  EXPECT_EQ(listed_[0]["interface"], "aravis");
  EXPECT_EQ(listed_[0]["id"], "aravis:Aravis-Fake-MOCAPGV01");
  EXPECT_EQ(listed_[0]["address"], "127.0.0.1");
  EXPECT_EQ(listed_[1]["address"], "127.0.0.2");
  EXPECT_EQ(listed_[1]["protocol"], "GigEVision");
  const auto r = net_->RunInside(std::string(MOCAP_CLI) + " capture list --no-synthetic");
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.output.find("MOCAPGV02"), std::string::npos) << r.output;
}

TEST_F(FakeGigE, RecordAllWithSoftwareTriggerIsComplete) {
  const std::string session = *dir_ / "take";
  constexpr int kFrames = 20;  // 2 s at 10 fps
  mocap::testing::HostLatencyProbe probe;
  const auto r = net_->RunInside(Record("--seconds 2 --fps 10 --trigger software --out " + session));
  bool realtime = HostKeptUp(probe);
  ASSERT_EQ(r.status, 0) << r.output;
  const SessionInfo info = ReadSessionInfo(session);
  EXPECT_EQ(info.frame_count, kFrames);
  ASSERT_EQ(info.cameras, (std::vector<std::string>{"cam0", "cam1"}));
  const json& cap = info.extra["capture"];
  EXPECT_EQ(cap["state"], "complete");
  EXPECT_EQ(cap["trigger"], "software");
  // The recorder is a process of its own, which the probe does not see: a trigger it
  // sent late (it says so) may merge with the next in one fake-camera tick, and that
  // index then has no frame.
  const int64_t late = cap["totals"]["late_triggers"].get<int64_t>();
  if (realtime && late > 0) {
    std::printf("the recorder sent %lld software trigger(s) late: the real-time checks are left "
                "out of this run\n", (long long)late);
    realtime = false;
  }
  EXPECT_EQ(cap["cameras"][0]["serial"], "MOCAPGV01");
  EXPECT_EQ(cap["cameras"][1]["serial"], "MOCAPGV02");
  FrameStoreReader store(session);
  const auto cams = ByCamera(store);
  if (const double fake_late = FakeCameraLateS(cams, kFakeTickS); realtime && fake_late > kMaxHostLatencyS) {
    std::printf("a fake camera took a frame %.1f ms after its tick (limit %.1f ms): the host ran it "
                "late, and the real-time checks are left out of this run\n",
                1e3 * fake_late, 1e3 * kMaxHostLatencyS);
    realtime = false;
  }
  for (const auto& v : cams) {
    ASSERT_FALSE(v.empty());
    // The cameras answered triggers, under any load: a camera left free-running (as
    // when setting the frame rate switched the trigger off) makes a frame per tick of
    // its rate, and its counter runs far past the triggers sent.
    EXPECT_LE(v.back().meta.frame_id - v.front().meta.frame_id, kFrames + 2);
    CheckStream(v, kFrames, false);  // the order; the timing below, by the cameras' clocks
  }
  const Image img = store.Read(cams[1][5]);
  EXPECT_EQ(img.width, 512);  // the fake camera's default Mono8 sensor
  EXPECT_EQ(img.bits, 8);
  if (!realtime) return;
  for (const char* k : {"missing", "dropped_queue", "dropped_disk", "duplicates", "incomplete",
                        "device_gaps"})
    EXPECT_EQ(cap["totals"][k], 0) << k;
  if (HasFailure()) PrintStreams(cams);
  // Triggered together: the two cameras' frames of one index are taken together, by
  // their clocks (both fake cameras stamp frames with this host's CLOCK_MONOTONIC; when
  // they reach the recorder is the fake cameras' scheduling, not the recorder's), unless
  // the trigger reached the fake cameras just either side of one of their ticks (the
  // two triggers go out some 0.1 ms apart): the two frames are then a tick apart, and
  // the recorder must say so, both frames out of sync. A real camera, answering at
  // once, has no such ticks.
  ASSERT_EQ(cams[0].size(), size_t(kFrames));
  ASSERT_EQ(cams[1].size(), size_t(kFrames));
  int a_tick_apart = 0;
  for (int k = 0; k < kFrames; ++k) {
    const FrameMeta &a = cams[0][size_t(k)].meta, &b = cams[1][size_t(k)].meta;
    ASSERT_EQ(a.frame, k);
    ASSERT_EQ(b.frame, k);
    const double apart = std::fabs(double(a.device_time_ns) - double(b.device_time_ns)) * 1e-9;
    if (std::fabs(apart - kFakeTickS) < kTriggerToleranceS) {
      ++a_tick_apart;
    } else {
      EXPECT_LT(apart, kTriggerToleranceS) << "frame " << k;
    }
    // Each frame one period after the one before, give or take the fake camera's tick.
    if (k > 0) {
      const double dt = (double(a.device_time_ns) - double(cams[0][size_t(k - 1)].meta.device_time_ns)) * 1e-9;
      EXPECT_NEAR(dt, kTriggerPeriodS, kFakeTickS + kTriggerToleranceS) << "frame " << k;
    }
  }
  std::printf("%d of %d triggers answered a fake-camera tick apart; %d frames out of sync\n",
              a_tick_apart, kFrames, cap["totals"]["out_of_sync"].get<int>());
  EXPECT_GE(cap["totals"]["out_of_sync"], 2 * a_tick_apart);
}

TEST_F(FakeGigE, RecordAllFreeRunningDropsNothing) {
  const std::string session = *dir_ / "take";
  mocap::testing::HostLatencyProbe probe;
  const auto r = net_->RunInside(Record("--seconds 2 --fps 20 --out " + session));
  const bool realtime = HostKeptUp(probe);
  ASSERT_EQ(r.status, 0) << r.output;
  const SessionInfo info = ReadSessionInfo(session);
  EXPECT_EQ(info.frame_count, 40);
  const json& cap = info.extra["capture"];
  FrameStoreReader store(session);
  const auto cams = ByCamera(store);
  for (size_t c = 0; c < cams.size(); ++c) {
    CheckStream(cams[c], 40, realtime, kMaxTimerSlipFrames);
  }
  if (!realtime) return;
  for (const char* k : {"dropped_queue", "dropped_disk", "duplicates", "incomplete", "device_gaps"})
    EXPECT_EQ(cap["totals"][k], 0) << k;
  for (size_t c = 0; c < cams.size(); ++c) {  // an index with no frame is missing, no other
    const json& cc = cap["cameras"][c];
    EXPECT_EQ(cc["frames_written"].get<int>(), int(cams[c].size())) << cc.dump();
    EXPECT_EQ(cc["frames_written"].get<int>() + cc["missing"].get<int>(), 40) << cc.dump();
  }
  // Free-running cameras are not phase-locked: the frames of one index farther apart than
  // the tolerance are counted out of sync, each camera's against the other's.
  std::map<int, int64_t> host1;
  for (const StoreEntry& e : cams[1]) host1[e.meta.frame] = e.meta.host_time_ns;
  int apart = 0;
  for (const StoreEntry& e : cams[0]) {
    const auto it = host1.find(e.meta.frame);
    if (it != host1.end())
      apart += std::fabs(double(e.meta.host_time_ns) - double(it->second)) * 1e-9 > kToleranceS;
  }
  EXPECT_EQ(cap["cameras"][0]["out_of_sync"], apart);
  EXPECT_EQ(cap["cameras"][1]["out_of_sync"], apart);
}

TEST_F(FakeGigE, CameraKilledMidRecordingLeavesTheOtherReadable) {
  const std::string session = *dir_ / "take";
  mocap::testing::HostLatencyProbe probe;
  const pid_t rec = net_->StartInside(
      {MOCAP_CLI, "capture", "record", "--cameras", "all", "--seconds", "4", "--fps", "20",
       "--stall-timeout", "1", "--out", session},
      *dir_ / "record.log");
  ASSERT_GT(rec, 0);
  // Once camera 2 has recorded some frames, kill it.
  bool going = false;
  for (int i = 0; i < 200 && !going; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (!FrameStoreReader::Exists(session)) continue;
    try {
      FrameStoreReader r(session);
      int n1 = 0;
      for (const StoreEntry& e : r.entries()) n1 += e.meta.camera == 1;
      going = n1 >= 15;
    } catch (const Error&) {
    }
  }
  ASSERT_TRUE(going) << ReadText(*dir_ / "record.log");
  net_->Kill(cam_pid_[1], SIGKILL);
  int st = 0;
  ASSERT_TRUE(mocap::testing::WaitExit(rec, 30, &st)) << "recorder did not finish";
  net_->Forget(rec);
  const bool realtime = HostKeptUp(probe);
  const std::string log = ReadText(*dir_ / "record.log");
  EXPECT_EQ(WEXITSTATUS(st), 1) << log;
  EXPECT_NE(log.find("warning: camera cam1"), std::string::npos) << log;
  EXPECT_NE(log.find("stopped answering"), std::string::npos) << log;
  const SessionInfo info = ReadSessionInfo(session);
  EXPECT_EQ(info.frame_count, 80);
  const json& c = info.extra["capture"]["cameras"];
  // The survivor: recorded to the end, and not one frame it made was lost (no id skipped,
  // nothing dropped, duplicated or damaged). It may have made fewer frames than the 80
  // periods: the fake camera is a user process whose frame timer slips when the host is
  // loaded (the kill's cleanup adds to it), and an index it produced no frame for is
  // counted as missing.
  EXPECT_EQ(c[0]["status"], "ok");
  EXPECT_EQ(c[0]["duplicates"], 0) << c[0].dump();
  if (realtime) {
    for (const char* k : {"dropped_queue", "dropped_disk", "incomplete", "device_gaps", "driver_drops"})
      EXPECT_EQ(c[0][k], 0) << k << ": " << c[0].dump();
  }
  const int written0 = c[0]["frames_written"].get<int>();
  if (realtime) {
    EXPECT_EQ(written0 + c[0]["missing"].get<int>(), 80) << c[0].dump();
    EXPECT_GE(written0, 80 - kMaxTimerSlipFrames) << c[0].dump();
  }
  EXPECT_EQ(c[1]["status"], "lost");
  EXPECT_GE(c[1]["frames_written"].get<int>(), 15);
  EXPECT_LT(c[1]["frames_written"].get<int>(), 80);
  EXPECT_EQ(c[1]["missing"].get<int>(), 80 - c[1]["frames_written"].get<int>());
  SessionFrames frames(session);
  int readable = 0;
  for (int k = 0; k < 80; ++k) readable += !frames.Read(0, k).empty();
  EXPECT_EQ(readable, written0);
}

TEST_F(FakeGigE, RecorderKilledThenRecoverKeepsEveryWholeFrame) {
  const std::string session = *dir_ / "take";
  const pid_t rec = net_->StartInside(
      {MOCAP_CLI, "capture", "record", "--cameras", "all", "--seconds", "20", "--fps", "20",
       "--out", session},
      *dir_ / "record.log");
  ASSERT_GT(rec, 0);
  bool enough = false;
  for (int i = 0; i < 200 && !enough; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (!FrameStoreReader::Exists(session)) continue;
    try {
      enough = FrameStoreReader(session).entries().size() >= 40;
    } catch (const Error&) {
    }
  }
  ASSERT_TRUE(enough) << ReadText(*dir_ / "record.log");
  net_->Kill(rec, SIGKILL);
  EXPECT_EQ(ReadSessionInfo(session).extra["capture"]["state"], "recording");
  size_t whole = 0;
  int last_index = -1;
  {
    FrameStoreReader r(session);  // what was fully written when the recorder died
    whole = r.entries().size();
    last_index = r.frame_count() - 1;
  }
  const auto rr = mocap::testing::RunShell(std::string(MOCAP_CLI) + " session recover " + session);
  ASSERT_EQ(rr.status, 0) << rr.output;
  const SessionInfo info = ReadSessionInfo(session);
  EXPECT_EQ(info.extra["capture"]["state"], "recovered");
  EXPECT_EQ(info.frame_count, last_index + 1);
  FrameStoreReader r(session);
  ASSERT_EQ(r.entries().size(), whole);
  EXPECT_EQ(r.valid_bytes(), r.file_bytes());
  for (const StoreEntry& e : r.entries()) ASSERT_NO_THROW(r.Read(e));
  // And the PNG export gives the same pixels.
  const auto ex = mocap::testing::RunShell(std::string(MOCAP_CLI) + " session export-png " + session);
  ASSERT_EQ(ex.status, 0) << ex.output;
  const StoreEntry& e = r.entries()[whole / 2];
  const Image png = ReadImage(FramePath(session, info.cameras[size_t(e.meta.camera)], e.meta.frame));
  EXPECT_EQ(png.data, r.Read(e).data);
}

}  // namespace
}  // namespace mocap::capture
