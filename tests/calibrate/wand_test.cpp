// Wand calibration against the ground truth of synthetic wand waves: accuracy of the
// poses, the residuals against their statistical floor, robustness to outliers and
// missing detections, and clear errors on degenerate input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <random>

#include "calibrate/geometry.h"
#include "calibrate/wand.h"
#include "calibrate/wand_cost.h"
#include "core/error.h"
#include "core/rotation.h"
#include "data-synth/rig.h"
#include "data-synth/wand.h"

namespace mocap::calib {
namespace {

constexpr double kNoisePx = 0.1;          // centroid noise per axis
constexpr double kFloorTolerance = 0.05;  // RMS within 5% of the statistical floor
// Accuracy held for the short default runs (600 frames); the 3000-frame figures of
// docs/calibration.md come from the long test below.
constexpr double kCentreTolShortM = 0.0005;
constexpr double kAngleTolShortDeg = 0.01;
constexpr double kCentreTolTwoMarkerShortM = 0.001;
constexpr double kCentreTolLongM = 0.0002;
constexpr double kAngleTolLongDeg = 0.005;
constexpr double kWandStdExcess = 1.05;  // wand length scatter over what noise alone gives

// RMS of 2D errors expected at the optimum: each axis sigma * sqrt(1 - p/r).
double StatisticalFloor(const WandSummary& s) {
  const double r = 2.0 * s.observations;
  return std::sqrt(2.0) * kNoisePx * std::sqrt(1.0 - s.parameters / r);
}

Rig IntrinsicsOnly(const Rig& truth) {
  Rig r = truth;
  for (Camera& c : r.cameras) {
    c.has_pose = false;
    c.pose = CameraPose();
  }
  return r;
}

struct Outcome {
  WandSummary summary;
  RigComparison cmp;
};

Outcome RunWave(int frames, std::vector<double> spacings, double missing, double outliers,
            uint64_t seed = 7) {
  const Rig truth = synth::MakeStudioRig();
  synth::WandWaveOptions wo;
  wo.frames = frames;
  wo.spacings = spacings;
  wo.noise_px = kNoisePx;
  wo.missing_fraction = missing;
  wo.outlier_fraction = outliers;
  wo.seed = seed;
  const synth::WandWave wave = synth::SynthesizeWandWave(truth, wo);
  WandOptions opt;
  opt.wand.spacings = spacings;
  Rig rig = IntrinsicsOnly(truth);
  Outcome out;
  out.summary = CalibrateRigFromWand(wave.detections, opt, &rig);
  out.cmp = CompareRigs(rig, truth, /*with_scale=*/false);
  return out;
}

void ExpectAccurate(const Outcome& o, double centre_tol_m, double angle_tol_deg) {
  const double floor = StatisticalFloor(o.summary);
  EXPECT_NEAR(o.summary.rms_px, floor, kFloorTolerance * floor);
  EXPECT_LT(o.cmp.max_centre_error_m, centre_tol_m);
  EXPECT_LT(Rad2Deg(o.cmp.max_angle_error_rad), angle_tol_deg);
  // The free triangulation's length scatter is bounded below by the centroid noise; a
  // good calibration adds nothing to it.
  EXPECT_LT(o.summary.wand_length_std_mm, kWandStdExcess * o.summary.wand_length_noise_std_mm);
  // The same for the joint triangulation (collinear at the known ratios, length free).
  EXPECT_LT(o.summary.wand_length_joint_std_mm,
            kWandStdExcess * o.summary.wand_length_joint_noise_std_mm);
  EXPECT_GT(o.summary.wand_length_frames, 0);
  for (double e : o.cmp.centre_error_m) EXPECT_TRUE(std::isfinite(e));
  std::printf("rms %.5f px (floor %.5f), centres max %.4f mm, angle max %.5f deg, wand free %.3f +- %.3f mm "
              "(noise alone %.3f), joint %.3f +- %.3f mm (noise alone %.3f), %d frames, %.2f s (adjustment %.2f s)\n",
              o.summary.rms_px, floor, 1000 * o.cmp.max_centre_error_m,
              Rad2Deg(o.cmp.max_angle_error_rad), o.summary.wand_length_mean_mm,
              o.summary.wand_length_std_mm, o.summary.wand_length_noise_std_mm,
              o.summary.wand_length_joint_mean_mm, o.summary.wand_length_joint_std_mm,
              o.summary.wand_length_joint_noise_std_mm, o.summary.wand_length_frames,
              o.summary.seconds, o.summary.bundle_seconds);
}

TEST(WandCalibration, ThreeMarkerWandReachesTheFloor) {
  ExpectAccurate(RunWave(600, {0.2, 0.3}, 0, 0), kCentreTolShortM, kAngleTolShortDeg);
}

TEST(WandCalibration, TwoMarkerWand) {
  // Two markers give a frame 4 equations fewer than three: looser in the short run.
  ExpectAccurate(RunWave(600, {0.5}, 0, 0), kCentreTolTwoMarkerShortM, kAngleTolShortDeg);
}

TEST(WandCalibration, OutliersAndMissing) {
  const Outcome o = RunWave(600, {0.2, 0.3}, 0.05, 0.02);
  ExpectAccurate(o, kCentreTolShortM, kAngleTolShortDeg);
  int dropped = 0;
  for (const auto& c : o.summary.cameras) dropped += c.outliers;
  EXPECT_GT(dropped, 0);
}

// The figures of docs/calibration.md: studio-8, 3000 frames. Runs when
// MOCAP_LONG_TESTS is set (or with --gtest_also_run_disabled_tests).
TEST(WandCalibration, DISABLED_Studio8Full) {
  ExpectAccurate(RunWave(3000, {0.2, 0.3}, 0, 0), kCentreTolLongM, kAngleTolLongDeg);
  ExpectAccurate(RunWave(3000, {0.2, 0.3}, 0.05, 0.02), kCentreTolLongM, kAngleTolLongDeg);
}

}  // namespace
}  // namespace mocap::calib

