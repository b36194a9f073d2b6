// Rotations: Euler round trips in all six orders over random samples and at gimbal
// lock, continuity selection, Rodrigues round trips.
#include <gtest/gtest.h>

#include <random>

#include "core/rotation.h"

namespace mocap {
namespace {

constexpr double kMatrixTol = 1e-12;

class EulerTest : public ::testing::TestWithParam<EulerOrder> {};

TEST_P(EulerTest, RoundTripRandom) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> a(-kPi, kPi), b(-kPi / 2 + 1e-3, kPi / 2 - 1e-3);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d e(a(rng), b(rng), a(rng));
    const Eigen::Matrix3d R = EulerToMatrix(e, GetParam());
    const Eigen::Vector3d e2 = MatrixToEuler(R, GetParam());
    EXPECT_LT((EulerToMatrix(e2, GetParam()) - R).norm(), kMatrixTol);
    EXPECT_LT((e2 - e).norm(), 1e-8) << EulerOrderName(GetParam());
  }
}

TEST_P(EulerTest, GimbalLockStillReproducesTheMatrix) {
  for (double b : {kPi / 2, -kPi / 2}) {
    const Eigen::Vector3d e(0.3, b, -0.7);
    const Eigen::Matrix3d R = EulerToMatrix(e, GetParam());
    EXPECT_LT((EulerToMatrix(MatrixToEuler(R, GetParam()), GetParam()) - R).norm(), 1e-9);
  }
}

TEST_P(EulerTest, NearChoosesTheContinuousSolution) {
  // 179 deg then -179 deg of the first axis: the near solution continues to 181.
  const Eigen::Vector3d prev(Deg2Rad(179), 0.1, 0.2);
  const Eigen::Matrix3d R = EulerToMatrix(Eigen::Vector3d(Deg2Rad(-179), 0.1, 0.2), GetParam());
  const Eigen::Vector3d e = MatrixToEulerNear(R, GetParam(), prev);
  EXPECT_NEAR(Rad2Deg(e[0]), 181, 1e-9);
  EXPECT_LT((EulerToMatrix(e, GetParam()) - R).norm(), kMatrixTol);
}

TEST_P(EulerTest, ElementaryRotationsCompose) {
  const auto ax = EulerAxes(GetParam());
  const Eigen::Vector3d e(0.1, 0.2, 0.3);
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d axis = Eigen::Vector3d::Zero();
    axis[ax[i]] = 1;
    R = R * Eigen::AngleAxisd(e[i], axis).toRotationMatrix();
  }
  EXPECT_LT((EulerToMatrix(e, GetParam()) - R).norm(), kMatrixTol);
}

INSTANTIATE_TEST_SUITE_P(AllOrders, EulerTest,
                         ::testing::Values(EulerOrder::kXYZ, EulerOrder::kXZY, EulerOrder::kYXZ,
                                           EulerOrder::kYZX, EulerOrder::kZXY, EulerOrder::kZYX),
                         [](const auto& info) { return EulerOrderName(info.param); });

TEST(Rotation, RodriguesRoundTrip) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 500; ++i) {
    Eigen::Vector3d r(u(rng), u(rng), u(rng));
    r *= 3.0 / std::max(1.0, r.norm());
    const Eigen::Matrix3d R = RodriguesToMatrix(r);
    EXPECT_LT((RodriguesToMatrix(MatrixToRodrigues(R)) - R).norm(), 1e-10);
  }
  EXPECT_LT((RodriguesToMatrix(Eigen::Vector3d::Zero()) - Eigen::Matrix3d::Identity()).norm(), 1e-15);
}

TEST(Rotation, AngleBetween) {
  const Eigen::Matrix3d A = RodriguesToMatrix(Eigen::Vector3d(0.2, 0.1, -0.3));
  const Eigen::Matrix3d B = A * RodriguesToMatrix(Eigen::Vector3d(0, 0, 0.25));
  EXPECT_NEAR(RotationAngle(A, B), 0.25, 1e-12);
  EXPECT_NEAR(RotationAngle(A, A), 0.0, 1e-12);
}

TEST(Rotation, ParseOrder) {
  EulerOrder o;
  EXPECT_TRUE(ParseEulerOrder("zxy", &o));
  EXPECT_EQ(o, EulerOrder::kZXY);
  EXPECT_FALSE(ParseEulerOrder("XXY", &o));
}

}  // namespace
}  // namespace mocap
