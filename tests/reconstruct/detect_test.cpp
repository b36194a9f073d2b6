// Detection: centroids of rendered markers against the true projections, 16-bit
// frames, and frames that hold nothing or only glare.
#include <gtest/gtest.h>

#include <cmath>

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

TEST(Detect, OptionsValidate) {
  DetectOptions o;
  std::string e;
  EXPECT_TRUE(o.IsValid(&e));
  o.min_area = 0;
  EXPECT_FALSE(o.IsValid(&e));
}

}  // namespace
}  // namespace mocap
