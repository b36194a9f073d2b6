// IK on the built-in skeleton: exact markers give back the true joint angles; noisy
// markers give a residual at the noise level; missing markers are tolerated.
#include <gtest/gtest.h>

#include "retarget/motion_compare.h"

#include <cstdio>
#include <random>

#include "core/body_model.h"
#include "data-synth/performer.h"
#include "formats/c3d.h"
#include "retarget/ik.h"
#include "test_util.h"

namespace mocap {
namespace {

constexpr double kExactAngleDeg = 0.05;  // RMS, noise-free markers
constexpr double kIkNoiseM = 0.0005;       // 0.5 mm marker noise
// A joint's largest step between frames against the largest marker step of the take
// (CMU 85_02: markers step up to 10.3 cm a frame).
constexpr double kJointOverMarkerStep = 1.5;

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
  for (int j = 1; j < tmpl.num_joints(); ++j) {
    if (tmpl.joints[j].offset.norm() > 0) {
      EXPECT_LT((fitted.joints[j].offset.normalized() - tmpl.joints[j].offset.normalized()).norm(), 1e-12);
    }
  }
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

// A leg's markers lost from a 4 s walk (all but the thigh marker, which alone leaves the
// thigh's twist and everything below the knee unseen), 0.5 mm noise, for 1.5 s and for
// 0.25 s. With the gap prior the leg moves on through the gap along its interpolation
// and meets the observed pose at the gap's end: no frame-to-frame jump beyond the
// truth's own, and the leg's angles in the gap stay near the truth. A curve across
// 1.5 s of walking cannot follow the one and a half strides inside it (the truth swings
// the knee through 60 degrees there): the knee is the largest error of the long gap.
constexpr double kGapStartS = 1.2;
// Largest joint step against the truth's own (measured 1.45: 3.30 deg, as the take solved
// without the gap; the noise's).
constexpr double kGapJumpRatio = 1.6;
constexpr double kGapFootStepM = 0.04;       // largest step of the gap leg's foot, per frame (truth 32 mm)
constexpr double kLongGapS = 1.5, kLongGapLegRmsDeg = 20.0;   // measured 17.9 deg (smoothness only 21.3)
constexpr double kShortGapS = 0.25, kShortGapLegRmsDeg = 3.0; // measured 1.8 deg
constexpr double kGapOtherAngleRmsDeg = 0.7; // every other joint, every frame (measured 0.61, 0.59)

struct GapFigures {
  double largest_step_deg = 0;  // largest frame-to-frame change of a joint's local rotation
  double foot_step_m = 0;       // largest frame-to-frame move of the right foot's joint
  double leg_rms_deg = 0;       // right leg's joints against the truth, frames in the gap
  double other_rms_deg = 0;     // the other joints against the truth, every frame
};

GapFigures MeasureGap(const Skeleton& s, const Motion& truth, const Motion& got, int first, int last) {
  GapFigures g;
  const int foot = s.Find("RightFoot");
  std::vector<Eigen::Isometry3d> a, b;
  double leg_sq = 0, other_sq = 0;
  long leg_n = 0, other_n = 0;
  for (int f = 0; f < got.num_frames; ++f) {
    for (int j = 1; j < s.num_joints(); ++j) {
      if (s.joints[j].end_site) continue;
      if (f > 0)
        g.largest_step_deg = std::max(g.largest_step_deg, Rad2Deg(RotationAngle(s.LocalRotation(j, got.frame(f - 1)),
                                                                                 s.LocalRotation(j, got.frame(f)))));
      const double e = RotationAngle(s.LocalRotation(j, truth.frame(f)), s.LocalRotation(j, got.frame(f)));
      const std::string& name = s.joints[j].name;
      if (name == "RightUpLeg" || name == "RightLeg" || name == "RightFoot") {
        if (f >= first && f <= last) leg_sq += e * e, ++leg_n;
      } else {
        other_sq += e * e, ++other_n;
      }
    }
    if (f > 0) {
      s.ForwardKinematics(got.frame(f - 1), &a);
      s.ForwardKinematics(got.frame(f), &b);
      g.foot_step_m = std::max(g.foot_step_m, (a[foot].translation() - b[foot].translation()).norm());
    }
  }
  g.leg_rms_deg = Rad2Deg(std::sqrt(leg_sq / leg_n));
  g.other_rms_deg = Rad2Deg(std::sqrt(other_sq / other_n));
  return g;
}

TEST(IK, ALegWithoutMarkersMovesOnThroughTheGapAndMeetsItsEnd) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  const Motion truth = IkWalk(4.0);
  MarkerTrajectories complete = synth::MarkerTrajectoriesOf(s, ms, truth);
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0, kIkNoiseM);
  for (auto& p : complete.points) p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  for (const auto& [seconds, leg_tol] : {std::pair{kLongGapS, kLongGapLegRmsDeg}, std::pair{kShortGapS, kShortGapLegRmsDeg}}) {
    MarkerTrajectories m = complete;
    const int first = static_cast<int>(kGapStartS * m.fps), last = first + static_cast<int>(seconds * m.fps) - 1;
    for (const char* name : {"RKNE", "RSHN", "RANK", "RHEE", "RMT5", "RTOE"}) {
      const int c = m.Find(name);
      ASSERT_GE(c, 0) << name;
      for (int f = first; f <= last; ++f) m.at(f, c) = MissingPoint();
    }
    const GapFigures own = MeasureGap(s, truth, truth, first, last);
    IKOptions without;
    without.gap_prior = 0;
    IKSummary s0, s1;
    const GapFigures before = MeasureGap(s, truth, SolveIK(s, ms, m, without, &s0), first, last);
    const GapFigures after = MeasureGap(s, truth, SolveIK(s, ms, m, IKOptions{}, &s1), first, last);
    const GapFigures whole = MeasureGap(s, truth, SolveIK(s, ms, complete, IKOptions{}, nullptr), first, last);
    std::printf("gap of %.2f s:\n", seconds);
    for (const auto& [what, g] : {std::pair{"truth", own}, std::pair{"no gap", whole}, std::pair{"smoothness only", before},
                                  std::pair{"gap prior", after}})
      std::printf("  %-16s largest joint step %.2f deg, foot step %.1f mm, leg in the gap %.2f deg RMS, others %.3f deg RMS\n",
                  what, g.largest_step_deg, 1000 * g.foot_step_m, g.leg_rms_deg, g.other_rms_deg);
    EXPECT_EQ(s1.gap_frames, last - first + 1);
    EXPECT_LT(after.largest_step_deg, kGapJumpRatio * own.largest_step_deg);
    EXPECT_LT(after.foot_step_m, kGapFootStepM);
    EXPECT_LT(after.leg_rms_deg, leg_tol);
    EXPECT_LT(after.other_rms_deg, kGapOtherAngleRmsDeg);
  }
}

