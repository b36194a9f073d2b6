// Robustness of detection and triangulation: blobs of overlapping markers are dropped by
// shape (touching ones are split, see detect_test.cpp), a ray with a biased centroid is
// rejected by the leave-one-out test, static spots (reflections) are masked, and bad
// input (missing cameras, empty or white frames, frames of different sizes) gives a
// result for what can be computed.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/body_model.h"
#include "data-synth/render.h"
#include "data-synth/rig.h"
#include "reconstruct/detect.h"
#include "reconstruct/reconstruct.h"

namespace mocap {
namespace {

// A lone rendered 14 mm marker is round: its second-moment ratio stays well under the
// default limit (1.5), while two touching markers give about 5 (see Elongation in
// detect.cpp).
constexpr double kLoneMarkerMaxPositionErrorPx = 0.08;  // detect_test's centroid tolerance
// The leave-one-out test must bring the point back to what the unbiased rays give:
// noise-free rays, so only the biased ray's influence remains.
constexpr double kExactTolM = 1e-6;
constexpr double kBiasPx = 0.6;  // a merged blob's typical centroid offset, under max_reprojection

Camera StudioCamera() { return synth::MakeStudioRig().cameras[0]; }

Image Render(const Camera& cam, const std::vector<Eigen::Vector3d>& pts,
             std::vector<synth::MarkerView>* views = nullptr) {
  synth::RenderOptions o;
  auto v = synth::ViewMarkers(cam, pts, {}, o);
  if (views) *views = v;
  return synth::RenderFrame(cam, pts, v, o, 0, 0);
}

TEST(RobustDetect, TouchingMarkersAreDroppedALoneOneIsKept) {
  const Camera cam = StudioCamera();
  // Two markers 11 mm apart side by side (their discs overlap in the image), and a lone
  // one 20 cm away, all about 4.5 m from the camera.
  const Eigen::Vector3d centre(0, 0, 0.9);
  const Eigen::Matrix3d Rwc = cam.pose.R().transpose();
  const Eigen::Vector3d right = Rwc.col(0);
  const std::vector<Eigen::Vector3d> pts = {centre, centre + 0.011 * right, centre + 0.2 * right};
  std::vector<synth::MarkerView> views;
  const Image img = Render(cam, pts, &views);
  ASSERT_TRUE(views[0].merged && views[1].merged && views[2].visible());

  DetectStats st;
  DetectOptions keep_all;
  keep_all.max_elongation = 0;
  EXPECT_EQ(DetectMarkers(img, keep_all, &st).size(), 2u);  // the merged blob and the lone one
  EXPECT_EQ(st.rejected_shape, 0);

  const auto c = DetectMarkers(img, DetectOptions{}, &st);
  EXPECT_EQ(st.rejected_shape, 1);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_LT(std::hypot(c[0].x - views[2].px.x(), c[0].y - views[2].px.y()), kLoneMarkerMaxPositionErrorPx);
}

TEST(RobustDetect, NoLoneMarkerIsDroppedByShape) {
  // Markers spread over the image at 2.5 to 6 m: every one clear of the others is kept.
  const Camera cam = StudioCamera();
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 60; ++i) {
    const double a = i * 2.399963, r = 0.1 + 1.2 * std::sqrt((i + 0.5) / 60);
    pts.emplace_back(r * std::cos(a), r * std::sin(a), 0.2 + 1.6 * ((i * 37) % 60) / 60.0);
  }
  std::vector<synth::MarkerView> views;
  const Image img = Render(cam, pts, &views);
  const auto c = DetectMarkers(img, DetectOptions{});
  int isolated = 0, found = 0;
  for (const auto& v : views) {
    // Markers whose images come within 3 px of another's may join it at the threshold.
    bool alone = v.visible();
    for (const auto& w : views)
      if (&w != &v && w.in_front && (w.px - v.px).norm() < v.radius_px + w.radius_px + 3) alone = false;
    if (!alone) continue;
    ++isolated;
    for (const auto& d : c) found += std::hypot(d.x - v.px.x(), d.y - v.px.y()) < kLoneMarkerMaxPositionErrorPx;
  }
  EXPECT_GT(isolated, 40);
  EXPECT_EQ(found, isolated);
}

// One point seen by six cameras, one of its centroids moved by kBiasPx.
TEST(RobustTriangulate, BiasedRayIsRejected) {
  const Rig rig = synth::MakeStudioRig();
  const Eigen::Vector3d X(0.1, -0.2, 1.1);
  std::vector<std::vector<Centroid>> cents(rig.size());
  int seen = 0;
  for (int c = 0; c < rig.size() && seen < 6; ++c) {
    Eigen::Vector2d px;
    if (!rig.cameras[c].Project(X, &px) || !rig.cameras[c].InImage(px)) continue;
    Centroid ce;
    ce.x = px.x() + (seen == 0 ? kBiasPx : 0);
    ce.y = px.y();
    cents[c].push_back(ce);
    ++seen;
  }
  ASSERT_EQ(seen, 6);
  const auto obs = PrepareObservations(rig, cents);
  CorrespondOptions off;
  off.outlier_px = 0;
  const auto plain = CorrespondFrame(rig, obs, off);
  const auto robust = CorrespondFrame(rig, obs, CorrespondOptions{});
  ASSERT_EQ(plain.size(), 1u);
  ASSERT_EQ(robust.size(), 1u);
  EXPECT_EQ(plain[0].rays, 6);
  EXPECT_EQ(robust[0].rays, 5);
  EXPECT_GT((plain[0].position - X).norm(), 10 * kExactTolM);  // the bias shows without the test
  EXPECT_LT((robust[0].position - X).norm(), kExactTolM);
}

TEST(RobustTriangulate, ConsistentNoisyRaysAreKept) {
  // 0.05 px noise on every ray of 41 points: the test must drop (almost) nothing.
  const Rig rig = synth::MakeStudioRig();
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0, 0.05);
  std::uniform_real_distribution<double> u(-0.7, 0.7), z(0.2, 1.7);
  std::vector<std::vector<Centroid>> cents(rig.size());
  long rays = 0;
  std::vector<Eigen::Vector3d> pts;
  while (pts.size() < 41) {
    const Eigen::Vector3d X(u(rng), u(rng), z(rng));
    bool apart = true;
    for (const auto& q : pts) apart &= (q - X).norm() > 0.05;
    if (!apart) continue;
    pts.push_back(X);
    for (int c = 0; c < rig.size(); ++c) {
      Eigen::Vector2d px;
      if (!rig.cameras[c].Project(X, &px) || !rig.cameras[c].InImage(px)) continue;
      cents[c].push_back({px.x() + g(rng), px.y() + g(rng), 30, 3000});
      ++rays;
    }
  }
  const auto got = CorrespondFrame(rig, PrepareObservations(rig, cents), CorrespondOptions{});
  long kept = 0;
  for (const auto& p : got) kept += p.rays;
  EXPECT_GE(got.size(), 41u);
  EXPECT_GE(kept, rays - 2) << "of " << rays;  // a 3-sigma draw may still be an outlier
}

