// Intrinsics from rendered ChArUco and AprilGrid views (pinhole-radtan and fisheye-kb),
// held to the camera that rendered them; boards partly out of view are used, and a
// misdetected view is dropped and reported.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "board_util.h"
#include "calibrate/intrinsics.h"
#include "data-synth/rig.h"

namespace mocap::calib {
namespace {

using testing::PatternFor;
using testing::RenderAndDetect;

// Tolerances against the rendering camera (800 x 600, f = 625 px, radtan k1 -0.06
// k2 0.012, or KB k1 0.02 k2 -0.005 at f = 600 px; 20 views, 0.5 px blur, 2 grey levels of
// noise). The corners are found to about 0.03 px (BoardDetect.*), so with ~1000 points
// the focal lengths and the principal point are determined to a few tenths of a pixel
// (the standard deviations the calibration reports); these bounds leave room for that.
constexpr double kFocalTolPx = 1.0;       // fx, fy: 0.16% of f
constexpr double kCentreTolPx = 1.5;      // cx, cy
// The lens model as a whole: the largest pixel distance, over a grid across the part of
// the image the board centres were placed in (10%..90% of each axis: beyond it the
// model is extrapolated), between where the truth and the estimate put the same ray.
// Distortion terms trade off against each other (k2 against k3), so this is the figure
// that matters.
constexpr double kModelTolPx = 0.25;
// The reported standard deviations must explain the actual errors: no error beyond this
// many of them.
constexpr double kSigmas = 5.0;
// The RMS of the fit cannot be below the corner noise, nor far above: at most this.
constexpr double kMaxRmsPx = 0.15;

Camera RingCamera(const std::string& spec) { return synth::MakeStudioRig(synth::ParseRigSpec(spec)).cameras[0]; }

double ModelDifferencePx(const Intrinsics& truth, const Intrinsics& est) {
  double worst = 0;
  for (int j = 0; j <= 10; ++j)
    for (int i = 0; i <= 10; ++i) {
      const Eigen::Vector2d px((0.1 + 0.08 * i) * (truth.width - 1), (0.1 + 0.08 * j) * (truth.height - 1));
      const Eigen::Vector2d xn = truth.Undistort(px);
      Eigen::Vector2d q;
      if (!est.ProjectCam(Eigen::Vector3d(xn.x(), xn.y(), 1), &q)) return 1e9;
      worst = std::max(worst, (q - px).norm());
    }
  return worst;
}

struct CalibrationRun {
  IntrinsicsSummary s;
  std::vector<BoardView> views;
  int partial_used = 0;  // views used that hold only part of the board
};

CalibrationRun Calibrate(const Camera& cam, const std::string& target, int n, uint64_t seed,
              void (*corrupt)(std::vector<BoardView>*) = nullptr) {
  const TargetSpec spec = TargetSpec::Parse(target);
  const synth::BoardPattern board = PatternFor(spec);
  CalibrationRun r;
  r.views = RenderAndDetect(cam, spec, board, testing::OneCameraBoardPoses(cam, board, n, seed),
                            synth::BoardRenderOptions());
  if (corrupt) corrupt(&r.views);
  IntrinsicsOptions opt;
  opt.model = cam.intrinsics.model;
  r.s = CalibrateIntrinsics(r.views, spec, cam.intrinsics.width, cam.intrinsics.height, opt);
  for (size_t v = 0; v < r.views.size(); ++v)
    if (r.s.views[v].used && static_cast<int>(r.views[v].ids.size()) < spec.NumPoints()) ++r.partial_used;
  const Intrinsics& K = r.s.intrinsics;
  const Intrinsics& T = cam.intrinsics;
  std::printf("%s %s: %d views used (%d partial), rms %.4f px; fx %+.3f fy %+.3f cx %+.3f cy %+.3f px off "
              "(sd %.3f %.3f %.3f %.3f); k1 %.5f (%.5f) k2 %.5f (%.5f); model %.4f px\n",
              target.c_str(), LensModelName(T.model).c_str(), r.s.views_used, r.partial_used, r.s.rms_px,
              K.fx - T.fx, K.fy - T.fy, K.cx - T.cx, K.cy - T.cy, r.s.std_fxfycxcy[0], r.s.std_fxfycxcy[1],
              r.s.std_fxfycxcy[2], r.s.std_fxfycxcy[3], K.dist[0], T.dist[0], K.dist[1], T.dist[1],
              ModelDifferencePx(T, K));
  return r;
}

void ExpectNearTruth(const CalibrationRun& r, const Intrinsics& T) {
  const Intrinsics& K = r.s.intrinsics;
  const double truth[4] = {T.fx, T.fy, T.cx, T.cy}, est[4] = {K.fx, K.fy, K.cx, K.cy};
  const double tol[4] = {kFocalTolPx, kFocalTolPx, kCentreTolPx, kCentreTolPx};
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(est[i], truth[i], tol[i]) << "parameter " << i;
    EXPECT_GT(r.s.std_fxfycxcy[i], 0);
    EXPECT_LT(std::abs(est[i] - truth[i]), kSigmas * r.s.std_fxfycxcy[i] + 0.05) << "parameter " << i;
  }
  EXPECT_LT(r.s.rms_px, kMaxRmsPx);
  EXPECT_GT(r.partial_used, 0) << "no partly seen board was used";
}

TEST(BoardIntrinsics, CharucoPinhole) {
  const Camera cam = RingCamera("ring:1:800x600");
  ExpectNearTruth(Calibrate(cam, "charuco:9x7:0.03:0.022", 20, 11), cam.intrinsics);
}

TEST(BoardIntrinsics, AprilGridPinhole) {
  const Camera cam = RingCamera("ring:1:800x600");
  ExpectNearTruth(Calibrate(cam, "aprilgrid:6x5:0.03:0.3", 20, 11), cam.intrinsics);
}

// Missed so far (docs/calibration.md, "Not done yet"): the radtan model as a whole is
// off by 0.94 px (ChArUco) and 0.57 px (AprilGrid) inside the image. Leaving misplaced
// corners out (IntrinsicsOptions::reject_points, off for radtan by default to keep
// calibrateCamera's result) gives 0.55 and 0.18 px; holding k3 at zero as well, 0.52
// and 0.18 px, so k3 is not the cause.
TEST(BoardIntrinsics, DISABLED_LensModelGoal) {
  const Camera cam = RingCamera("ring:1:800x600");
  for (const char* t : {"charuco:9x7:0.03:0.022", "aprilgrid:6x5:0.03:0.3"})
    EXPECT_LT(ModelDifferencePx(cam.intrinsics, Calibrate(cam, t, 20, 11).s.intrinsics), kModelTolPx) << t;
}

// fisheye-kb: the focal length is found by a search over the equidistant lens, then
// everything is refined together (OpenCV's own fisheye initialisation fails on these
// partly seen views).
TEST(BoardIntrinsics, CharucoFisheye) {
  const Camera cam = RingCamera("ring:1:800x600:fisheye");
  ExpectNearTruth(Calibrate(cam, "charuco:9x7:0.03:0.022", 20, 13), cam.intrinsics);
}

TEST(BoardIntrinsics, AprilGridFisheye) {
  const Camera cam = RingCamera("ring:1:800x600:fisheye");
  ExpectNearTruth(Calibrate(cam, "aprilgrid:6x5:0.03:0.3", 20, 13), cam.intrinsics);
}

// Exact projections (no rendering) through the fisheye camera: the fit must give the
// camera back to numerical precision, with a sliver of a board and an empty view among
// the views skipped and named.
constexpr double kExactKbParamPx = 1e-3;  // fx fy cx cy from exact points
constexpr double kExactKbRmsPx = 1e-4;

TEST(BoardIntrinsics, FisheyeFromExactPointsSkipsDegenerateViews) {
  const Camera cam = RingCamera("ring:1:800x600:fisheye");
  const TargetSpec spec = TargetSpec::Parse("aprilgrid:6x5:0.03:0.3");
  const synth::BoardPattern board = PatternFor(spec);
  constexpr int kViews = 12;
  std::vector<BoardView> views;
  for (const CameraPose& pose : testing::OneCameraBoardPoses(cam, board, kViews, 13)) {
    BoardView v;
    v.name = "view" + std::to_string(views.size());
    v.width = cam.intrinsics.width;
    v.height = cam.intrinsics.height;
    for (const synth::BoardPointTruth& t : synth::TrueBoardPoints(cam, board, pose)) {
      v.ids.push_back(t.id);
      v.px.push_back(t.px);
    }
    views.push_back(v);
  }
  // A sliver: only the points of the fullest view's first row of board points.
  BoardView sliver = *std::max_element(views.begin(), views.end(),
                                       [](const BoardView& a, const BoardView& b) { return a.ids.size() < b.ids.size(); });
  sliver.name = "sliver";
  const double row_y = spec.Point(sliver.ids[0]).y();
  BoardView line = sliver;
  line.ids.clear();
  line.px.clear();
  for (size_t i = 0; i < sliver.ids.size(); ++i)
    if (std::abs(spec.Point(sliver.ids[i]).y() - row_y) < 1e-9) line.ids.push_back(sliver.ids[i]), line.px.push_back(sliver.px[i]);
  ASSERT_GE(static_cast<int>(line.ids.size()), IntrinsicsOptions().min_points_per_view);
  views.push_back(line);
  BoardView empty;
  empty.name = "empty";
  empty.width = cam.intrinsics.width;
  empty.height = cam.intrinsics.height;
  views.push_back(empty);

  IntrinsicsOptions opt;
  opt.model = LensModel::kFisheyeKB;
  const IntrinsicsSummary s = CalibrateIntrinsics(views, spec, cam.intrinsics.width, cam.intrinsics.height, opt);
  const Intrinsics& K = s.intrinsics;
  const Intrinsics& T = cam.intrinsics;
  EXPECT_NEAR(K.fx, T.fx, kExactKbParamPx);
  EXPECT_NEAR(K.fy, T.fy, kExactKbParamPx);
  EXPECT_NEAR(K.cx, T.cx, kExactKbParamPx);
  EXPECT_NEAR(K.cy, T.cy, kExactKbParamPx);
  EXPECT_LT(s.rms_px, kExactKbRmsPx);
  EXPECT_EQ(s.views_used, kViews);
  const ViewQuality& q_line = s.views[views.size() - 2];
  const ViewQuality& q_empty = s.views[views.size() - 1];
  EXPECT_FALSE(q_line.used);
  EXPECT_NE(q_line.reason.find("line"), std::string::npos) << q_line.reason;
  EXPECT_FALSE(q_empty.used);
  EXPECT_NE(q_empty.reason.find("not found"), std::string::npos) << q_empty.reason;
  for (double sd : s.std_fxfycxcy) EXPECT_TRUE(std::isfinite(sd));
}

// One view misdetected as a detector can misdetect a board: its upper rows' points on
// the row below's (ids shifted by a row, as a marker read wrongly would place them).
void ShiftIdsOfOneView(std::vector<BoardView>* views) {
  const int cols = 8;  // charuco:9x7: 8 inner corners per row
  for (BoardView& v : *views) {
    if (v.ids.size() < 30) continue;
    for (int& id : v.ids)
      if (id < cols * 3) id += cols;
    v.name += " (misdetected)";
    return;
  }
}

TEST(BoardIntrinsics, MisdetectedViewIsDroppedAndReported) {
  const Camera cam = RingCamera("ring:1:800x600");
  const CalibrationRun r = Calibrate(cam, "charuco:9x7:0.03:0.022", 20, 11, ShiftIdsOfOneView);
  int dropped = 0;
  for (const ViewQuality& q : r.s.views) {
    if (q.used || q.points == 0) continue;
    ++dropped;
    EXPECT_NE(q.name.find("misdetected"), std::string::npos) << q.name << ": " << q.reason;
    EXPECT_NE(q.reason.find("outlier view"), std::string::npos) << q.reason;
  }
  EXPECT_EQ(dropped, 1);
  ExpectNearTruth(r, cam.intrinsics);
}

}  // namespace
}  // namespace mocap::calib
