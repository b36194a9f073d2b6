// The analytic kinematics and frame solver: the Jacobian against Ceres' automatic
// differentiation, exact recovery of a random pose, joint limits, robustness to a
// wrong marker, and agreement with the Ceres reference solve over a take.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include "retarget/motion_compare.h"

#include <random>

#include "core/body_model.h"
#include "data-synth/performer.h"
#include "retarget/frame_solver.h"
#include "retarget/ik.h"
#include "retarget/kinematics.h"

namespace mocap {
namespace {

constexpr double kJacobianTol = 1e-10;     // analytic vs automatic derivative
constexpr double kExactPoseRad = 1e-6;     // pose recovered from exact markers
constexpr double kLimitTol = 1e-12;        // a limited channel never leaves its range
constexpr double kRobustAngleDeg = 0.2;    // RMS angle error with one marker 15 cm off
constexpr double kSolversAgreeDeg = 0.02;  // analytic vs Ceres solve, RMS over a take

std::vector<double> RandomPose(const Skeleton& s, std::mt19937& rng, double amp) {
  std::uniform_real_distribution<double> u(-amp, amp);
  std::vector<double> x(s.num_channels());
  for (double& v : x) v = u(rng);
  x[0] += 1.0;
  x[2] += 0.9;
  return x;
}

using testing::AngleRmsDeg;

TEST(Kinematics, JacobianMatchesAutomaticDifferentiation) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  const KinematicModel model(s);
  std::mt19937 rng(11);
  using Jet = ceres::Jet<double, 64>;
  ASSERT_LE(s.num_channels(), 64);
  for (int trial = 0; trial < 5; ++trial) {
    const std::vector<double> x = RandomPose(s, rng, 1.2);
    std::vector<Jet> xj(s.num_channels());
    for (int i = 0; i < s.num_channels(); ++i) xj[i] = Jet(x[i], i);
    std::vector<Eigen::Matrix<Jet, 3, 3>> R;
    std::vector<Eigen::Matrix<Jet, 3, 1>> t;
    s.ForwardKinematicsT(xj.data(), &R, &t);
    PoseState st;
    model.Evaluate(x.data(), &st);
    for (const MarkerDef& d : ms.markers) {
      const BodyPoint p{s.Find(d.segment), d.offset_in_segment};
      const Eigen::Matrix<Jet, 3, 1> pj = R[p.joint] * d.offset_in_segment.cast<Jet>() + t[p.joint];
      const Eigen::Vector3d w = model.Position(st, p);
      Eigen::Matrix<double, 3, Eigen::Dynamic> J;
      model.PointJacobian(st, p, w, &J);
      const auto& ch = model.ChainChannels(p.joint);
      for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(w[a], pj[a].a, 1e-12);
        for (int c = 0; c < s.num_channels(); ++c) {
          const auto it = std::find(ch.begin(), ch.end(), c);
          const double mine = it == ch.end() ? 0.0 : J(a, it - ch.begin());
          EXPECT_NEAR(mine, pj[a].v[c], kJacobianTol) << d.name << " channel " << c;
        }
      }
    }
  }
}

std::vector<PointTarget> MarkerTargets(const Skeleton& s, const MarkerSet& ms, const double* x) {
  const auto p = synth::MarkerPositions(s, ms, x);
  std::vector<PointTarget> t;
  for (size_t k = 0; k < p.size(); ++k)
    t.push_back({{s.Find(ms.markers[k].segment), ms.markers[k].offset_in_segment}, p[k], 1.0});
  return t;
}

TEST(FrameSolver, RecoversAPoseFromExactMarkers) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  const KinematicModel model(s);
  FrameSolver solver(model);
  std::mt19937 rng(12);
  for (int trial = 0; trial < 10; ++trial) {
    const std::vector<double> truth = RandomPose(s, rng, 0.6);
    std::vector<double> x = truth;
    std::normal_distribution<double> g(0, 0.15);  // a warm start 0.15 rad off per channel
    for (double& v : x) v += g(rng);
    const FrameSolveSummary sum = solver.Solve(MarkerTargets(s, ms, truth.data()), nullptr, {}, x.data());
    EXPECT_TRUE(sum.converged);
    EXPECT_LT(sum.rms, 1e-9);
    // The hands' two channels and everything else are observed: the pose is unique.
    for (int i = 0; i < s.num_channels(); ++i) EXPECT_NEAR(x[i], truth[i], kExactPoseRad) << i;
  }
}

TEST(FrameSolver, KeepsJointLimits) {
  Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  std::mt19937 rng(13);
  const std::vector<double> truth = RandomPose(s, rng, 0.6);
  // Limit the left knee's flexion to below its true value: the solver must stop there.
  const int knee = s.Find("LeftLeg");
  Joint& J = s.joints[knee];
  J.limits.assign(J.channels.size(), {-kPi, kPi});
  const double bound = truth[J.first_channel] - 0.2;
  J.limits[0] = {-kPi, bound};
  const KinematicModel model(s);
  FrameSolver solver(model);
  std::vector<double> x = truth;
  x[J.first_channel] = bound - 0.3;
  solver.Solve(MarkerTargets(s, ms, truth.data()), nullptr, {}, x.data());
  EXPECT_LE(x[J.first_channel], bound + kLimitTol);
  EXPECT_NEAR(x[J.first_channel], bound, 1e-6);  // pressed against the limit
}

TEST(IK, RobustToOneWrongMarker) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  synth::PerformanceOptions po;
  po.seconds = 1.0;
  const Motion truth = synth::MakePerformance(s, po);
  MarkerTrajectories m = synth::MarkerTrajectoriesOf(s, ms, truth);
  const int bad = m.Find("LELB");
  for (int f = 0; f < m.num_frames; ++f) m.at(f, bad) += Eigen::Vector3d(0.0, 0.15, 0.0);
  IKSummary sum;
  const Motion got = SolveIK(s, ms, m, IKOptions{}, &sum);
  EXPECT_LT(AngleRmsDeg(s, truth, got), kRobustAngleDeg);
  EXPECT_EQ(sum.outlier_samples, m.num_frames);  // the wrong marker and only it
}

TEST(IK, AnalyticAndCeresSolversAgree) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  synth::PerformanceOptions po;
  po.seconds = 0.6;
  const Motion truth = synth::MakePerformance(s, po);
  MarkerTrajectories m = synth::MarkerTrajectoriesOf(s, ms, truth);
  std::mt19937 rng(14);
  std::normal_distribution<double> g(0, 0.001);
  for (auto& p : m.points) p += Eigen::Vector3d(g(rng), g(rng), g(rng));
  IKOptions a, c;
  c.solver = IKSolver::kCeres;
  IKSummary sa, sc;
  const Motion ma = SolveIK(s, ms, m, a, &sa), mc = SolveIK(s, ms, m, c, &sc);
  EXPECT_LT(AngleRmsDeg(s, ma, mc), kSolversAgreeDeg);
  EXPECT_NEAR(sa.rms_residual_m, sc.rms_residual_m, 1e-5);
}

}  // namespace
}  // namespace mocap
