// IK on the built-in skeleton: exact markers give back the true joint angles; noisy
// markers give a residual at the noise level; missing markers are tolerated.
#include <gtest/gtest.h>

#include "retarget/motion_compare.h"

#include <cstdio>
#include <random>

#include "core/body_model.h"
#include "data-synth/performer.h"
#include "retarget/ik.h"

namespace mocap {
namespace {

constexpr double kExactAngleDeg = 0.05;  // RMS, noise-free markers
constexpr double kIkNoiseM = 0.0005;       // 0.5 mm marker noise

using testing::AngleRmsDeg;

Motion IkWalk(double seconds) {
  synth::PerformanceOptions o;
  o.seconds = seconds;
  return synth::MakePerformance(BuiltinSkeleton(), o);
}

TEST(IK, ExactMarkersGiveTheTrueAngles) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  const Motion truth = IkWalk(1.5);
  const MarkerTrajectories m = synth::MarkerTrajectoriesOf(s, ms, truth);
  IKSummary sum;
  const Motion got = SolveIK(s, ms, m, IKOptions{}, &sum);
  EXPECT_EQ(sum.skipped_frames, 0);
  EXPECT_LT(sum.rms_residual_m, 1e-5);
  EXPECT_LT(AngleRmsDeg(s, truth, got), kExactAngleDeg);
}

TEST(IK, NoisyAndMissingMarkers) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  const Motion truth = IkWalk(1.0);
  MarkerTrajectories m = synth::MarkerTrajectoriesOf(s, ms, truth);
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0, kIkNoiseM);
  std::uniform_real_distribution<double> u(0, 1);
  for (int f = 0; f < m.num_frames; ++f)
    for (int k = 0; k < m.num_markers(); ++k) {
      if (u(rng) < 0.05) {
        m.at(f, k) = MissingPoint();
        continue;
      }
      m.at(f, k) += Eigen::Vector3d(g(rng), g(rng), g(rng));
    }
  IKSummary sum;
  const Motion got = SolveIK(s, ms, m, IKOptions{}, &sum);
  // A fit of 46 channels to ~117 coordinates per frame leaves a residual below the noise.
  EXPECT_LT(sum.rms_residual_m, kIkNoiseM * std::sqrt(3.0));
  EXPECT_LT(AngleRmsDeg(s, truth, got), 1.0);
}

// A subject the built-in body does not match: other proportions (legs 10 % longer, arms
// 12 % longer, trunk 6 % shorter, pelvis 15 % narrower) and markers worn elsewhere (every
// one moved by up to 1 cm, the right thigh marker 10 cm higher, as CMU's asymmetric
// thigh markers are), 0.5 mm noise. Solved with the built-in skeleton and marker set, no
// calibration. The joint angles cannot all come back: a marker 1 cm off beside a bone
// (the shin marker 4-6 cm from the shank's axis) leaves the bone's twist unseen by
// 10-15 degrees, which the knee and ankle angles share.
constexpr double kPlacedResidualM = 0.002;    // measured 1.09 mm (first pass 36.7 mm)
constexpr double kPlacedAngleDeg = 11.0;      // measured 8.8 deg RMS (first pass 17.6 deg)
constexpr double kPlacedOutlierShare = 0.001; // measured 0.0 % (first pass 36.8 %)