// Detections over `frames` frames: `moving` points sweeping across camera 0 and one
// static spot, with 0.02 px jitter.
Detections MovingAndStatic(int frames, int cameras) {
  Detections d;
  d.Resize(frames, cameras);
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0, 0.02);
  for (int f = 0; f < frames; ++f)
    for (int c = 0; c < cameras; ++c) {
      for (int k = 0; k < 5; ++k) d.frames[f][c].push_back({100.0 + 2.0 * f + 50 * k, 300.0 + k, 30, 3000});
      d.frames[f][c].push_back({640.3 + g(rng), 512.7 + g(rng), 20, 2000});
    }
  return d;
}

TEST(RobustMask, StaticSpotsAreMaskedMovingPointsKept) {
  constexpr double kFps = 120;
  Detections d = MovingAndStatic(300, 2);
  long removed = 0;
  const auto spots = MaskStaticDetections(&d, kFps, StaticMaskOptions{}, &removed);
  ASSERT_EQ(spots.size(), 2u);  // one per camera
  EXPECT_NEAR(spots[0].x, 640.3, 0.01);
  EXPECT_NEAR(spots[0].y, 512.7, 0.01);
  EXPECT_EQ(removed, 600);
  for (const auto& f : d.frames)
    for (const auto& c : f) EXPECT_EQ(c.size(), 5u);
  // A take shorter than min_seconds is left alone (a performer may be holding still).
  Detections shorter = MovingAndStatic(100, 2);
  EXPECT_TRUE(MaskStaticDetections(&shorter, kFps, StaticMaskOptions{}).empty());
}

