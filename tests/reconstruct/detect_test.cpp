// Detection: centroids of rendered markers against the true projections, touching
// markers split and overlapping ones dropped, 16-bit frames, and frames that hold
// nothing or only glare.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "data-synth/render.h"
#include "data-synth/rig.h"
#include "reconstruct/detect.h"

namespace mocap {
namespace {

constexpr double kCentroidRmsPx = 0.08;  // rendered 14 mm markers with sensor noise

struct Scene {
  Camera cam = synth::MakeStudioRig().cameras[0];
  std::vector<Eigen::Vector3d> pts;
  std::vector<synth::MarkerView> views;
  Image img;
};

Scene MakeScene(int n, uint64_t seed) {
  Scene s;
  for (int i = 0; i < n; ++i) {
    const double a = i * 2.399963, r = 0.05 + 0.9 * std::sqrt((i + 0.5) / n);
    s.pts.emplace_back(r * std::cos(a), r * std::sin(a), 0.3 + 1.4 * ((i * 37) % n) / double(n));
  }
  synth::RenderOptions o;
  o.seed = seed;
  s.views = synth::ViewMarkers(s.cam, s.pts, {}, o);
  s.img = synth::RenderFrame(s.cam, s.pts, s.views, o, 0, 0);
  return s;
}

double MatchRms(const Scene& s, const std::vector<Centroid>& c, int* matched, int* visible) {
  double sq = 0;
  *matched = *visible = 0;
  for (const auto& v : s.views) {
    if (!v.visible()) continue;
    ++*visible;
    double best = 1.0;
    for (const auto& d : c) best = std::min(best, std::hypot(d.x - v.px.x(), d.y - v.px.y()));
    if (best < 1.0) {
      ++*matched;
      sq += best * best;
    }
  }
  return *matched ? std::sqrt(sq / *matched) : 1e9;
}

TEST(Detect, CentroidsOfRenderedMarkers) {
  const Scene s = MakeScene(50, 3);
  const auto c = DetectMarkers(s.img, DetectOptions{});
  int matched, visible;
  const double rms = MatchRms(s, c, &matched, &visible);
  EXPECT_GT(visible, 40);
  EXPECT_EQ(matched, visible);
  EXPECT_LT(rms, kCentroidRmsPx);
  EXPECT_LE(c.size(), static_cast<size_t>(50));
}

// Thresholds are on the 8-bit scale and apply to the high byte of 16-bit frames, so an
// 8-bit frame shifted into 16 bits must give the same blobs and centroids.
TEST(Detect, SixteenBitFramesGiveTheSameCentroids) {
  const Scene s = MakeScene(30, 5);
  Image w(s.img.width, s.img.height, 16);
  for (int y = 0; y < s.img.height; ++y)
    for (int x = 0; x < s.img.width; ++x) w.row16(y)[x] = static_cast<uint16_t>(s.img.row8(y)[x] << 8);
  const auto a = DetectMarkers(s.img, DetectOptions{});
  const auto b = DetectMarkers(w, DetectOptions{});
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_NEAR(a[i].x, b[i].x, 0.02);
    EXPECT_NEAR(a[i].y, b[i].y, 0.02);
  }
}

TEST(Detect, EmptyAndWhiteFrames) {
  Image dark(640, 480, 8);
  EXPECT_TRUE(DetectMarkers(dark, DetectOptions{}).empty());
  Image white(640, 480, 8);
  std::fill(white.data.begin(), white.data.end(), 255);
  DetectStats st;
  EXPECT_TRUE(DetectMarkers(white, DetectOptions{}, &st).empty());
  EXPECT_EQ(st.rejected_large, 1);
  EXPECT_TRUE(DetectMarkers(Image(), DetectOptions{}).empty());
}

TEST(Detect, DiagonalPixelsJoinOneBlob) {
  Image img(16, 16, 8);
  img.row8(4)[4] = 200;
  img.row8(5)[5] = 200;
  img.row8(6)[6] = 200;
  img.row8(6)[2] = 200;  // a separate blob
  img.row8(7)[2] = 200;
  DetectOptions o;
  o.background = 0;
  const auto c = DetectMarkers(img, o);
  ASSERT_EQ(c.size(), 2u);
  bool found = false;
  for (const auto& b : c)
    if (b.area == 3) {
      EXPECT_NEAR(b.x, 5.0, 1e-12);
      EXPECT_NEAR(b.y, 5.0, 1e-12);
      found = true;
    }
  EXPECT_TRUE(found);
}

// Two markers side by side at `separation_m`, `depth_m` in front of the studio camera
// (along its optical axis, turned by `angle` about it), rendered with sensor noise.
struct Pair {
  Scene s;
  std::vector<Centroid> c;
  DetectStats st;
};

Pair RenderPair(double separation_m, double depth_m, double angle, uint64_t seed,
                const DetectOptions& o = {}) {
  Pair p;
  const Camera& cam = p.s.cam;
  const Eigen::Matrix3d Rwc = cam.pose.R().transpose();
  const Eigen::Vector3d centre = cam.pose.CentreInWorld() + depth_m * Rwc.col(2);
  const Eigen::Vector3d side = std::cos(angle) * Rwc.col(0) + std::sin(angle) * Rwc.col(1);
  p.s.pts = {centre - 0.5 * separation_m * side, centre + 0.5 * separation_m * side};
  synth::RenderOptions r;
  r.seed = seed;
  p.s.views = synth::ViewMarkers(cam, p.s.pts, {}, r);
  p.s.img = synth::RenderFrame(cam, p.s.pts, p.s.views, r, 0, 0);
  p.c = DetectMarkers(p.s.img, o, &p.st);
  return p;
}

// Distance from the true pixel of marker k to the nearest detection.
double NearestPx(const Pair& p, int k) {
  double best = 1e9;
  for (const auto& d : p.c) best = std::min(best, std::hypot(d.x - p.s.views[k].px.x(), d.y - p.s.views[k].px.y()));
  return best;
}

// Two 14 mm markers at decreasing separation, turned through eight directions in the
// image. Touching images (closer than the sum of the radii plus a pixel, so the truth
// calls them merged) are fitted by two discs and split; overlapping ones (one partly
// hiding the other) are dropped, never reported as one centroid between the two.
// Tolerances from what `Detect.TouchingMarkersAreSplitAtTheirCentres` prints: split
// centroids 0.006-0.024 px RMS per separation at 4.5 m and 0.011-0.014 px at 6 m, worst
// single centroid 0.086 px (17 mm at 4.5 m, where the valley between the two is shallow).
constexpr double kSplitCentroidRmsPx = 0.05;
constexpr double kSplitCentroidMaxPx = 0.15;
constexpr int kDirections = 8;

struct SplitFigures {
  int trials = 0, split = 0, dropped = 0, two = 0;
  double rms = 0, max = 0;
};

SplitFigures MeasurePairs(double separation_m, double depth_m) {
  SplitFigures f;
  double sq = 0;
  int n = 0;
  for (int t = 0; t < kDirections; ++t) {
    const Pair p = RenderPair(separation_m, depth_m, 0.37 * t, 100 + t);
    ++f.trials;
    f.split += p.st.split;
    f.dropped += p.st.rejected_shape;
    if (p.c.size() != 2) continue;
    ++f.two;
    for (int k = 0; k < 2; ++k) {
      const double e = NearestPx(p, k);
      sq += e * e;
      f.max = std::max(f.max, e);
      ++n;
    }
  }
  f.rms = n ? std::sqrt(sq / n) : 0;
  return f;
}

TEST(Detect, TouchingMarkersAreSplitAtTheirCentres) {
  // At 4.5 m (disc radius 1.56 px) 17 mm is 3.8 px, 13 mm 2.9 px; at 6 m (1.17 px, blobs
  // of under 12 pixels) 16 mm is 2.7 px, 13 mm 2.2 px.
  for (const auto& [depth, separations] :
       {std::pair<double, std::vector<double>>{4.5, {0.017, 0.016, 0.015, 0.014, 0.013}},
        {6.0, {0.016, 0.015, 0.014}}}) {
    for (double sep : separations) {
      SCOPED_TRACE(::testing::Message() << "depth " << depth << " m, separation " << 1000 * sep << " mm");
      const Pair p = RenderPair(sep, depth, 0, 1);
      ASSERT_TRUE(p.s.views[0].merged && p.s.views[1].merged);  // the truth calls them merged
      const SplitFigures f = MeasurePairs(sep, depth);
      std::printf("depth %.1f m, %4.1f mm (%.2f px): split %d/%d, two centroids %d/%d, RMS %.4f px, max %.4f px\n",
                  depth, 1000 * sep, (p.s.views[0].px - p.s.views[1].px).norm(), f.split, f.trials, f.two,
                  f.trials, f.rms, f.max);
      EXPECT_EQ(f.two, f.trials);          // both markers found every time
      EXPECT_GE(2 * f.split, f.trials);    // mostly by splitting one blob (else two blobs)
      EXPECT_LT(f.rms, kSplitCentroidRmsPx);
      EXPECT_LT(f.max, kSplitCentroidMaxPx);
    }
  }
}

TEST(Detect, OverlappingMarkersAreDroppedNotAveraged) {
  // 12 mm at 4.5 m is 2.7 px between centres for radii of 1.56 px: the discs overlap and
  // the farther one's centre is uncertain. Whatever is reported must be a true centre.
  for (double sep : {0.012, 0.011, 0.010, 0.008}) {
    SCOPED_TRACE(::testing::Message() << "separation " << 1000 * sep << " mm");
    for (int t = 0; t < kDirections; ++t) {
      const Pair p = RenderPair(sep, 4.5, 0.37 * t, 100 + t);
      EXPECT_EQ(p.st.split, 0);
      EXPECT_EQ(p.st.rejected_shape, 1);
      EXPECT_TRUE(p.c.empty());
    }
  }
}

TEST(Detect, LoneMarkersAreNotSplit) {
  const Scene s = MakeScene(50, 3);
  DetectStats st;
  DetectMarkers(s.img, DetectOptions{}, &st);
  EXPECT_EQ(st.split, 0);
  EXPECT_EQ(st.rejected_shape, 0);
}

TEST(Detect, OptionsValidate) {
  DetectOptions o;
  std::string e;
  EXPECT_TRUE(o.IsValid(&e));
  o.min_area = 0;
  EXPECT_FALSE(o.IsValid(&e));
  o = DetectOptions{};
  o.split_max_rms = 0;
  EXPECT_FALSE(o.IsValid(&e));
}

}  // namespace
}  // namespace mocap
