// IK on the built-in skeleton: exact markers give back the true joint angles; noisy
// markers give a residual at the noise level; missing markers are tolerated.
#include <gtest/gtest.h>

#include "retarget/motion_compare.h"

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

TEST(IK, RejectsMarkersThatMatchNothing) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  MarkerTrajectories m;
  m.Resize(3, {"A", "B", "C"});
  EXPECT_THROW(SolveIK(s, ms, m, IKOptions{}, nullptr), std::exception);
}

}  // namespace
}  // namespace mocap