TEST(RobustInput, MissingCamerasAndEmptyFramesGiveWhatCanBeComputed) {
  // Detections for fewer cameras than the rig, frames with no cameras at all, and empty
  // frames: no crash, no NaN, one result frame per input frame.
  const Rig rig = synth::MakeStudioRig();
  Detections d;
  d.Resize(30, 3);
  d.frames[10].clear();  // a frame without a camera list
  for (int f = 0; f < 30; ++f) {
    if (f >= 20 || f == 10) continue;  // the last ten frames stay empty
    for (int c = 0; c < 3; ++c) {
      Eigen::Vector2d px;
      ASSERT_TRUE(rig.cameras[c].Project(Eigen::Vector3d(0, 0, 1 + 0.001 * f), &px));
      d.frames[f][c].push_back({px.x(), px.y(), 30, 3000});
    }
  }
  const auto pts = TriangulateFrames(rig, d, CorrespondOptions{}, 1);
  ASSERT_EQ(pts.size(), 30u);
  for (int f = 0; f < 30; ++f) {
    if (f >= 20 || f == 10) {
      EXPECT_TRUE(pts[f].empty());
      continue;
    }
    ASSERT_EQ(pts[f].size(), 1u) << f;
    EXPECT_TRUE(pts[f][0].position.allFinite());
    EXPECT_EQ(pts[f][0].rays, 3);
  }
  ReconstructSummary s;
  const MarkerTrajectories m =
      Reconstruct(rig, d, 120, BuiltinMarkerSet(), BuiltinSkeleton(), ReconstructOptions{}, &s);
  EXPECT_EQ(m.num_frames, 30);
  EXPECT_EQ(s.points, 19);
  for (int f = 0; f < m.num_frames; ++f)
    for (int k = 0; k < m.num_markers(); ++k)
      if (m.valid(f, k)) {
        EXPECT_TRUE(m.at(f, k).allFinite());
      }
}

TEST(RobustInput, WhiteAndOddFramesGiveNoDetections) {
  // An all-white frame is one oversized blob (rejected, counted), a saturated 16-bit frame
  // too, and a 1x1 frame or a frame of one bright row is handled without reading outside.
  DetectStats st;
  Image white(320, 240, 8);
  std::fill(white.data.begin(), white.data.end(), 255);
  EXPECT_TRUE(DetectMarkers(white, DetectOptions{}, &st).empty());
  EXPECT_EQ(st.rejected_large, 1);
  Image white16(320, 240, 16);
  std::fill(white16.data.begin(), white16.data.end(), 0xFF);
  EXPECT_TRUE(DetectMarkers(white16, DetectOptions{}, &st).empty());
  EXPECT_EQ(st.rejected_large, 1);
  Image one(1, 1, 8);
  one.data[0] = 255;
  DetectOptions o;
  o.min_area = 1;
  o.background = 0;  // the median of a one-pixel frame is that pixel
  const auto c = DetectMarkers(one, o);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_TRUE(std::isfinite(c[0].x) && std::isfinite(c[0].y));
  Image row(64, 1, 8);
  std::fill(row.data.begin(), row.data.end(), 200);
  const auto r = DetectMarkers(row, o, &st);
  EXPECT_EQ(st.rejected_shape, 1);  // a line is no marker
  EXPECT_TRUE(r.empty());
}

}  // namespace
}  // namespace mocap
