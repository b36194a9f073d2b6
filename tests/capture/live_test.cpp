// The live pipeline on a recording: the synthetic studio's 8 cameras (1280x1024) are
// recorded with centroids only, detected, reconstructed with their rig and labelled
// while recording; the labelled markers are compared with the performance's truth, and
// the OSC stream is received by a liblo server in the test and checked against the
// layout of docs/capture.md and against what the pipeline labelled.
#include <gtest/gtest.h>
#include <lo/lo.h>

#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <thread>

#include "apps/pipeline/live.h"
#include "capture/recorder.h"
#include "capture/synth_source.h"
#include "core/body_model.h"
#include "data-synth/performer.h"
#include "data-synth/render.h"
#include "formats/session.h"
#include "test_util.h"

namespace mocap::capture {
namespace {

using mocap::testing::TempDir;

constexpr char kRig[] = "studio-8";  // the default studio: 8 cameras, 1280x1024
constexpr double kLiveFps = 60;
constexpr double kSeconds = 1.0;
constexpr double kPerformanceSeconds = 10.0;  // SynthSourceOptions' default length
constexpr uint64_t kSeed = 1;
// From tests/e2e/demo_test.cpp (the offline pipeline on the same studio): 3D error
// under 1 mm RMS, 99 % of labelled samples correct, 95 % of the samples that two or
// more cameras see reconstructed.
constexpr double kMaxRmsErrorM = 1e-3;
constexpr double kMinCorrectFraction = 0.99;
constexpr double kMinSeenReconstructed = 0.95;
// A labelled sample is correct when it is nearer its own marker's truth than this (the
// closest two markers of the CMU set are about 4 cm apart).
constexpr double kCorrectM = 0.01;
constexpr double kOscWaitS = 5.0;  // for the last UDP datagrams to arrive

// What the test's OSC server received.
struct Received {
  std::mutex mu;
  struct FrameMsg {
    int frame, labelled, unlabelled;
    int64_t host_ns;
    lo_timetag tt;
  };
  std::vector<FrameMsg> frames;
  struct MarkerMsg {
    std::string name;
    int label;
    float x, y, z;
    lo_timetag tt;
  };
  std::vector<MarkerMsg> markers;
  int unlabelled = 0;
  std::vector<std::vector<std::string>> labels;
  int wrong_types = 0;
};

// liblo's arguments point into the message at OSC's 4-byte alignment, less than the
// lo_arg union's own: read them through their bytes, not through the union's members.
template <typename T>
T Arg(const lo_arg* a) {
  T v;
  std::memcpy(&v, reinterpret_cast<const char*>(a), sizeof v);
  return v;
}
const char* StringArg(const lo_arg* a) { return reinterpret_cast<const char*>(a); }

int OnFrameMsg(const char*, const char* types, lo_arg** argv, int, lo_message m, void* user) {
  auto* r = static_cast<Received*>(user);
  std::lock_guard<std::mutex> lock(r->mu);
  r->frames.push_back({Arg<int32_t>(argv[0]), Arg<int32_t>(argv[2]), Arg<int32_t>(argv[3]), Arg<int64_t>(argv[1]),
                       lo_message_get_timestamp(m)});
  return 0;
}
int OnMarkerMsg(const char*, const char*, lo_arg** argv, int, lo_message m, void* user) {
  auto* r = static_cast<Received*>(user);
  std::lock_guard<std::mutex> lock(r->mu);
  r->markers.push_back({StringArg(argv[0]), Arg<int32_t>(argv[1]), Arg<float>(argv[2]), Arg<float>(argv[3]),
                        Arg<float>(argv[4]),
                        lo_message_get_timestamp(m)});
  return 0;
}
int OnUnlabelledMsg(const char*, const char*, lo_arg**, int, lo_message, void* user) {
  auto* r = static_cast<Received*>(user);
  std::lock_guard<std::mutex> lock(r->mu);
  ++r->unlabelled;
  return 0;
}
int OnLabelsMsg(const char*, const char* types, lo_arg** argv, int argc, lo_message, void* user) {
  auto* r = static_cast<Received*>(user);
  std::lock_guard<std::mutex> lock(r->mu);
  std::vector<std::string> names;
  for (int i = 0; i < argc; ++i) {
    if (types[i] != 's') ++r->wrong_types;
    else names.push_back(StringArg(argv[i]));
  }
  r->labels.push_back(names);
  return 0;
}
// Any message the layout does not have (or with other types) lands here.
int OnOther(const char*, const char*, lo_arg**, int, lo_message, void* user) {
  auto* r = static_cast<Received*>(user);
  std::lock_guard<std::mutex> lock(r->mu);
  ++r->wrong_types;
  return 0;
}

class LiveRecording : public ::testing::Test {
 protected:
  // One recording for the whole suite (rendering 8 cameras is what takes the time).
  static void SetUpTestSuite() {
    server_ = lo_server_thread_new(nullptr, nullptr);  // a free UDP port
    ASSERT_NE(server_, nullptr);
    rx_ = new Received;
    lo_server_thread_add_method(server_, "/mocap/frame", "ihii", OnFrameMsg, rx_);
    lo_server_thread_add_method(server_, "/mocap/marker", "sifff", OnMarkerMsg, rx_);
    lo_server_thread_add_method(server_, "/mocap/unlabelled", "ifff", OnUnlabelledMsg, rx_);
    lo_server_thread_add_method(server_, "/mocap/labels", nullptr, OnLabelsMsg, rx_);
    lo_server_thread_add_method(server_, nullptr, nullptr, OnOther, rx_);
    lo_server_thread_start(server_);

    dir_ = new TempDir("live");
    std::vector<std::unique_ptr<CameraSource>> cams;
    for (int i = 0; i < 8; ++i) {
      SynthSourceOptions so;
      so.rig = kRig;
      so.camera = i;
      so.seed = kSeed;
      so.seconds = kPerformanceSeconds;
      so.realtime = false;  // every frame, however long rendering takes
      cams.push_back(OpenSynthCamera(so));
    }
    rig_ = SynthRig(kRig);
    LiveOptions lo;
    lo.label.search_seconds = 0.25;  // the rest of the take is labelled online
    lo.reorder_frames = 10000;       // unpaced cameras drift apart; wait for all of them
    lo.osc = "127.0.0.1:" + std::to_string(lo_server_thread_get_port(server_));
    live_ = new LivePipeline(rig_, kLiveFps, BuiltinMarkerSet(), BuiltinSkeleton(), lo);
    live_->on_frame = [](const LabelledFrame& f) { sent_.push_back(f); };
    RecordOptions o;
    o.fps = kLiveFps;
    o.seconds = kSeconds;
    o.store_frames = false;  // centroids only
    o.live_threads = 2;
    o.live_queue_frames = 8 * size_t(kLiveFps * kSeconds);  // the whole take: nothing dropped
    o.live = [](int cam, int64_t frame, const Frame& f) {
      if (cam == 0) {
        std::lock_guard<std::mutex> lock(ids_mu_);
        frame_ids_[frame] = f.frame_id;  // which frame of the performance it shows
      }
      live_->OnFrame(cam, frame, f);
    };
    summary_ = Record(*dir_ / "take", cams, o);
    live_->Finish();
    // Wait for the datagrams still on their way.
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(kOscWaitS);
    while (std::chrono::steady_clock::now() < end) {
      {
        std::lock_guard<std::mutex> lock(rx_->mu);
        if (int64_t(rx_->frames.size()) >= live_->summary().osc_bundles) break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  static void TearDownTestSuite() {
    lo_server_thread_stop(server_);
    lo_server_thread_free(server_);
    delete live_;
    delete dir_;
    delete rx_;
  }

  static inline lo_server_thread server_ = nullptr;
  static inline Received* rx_ = nullptr;
  static inline TempDir* dir_ = nullptr;
  static inline Rig rig_;
  static inline LivePipeline* live_ = nullptr;
  static inline RecordSummary summary_;
  static inline std::vector<LabelledFrame> sent_;
  static inline std::mutex ids_mu_;
  static inline std::map<int64_t, int64_t> frame_ids_;
};

TEST_F(LiveRecording, RecordsCentroidsOnlyAndEveryFrame) {
  const int frames = int(std::llround(kLiveFps * kSeconds));
  ASSERT_EQ(summary_.ended, "complete") << summary_.message;
  ASSERT_EQ(summary_.frame_count, frames);
  EXPECT_EQ(summary_.bytes, 0);  // no frame store
  for (const CameraReport& c : summary_.cameras) {
    EXPECT_EQ(c.written, frames) << c.name;
    EXPECT_EQ(c.live_dropped, 0) << c.name;
  }
  const LiveSummary s = live_->summary();
  EXPECT_EQ(s.frames_detected, 8 * frames);
  EXPECT_EQ(s.frames_reconstructed, frames);
  EXPECT_EQ(s.frames_incomplete, 0);
  EXPECT_EQ(s.frames_late, 0);
  EXPECT_GE(s.start.tpose_frame, 0);
  // Latency runs on the host's clock from the recorder taking a frame, also for these
  // cameras on a virtual clock (from their timestamps it came out negative).
  std::printf("latency median %.1f ms, max %.1f ms\n", s.latency_ms_median, s.latency_ms_max);
  EXPECT_GT(s.latency_ms_median, 0.0);
  EXPECT_GE(s.latency_ms_max, s.latency_ms_median);
  // Unpaced cameras wait once warm (three frames each) for the slower ones, so the take
  // starts at their third, last warm-up frame, in the performance's opening T-pose
  // (0.3 s), however long the slowest took to start: before, the fast ones ran on, and
  // the take could start after the T-pose.
  constexpr int64_t kLastWarmupFrameId = 2;
  ASSERT_TRUE(frame_ids_.count(0));
  EXPECT_EQ(frame_ids_[0], kLastWarmupFrameId);
  EXPECT_EQ(int(sent_.size()), frames);
  for (size_t i = 0; i < sent_.size(); ++i) EXPECT_EQ(sent_[i].frame, int(i));
  const Detections det = live_->detections(frames);
  ASSERT_EQ(det.num_frames(), frames);
  for (int f = 0; f < frames; ++f)
    for (int c = 0; c < 8; ++c) EXPECT_FALSE(det.frames[size_t(f)][size_t(c)].empty()) << f << " " << c;
}

TEST_F(LiveRecording, LabelledMarkersMatchTheTruth) {
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  synth::PerformanceOptions po;
  po.kind = "walk";
  po.seconds = kPerformanceSeconds;
  po.fps = kLiveFps;
  po.seed = kSeed;
  const Motion motion = synth::MakePerformance(skel, po);
  const auto capsules = BuiltinCapsules();
  synth::RenderOptions ropt;
  ropt.seed = kSeed;
  const MarkerTrajectories live = live_->markers(summary_.frame_count);
  const int nl = int(ms.markers.size());
  double sq = 0;
  long n = 0, correct = 0, seen2 = 0, seen2_done = 0;
  for (int f = 0; f < live.num_frames; ++f) {
    ASSERT_TRUE(frame_ids_.count(f)) << f;
    const int k = int(frame_ids_[f] % motion.num_frames);
    const auto truth = synth::MarkerPositions(skel, ms, motion.frame(k));
    const auto body = synth::CapsulesInWorld(skel, capsules, motion.frame(k));
    std::vector<int> cams_seeing(size_t(nl), 0);
    for (const Camera& cam : rig_.cameras) {
      const auto views = synth::ViewMarkers(cam, truth, body, ropt);
      for (int l = 0; l < nl; ++l) cams_seeing[size_t(l)] += views[size_t(l)].visible();
    }
    for (int l = 0; l < nl; ++l) {
      const bool got = live.valid(f, l);
      if (cams_seeing[size_t(l)] >= 2) {
        ++seen2;
        seen2_done += got;
      }
      if (!got) continue;
      const double e = (live.at(f, l) - truth[size_t(l)]).norm();
      ++n;
      correct += e < kCorrectM;
      if (e < kCorrectM) sq += e * e;
    }
  }
  ASSERT_GT(n, 0);
  // RMS over the correctly labelled samples (a wrong label is counted, not averaged in).
  const double rms = std::sqrt(sq / double(std::max<long>(correct, 1)));
  std::printf("live vs truth: %ld labelled samples, %.3f %% correct, RMS %.3f mm, %.2f %% of "
              "the %ld samples seen by 2+ cameras reconstructed\n",
              n, 100.0 * double(correct) / double(n), rms * 1e3,
              100.0 * double(seen2_done) / double(seen2), seen2);
  EXPECT_LT(rms, kMaxRmsErrorM);
  EXPECT_GE(double(correct) / double(n), kMinCorrectFraction) << correct << " of " << n;
  EXPECT_GE(double(seen2_done) / double(seen2), kMinSeenReconstructed) << seen2_done << " of " << seen2;
}

TEST_F(LiveRecording, OscStreamFollowsTheDocumentedLayout) {
  std::lock_guard<std::mutex> lock(rx_->mu);
  const MarkerSet ms = BuiltinMarkerSet();
  EXPECT_EQ(rx_->wrong_types, 0);
  // /mocap/labels: the marker set's labels, at the start and once a second after.
  ASSERT_FALSE(rx_->labels.empty());
  EXPECT_EQ(rx_->labels[0], ms.Labels());
  EXPECT_EQ(int(rx_->labels.size()), int(std::ceil(double(sent_.size()) / kLiveFps)));
  // One /mocap/frame per frame, in order, with its counts; the bundle's time tag is the
  // frame's host time.
  ASSERT_EQ(rx_->frames.size(), sent_.size());
  size_t mk = 0;
  int unlabelled = 0;
  for (size_t i = 0; i < sent_.size(); ++i) {
    const auto& fm = rx_->frames[i];
    const LabelledFrame& lf = sent_[i];
    EXPECT_EQ(fm.frame, lf.frame);
    EXPECT_EQ(fm.labelled, lf.num_labelled());
    EXPECT_EQ(fm.unlabelled, int(lf.unlabelled.size()));
    unlabelled += fm.unlabelled;
    const double tt_s = double(fm.tt.sec) - 2208988800.0 + double(fm.tt.frac) / 4294967296.0;
    EXPECT_NEAR(tt_s, double(fm.host_ns) * 1e-9, 1e-6) << i;
    // Then one /mocap/marker per labelled marker, in marker-set order.
    for (int l = 0; l < int(lf.labelled.size()); ++l) {
      if (std::isnan(lf.labelled[size_t(l)].x())) continue;
      ASSERT_LT(mk, rx_->markers.size());
      const auto& m = rx_->markers[mk++];
      EXPECT_EQ(m.label, l);
      EXPECT_EQ(m.name, ms.markers[size_t(l)].name);
      EXPECT_EQ(m.x, float(lf.labelled[size_t(l)].x()));
      EXPECT_EQ(m.y, float(lf.labelled[size_t(l)].y()));
      EXPECT_EQ(m.z, float(lf.labelled[size_t(l)].z()));
      EXPECT_EQ(m.tt.sec, fm.tt.sec);
      EXPECT_EQ(m.tt.frac, fm.tt.frac);
    }
  }
  EXPECT_EQ(mk, rx_->markers.size());
  EXPECT_EQ(rx_->unlabelled, unlabelled);
  EXPECT_EQ(live_->summary().osc_errors, 0);
}

}  // namespace
}  // namespace mocap::capture