namespace mocap::calib {
namespace {

synth::WandWave SmallWave(const Rig& truth, uint64_t seed = 3) {
  synth::WandWaveOptions wo;
  wo.frames = 300;
  wo.spacings = {0.5};
  wo.seed = seed;
  return synth::SynthesizeWandWave(truth, wo);
}

std::string ErrorOf(const Detections& det, const Rig& truth) {
  WandOptions opt;
  opt.wand.spacings = {0.5};
  Rig rig = IntrinsicsOnly(truth);
  try {
    CalibrateRigFromWand(det, opt, &rig);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(WandDegenerate, CameraThatSeesNothingIsNamed) {
  const Rig truth = synth::MakeStudioRig();
  synth::WandWave w = SmallWave(truth);
  for (auto& f : w.detections.frames) f[5].clear();
  EXPECT_NE(ErrorOf(w.detections, truth).find("'cam5' never saw the wand"), std::string::npos);
}

TEST(WandDegenerate, TooFewViewsIsNamed) {
  const Rig truth = synth::MakeStudioRig();
  synth::WandWave w = SmallWave(truth);
  for (int f = 10; f < w.detections.num_frames(); ++f) w.detections.frames[f][2].clear();
  EXPECT_NE(ErrorOf(w.detections, truth).find("'cam2' saw the wand in only"), std::string::npos);
}

TEST(WandDegenerate, PointsOnALineAreRejected) {
  const Rig truth = synth::MakeStudioRig();
  // The wand slides along one straight line without turning.
  Detections det;
  det.Resize(200, truth.size());
  for (int f = 0; f < 200; ++f) {
    const Eigen::Vector3d c(-1.0 + f * 0.01, 0.2, 1.0), d(0, 0, 1);
    for (int ci = 0; ci < truth.size(); ++ci)
      for (double o : {-0.25, 0.25}) {
        Eigen::Vector2d px;
        if (truth.cameras[ci].Project(c + o * d, &px) && truth.cameras[ci].InImage(px))
          det.frames[f][ci].push_back({px.x(), px.y(), 10, 100});
      }
  }
  const std::string e = ErrorOf(det, truth);
  EXPECT_NE(e.find("camera '"), std::string::npos) << e;
  EXPECT_NE(e.find("line"), std::string::npos) << e;
}

// 600 frames of the 3-marker wand at the test noise.
synth::WandWaveOptions ShortThreeMarkerWave() {
  synth::WandWaveOptions wo;
  wo.frames = 600;
  wo.spacings = {0.2, 0.3};
  wo.noise_px = kNoisePx;
  return wo;
}

// Calibrates `truth`'s intrinsics-only copy from a wave of `truth` (the rig in *rig).
WandSummary CalibrateWave(const Rig& truth, const synth::WandWaveOptions& wo, const WandOptions& opt, Rig* rig) {
  const synth::WandWave w = synth::SynthesizeWandWave(truth, wo);
  *rig = IntrinsicsOnly(truth);
  return CalibrateRigFromWand(w.detections, opt, rig);
}

// Stray centroids (reflections, other markers) beside the wand: frames with up to 32
// centroids are searched (8 had been the limit: 5 strays a frame on average left out 38%
// of the frames); a camera's frame left out for strays is taken back when the wand the
// other cameras see picks its markers out; frames still left out are counted and warned
// of, and a camera that the strays leave with too few frames is told so, not that it
// never saw the wand.
TEST(WandDegenerate, StrayCentroidsAreSearchedThroughAndTold) {
  const Rig truth = synth::MakeStudioRig(synth::ParseRigSpec("ring:3"));
  synth::WandWaveOptions wo = ShortThreeMarkerWave();
  wo.spurious_per_frame = 5;
  WandOptions opt;
  opt.wand.spacings = wo.spacings;
  {
    const synth::WandWave w = synth::SynthesizeWandWave(truth, wo);
    Rig rig = IntrinsicsOnly(truth);
    opt.recover_stray_frames = false;
    const WandSummary left = CalibrateRigFromWand(w.detections, opt, &rig);
    EXPECT_GT(left.frames_used, wo.frames * 2 / 3);
    EXPECT_LT(CompareRigs(rig, truth, false).max_centre_error_m, kCentreTolShortM);
    bool told = false;
    for (const auto& m : left.warnings) told |= m.find("left out: mask reflections") != std::string::npos;
    EXPECT_TRUE(told);
    EXPECT_EQ(left.recovered_views, 0);
    opt.recover_stray_frames = true;
    rig = IntrinsicsOnly(truth);
    const WandSummary back = CalibrateRigFromWand(w.detections, opt, &rig);
    EXPECT_LT(CompareRigs(rig, truth, false).max_centre_error_m, kCentreTolShortM);
    int views_left = 0, views_back = 0;
    for (int c = 0; c < truth.size(); ++c) {
      views_left += left.cameras[c].views;
      views_back += back.cameras[c].views;
    }
    // Nearly every view taken back is kept by the adjustment (ring of 3, seed 1: all).
    EXPECT_GT(back.recovered_views, views_left / 10);
    EXPECT_GE(views_back, views_left + back.recovered_views * 9 / 10);
  }
  wo.spurious_per_frame = 20;
  const synth::WandWave w = synth::SynthesizeWandWave(truth, wo);
  Rig rig = IntrinsicsOnly(truth);
  try {
    CalibrateRigFromWand(w.detections, opt, &rig);
    ADD_FAILURE() << "calibrated through 20 strays a frame";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.find("never saw the wand"), std::string::npos) << m;
    EXPECT_NE(m.find("frames with stray centroids"), std::string::npos) << m;
    EXPECT_NE(m.find("left out: mask reflections"), std::string::npos) << m;
  }
}

// Static spots (reflections, lamps, other cameras' strobes: 3 per camera, in every frame)
// leave a 1- or 2-marker wand ambiguous in every frame of every camera. They are masked
// before the wand is looked for; the few spot detections the mask misses (those jittered
// past its 0.3 px radius) are picked out by the other cameras' wand. The calibration
// then keeps (nearly) every view of the clean wave and its accuracy.
TEST(WandDegenerate, StaticReflectionsAreMasked) {
  const Rig truth = synth::MakeStudioRig();
  for (const std::vector<double> spacings : {std::vector<double>{0.5}, std::vector<double>{0.0}}) {
    SCOPED_TRACE(spacings[0] == 0 ? "one LED" : "two markers");
    synth::WandWaveOptions wo = ShortThreeMarkerWave();
    wo.spacings = spacings;
    WandOptions opt;
    opt.wand.spacings = spacings;
    Rig clean_rig, rig;
    const WandSummary clean = CalibrateWave(truth, wo, opt, &clean_rig);
    wo.reflections = 3;
    const WandSummary s = CalibrateWave(truth, wo, opt, &rig);
    EXPECT_EQ(s.static_spots, 3 * truth.size());
    const bool one_led = spacings[0] == 0;
    const RigComparison cmp = CompareRigs(rig, truth, one_led);
    EXPECT_LT(cmp.max_centre_error_m, one_led ? kCentreTolShortM : kCentreTolTwoMarkerShortM);
    EXPECT_LT(Rad2Deg(cmp.max_angle_error_rad), kAngleTolShortDeg);
    for (int c = 0; c < truth.size(); ++c) {
      EXPECT_EQ(s.cameras[c].static_spots, 3);
      // A spot merging with a marker hides that marker's image in this wave alone.
      EXPECT_GE(s.cameras[c].views, clean.cameras[c].views * 98 / 100) << truth.cameras[c].name;
    }
    // Without the mask, every frame of a camera shows more centroids than the wand's markers.
    opt.mask.enabled = false;
    EXPECT_THROW(CalibrateWave(truth, wo, opt, &rig), Error);
  }
}

// A wave whose initialisation starts badly (studio-8, 600 frames, half a stray a frame,
// seed 1: 7.1 px RMS after the initialisation) once lost 1,307 of its views as outliers
// (every view more than 4 init thresholds off, and those dropped while a camera was
// still far off) and with them 0.46 mm of accuracy. Everything set aside is judged again
// from the adjusted poses: the views are kept, and the accuracy with them.
TEST(WandDegenerate, ABadStartLosesNoViews) {
  const Rig truth = synth::MakeStudioRig();
  synth::WandWaveOptions wo = ShortThreeMarkerWave();
  wo.seed = 1;
  WandOptions opt;
  opt.wand.spacings = wo.spacings;
  Rig clean_rig, rig;
  const WandSummary clean = CalibrateWave(truth, wo, opt, &clean_rig);
  wo.spurious_per_frame = 0.5;
  const WandSummary s = CalibrateWave(truth, wo, opt, &rig);
  EXPECT_GT(s.initial_rms_px, 2.0);  // the bad start this test is about
  int views = 0, clean_views = 0, outliers = 0;
  for (int c = 0; c < truth.size(); ++c) {
    views += s.cameras[c].views;
    clean_views += clean.cameras[c].views;
    outliers += s.cameras[c].outliers;
  }
  EXPECT_GE(views, clean_views * 99 / 100);
  EXPECT_LT(outliers, views / 100);
  EXPECT_LT(CompareRigs(rig, truth, false).max_centre_error_m, kCentreTolShortM);
  EXPECT_LT(Rad2Deg(CompareRigs(rig, truth, false).max_angle_error_rad), kAngleTolShortDeg);
}

TEST(WandSpec, ParsesAndRejects) {
  EXPECT_EQ(WandSpec::Parse("0.2,0.3").spacings.size(), 2u);
  EXPECT_EQ(WandSpec::Parse("0").NumMarkers(), 1);
  for (const char* bad : {"0.5,", ",0.5", "0x1p-1", "0.2,abc", "-0.5", "0.1,0.1,0.1"})
    EXPECT_THROW(WandSpec::Parse(bad), UsageError) << bad;
}

TEST(WandRefine, BumpedCameraIsReposed) {
  const Rig truth = synth::MakeStudioRig();
  const synth::WandWaveOptions wo = ShortThreeMarkerWave();
  const synth::WandWave w = synth::SynthesizeWandWave(truth, wo);
  Rig old = truth;
  // Camera 3 was knocked by 2 degrees.
  old.cameras[3].pose.rvec += Eigen::Vector3d(0.02, -0.025, 0.01);
  WandOptions opt;
  opt.wand.spacings = wo.spacings;
  opt.refine_existing = true;
  const WandSummary s = CalibrateRigFromWand(w.detections, opt, &old);
  const RigComparison c = CompareRigs(old, truth, false);
  EXPECT_LT(c.max_centre_error_m, kCentreTolShortM);
  EXPECT_LT(Rad2Deg(c.max_angle_error_rad), kAngleTolShortDeg);
  // cam3 is named, and no other camera.
  int named = 0, others = 0;
  for (const auto& m : s.warnings) {
    named += m.find("'cam3' had moved") != std::string::npos;
    others += m.find("had moved") != std::string::npos && m.find("'cam3'") == std::string::npos;
  }
  EXPECT_EQ(named, 1);
  EXPECT_EQ(others, 0);
}

// A camera moved 5 cm or 20 cm along its x axis in a ring of 6: it alone is named (the
// points the others triangulated had named every camera, the moved one spoiling them),
// and an unmoved rig names none.
TEST(WandRefine, OnlyTheMovedCameraIsNamed) {
  const Rig truth = synth::MakeStudioRig(synth::ParseRigSpec("ring:6"));
  const synth::WandWaveOptions wo = ShortThreeMarkerWave();
  const synth::WandWave w = synth::SynthesizeWandWave(truth, wo);
  for (double moved_m : {0.0, 0.05, 0.2}) {
    Rig old = truth;
    old.cameras[3].pose.tvec.x() += moved_m;
    WandOptions opt;
    opt.wand.spacings = wo.spacings;
    opt.refine_existing = true;
    const WandSummary s = CalibrateRigFromWand(w.detections, opt, &old);
    std::vector<std::string> named;
    std::string all;
    for (const auto& m : s.warnings)
      if (m.find("had moved") != std::string::npos) named.push_back(m), all += m + "; ";
    if (moved_m == 0) {
      EXPECT_TRUE(named.empty()) << all;
    } else {
      ASSERT_EQ(named.size(), 1u) << moved_m << " m: " << all;
      EXPECT_NE(named[0].find("'cam3'"), std::string::npos) << all;
    }
    EXPECT_LT(CompareRigs(old, truth, false).max_centre_error_m, kCentreTolShortM) << moved_m;
  }
}

// Intrinsics that are a little off (as from a board calibration done at another focus,
// or a nominal lens) are refined by the wave itself: every camera's fx fy cx cy k1 k2.
// The studio's 1000 px focal length is determined by 600 frames of wand to a fraction
// of a pixel; the bounds allow for that, and are a tenth of the errors put in.
constexpr double kRefinedFocalTolPx = 1.0;   // of 10 px put in (1%)
constexpr double kRefinedCentreTolPx = 1.0;  // of 8 px put in
constexpr double kRefinedK1Tol = 0.004;      // of 0.04 put in
// The poses then carry what is left of the intrinsics' errors: a principal point off by
// d px turns the camera by d / f rad, a focal length off by d px moves it along its axis
// by d / f of its ~5 m distance.
constexpr double kStudioFocalPx = 1000;
constexpr double kStudioDistanceM = 5;
constexpr double kRefinedCentreTolM = kRefinedFocalTolPx / kStudioFocalPx * kStudioDistanceM;
constexpr double kRefinedAngleTolDeg = kRefinedCentreTolPx / kStudioFocalPx * 180 / 3.14159265358979;

TEST(WandRefine, IntrinsicsAreRefinedByTheWave) {
  const Rig truth = synth::MakeStudioRig();
  const synth::WandWaveOptions wo = ShortThreeMarkerWave();
  const synth::WandWave w = synth::SynthesizeWandWave(truth, wo);
  Rig rig = IntrinsicsOnly(truth);
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    Intrinsics& in = rig.cameras[c].intrinsics;
    const double sign = c % 2 ? 1 : -1;  // some too long, some too short
    in.fx += sign * 0.01 * in.fx;
    in.fy += sign * 0.01 * in.fy;
    in.cx += 8 * sign;
    in.cy -= 8 * sign;
    in.dist[0] += 0.04 * sign;
  }
  WandOptions opt;
  opt.wand.spacings = wo.spacings;
  opt.refine_intrinsics = true;
  const WandSummary s = CalibrateRigFromWand(w.detections, opt, &rig);
  const RigComparison cmp = CompareRigs(rig, truth, false);
  // With the intrinsics right, the fit reaches the floor its parameters allow.
  const double floor = StatisticalFloor(s);
  EXPECT_NEAR(s.rms_px, floor, kFloorTolerance * floor);
  EXPECT_LT(cmp.max_centre_error_m, kRefinedCentreTolM);
  EXPECT_LT(Rad2Deg(cmp.max_angle_error_rad), kRefinedAngleTolDeg);
  double worst_f = 0, worst_c = 0, worst_k1 = 0;
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    const Intrinsics &e = rig.cameras[c].intrinsics, &t = truth.cameras[c].intrinsics;
    worst_f = std::max({worst_f, std::abs(e.fx - t.fx), std::abs(e.fy - t.fy)});
    worst_c = std::max({worst_c, std::abs(e.cx - t.cx), std::abs(e.cy - t.cy)});
    worst_k1 = std::max(worst_k1, std::abs(e.dist[0] - t.dist[0]));
  }
  EXPECT_LT(worst_f, kRefinedFocalTolPx);
  EXPECT_LT(worst_c, kRefinedCentreTolPx);
  EXPECT_LT(worst_k1, kRefinedK1Tol);
  std::printf("refined intrinsics: rms %.5f px (floor %.5f), worst fx/fy %.3f px, cx/cy %.3f px, k1 %.5f; "
              "centres max %.4f mm, angle max %.5f deg\n",
              s.rms_px, floor, worst_f, worst_c, worst_k1, 1000 * cmp.max_centre_error_m,
              Rad2Deg(cmp.max_angle_error_rad));
}

}  // namespace
}  // namespace mocap::calib