// A take with every marker is solved exactly as without the gap prior.
TEST(IK, ATakeWithoutGapsIsSolvedAsWithoutTheGapPrior) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  MarkerTrajectories m = synth::MarkerTrajectoriesOf(s, ms, IkWalk(1.0));
  std::mt19937 rng(12);
  std::normal_distribution<double> noise(0, kIkNoiseM);
  for (auto& p : m.points) p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  IKOptions without;
  without.gap_prior = 0;
  IKSummary s0, s1;
  const Motion a = SolveIK(s, ms, m, without, &s0), b = SolveIK(s, ms, m, IKOptions{}, &s1);
  EXPECT_EQ(s1.gap_frames, 0);
  EXPECT_EQ(a.values, b.values);
}

// CMU 85_02 through the built-in skeleton and marker set: the left arm's markers move
// smoothly through frames 660-700, but the solve of a frame could take the arm's other
// branch (turned about its axis the other way), the elbow leaping 15-26 cm in one frame
// and back. The branch guard solves such a frame again held closer to the previous pose.
TEST(IK, NoJointLeapsWhereTheMarkersDoNot) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const MarkerTrajectories mk = ReadC3d(data + "/c3d/cmu-85_02.c3d");
  double marker_step = 0;
  for (int f = 1; f < mk.num_frames; ++f)
    for (int k = 0; k < mk.num_markers(); ++k)
      if (mk.valid(f, k) && mk.valid(f - 1, k)) marker_step = std::max(marker_step, (mk.at(f, k) - mk.at(f - 1, k)).norm());
  // As `mocap solve` does: the markers placed and the bones fitted on the take.
  const Skeleton s = BuiltinSkeleton();
  Skeleton fitted_with, fitted_without;
  auto largest_joint_step = [&](const Motion& m, const Skeleton& on) {
    double worst = 0;
    std::vector<Eigen::Isometry3d> A, B;
    for (int f = 1; f < m.num_frames; ++f) {
      on.ForwardKinematics(m.frame(f - 1), &A);
      on.ForwardKinematics(m.frame(f), &B);
      for (size_t j = 0; j < A.size(); ++j) worst = std::max(worst, (A[j].translation() - B[j].translation()).norm());
    }
    return worst;
  };
  IKOptions o;
  IKSummary guarded, unguarded;
  const Motion with = SolveIK(s, BuiltinMarkerSet(), mk, o, &guarded, {}, &fitted_with);
  o.branch_guard = false;
  const Motion without = SolveIK(s, BuiltinMarkerSet(), mk, o, &unguarded, {}, &fitted_without);
  const double step_with = largest_joint_step(with, fitted_with), step_without = largest_joint_step(without, fitted_without);
  std::printf("largest marker step %.1f cm; joint step %.1f cm guarded (%ld frames held), %.1f cm not; "
              "residual %.2f / %.2f mm\n", 100 * marker_step, 100 * step_with, guarded.branch_frames,
              100 * step_without, 1000 * guarded.rms_residual_m, 1000 * unguarded.rms_residual_m);
  EXPECT_LT(step_with, kJointOverMarkerStep * marker_step);
  EXPECT_GT(step_without, kJointOverMarkerStep * marker_step);  // what the guard is for
  EXPECT_LE(guarded.rms_residual_m, unguarded.rms_residual_m);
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
