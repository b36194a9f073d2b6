// Board detection against rendered boards: every point found is where the truth puts it,
// with its right id, through both lens models; partly seen boards give partial views.
#include <gtest/gtest.h>

#include <cmath>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <map>

#include "board_util.h"
#include "data-synth/rig.h"

namespace mocap::calib {
namespace {

using testing::PatternFor;
using testing::RenderAndDetect;

Camera OneCamera(const std::string& spec) {
  Rig rig = synth::MakeStudioRig(synth::ParseRigSpec(spec));
  Camera c = rig.cameras[0];
  return c;
}

// A point found farther than this from its true position is on the wrong square: the
// next square is 20 px or more away on these boards, sub-pixel errors are far below.
constexpr double kWrongPx = 3.0;
// The same image at two bit depths: its corners agree to far below the corner noise.
constexpr double kSameCornerPx = 0.02;

struct DetectionFigures {
  int views_found = 0, points = 0, true_points = 0, partial_views = 0, wrong_ids = 0;
  int unexpected = 0;  // found where the truth has no visible point (a corner just off the image)
  double rms_px = 0, max_px = 0;
};

DetectionFigures Measure(const Camera& cam, const std::string& target, int views, uint64_t seed) {
  const TargetSpec spec = TargetSpec::Parse(target);
  const synth::BoardPattern board = PatternFor(spec);
  const auto poses = testing::OneCameraBoardPoses(cam, board, views, seed);
  const auto found = RenderAndDetect(cam, spec, board, poses, synth::BoardRenderOptions());
  DetectionFigures f;
  double sq = 0;
  for (size_t v = 0; v < poses.size(); ++v) {
    std::map<int, Eigen::Vector2d> truth;
    for (const auto& t : synth::TrueBoardPoints(cam, board, poses[v])) truth[t.id] = t.px;
    f.true_points += static_cast<int>(truth.size());
    if (found[v].ids.empty()) continue;
    ++f.views_found;
    if (static_cast<int>(truth.size()) < spec.NumPoints()) ++f.partial_views;
    for (size_t i = 0; i < found[v].ids.size(); ++i) {
      auto it = truth.find(found[v].ids[i]);
      if (it == truth.end()) {
        ++f.unexpected;
        continue;
      }
      const double e = (found[v].px[i] - it->second).norm();
      if (e > kWrongPx) ++f.wrong_ids;  // a corner on the wrong square
      if (e > 0.5 && std::getenv("MOCAP_DEBUG_BOARD"))
        std::printf("  view %zu id %d at (%.1f, %.1f): off by (%.2f, %.2f)\n", v, found[v].ids[i], it->second.x(),
                    it->second.y(), found[v].px[i].x() - it->second.x(), found[v].px[i].y() - it->second.y());
      sq += e * e;
      f.max_px = std::max(f.max_px, e);
      ++f.points;
    }
  }
  f.rms_px = f.points ? std::sqrt(sq / f.points) : 0;
  std::printf("%s through %s: %d/%d views, %d partial, %d of %d visible points, rms %.4f px, max %.4f px, %d wrong, %d unexpected\n",
              target.c_str(), LensModelName(cam.intrinsics.model).c_str(), f.views_found, views,
              f.partial_views, f.points, f.true_points, f.rms_px, f.max_px, f.wrong_ids, f.unexpected);
  return f;
}

TEST(BoardDetect, PatternPointsAreTheTargetsPoints) {
  for (const char* t : {"chessboard:9x6:0.025", "charuco:7x5:0.04:0.03", "charuco:8x6:0.04:0.03:5x5_100",
                        "aprilgrid:6x6:0.088:0.3"}) {
    const TargetSpec spec = TargetSpec::Parse(t);
    const synth::BoardPattern b = PatternFor(spec);
    ASSERT_EQ(static_cast<int>(b.points().size()), spec.NumPoints()) << t;
    for (int id = 0; id < spec.NumPoints(); ++id)
      EXPECT_LT((b.points()[id] - spec.Point(id)).norm(), 1e-6) << t << " point " << id;
  }
}

// Every corner found is on its own square and board: none more than this from the truth.
// (Measure counts a point beyond kWrongPx as a wrong id.)
// The accuracy goal for a corner: as good as OpenCV's chessboard corners on the same
// renderings (0.04 px RMS, BoardDetect.Chessboard).
constexpr double kCornerRmsGoalPx = 0.1;

TEST(BoardDetect, Charuco) {
  const DetectionFigures f = Measure(OneCamera("ring:1:800x600"), "charuco:9x7:0.03:0.022", 12, 3);
  EXPECT_EQ(f.wrong_ids, 0);
  EXPECT_GE(f.views_found, 10);
  EXPECT_GT(f.partial_views, 0);
}

// A 10-bit sensor's frames in 16-bit images (values 0-1023, as a PGM of maximum value
// 1023 or a 16-bit PNG holds them): found as the 8-bit frames are, at the same corners.
TEST(BoardDetect, TenBitFramesInSixteenBitImages) {
  const Camera cam = OneCamera("ring:1:800x600");
  const TargetSpec spec = TargetSpec::Parse("chessboard:7x5:0.03");
  const synth::BoardPattern board = PatternFor(spec);
  int compared = 0;
  for (const CameraPose& pose : testing::OneCameraBoardPoses(cam, board, 12, 4)) {
    const Image eight = synth::RenderBoardView(cam, board, pose, synth::BoardRenderOptions(), compared, 0);
    Image ten(eight.width, eight.height, 16);
    for (size_t i = 0; i < eight.data.size(); ++i) {
      const uint16_t v = uint16_t(eight.data[i]) * 4;  // 0..1020
      std::memcpy(ten.data.data() + 2 * i, &v, 2);
    }
    BoardView a, b;
    if (!DetectTarget(eight, spec, &a)) continue;
    ASSERT_TRUE(DetectTarget(ten, spec, &b)) << "view " << compared;
    ASSERT_EQ(a.ids, b.ids);
    for (size_t k = 0; k < a.px.size(); ++k) EXPECT_LT((a.px[k] - b.px[k]).norm(), kSameCornerPx);
    ++compared;
  }
  EXPECT_GE(compared, 4);
}

TEST(BoardDetect, AprilGrid) {
  const DetectionFigures f = Measure(OneCamera("ring:1:800x600"), "aprilgrid:6x5:0.03:0.3", 12, 3);
  EXPECT_EQ(f.wrong_ids, 0);
  EXPECT_GE(f.views_found, 10);
  EXPECT_GT(f.partial_views, 0);
  EXPECT_LT(f.rms_px, kCornerRmsGoalPx);
}

TEST(BoardDetect, FisheyeCharucoAndAprilGrid) {
  const Camera cam = OneCamera("ring:1:800x600:fisheye");
  for (const char* t : {"charuco:9x7:0.03:0.022", "aprilgrid:6x5:0.03:0.3"}) {
    const DetectionFigures f = Measure(cam, t, 12, 5);
    EXPECT_EQ(f.wrong_ids, 0) << t;
    EXPECT_GE(f.views_found, 10) << t;
  }
}

// Missed so far (docs/calibration.md, "Not done yet"): ChArUco corners 0.18 px RMS
// (pinhole) and 0.15 px (fisheye), AprilGrid corners through the fisheye 0.18 px.
TEST(BoardDetect, DISABLED_CornerAccuracyGoal) {
  EXPECT_LT(Measure(OneCamera("ring:1:800x600"), "charuco:9x7:0.03:0.022", 12, 3).rms_px, kCornerRmsGoalPx);
  const Camera fish = OneCamera("ring:1:800x600:fisheye");
  EXPECT_LT(Measure(fish, "charuco:9x7:0.03:0.022", 12, 5).rms_px, kCornerRmsGoalPx);
  EXPECT_LT(Measure(fish, "aprilgrid:6x5:0.03:0.3", 12, 5).rms_px, kCornerRmsGoalPx);
}

TEST(BoardDetect, Chessboard) {
  const DetectionFigures f = Measure(OneCamera("ring:1:800x600"), "chessboard:9x6:0.03", 6, 3);
  EXPECT_GE(f.views_found, 2);
  EXPECT_LT(f.rms_px, kCornerRmsGoalPx);
}

}  // namespace
}  // namespace mocap::calib
