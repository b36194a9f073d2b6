// Timestamp matching across cameras and the bounded queue between stages.
#include "capture/sync.h"

#include <gtest/gtest.h>

#include <random>

#include "capture/bounded_queue.h"

namespace mocap::capture {
namespace {

constexpr double kSyncFps = 100.0;
constexpr uint64_t kPeriodNs = 10000000;  // 1 / kSyncFps
constexpr uint64_t kT0 = 1000000000000ull;

TEST(FrameMatcher, JitteredFramesLandOnTheirIndex) {
  FrameMatcher m(2, kSyncFps, 0.25 / kSyncFps);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> jitter(-1000000, 1000000);  // +-1 ms
  for (int k = 0; k < 200; ++k) {
    for (int c = 0; c < 2; ++c) {
      const auto r = m.Assign(c, kT0 + uint64_t(k) * kPeriodNs + uint64_t(jitter(rng) + 1000000));
      EXPECT_EQ(r.frame, k);
      EXPECT_FALSE(r.duplicate);
      EXPECT_FALSE(r.out_of_sync);
    }
  }
}

TEST(FrameMatcher, FrameReachingTheHostLateKeepsItsIndexByTheDeviceClock) {
  // A loaded host delivers frame 5 0.6 periods late and frame 6 on time. By the host
  // clock alone frame 5 would take index 6 and frame 6 would be a duplicate (one frame
  // missing, one dropped); the camera's timestamps say each is one period after the last.
  constexpr uint64_t kLateNs = 6 * kPeriodNs / 10;
  FrameMatcher m(1, kSyncFps, 0.25 / kSyncFps);
  m.SetStart(kT0);
  for (int k = 0; k < 10; ++k) {
    const uint64_t device = 5000 + uint64_t(k) * kPeriodNs;
    const uint64_t host = kT0 + uint64_t(k) * kPeriodNs + (k == 5 ? kLateNs : 0);
    const auto r = m.Assign(0, host, device);
    EXPECT_EQ(r.frame, k);
    EXPECT_FALSE(r.duplicate) << k;
  }
  // A real gap in the camera's clock is still a gap.
  EXPECT_EQ(m.Assign(0, kT0 + 12 * kPeriodNs, 5000 + 12 * kPeriodNs).frame, 12);
  // Without device timestamps the host clock decides, as before.
  FrameMatcher h(1, kSyncFps, 0.25 / kSyncFps);
  h.SetStart(kT0);
  EXPECT_EQ(h.Assign(0, kT0).frame, 0);
  EXPECT_EQ(h.Assign(0, kT0 + kPeriodNs + kLateNs).frame, 2);
}

TEST(FrameMatcher, DeviceClockFarFromTheHostIsNotFollowed) {
  // A camera clock that disagrees with the host by more than kMaxHostLagS (here one
  // that ticks at half speed) is overruled by the host clock.
  FrameMatcher m(1, kSyncFps, 0.25 / kSyncFps);
  m.SetStart(kT0);
  int64_t last = 0;
  for (int k = 0; k < 100; ++k) {
    const auto r = m.Assign(0, kT0 + uint64_t(k) * kPeriodNs, 1 + uint64_t(k) * kPeriodNs * 2);
    last = r.frame;
  }
  EXPECT_NEAR(double(last), 99.0, FrameMatcher::kMaxHostLagS * kSyncFps + 1);
}

// A triggered camera whose answer to each trigger comes after a latency that varies from
// 0 to 0.7 periods (as a camera that takes its frames on a clock of its own does, or a
// host that is slow to take them) with its own clock stamping the answer as late: each
// frame is one trigger, and its counter says which.
TEST(FrameMatcher, TriggeredFramesOfVaryingLatencyAreCountedOntoTheirIndex) {
  constexpr int kFrames = 200;
  auto latency = [](int k) { return uint64_t((k * 37) % 8) * kPeriodNs / 10; };  // 0..0.7 p
  // Frames not on their trigger's index (misplaced or dropped as duplicates).
  auto misplaced = [&](bool triggered) {
    FrameMatcher m(1, kSyncFps, 0.25 / kSyncFps, triggered);
    m.SetStart(kT0);
    int wrong = 0;
    for (int k = 0; k < kFrames; ++k) {
      const uint64_t t = kT0 + uint64_t(k) * kPeriodNs + latency(k);
      const auto r = m.Assign(0, t, t - 1000, 5000 + k);
      if (r.duplicate || r.frame != k) ++wrong;
    }
    return wrong;
  };
  EXPECT_EQ(misplaced(true), 0);
  // By the clocks alone most of the same frames land elsewhere.
  EXPECT_GT(misplaced(false), kFrames / 2);
}

TEST(FrameMatcher, TriggerTheCameraMissedLeavesItsIndexEmpty) {
  // Triggers 0-4 answered, trigger 5 missed, 6-9 answered: the counter steps by one
  // across the miss, the host clock by two periods, and the host clock rules.
  FrameMatcher m(1, kSyncFps, 0.25 / kSyncFps, true);
  m.SetStart(kT0);
  int64_t id = 100;
  for (int k = 0; k < 10; ++k) {
    if (k == 5) continue;
    const uint64_t t = kT0 + uint64_t(k) * kPeriodNs + 200000;
    const auto r = m.Assign(0, t, t, id++);
    EXPECT_EQ(r.frame, k);
    EXPECT_FALSE(r.duplicate) << k;
  }
}

TEST(FrameMatcher, GapsDuplicatesAndOutOfSyncAreTold) {
  FrameMatcher m(2, kSyncFps, 0.25 / kSyncFps);
  m.SetStart(kT0);
  EXPECT_EQ(m.Assign(0, kT0).frame, 0);
  EXPECT_EQ(m.Assign(0, kT0 + kPeriodNs).frame, 1);
  EXPECT_EQ(m.Assign(0, kT0 + 4 * kPeriodNs).frame, 4);  // frames 2, 3 lost
  const auto dup = m.Assign(0, kT0 + 4 * kPeriodNs + kPeriodNs / 5);
  EXPECT_TRUE(dup.duplicate);
  EXPECT_EQ(dup.frame, 4);
  // Camera 1 runs 4 ms late: same indices, out of sync beyond the 2.5 ms tolerance.
  const auto late = m.Assign(1, kT0 + 4000000);
  EXPECT_EQ(late.frame, 0);
  EXPECT_TRUE(late.out_of_sync);
  EXPECT_NEAR(late.deviation_s, 0.004, 1e-9);
  // Frames from before the start are before the recording.
  EXPECT_LT(m.Assign(1, kT0 - 3 * kPeriodNs).frame, 1);
}

TEST(FrameMatcher, CameraHalfAPeriodOutOfPhaseDoesNotAlternate) {
  // Jitter around a phase of exactly half a period would make plain rounding flip
  // between two indices; placing each frame after the camera's previous one does not.
  FrameMatcher m(2, kSyncFps, 0.6 / kSyncFps);
  m.SetStart(kT0);
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> jitter(-300000, 300000);
  int64_t last = -1;
  for (int k = 0; k < 300; ++k) {
    const auto r = m.Assign(1, kT0 + uint64_t(k) * kPeriodNs + kPeriodNs / 2 + uint64_t(jitter(rng) + 300000) - 300000);
    EXPECT_FALSE(r.duplicate) << k;
    if (last >= 0) {
      EXPECT_EQ(r.frame, last + 1) << k;
    }
    last = r.frame;
  }
}

TEST(BoundedQueue, RefusesWhenFullAndKeepsOrder) {
  BoundedQueue<int> q(3, 1000);
  EXPECT_TRUE(q.TryPush(1, 10));
  EXPECT_TRUE(q.TryPush(2, 10));
  EXPECT_TRUE(q.TryPush(3, 10));
  EXPECT_FALSE(q.TryPush(4, 10));  // full by count
  EXPECT_EQ(*q.Pop(std::chrono::milliseconds(1)), 1);
  EXPECT_FALSE(q.TryPush(5, 995));  // full by cost
  EXPECT_TRUE(q.TryPush(6, 10));
  q.Close();
  EXPECT_FALSE(q.TryPush(7, 1));
  EXPECT_EQ(*q.Pop(std::chrono::milliseconds(1)), 2);
  EXPECT_EQ(*q.Pop(std::chrono::milliseconds(1)), 3);
  EXPECT_EQ(*q.Pop(std::chrono::milliseconds(1)), 6);
  EXPECT_FALSE(q.Pop(std::chrono::milliseconds(1)).has_value());
  EXPECT_TRUE(q.closed_and_empty());
  EXPECT_EQ(q.peak(), 3u);
}

}  // namespace
}  // namespace mocap::capture
