// Floor and L-frame: a rig in an arbitrary frame is brought back to the true world by an
// L-frame or floor markers seen by its cameras.
#include <gtest/gtest.h>

#include <algorithm>

#include "calibrate/floor.h"
#include "core/error.h"
#include "core/rotation.h"
#include "data-synth/rig.h"
#include "data-synth/wand.h"

namespace mocap::calib {
namespace {

constexpr double kFloorCentreTolM = 0.002;    // camera centres after the floor step, vs truth
constexpr double kAngleTolDeg = 0.05;    // camera orientations
constexpr double kFitTolMm = 1.0;        // layout fit residual at 0.1 px noise
constexpr int kFrames = 240;             // two seconds of a static L-frame at 120 fps

synth::StaticMarkersOptions Frames() {
  synth::StaticMarkersOptions o;
  o.frames = kFrames;
  return o;
}

// The truth moved by an arbitrary rigid transform: what a wand calibration gives.
Rig Displaced(const Rig& truth) {
  Rig r = truth;
  Similarity s;
  s.R = RodriguesToMatrix(Eigen::Vector3d(0.3, -0.2, 1.1));
  s.t = Eigen::Vector3d(0.4, -1.2, 2.0);
  TransformRig(s, &r);
  return r;
}

void ExpectMatchesTruth(const Rig& est, const Rig& truth) {
  for (int c = 0; c < truth.size(); ++c) {
    EXPECT_LT((est.cameras[c].pose.CentreInWorld() - truth.cameras[c].pose.CentreInWorld()).norm(), kFloorCentreTolM)
        << truth.cameras[c].name;
    EXPECT_LT(Rad2Deg(RotationAngle(est.cameras[c].pose.R(), truth.cameras[c].pose.R())), kAngleTolDeg);
  }
}

class LFrame : public ::testing::TestWithParam<std::string> {};

TEST_P(LFrame, RecoversTheWorld) {
  const Rig truth = synth::MakeStudioRig();
  FloorOptions opt;
  opt.layout = LFrameLayout::Parse(GetParam());
  const Detections det = synth::SynthesizeStaticMarkers(truth, opt.layout.markers, Frames());
  Rig rig = Displaced(truth);
  const FloorSummary s = SetFloorFromLFrame(det, opt, &rig);
  EXPECT_LT(s.fit_rms_mm, kFitTolMm);
  EXPECT_TRUE(s.warnings.empty()) << s.warnings[0];
  ExpectMatchesTruth(rig, truth);
}

TEST(Floor, ARigOfAnotherSetupIsWarnedOf) {
  const Rig truth = synth::MakeStudioRig();
  FloorOptions opt;
  opt.layout = LFrameLayout::Parse("cs200");
  const Detections det = synth::SynthesizeStaticMarkers(truth, opt.layout.markers, Frames());
  // cam0 and cam1 swapped: the frame is found (among ghosts), but those two cameras do
  // not see it where the rig puts it.
  Rig rig = Displaced(truth);
  std::swap(rig.cameras[0].pose, rig.cameras[1].pose);
  const FloorSummary s = SetFloorFromLFrame(det, opt, &rig);
  ASSERT_EQ(s.warnings.size(), 2u);
  EXPECT_NE(s.warnings[0].find("camera 'cam0'"), std::string::npos) << s.warnings[0];
  EXPECT_NE(s.warnings[1].find("camera 'cam1'"), std::string::npos) << s.warnings[1];
}

INSTANTIATE_TEST_SUITE_P(Layouts, LFrame, ::testing::Values("cs200", "lframe4", "0,0,0.01;0.4,0,0.01;0,0.25,0.01;0.1,0.1,0.05"));

TEST(Floor, PlaneFromFloorMarkers) {
  const Rig truth = synth::MakeStudioRig();
  FloorOptions opt;
  std::vector<Eigen::Vector3d> pts = {{-0.5, -0.4, opt.marker_radius}, {0.6, -0.3, opt.marker_radius},
                                      {0.2, 0.7, opt.marker_radius}, {-0.4, 0.5, opt.marker_radius}};
  const Detections det = synth::SynthesizeStaticMarkers(truth, pts, Frames());
  Rig rig = Displaced(truth);
  const FloorSummary s = SetFloorFromMarkers(det, opt, &rig);
  EXPECT_LT(s.fit_rms_mm, kFitTolMm);
  // Only the floor is fixed: heights and tilt match, the rotation about Z is free.
  for (int c = 0; c < truth.size(); ++c) {
    EXPECT_NEAR(rig.cameras[c].pose.CentreInWorld().z(), truth.cameras[c].pose.CentreInWorld().z(), kFloorCentreTolM);
  }
}

// A static marker off the floor (on a box 5 cm up, on a stand at 0.9 m) beside four on
// it: left out and said, the floor from the four (it had tilted the world: camera heights
// 15 mm off for the box, 280 mm for the stand).
TEST(Floor, AMarkerOffTheFloorIsLeftOut) {
  const Rig truth = synth::MakeStudioRig();
  FloorOptions opt;
  for (const double height : {0.05, 0.9}) {
    std::vector<Eigen::Vector3d> pts = {{-0.5, -0.4, opt.marker_radius}, {0.6, -0.3, opt.marker_radius},
                                        {0.2, 0.7, opt.marker_radius}, {-0.4, 0.5, opt.marker_radius},
                                        {0.1, 0.1, height}};
    const Detections det = synth::SynthesizeStaticMarkers(truth, pts, Frames());
    Rig rig = Displaced(truth);
    const FloorSummary s = SetFloorFromMarkers(det, opt, &rig);
    EXPECT_LT(s.fit_rms_mm, kFitTolMm);
    ASSERT_EQ(s.warnings.size(), 1u) << height;
    EXPECT_NE(s.warnings[0].find("not on the floor plane of the other 4"), std::string::npos) << s.warnings[0];
    for (int c = 0; c < truth.size(); ++c)
      EXPECT_NEAR(rig.cameras[c].pose.CentreInWorld().z(), truth.cameras[c].pose.CentreInWorld().z(), kFloorCentreTolM);
  }
}

// Seven static strays beside a cs200 (ten candidates: the search had stopped at eight,
// so the frame was found or not by the detections' order), and a stray completing the
// frame to a rectangle (a second, turned copy of the layout: the world could be either).
TEST(Floor, StraysBesideTheLFrame) {
  const Rig truth = synth::MakeStudioRig();
  FloorOptions opt;
  opt.layout = LFrameLayout::Parse("cs200");
  std::vector<Eigen::Vector3d> pts = opt.layout.markers;
  for (int k = 0; k < 7; ++k) pts.push_back(Eigen::Vector3d(-1.5 + 0.45 * k, 1.2 - 0.3 * k, 0.01 + 0.1 * k));
  for (const bool reversed : {false, true}) {
    Detections det = synth::SynthesizeStaticMarkers(truth, pts, Frames());
    if (reversed)
      for (auto& frame : det.frames)
        for (auto& cam : frame) std::reverse(cam.begin(), cam.end());
    Rig rig = Displaced(truth);
    EXPECT_GE(SetFloorFromLFrame(det, opt, &rig).points.size(), pts.size());  // more than 8 candidates
    ExpectMatchesTruth(rig, truth);
  }
  std::vector<Eigen::Vector3d> rect = opt.layout.markers;
  rect.push_back(Eigen::Vector3d(0.15, 0.20, 0.01));
  const Detections det = synth::SynthesizeStaticMarkers(truth, rect, Frames());
  Rig rig = Displaced(truth);
  try {
    SetFloorFromLFrame(det, opt, &rig);
    ADD_FAILURE() << "a rectangle of markers was taken for one L-frame";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("two sets of the static markers match"), std::string::npos) << e.what();
  }
}

TEST(Floor, MissingLFrameIsAClearError) {
  const Rig truth = synth::MakeStudioRig();
  FloorOptions opt;
  opt.layout = LFrameLayout::Parse("lframe4");
  // Only three markers present.
  const Detections det = synth::SynthesizeStaticMarkers(truth, {{0, 0, 0.01}, {0.2, 0, 0.01}, {0, 0.3, 0.01}}, {});
  Rig rig = truth;
  EXPECT_THROW(SetFloorFromLFrame(det, opt, &rig), Error);
}

TEST(Floor, LayoutsThatLeaveTheFrameAmbiguousAreRefused) {
  // On one line (exactly or nearly), markers on top of each other, and layouts whose
  // distances survive a relabelling (a square, an isosceles triangle).
  for (const char* bad : {"0,0,0;0.1,0,0;0.3,0,0", "0,0,0;0.1,0,0;0.3,0.001,0", "0,0,0;0,0,0;0.2,0.1,0",
                          "0,0,0;0.2,0,0;0,0.2,0;0.2,0.2,0", "0,0,0;0.2,0,0;0,0.2,0"})
    EXPECT_THROW(LFrameLayout::Parse(bad), UsageError) << bad;
  // Arms of different lengths fix the frame.
  EXPECT_NO_THROW(LFrameLayout::Parse("0,0,0;0.25,0,0;0,0.15,0"));
  EXPECT_NO_THROW(LFrameLayout::Parse("cs200"));
  EXPECT_NO_THROW(LFrameLayout::Parse("lframe4"));
}

}  // namespace
}  // namespace mocap::calib
