// The synthetic studio: the default rig's layout, performances that stand on the
// floor, a renderer that is deterministic and puts each marker's light where its
// centre projects.
#include <gtest/gtest.h>

#include <cmath>

#include "core/body_model.h"
#include "data-synth/performer.h"
#include "data-synth/render.h"
#include "data-synth/rig.h"
#include "data-synth/session_synth.h"

namespace mocap::synth {
namespace {

constexpr double kFloorTol = 1e-9;       // metres: no sole point below the floor
constexpr double kMaxHover = 0.01;       // metres: the lowest sole point stays this close to it
constexpr double kCentroidTol = 0.03;    // px: noise-free light centroid vs projection

TEST(StudioRig, DefaultLayout) {
  const Rig rig = MakeStudioRig();
  ASSERT_EQ(rig.size(), 8);
  for (const Camera& c : rig.cameras) {
    const Eigen::Vector3d C = c.pose.CentreInWorld();
    EXPECT_NEAR(C.head<2>().norm(), 4.5, 1e-9);
    EXPECT_NEAR(C.z(), 2.5, 0.16);
    EXPECT_EQ(c.intrinsics.width, 1280);
    EXPECT_EQ(c.intrinsics.height, 1024);
    // The floor's centre and corners at 1 m height are in view.
    for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1.8)}) {
      Eigen::Vector2d px;
      ASSERT_TRUE(c.Project(p, &px));
      EXPECT_TRUE(c.InImage(px)) << c.name;
    }
  }
}

TEST(StudioRig, Specs) {
  EXPECT_EQ(ParseRigSpec("studio-12").cameras, 12);
  const StudioOptions o = ParseRigSpec("ring:6:1920x1080:fisheye");
  EXPECT_EQ(o.cameras, 6);
  EXPECT_EQ(o.width, 1920);
  EXPECT_EQ(o.model, LensModel::kFisheyeKB);
  EXPECT_THROW(ParseRigSpec("studio-x"), std::exception);
  EXPECT_THROW(ParseRigSpec("ring:0"), std::exception);
}

TEST(Performer, WalkStandsOnTheFloorAndMoves) {
  const Skeleton s = BuiltinSkeleton();
  PerformanceOptions o;
  o.seconds = 3;
  const Motion m = MakePerformance(s, o);
  ASSERT_EQ(m.num_frames, 360);
  const MarkerSet ms = BuiltinMarkerSet();
  double travelled = 0;
  Eigen::Vector3d prev = Eigen::Vector3d::Zero();
  for (int f = 0; f < m.num_frames; ++f) {
    std::vector<Eigen::Isometry3d> T;
    s.ForwardKinematics(m.frame(f), &T);
    double lo = 1e9;
    for (const char* foot : {"LeftFoot", "RightFoot"})
      for (const Eigen::Vector3d& p : {Eigen::Vector3d(-0.05, 0, -0.08), Eigen::Vector3d(0.17, 0, -0.08)})
        lo = std::min(lo, (T[s.Find(foot)] * p).z());
    EXPECT_GT(lo, -kFloorTol);
    EXPECT_LT(lo, kMaxHover);
    const Eigen::Vector3d root = T[0].translation();
    if (f > 0) travelled += (root - prev).head<2>().norm();
    prev = root;
  }
  // 0.3 s T-pose, 0.6 s ramp, then 1.2 m/s.
  EXPECT_GT(travelled, 2.2);
  EXPECT_LT(travelled, 3.2);
}

TEST(Performer, RomCoversEveryJoint) {
  const Skeleton s = BuiltinSkeleton();
  PerformanceOptions o;
  o.kind = "rom";
  o.seconds = 0;
  const Motion m = MakePerformance(s, o);
  std::vector<double> range(s.num_channels(), 0);
  for (int f = 0; f < m.num_frames; ++f)
    for (int c = 0; c < s.num_channels(); ++c) range[c] = std::max(range[c], std::abs(m.frame(f)[c]));
  for (const Joint& j : s.joints)
    if (!j.end_site && j.parent >= 0) {
      double r = 0;
      for (size_t c = 0; c < j.channels.size(); ++c) r = std::max(r, range[j.first_channel + c]);
      EXPECT_GT(r, 0.25) << j.name;
    }
}

Camera TestCamera() {
  Camera c = MakeStudioRig().cameras[0];
  return c;
}

