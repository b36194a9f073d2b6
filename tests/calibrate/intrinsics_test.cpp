// Intrinsics from OpenCV's own chessboard sample images, held to OpenCV 4.6's result.
#include <gtest/gtest.h>

#include <filesystem>

#include "calibrate/intrinsics.h"
#include "core/error.h"
#include "formats/image_io.h"
#include "test_util.h"

namespace mocap::calib {
namespace {

// OpenCV 4.6 calibrateCamera, default flags, on left01..14.jpg.
constexpr double kRefRms = 0.4088, kRefFx = 536.07, kRefFy = 536.02, kRefCx = 342.37, kRefCy = 235.54;
constexpr double kParamTolPx = 0.5;    // fx fy cx cy within this
constexpr double kRmsTolFraction = 0.01;

std::vector<BoardView> LeftViews(const std::string& data, const TargetSpec& spec) {
  const std::string dir = data + "/calib/opencv-left";
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".jpg") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files.size(), 13u);
  std::vector<BoardView> views;
  for (const auto& f : files) {
    BoardView v;
    v.name = f;
    DetectTarget(ReadImage(f), spec, &v);
    views.push_back(v);
  }
  return views;
}

TEST(Intrinsics, OpenCvLeftImages) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const TargetSpec spec = TargetSpec::Parse("chessboard:9x6:0.025");
  const std::vector<BoardView> views = LeftViews(data, spec);
  const IntrinsicsSummary s = CalibrateIntrinsics(views, spec, 640, 480, IntrinsicsOptions());
  EXPECT_NEAR(s.intrinsics.fx, kRefFx, kParamTolPx);
  EXPECT_NEAR(s.intrinsics.fy, kRefFy, kParamTolPx);
  EXPECT_NEAR(s.intrinsics.cx, kRefCx, kParamTolPx);
  EXPECT_NEAR(s.intrinsics.cy, kRefCy, kParamTolPx);
  EXPECT_NEAR(s.rms_px, kRefRms, kRmsTolFraction * kRefRms);
  EXPECT_EQ(s.views_used, 13);
  // left02 fits four times worse than the rest: kept (it is a whole board) but reported.
  ASSERT_FALSE(s.warnings.empty());
  EXPECT_NE(s.warnings[0].find("left02"), std::string::npos);
  // Uncertainties are positive and small against the values.
  for (double sd : s.std_fxfycxcy) {
    EXPECT_GT(sd, 0);
    EXPECT_LT(sd, 5);
  }
  std::printf("rms %.4f fx %.3f fy %.3f cx %.3f cy %.3f (sd %.3f %.3f %.3f %.3f)\n", s.rms_px,
              s.intrinsics.fx, s.intrinsics.fy, s.intrinsics.cx, s.intrinsics.cy, s.std_fxfycxcy[0],
              s.std_fxfycxcy[1], s.std_fxfycxcy[2], s.std_fxfycxcy[3]);
}

TEST(Intrinsics, ViewsThatDoNotDetermineTheCameraAreRefused) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const TargetSpec spec = TargetSpec::Parse("chessboard:9x6:0.025");
  const std::vector<BoardView> views = LeftViews(data, spec);
  // One view three times: the fit would be good, but the focal length not pinned down.
  // The copies are told apart as the same view, under either lens model (the fisheye
  // fit had calibrated from four copies, fx 554.7 with an sd of 2.9 px, truth ~536).
  for (LensModel model : {LensModel::kPinholeRadtan, LensModel::kFisheyeKB}) {
    IntrinsicsOptions opt;
    opt.model = model;
    const std::vector<BoardView> same = {views[0], views[0], views[0], views[0]};
    try {
      CalibrateIntrinsics(same, spec, 640, 480, opt);
      ADD_FAILURE() << "a repeated view calibrated";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("3 are the same view as another"), std::string::npos) << e.what();
    }
  }
  // Views all facing the camera, each its own: the fit does not pin the focal length.
  std::vector<BoardView> facing = {views[0], views[0], views[0]};
  for (size_t v = 1; v < facing.size(); ++v)
    for (auto& p : facing[v].px) p += Eigen::Vector2d(3.0 * double(v), 2.0 * double(v));  // the board slid
  try {
    CalibrateIntrinsics(facing, spec, 640, 480, IntrinsicsOptions());
    ADD_FAILURE() << "views that do not determine the camera calibrated";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("do not determine the camera"), std::string::npos) << e.what();
  }
}

TEST(Intrinsics, StricterThresholdDropsTheWorstView) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const TargetSpec spec = TargetSpec::Parse("chessboard:9x6:0.025");
  IntrinsicsOptions opt;
  opt.outlier_view_min_px = 1.0;
  const IntrinsicsSummary s = CalibrateIntrinsics(LeftViews(data, spec), spec, 640, 480, opt);
  EXPECT_EQ(s.views_used, 12);
  for (const auto& v : s.views) {
    if (!v.used) {
      EXPECT_NE(v.name.find("left02"), std::string::npos);
    }
  }
  EXPECT_LT(s.rms_px, 0.3);
}

TEST(Intrinsics, TooFewViewsNamesThem) {
  const TargetSpec spec = TargetSpec::Parse("chessboard:9x6:0.025");
  std::vector<BoardView> views(2);
  views[0].name = "a.png";
  views[1].name = "b.png";
  try {
    CalibrateIntrinsics(views, spec, 640, 480, IntrinsicsOptions());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a.png"), std::string::npos) << e.what();
  }
}

TEST(TargetSpec, ParsesAndRejects) {
  const TargetSpec c = TargetSpec::Parse("charuco:8x6:0.04:0.03:5x5_100");
  EXPECT_EQ(c.NumPoints(), 35);
  const TargetSpec a = TargetSpec::Parse("aprilgrid:6x6:0.088:0.3");
  EXPECT_EQ(a.NumPoints(), 144);
  EXPECT_NEAR(a.Point(4 * 1 + 0).x(), 0.088 * 1.3, 1e-12);
  EXPECT_THROW(TargetSpec::Parse("chessboard:9x6"), UsageError);
  EXPECT_THROW(TargetSpec::Parse("circles:9x6:0.1"), UsageError);
  EXPECT_THROW(TargetSpec::Parse("chessboard:9x6:-1"), UsageError);
  EXPECT_THROW(TargetSpec::Parse("chessboard:9x6x3:0.025"), UsageError);
  EXPECT_THROW(TargetSpec::Parse("chessboard:9x6abc:0.025"), UsageError);
  // More markers or tags than the dictionary holds: said at once, with the counts.
  auto message = [](const std::string& spec) {
    try {
      TargetSpec::Parse(spec);
    } catch (const UsageError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message("aprilgrid:30x30:0.03:0.3").find("needs 900 tags, tag36h11 has 587"), std::string::npos);
  EXPECT_NE(message("aprilgrid:7x6:0.03:0.3:tag16h5").find("needs 42 tags, tag16h5 has 30"), std::string::npos);
  EXPECT_NE(message("charuco:11x11:0.03:0.02").find("needs 60 markers, dictionary 4x4_50 has 50"), std::string::npos);
  EXPECT_EQ(message("charuco:11x11:0.03:0.02:4x4_100"), "accepted");
}

}  // namespace
}  // namespace mocap::calib
