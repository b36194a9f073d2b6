// Skeleton: forward kinematics, exact axis changes, re-expression in another rotation
// order, and the built-in body model's consistency.
#include <gtest/gtest.h>

#include <random>

#include "core/body_model.h"
#include "core/skeleton.h"

namespace mocap {
namespace {

constexpr double kPositionTol = 1e-9;  // metres

std::vector<double> RandomPose(const Skeleton& s, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  std::vector<double> v(s.num_channels());
  for (double& x : v) x = u(rng);
  return v;
}

std::vector<Eigen::Vector3d> JointPositions(const Skeleton& s, const double* v) {
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(v, &T);
  std::vector<Eigen::Vector3d> p;
  for (const auto& t : T) p.push_back(t.translation());
  return p;
}

TEST(Skeleton, ForwardKinematicsOfAChain) {
  Skeleton s;
  Joint a;
  a.name = "a";
  a.channels = {Channel::kZrot};
  s.Add(a);
  Joint b;
  b.name = "b";
  b.parent = 0;
  b.offset = Eigen::Vector3d(1, 0, 0);
  b.channels = {Channel::kZrot};
  s.Add(b);
  Joint e;
  e.name = "end";
  e.parent = 1;
  e.offset = Eigen::Vector3d(1, 0, 0);
  e.end_site = true;
  s.Add(e);
  s.Finalize();
  const double v[] = {kPi / 2, kPi / 2};
  const auto p = JointPositions(s, v);
  EXPECT_LT((p[1] - Eigen::Vector3d(0, 1, 0)).norm(), 1e-12);
  EXPECT_LT((p[2] - Eigen::Vector3d(-1, 1, 0)).norm(), 1e-12);
}

TEST(Skeleton, ChangeAxesMapsWorldPositionsExactly) {
  const Skeleton s = BuiltinSkeleton();
  Motion m;
  m.Resize(1, s.num_channels());
  const auto pose = RandomPose(s, 11);
  std::copy(pose.begin(), pose.end(), m.frame(0));
  const auto before = JointPositions(s, m.frame(0));
  Skeleton s2 = s;
  Motion m2 = m;
  const AxisMap map = AxisMap::ZupToYup();
  ChangeAxes(map, 100.0, &s2, &m2);
  const auto after = JointPositions(s2, m2.frame(0));
  for (size_t j = 0; j < before.size(); ++j)
    EXPECT_LT((after[j] - 100.0 * map.Apply(before[j])).norm(), 1e-7) << s.joints[j].name;
  ChangeAxes(map.Inverse(), 0.01, &s2, &m2);
  const auto back = JointPositions(s2, m2.frame(0));
  for (size_t j = 0; j < before.size(); ++j) EXPECT_LT((back[j] - before[j]).norm(), kPositionTol);
}

TEST(Skeleton, ReorderRotationsKeepsWorldPositions) {
  const Skeleton s = BuiltinSkeleton();
  Motion m;
  m.Resize(20, s.num_channels());
  for (int f = 0; f < 20; ++f) {
    const auto pose = RandomPose(s, 100 + f);
    std::copy(pose.begin(), pose.end(), m.frame(f));
  }
  for (EulerOrder o : {EulerOrder::kXYZ, EulerOrder::kZXY, EulerOrder::kYZX}) {
    Skeleton s2 = s;
    Motion m2 = m;
    ReorderRotations(o, &s2, &m2);
    for (int f = 0; f < 20; ++f) {
      const auto a = JointPositions(s, m.frame(f)), b = JointPositions(s2, m2.frame(f));
      for (size_t j = 0; j < a.size(); ++j) EXPECT_LT((a[j] - b[j]).norm(), kPositionTol);
    }
  }
}

TEST(Skeleton, FinalizeRejectsParentAfterChild) {
  Skeleton s;
  Joint a;
  a.name = "a";
  a.parent = 1;
  s.joints.push_back(a);
  Joint b;
  b.name = "b";
  s.joints.push_back(b);
  EXPECT_THROW(s.Finalize(), std::exception);
}

TEST(BodyModel, MarkerSetHasTheCmuLabelsOnRealSegments) {
  const MarkerSet ms = BuiltinMarkerSet();
  const Skeleton s = BuiltinSkeleton();
  ASSERT_EQ(ms.markers.size(), 41u);
  for (size_t i = 0; i < ms.markers.size(); ++i) {
    EXPECT_EQ(ms.markers[i].name, CmuMarkerLabels()[i]);
    EXPECT_GE(s.Find(ms.markers[i].segment), 0) << ms.markers[i].name;
  }
  EXPECT_EQ(ms.Find("Male:LFWT"), 0);
}

TEST(BodyModel, MarkersSitOutsideTheirSegmentsCapsules) {
  const MarkerSet ms = BuiltinMarkerSet();
  constexpr double kMarkerRadius = 0.007;
  for (const BodyCapsule& c : BuiltinCapsules())
    for (const MarkerDef& m : ms.markers) {
      if (m.segment != c.segment) continue;
      const Eigen::Vector3d ab = c.b_in_segment - c.a_in_segment;
      const double t = std::clamp((m.offset_in_segment - c.a_in_segment).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      const double d = (m.offset_in_segment - (c.a_in_segment + t * ab)).norm();
      EXPECT_GT(d, c.radius + kMarkerRadius) << m.name << " inside " << c.segment;
    }
}

TEST(BodyModel, StandingOnTheFloor) {
  const Skeleton s = BuiltinSkeleton();
  std::vector<double> v(s.num_channels(), 0.0);
  v[2] = BuiltinStandingRootHeight();
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(v.data(), &T);
  const Eigen::Vector3d ankle = T[s.Find("LeftFoot")].translation();
  EXPECT_NEAR(ankle.z(), 0.08, 1e-12);
  EXPECT_GT(ankle.y(), 0);  // the left side is +Y
}

}  // namespace
}  // namespace mocap

namespace mocap {

TEST(FrameRate, RoundedFrameTimesStandForTheirRoundRate) {
  // Frame times as files print them, and the rates they stand for.
  EXPECT_EQ(NominalRate(1 / 0.0083333), 120.0);         // CMU BVH
  EXPECT_EQ(NominalRate(1 / 0.0333333), 30.0);
  EXPECT_EQ(NominalRate(1 / 0.0416667), 24.0);
  EXPECT_EQ(NominalRate(120.0), 120.0);
  EXPECT_NEAR(NominalRate(1 / 0.0333667), 30 / 1.001, 1e-12);  // NTSC 29.97 Hz
  EXPECT_NEAR(NominalRate(1 / 0.0083417), 120 / 1.001, 1e-12);
  // Rates that are not a rounding stay what they are.
  EXPECT_NEAR(NominalRate(29.97), 30 / 1.001, 1e-12);  // "29.97" is NTSC's 30/1.001
  EXPECT_EQ(NominalRate(119.5), 119.5);
  EXPECT_EQ(NominalRate(100.01), 100.01);
  EXPECT_EQ(NominalRate(0.5), 0.5);
  // 2752 frames of .0083333 cover 2752 frames at 120 Hz, and 1376 at 60 Hz.
  EXPECT_EQ(ResampledFrameCount(2752, 1 / 0.0083333, 120.0), 2752);
  EXPECT_EQ(ResampledFrameCount(2752, 1 / 0.0083333, 60.0), 1376);
  EXPECT_EQ(ResampledFrameCount(480, 120.0, 100.0), 400);
  EXPECT_EQ(ResampledFrameCount(0, 120.0, 100.0), 0);
}

}  // namespace mocap
