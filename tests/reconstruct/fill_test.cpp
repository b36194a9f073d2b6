// Gap filling and filtering on true marker trajectories of the synthetic walk, with
// gaps cut into them: each method's error against the removed samples.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "core/body_model.h"
#include "data-synth/performer.h"
#include "reconstruct/fill.h"
#include "reconstruct/filter.h"

namespace mocap {
namespace {

// Named figures (metres RMS over the filled samples).
constexpr double kSplineBeatsLinear = 2.0;  // a 10-frame gap at 120 fps
constexpr double kRigid60 = 0.0005;      // a marker on the pelvis: rigid with its donors
constexpr double kPcaBeatsSpline = 2.0;  // at 60 frames, for a limb marker

MarkerTrajectories Truth(double seconds) {
  synth::PerformanceOptions o;
  o.seconds = seconds;
  const Skeleton s = BuiltinSkeleton();
  return synth::MarkerTrajectoriesOf(s, BuiltinMarkerSet(), synth::MakePerformance(s, o));
}

double FillError(const MarkerTrajectories& truth, const std::string& label, int first, int len,
                 const std::string& method, FillSummary* sum = nullptr) {
  MarkerTrajectories m = truth;
  const int k = m.Find(label);
  for (int f = first; f < first + len; ++f) {
    m.at(f, k) = MissingPoint();
    m.residual[m.index(f, k)] = -1;
  }
  FillOptions o;
  o.method = method;
  FillSummary s;
  FillGaps(&m, o, &s);
  if (sum) *sum = s;
  double sq = 0;
  for (int f = first; f < first + len; ++f) {
    if (!m.valid(f, k)) return 1e9;
    EXPECT_EQ(m.residual[m.index(f, k)], 0.0f);
    sq += (m.at(f, k) - truth.at(f, k)).squaredNorm();
  }
  return std::sqrt(sq / len);
}

TEST(Fill, SplineOnShortGapsBeatsStraightLines) {
  const MarkerTrajectories t = Truth(3);
  for (const char* label : {"LKNE", "RWRA", "LTOE"}) {
    const int k = t.Find(label);
    double lin = 0;
    for (int f = 200; f < 210; ++f) {
      const double s = (f - 199) / 11.0;
      lin += ((1 - s) * t.at(199, k) + s * t.at(210, k) - t.at(f, k)).squaredNorm();
    }
    lin = std::sqrt(lin / 10);
    EXPECT_LT(kSplineBeatsLinear * FillError(t, label, 200, 10, "spline"), lin) << label;
  }
}

TEST(Fill, RigidOnLongGapsOfARigidSegment) {
  const MarkerTrajectories t = Truth(3);
  FillSummary s;
  EXPECT_LT(FillError(t, "LFWT", 150, 60, "rigid", &s), kRigid60);
  EXPECT_EQ(s.by_rigid, 1);
  EXPECT_LT(FillError(t, "STRN", 150, 60, "auto", &s), kRigid60);
  EXPECT_EQ(s.by_rigid, 1);
}

TEST(Fill, PcaBeatsTheSplineOnLongLimbGaps) {
  const MarkerTrajectories t = Truth(4);
  const double spline = FillError(t, "LANK", 200, 60, "spline");
  const double pca = FillError(t, "LANK", 200, 60, "pca");
  EXPECT_LT(pca * kPcaBeatsSpline, spline) << "pca " << pca << " spline " << spline;
}

TEST(Fill, GapsAtTheEndsStayOpen) {
  MarkerTrajectories t = Truth(1);
  const int k = t.Find("LTOE");
  for (int f = 0; f < 5; ++f) t.at(f, k) = MissingPoint();
  FillSummary s;
  FillGaps(&t, FillOptions{}, &s);
  EXPECT_EQ(s.left_open, 1);
  EXPECT_FALSE(t.valid(0, k));
}

TEST(Filter, ButterworthPassesSlowAndStopsFastSignals) {
  const double fs = 120;
  std::vector<double> slow(600), fast(600);
  for (int i = 0; i < 600; ++i) {
    slow[i] = std::sin(2 * M_PI * 1.0 * i / fs);
    fast[i] = std::sin(2 * M_PI * 30.0 * i / fs);
  }
  const auto ys = ButterworthZeroPhase(slow, 6, fs, 4), yf = ButterworthZeroPhase(fast, 6, fs, 4);
  double es = 0, af = 0;
  for (int i = 100; i < 500; ++i) {
    es = std::max(es, std::abs(ys[i] - slow[i]));
    af = std::max(af, std::abs(yf[i]));
  }
  EXPECT_LT(es, 0.01);  // 1 Hz passes (zero phase: no lag)
  EXPECT_LT(af, 1e-3);  // 30 Hz is gone
}

TEST(Filter, HampelRemovesSpikesOnly) {
  std::vector<double> x(200);
  for (int i = 0; i < 200; ++i) x[i] = std::sin(i * 0.05);
  std::vector<double> y = x;
  y[50] += 1.0;
  y[120] -= 0.8;
  const std::vector<double> spiky = y;
  EXPECT_EQ(HampelFilter(&y, 7, 3.0), 2);
  for (int i = 0; i < 200; ++i) {
    if (i == 50 || i == 120) {
      // A spike becomes its window's median.
      std::vector<double> w(spiky.begin() + i - 3, spiky.begin() + i + 4);
      std::nth_element(w.begin(), w.begin() + 3, w.end());
      EXPECT_EQ(y[i], w[3]);
    } else {
      EXPECT_EQ(y[i], x[i]) << i;
    }
  }
}

TEST(Filter, RunsDoNotBridgeGaps) {
  MarkerTrajectories t = Truth(1);
  const int k = t.Find("RKNE");
  for (int f = 40; f < 50; ++f) t.at(f, k) = MissingPoint();
  FilterOptions o;
  o.method = "butterworth";
  FilterTrajectories(&t, o);
  for (int f = 40; f < 50; ++f) EXPECT_FALSE(t.valid(f, k));
  EXPECT_TRUE(t.valid(39, k));
}

}  // namespace
}  // namespace mocap