namespace mocap::calib {
namespace {

// The hand-written Jacobians of the adjustment against Ceres' automatic derivatives of
// the templated residuals, which are exact to rounding.
constexpr double kJacobianRelTol = 1e-9;  // largest entry difference / largest entry, per block

// Largest |a - b| over a row-major block, relative to its largest |b|.
double RelativeDifference(const std::vector<double>& a, const std::vector<double>& b) {
  double diff = 0, scale = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    diff = std::max(diff, std::abs(a[i] - b[i]));
    scale = std::max(scale, std::abs(b[i]));
  }
  return scale > 0 ? diff / scale : diff;
}

struct JacobianCase {
  LensModel model;
  int markers;
  bool free_intrinsics;
};

class WandJacobian : public ::testing::TestWithParam<JacobianCase> {};

TEST_P(WandJacobian, AnalyticMatchesAutomatic) {
  const JacobianCase jc = GetParam();
  const int n = jc.markers;
  const Rig rig = synth::MakeStudioRig();
  std::mt19937_64 rng(11 + n);
  std::uniform_real_distribution<double> u(-1, 1);
  const double offsets[3] = {0, n == 3 ? 0.2 : 0.5, 0.5};
  int checked = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Camera& cam = rig.cameras[trial % rig.size()];
    const Intrinsics& K = cam.intrinsics;
    double intr[kWandIntrSize] = {K.fx, K.fy, K.cx, K.cy, -0.21, 0.06, 0.0012, -0.0007, 0.012};
    if (jc.model == LensModel::kFisheyeKB) {
      const double kb[5] = {0.04, -0.012, 0.003, -0.0004, 0};
      std::copy(kb, kb + 5, intr + 4);
    }
    // Poses from the studio, one at the identity (the fixed camera's), one with a tiny
    // rotation; wands 3..6 m in front of the camera, turned every way.
    double pose[6];
    Eigen::Vector3d rvec = cam.pose.rvec, tvec = cam.pose.tvec;
    if (trial == 0) rvec.setZero(), tvec.setZero();
    if (trial == 1) rvec = Eigen::Vector3d(1e-9, -2e-9, 5e-10), tvec.setZero();
    for (int a = 0; a < 3; ++a) pose[a] = rvec[a], pose[3 + a] = tvec[a];
    const CameraPose cp{rvec, tvec};
    const Eigen::Vector3d in_cam(0.8 * u(rng), 0.6 * u(rng), 4.5 + 1.5 * u(rng));
    const Eigen::Vector3d X0 = cp.R().transpose() * (in_cam - tvec);
    const Eigen::Vector3d d = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    double wand[6] = {X0.x(), X0.y(), X0.z(), d.x(), d.y(), d.z()};
    double observed[6];
    for (double& v : observed) v = 640 + 400 * u(rng);
    std::unique_ptr<ceres::CostFunction> analytic(NewWandCost(
        WandDerivatives::kAnalytic, jc.model, n, offsets, observed, intr, jc.free_intrinsics));
    std::unique_ptr<ceres::CostFunction> automatic(NewWandCost(
        WandDerivatives::kAutomatic, jc.model, n, offsets, observed, intr, jc.free_intrinsics));
    const std::vector<int32_t>& sizes = automatic->parameter_block_sizes();
    ASSERT_EQ(analytic->parameter_block_sizes(), sizes);
    ASSERT_EQ(analytic->num_residuals(), 2 * n);
    const double* params[3] = {pose, wand, intr};
    std::vector<std::vector<double>> ja(sizes.size()), jb(sizes.size());
    double* pa[3];
    double* pb[3];
    for (size_t k = 0; k < sizes.size(); ++k) {
      ja[k].assign(2 * n * sizes[k], 0);
      jb[k].assign(2 * n * sizes[k], 0);
      pa[k] = ja[k].data();
      pb[k] = jb[k].data();
    }
    std::vector<double> ra(2 * n), rb(2 * n), r_only(2 * n);
    ASSERT_TRUE(analytic->Evaluate(params, ra.data(), pa));
    ASSERT_TRUE(automatic->Evaluate(params, rb.data(), pb));
    ASSERT_TRUE(analytic->Evaluate(params, r_only.data(), nullptr));
    EXPECT_LT(RelativeDifference(ra, rb), 1e-12);
    EXPECT_EQ(ra, r_only);
    for (size_t k = 0; k < sizes.size(); ++k)
      EXPECT_LT(RelativeDifference(ja[k], jb[k]), kJacobianRelTol) << "block " << k << ", trial " << trial;
    ++checked;
  }
  EXPECT_EQ(checked, 40);
}

