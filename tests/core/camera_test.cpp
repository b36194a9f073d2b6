// Camera models: projection Jacobians against automatic differentiation, undistortion
// as the inverse of distortion, rays through pixels.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <random>

#include "core/camera.h"
#include "core/rotation.h"

namespace mocap {
namespace {

constexpr double kJacobianTol = 1e-9;   // relative, analytic vs autodiff
constexpr double kRoundTripPx = 1e-9;   // pixels, distort(undistort(p)) - p

Intrinsics MakeK(LensModel m) {
  Intrinsics K;
  K.width = 1280;
  K.height = 1024;
  K.model = m;
  K.fx = 1010;
  K.fy = 990;
  K.cx = 641.3;
  K.cy = 509.8;
  if (m == LensModel::kPinholeRadtan) K.dist = {-0.21, 0.07, 0.0012, -0.0008, -0.01};
  else K.dist = {0.03, -0.011, 0.004, -0.0007, 0};
  return K;
}

class CameraModelTest : public ::testing::TestWithParam<LensModel> {};

TEST_P(CameraModelTest, JacobianMatchesAutodiff) {
  const Intrinsics K = MakeK(GetParam());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.6, 0.6), z(1.0, 8.0);
  using J3 = ceres::Jet<double, 3>;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(u(rng) * 3, u(rng) * 3, z(rng));
    Eigen::Vector2d px;
    Eigen::Matrix<double, 2, 3> J;
    ASSERT_TRUE(K.ProjectCam(p, &px, &J));
    J3 X(p.x(), 0), Y(p.y(), 1), Z(p.z(), 2);
    J3 xd, yd;
    K.Distort(X / Z, Y / Z, &xd, &yd);
    const J3 u_px = K.fx * xd + K.cx, v_px = K.fy * yd + K.cy;
    EXPECT_NEAR(u_px.a, px.x(), 1e-9);
    EXPECT_NEAR(v_px.a, px.y(), 1e-9);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(J(0, k), u_px.v[k], kJacobianTol * std::max(1.0, std::abs(u_px.v[k])));
      EXPECT_NEAR(J(1, k), v_px.v[k], kJacobianTol * std::max(1.0, std::abs(v_px.v[k])));
    }
  }
}

TEST_P(CameraModelTest, UndistortInvertsDistort) {
  const Intrinsics K = MakeK(GetParam());
  for (int y = 0; y < K.height; y += 64)
    for (int x = 0; x < K.width; x += 64) {
      const Eigen::Vector2d px(x, y);
      const Eigen::Vector2d xn = K.Undistort(px);
      Eigen::Vector2d back;
      ASSERT_TRUE(K.ProjectCam(Eigen::Vector3d(xn.x(), xn.y(), 1.0), &back));
      EXPECT_LT((back - px).norm(), kRoundTripPx) << x << "," << y;
    }
}

INSTANTIATE_TEST_SUITE_P(Models, CameraModelTest,
                         ::testing::Values(LensModel::kPinholeRadtan, LensModel::kFisheyeKB));

TEST(Camera, RayPassesThroughProjectedPoint) {
  Camera cam;
  cam.intrinsics = MakeK(LensModel::kPinholeRadtan);
  cam.pose.rvec = Eigen::Vector3d(0.1, -0.4, 0.2);
  cam.pose.tvec = Eigen::Vector3d(0.3, -0.2, 4.0);
  const Eigen::Vector3d X(0.2, 0.5, 0.9);
  Eigen::Vector2d px;
  ASSERT_TRUE(cam.Project(X, &px));
  Eigen::Vector3d o, d;
  cam.Ray(px, &o, &d);
  const Eigen::Vector3d v = X - o;
  EXPECT_LT((v - v.dot(d) * d).norm(), 1e-9);
  EXPECT_NEAR((o - cam.pose.CentreInWorld()).norm(), 0, 1e-12);
}

TEST(Camera, BehindCameraDoesNotProject) {
  const Intrinsics K = MakeK(LensModel::kPinholeRadtan);
  Eigen::Vector2d px;
  EXPECT_FALSE(K.ProjectCam(Eigen::Vector3d(0, 0, -1), &px));
}

TEST(Camera, LensModelNames) {
  LensModel m;
  EXPECT_TRUE(ParseLensModel("fisheye-kb", &m));
  EXPECT_EQ(m, LensModel::kFisheyeKB);
  EXPECT_EQ(LensModelName(LensModel::kPinholeRadtan), "pinhole-radtan");
  EXPECT_FALSE(ParseLensModel("pinhole", &m));
}

}  // namespace
}  // namespace mocap