TEST(IK, PlacesMarkersAndFitsBonesOfASubjectTheSkeletonDoesNotMatch) {
  const Skeleton tmpl = BuiltinSkeleton();
  const MarkerSet tmpl_ms = BuiltinMarkerSet();
  Skeleton truth = tmpl;
  MarkerSet truth_ms = tmpl_ms;
  auto scale_of = [](const std::string& seg) {
    if (seg.find("Arm") != std::string::npos || seg.find("Hand") != std::string::npos) return 1.12;
    if (seg.find("Leg") != std::string::npos || seg.find("Foot") != std::string::npos) return 1.10;
    return 0.94;
  };
  for (Joint& j : truth.joints) {
    if (j.parent < 0) continue;
    const std::string& seg = truth.joints[j.parent].name;
    if (seg == "Hips") {
      if (j.name.find("UpLeg") != std::string::npos) j.offset.y() *= 0.85;
      else j.offset *= 0.94;
    } else {
      j.offset *= scale_of(seg);
    }
  }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.01, 0.01);
  for (MarkerDef& m : truth_ms.markers) {
    if (m.segment == "Hips") m.offset_in_segment.y() *= 0.85;
    else m.offset_in_segment *= scale_of(m.segment);
    m.offset_in_segment += Eigen::Vector3d(u(rng), u(rng), u(rng));
    if (m.name == "RTHI") m.offset_in_segment.z() += 0.10;
  }
  synth::PerformanceOptions po;
  po.seconds = 4;
  const Motion motion = synth::MakePerformance(truth, po);
  MarkerTrajectories m = synth::MarkerTrajectoriesOf(truth, truth_ms, motion);
  std::mt19937 noise_rng(3);
  std::normal_distribution<double> g(0, kIkNoiseM);
  for (auto& p : m.points) p += Eigen::Vector3d(g(noise_rng), g(noise_rng), g(noise_rng));

  IKOptions first_only;
  first_only.place_markers_rounds = 0;
  IKSummary before;
  const Motion got_before = SolveIK(tmpl, tmpl_ms, m, first_only, &before);
  IKSummary after;
  Skeleton fitted;
  const Motion got = SolveIK(tmpl, tmpl_ms, m, IKOptions{}, &after, {}, &fitted);
  const double samples = after.mean_markers * (after.frames - after.skipped_frames);
  const double angle_before = AngleRmsDeg(tmpl, motion, got_before), angle_after = AngleRmsDeg(fitted, motion, got);
  std::printf("first pass %.2f mm, %.1f %% outliers, %.2f deg; placed (%d rounds) %.2f mm, %.1f %% outliers, %.2f deg\n",
              1000 * before.rms_residual_m, 100.0 * before.outlier_samples / samples, angle_before,
              after.place_markers_rounds, 1000 * after.rms_residual_m, 100.0 * after.outlier_samples / samples, angle_after);
  ASSERT_TRUE(after.markers_placed);
  EXPECT_TRUE(after.bones_fitted);
  EXPECT_NEAR(after.first_pass_rms_residual_m, before.rms_residual_m, 1e-12);
  EXPECT_LT(after.rms_residual_m, kPlacedResidualM);
  EXPECT_LT(after.outlier_samples, kPlacedOutlierShare * samples);
  EXPECT_LT(angle_after, kPlacedAngleDeg);
  EXPECT_LT(angle_after, angle_before);
  // Bone directions are the skeleton's: the rest pose keeps its shape.
  for (int j = 1; j < tmpl.num_joints(); ++j)
    if (tmpl.joints[j].offset.norm() > 0)
      EXPECT_LT((fitted.joints[j].offset.normalized() - tmpl.joints[j].offset.normalized()).norm(), 1e-12);
}

// A subject the built-in body fits (exact markers): the first pass is kept as it is.
TEST(IK, KeepsTheMarkerSetWhereItFits) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  const MarkerTrajectories m = synth::MarkerTrajectoriesOf(s, ms, IkWalk(1.0));
  IKSummary sum;
  Skeleton fitted;
  SolveIK(s, ms, m, IKOptions{}, &sum, {}, &fitted);
  EXPECT_FALSE(sum.markers_placed);
  for (int j = 0; j < s.num_joints(); ++j) EXPECT_EQ(fitted.joints[j].offset, s.joints[j].offset);
}

TEST(IK, RejectsMarkersThatMatchNothing) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  MarkerTrajectories m;
  m.Resize(3, {"A", "B", "C"});
  EXPECT_THROW(SolveIK(s, ms, m, IKOptions{}, nullptr), std::exception);
}

}  // namespace
}  // namespace mocap