TEST(Render, DeterministicAndNoiseAsAsked) {
  const Camera cam = TestCamera();
  RenderOptions o;
  const std::vector<Eigen::Vector3d> pts = {Eigen::Vector3d(0, 0, 1)};
  const auto v = ViewMarkers(cam, pts, {}, o);
  const Image a = RenderFrame(cam, pts, v, o, 0, 5), b = RenderFrame(cam, pts, v, o, 0, 5);
  EXPECT_EQ(a.data, b.data);
  const Image c = RenderFrame(cam, pts, v, o, 0, 6);
  EXPECT_NE(a.data, c.data);
  // Background statistics away from the marker.
  double s = 0, s2 = 0;
  long n = 0;
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 200; ++x) {
      const double p = a.row8(y)[x];
      s += p;
      s2 += p * p;
      ++n;
    }
  const double mean = s / n, sd = std::sqrt(s2 / n - mean * mean);
  EXPECT_NEAR(mean, o.black_level, 0.1);
  EXPECT_NEAR(sd, o.noise_sigma, 0.15);
}

TEST(Render, LightIsCentredOnTheProjection) {
  const Camera cam = TestCamera();
  RenderOptions o;
  o.noise_sigma = 0;
  o.black_level = 0;
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.013, -0.021, 1.1), Eigen::Vector3d(-1.3, 1.7, 0.2),
                                   Eigen::Vector3d(1.9, 1.2, 1.9)}) {
    const std::vector<Eigen::Vector3d> pts = {p};
    const auto v = ViewMarkers(cam, pts, {}, o);
    ASSERT_TRUE(v[0].visible());
    const Image img = RenderFrame(cam, pts, v, o, 0, 0);
    double w = 0, wx = 0, wy = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        const double q = img.row8(y)[x];
        w += q;
        wx += q * x;
        wy += q * y;
      }
    ASSERT_GT(w, 0);
    EXPECT_NEAR(wx / w, v[0].px.x(), kCentroidTol);
    EXPECT_NEAR(wy / w, v[0].px.y(), kCentroidTol);
    // Apparent size: a 14 mm sphere at this distance, within what mild distortion and
    // the off-axis stretch change (a few per cent).
    const double pinhole = cam.intrinsics.fx * 0.007 / cam.pose.CamFromWorld(p).norm();
    EXPECT_NEAR(v[0].radius_px / pinhole, 1.0, 0.05);
  }
}

TEST(Render, BodyHidesMarkersBehindIt) {
  const Camera cam = TestCamera();
  const Eigen::Vector3d centre = cam.pose.CentreInWorld();
  const Eigen::Vector3d m(0, 0, 1);
  // A capsule halfway between the camera and the marker.
  const Eigen::Vector3d mid = 0.5 * (centre + m);
  const std::vector<WorldCapsule> body = {{mid - Eigen::Vector3d(0, 0, 0.2), mid + Eigen::Vector3d(0, 0, 0.2), 0.1}};
  const auto v = ViewMarkers(cam, {m}, body, RenderOptions{});
  EXPECT_TRUE(v[0].in_front);
  EXPECT_TRUE(v[0].occluded);
  EXPECT_FALSE(v[0].visible());
}

TEST(Render, TouchingMarkersAreMerged) {
  const Camera cam = TestCamera();
  const auto v = ViewMarkers(cam, {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 1.012)}, {}, RenderOptions{});
  EXPECT_TRUE(v[0].merged);
  EXPECT_TRUE(v[1].merged);
}

TEST(SynthSession, TruthRoundTrip) {
  SynthSessionOptions o;
  o.performance.seconds = 0.2;
  o.write_frames = false;
  const SynthTruth t = MakeSynthTruth(o);
  const std::string dir = ::testing::TempDir() + "/synth-roundtrip";
  WriteSynthSession(dir, o, t);
  const SynthTruth r = ReadSynthTruth(dir);
  ASSERT_EQ(r.markers.num_frames, t.markers.num_frames);
  ASSERT_EQ(r.markers.num_markers(), 41);
  for (int f = 0; f < t.markers.num_frames; ++f)
    for (int k = 0; k < 41; ++k) EXPECT_LT((r.markers.at(f, k) - t.markers.at(f, k)).norm(), 1e-8);
  for (int f = 0; f < t.markers.num_frames; ++f)
    for (int c = 0; c < t.rig.size(); ++c)
      for (int k = 0; k < 41; ++k) {
        EXPECT_EQ(r.views[f][c][k].visible(), t.views[f][c][k].visible());
        if (t.views[f][c][k].in_front) {
          EXPECT_LT((r.views[f][c][k].px - t.views[f][c][k].px).norm(), 1e-5);
        }
      }
  // The motion read back drives the skeleton to the same marker positions.
  const MarkerTrajectories again = MarkerTrajectoriesOf(r.skeleton, r.markerset, r.motion);
  for (int f = 0; f < t.markers.num_frames; ++f)
    for (int k = 0; k < 41; ++k) EXPECT_LT((again.at(f, k) - t.markers.at(f, k)).norm(), 1e-6);
}

}  // namespace
}  // namespace mocap::synth