INSTANTIATE_TEST_SUITE_P(
    Models, WandJacobian,
    ::testing::Values(JacobianCase{LensModel::kPinholeRadtan, 3, false},
                      JacobianCase{LensModel::kPinholeRadtan, 2, false},
                      JacobianCase{LensModel::kPinholeRadtan, 1, false},
                      JacobianCase{LensModel::kPinholeRadtan, 3, true},
                      JacobianCase{LensModel::kFisheyeKB, 3, false},
                      JacobianCase{LensModel::kFisheyeKB, 2, true},
                      JacobianCase{LensModel::kFisheyeKB, 1, true}));

TEST(WandJacobian, PointBehindTheCameraFailsTheEvaluation) {
  const double offsets[3] = {0, 0.5, 0};
  const double observed[4] = {100, 100, 200, 200};
  const double intr[kWandIntrSize] = {1000, 1000, 640, 512, 0, 0, 0, 0, 0};
  std::unique_ptr<ceres::CostFunction> cost(
      NewWandCost(WandDerivatives::kAnalytic, LensModel::kPinholeRadtan, 2, offsets, observed, intr, false));
  const double pose[6] = {0, 0, 0, 0, 0, 0};
  const double wand[6] = {0, 0, -3, 0, 0, 1};  // both markers behind the camera
  const double* params[2] = {pose, wand};
  double r[4];
  EXPECT_FALSE(cost->Evaluate(params, r, nullptr));
}

}  // namespace
}  // namespace mocap::calib
