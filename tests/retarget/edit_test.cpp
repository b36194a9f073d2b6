// Motion editing, checked as properties: quaternion maths round trips, Euler unrolling,
// the zero-phase Butterworth's gain at its cutoff, rotation filtering without wraps,
// resampling there and back, multiresolution filtering with unit gains, warping that
// meets its constraints, C1 blends.
#include <gtest/gtest.h>

#include <random>

#include "core/body_model.h"
#include "data-synth/performer.h"
#include "formats/bvh.h"
#include "retarget/edit_blend.h"
#include "retarget/edit_filter.h"
#include "retarget/edit_msp.h"
#include "retarget/edit_resample.h"
#include "retarget/edit_rotation.h"
#include "retarget/edit_warp.h"
#include "test_util.h"

namespace mocap::edit {
namespace {

constexpr double kExact = 1e-9;             // "returns the input": radians and metres
constexpr double kConstraintTol = 1e-6;     // every warp constraint met
constexpr double kRoundTripDeg = 0.1;       // resampling there and back
constexpr double kGainTol = 0.01;           // measured filter gain vs |H|^2
constexpr double kSeamFactor = 2.0;         // C1: seam acceleration vs the rest of the motion
constexpr double kCmuUnitsPerMetre = 1.0 / (0.0254 / 0.45);  // CMU BVH: ASF units (0.45 in)

Motion Walk(double seconds, uint64_t seed = 1, double radius = 1.2) {
  synth::PerformanceOptions o;
  o.seconds = seconds;
  o.tpose_seconds = 0;
  o.seed = seed;
  o.path_radius = radius;
  return synth::MakePerformance(BuiltinSkeleton(), o);
}

double MaxChannelDiff(const Motion& a, const Motion& b) {
  EXPECT_EQ(a.num_frames, b.num_frames);
  EXPECT_EQ(a.num_channels, b.num_channels);
  double m = 0;
  for (size_t i = 0; i < std::min(a.values.size(), b.values.size()); ++i)
    m = std::max(m, std::abs(a.values[i] - b.values[i]));
  return m;
}

// Largest joint rotation difference (radians) over frames and joints, and position diff.
double MaxRotationDiff(const Skeleton& s, const Motion& a, const Motion& b) {
  double m = 0;
  for (int f = 0; f < std::min(a.num_frames, b.num_frames); ++f)
    for (int j = 0; j < s.num_joints(); ++j)
      if (!s.joints[j].end_site)
        m = std::max(m, RotationAngle(s.LocalRotation(j, a.frame(f)), s.LocalRotation(j, b.frame(f))));
  return m;
}

TEST(EditRotation, LogExpRoundTripAndSlerp) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0, 1);
  for (int i = 0; i < 1000; ++i) {
    Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
    q.normalize();
    const Eigen::Quaterniond r = QuatExp(QuatLog(q));
    EXPECT_LT(std::abs(std::abs(q.dot(r)) - 1.0), 1e-12);
    Eigen::Quaterniond p(g(rng), g(rng), g(rng), g(rng));
    p.normalize();
    const double t = std::uniform_real_distribution<double>(0, 1)(rng);
    EXPECT_LT(std::abs(std::abs(Slerp(p, q, t).dot(p.slerp(t, q))) - 1.0), 1e-9);
  }
  EXPECT_NEAR(YawOf(YawRotation(2.5) * Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()))),
              2.5, 1e-12);
}

TEST(EditRotation, UnrollRemovesWrapsAndKeepsRotations) {
  // A joint spinning about a tilted axis, written as wrapped Euler angles.
  const Skeleton s = BuiltinSkeleton();
  Motion m = Walk(2.0);
  const RootChannels root = FindRoot(s);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.2, 1).normalized();
  for (int f = 0; f < m.num_frames; ++f) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.05 * f, axis).toRotationMatrix();
    const Eigen::Vector3d e = MatrixToEuler(R, root.rot.order);  // each in (-pi, pi]
    for (int t = 0; t < 3; ++t) m.frame(f)[root.rot.channel[t]] = e[t];
  }
  const Motion before = m;
  const UnrollSummary sum = UnrollEuler(s, &m);
  EXPECT_GT(sum.values_changed, 0);
  EXPECT_GT(sum.largest_jump_removed, Deg2Rad(180));
  EXPECT_LT(MaxRotationDiff(s, before, m), kExact);
  for (int f = 1; f < m.num_frames; ++f)
    for (int t = 0; t < 3; ++t)
      EXPECT_LT(std::abs(m.frame(f)[root.rot.channel[t]] - m.frame(f - 1)[root.rot.channel[t]]), 0.2) << f;
}

TEST(EditFilter, ButterworthZeroPhaseGainAtCutoffIsHalf) {
  const double fps = 120, fc = 6;
  for (int order : {1, 2, 4}) {
    const auto sec = ButterworthLowPass(order, fc, fps);
    EXPECT_NEAR(ZeroPhaseGain(sec, fc, fps), 0.5, 1e-12) << order;
    EXPECT_NEAR(ZeroPhaseGain(sec, 0, fps), 1.0, 1e-12) << order;
    // Measured on a long sinusoid: the middle of the filtered signal.
    for (double f : {1.0, 6.0, 12.0}) {
      Eigen::VectorXd x(2400);
      for (int i = 0; i < x.size(); ++i) x[i] = std::sin(2 * kPi * f * i / fps);
      FilterOptions o;
      o.order = order;
      o.cutoff_hz = fc;
      FilterSignal(o, fps, x);
      double amp = 0;
      for (int i = 600; i < 1800; ++i) amp = std::max(amp, std::abs(x[i]));
      EXPECT_NEAR(amp, ZeroPhaseGain(sec, f, fps), kGainTol) << "order " << order << " f " << f;
    }
  }
}

TEST(EditFilter, StraightLinesPassBothFilters) {
  for (const std::string kind : {"butterworth", "gaussian"}) {
    Eigen::VectorXd x(300);
    for (int i = 0; i < x.size(); ++i) x[i] = 0.3 - 0.01 * i;
    const Eigen::VectorXd y0 = x;
    FilterOptions o;
    o.kind = kind;
    FilterSignal(o, 120, x);
    EXPECT_LT((x - y0).cwiseAbs().maxCoeff(), 1e-9) << kind;
  }
  const auto k = GaussianKernel(3.0);
  double sum = 0;
  for (double v : k) sum += v;
  EXPECT_NEAR(sum, 1.0, 1e-15);
}

TEST(EditFilter, RotationsSmoothOnTheSphereAcrossEulerWraps) {
  // A root spinning at constant angular velocity through every Euler wrap: any symmetric
  // filter must return it exactly; with noise added, the filter brings it closer to the
  // clean spin, with no glitch at the wraps (a channel filter would smear 2 pi jumps).
  const Skeleton s = BuiltinSkeleton();
  Motion clean = Walk(3.0);
  const RootChannels root = FindRoot(s);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, 0.1, 1).normalized();
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0, Deg2Rad(1.0));
  Motion noisy = clean;
  for (int f = 0; f < clean.num_frames; ++f) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.04 * f, axis).toRotationMatrix();
    const Eigen::Vector3d e = MatrixToEuler(R, root.rot.order);
    const Eigen::Matrix3d Rn = R * RodriguesToMatrix(Eigen::Vector3d(g(rng), g(rng), g(rng)));
    const Eigen::Vector3d en = MatrixToEuler(Rn, root.rot.order);
    for (int t = 0; t < 3; ++t) {
      clean.frame(f)[root.rot.channel[t]] = e[t];
      noisy.frame(f)[root.rot.channel[t]] = en[t];
    }
  }
  for (const std::string kind : {"butterworth", "gaussian"}) {
    FilterOptions o;
    o.kind = kind;
    o.positions = false;
    const Motion fc = FilterMotion(s, clean, o);
    const Motion fn = FilterMotion(s, noisy, o);
    double spin_err = 0, noisy_err = 0, filtered_err = 0;
    for (int f = 0; f < clean.num_frames; ++f) {
      const Eigen::Matrix3d R = s.LocalRotation(0, clean.frame(f));
      spin_err = std::max(spin_err, RotationAngle(R, s.LocalRotation(0, fc.frame(f))));
      noisy_err += RotationAngle(R, s.LocalRotation(0, noisy.frame(f)));
      filtered_err = std::max(filtered_err, RotationAngle(R, s.LocalRotation(0, fn.frame(f))));
    }
    noisy_err /= clean.num_frames;
    EXPECT_LT(spin_err, 1e-9) << kind;
    EXPECT_LT(filtered_err, noisy_err) << kind << ": the worst filtered frame beats the mean noise";
  }
}

TEST(EditResample, ThereAndBackWithinATenthOfADegree) {
  const Skeleton s = BuiltinSkeleton();
  const Motion m = Walk(4.0);
  for (const std::string interp : {"linear", "cubic"}) {
    ResampleOptions o;
    o.interpolation = interp;
    const Motion down = ResampleMotionTo(s, m, 100.0, o);
    EXPECT_EQ(down.num_frames, 400);
    const Motion back = ResampleMotionTo(s, down, 120.0, o);
    ASSERT_EQ(back.num_frames, m.num_frames - 1);  // 4 s at 120 Hz: frames 0..479 cover 3.99 s
    // The default (cubic) is held to the figure; plain slerp (linear) is reported in
    // docs/editing.md (0.14 deg here).
    if (interp == "cubic") {
      EXPECT_LT(Rad2Deg(MaxRotationDiff(s, m, back)), kRoundTripDeg);
    }
    // Upsampling by an integer factor and back lands on the input frames exactly.
    const Motion up = ResampleMotionTo(s, m, 240.0, o);
    EXPECT_LT(MaxRotationDiff(s, m, ResampleMotionTo(s, up, 120.0, o)), kExact) << interp;
  }
}

TEST(EditResample, SlerpIsHalfwayBetweenFrames) {
  const Skeleton s = BuiltinSkeleton();
  const Motion m = Walk(1.0);
  const MotionSampler sampler(s, m, false);
  std::vector<double> v(m.num_channels);
  sampler.Sample(10.5, nullptr, v.data());
  for (int j = 1; j < s.num_joints(); ++j) {
    if (s.joints[j].end_site || s.joints[j].channels.size() != 3) continue;
    const Eigen::Quaterniond a(s.LocalRotation(j, m.frame(10))), b(s.LocalRotation(j, m.frame(11)));
    const Eigen::Quaterniond h(s.LocalRotation(j, v.data()));
    EXPECT_LT(std::abs(std::abs(h.dot(a.slerp(0.5, b))) - 1), 1e-12) << s.joints[j].name;
  }
}

TEST(EditMsp, UnitGainsReturnTheInput) {
  const Skeleton s = BuiltinSkeleton();
  const Motion m = Walk(3.0);
  MspSummary sum;
  const Motion out = MultiresolutionFilter(s, m, MspOptions{}, &sum);
  EXPECT_EQ(sum.levels, MspLevels(m.num_frames));
  EXPECT_EQ(sum.levels, 8);  // 256 <= 360 < 512
  EXPECT_LT(MaxChannelDiff(m, out), kExact);
  MspOptions unit;
  unit.gains.assign(sum.levels, 1.0);
  unit.boundary = "hold";
  EXPECT_LT(MaxChannelDiff(m, MultiresolutionFilter(s, m, unit)), kExact);
}

TEST(EditMsp, UnitGainsOnCmuClip) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  BvhOptions b;
  b.file_units_per_metre = kCmuUnitsPerMetre;
  const BvhFile f = ReadBvh(data + "/cmu/01_01.bvh", b);
  const Motion out = MultiresolutionFilter(f.skeleton, f.motion, MspOptions{});
  EXPECT_LT(MaxRotationDiff(f.skeleton, f.motion, out), kExact);
}

TEST(EditMsp, BandsAddUpAndGainsShapeTheSpectrum) {
  Eigen::VectorXd x(512);
  std::mt19937 rng(2);
  std::normal_distribution<double> g(0, 0.05);
  Eigen::VectorXd noise(512);
  for (int i = 0; i < 512; ++i) {
    noise[i] = g(rng);
    x[i] = std::sin(2 * kPi * i / 256.0) + noise[i];
  }
  const auto bands = MspBands(x, MspLevels(512), "reflect");
  ASSERT_EQ(bands.size(), 10u);
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(512);
  for (const auto& b : bands) sum += b;
  EXPECT_LT((sum - x).cwiseAbs().maxCoeff(), 1e-12);
  // White noise lives mostly in the finest bands; the slow sine in the coarse ones.
  EXPECT_GT(bands[0].squaredNorm(), 0.3 * noise.squaredNorm());
  Eigen::VectorXd smooth = sum - bands[0] - bands[1];
  double err = 0;
  for (int i = 0; i < 512; ++i) err += std::pow(smooth[i] - std::sin(2 * kPi * i / 256.0), 2);
  EXPECT_LT(err, 0.25 * noise.squaredNorm());
  // A constant has no bands at all.
  const auto c = MspBands(Eigen::VectorXd::Constant(100, 2.0), 6, "reflect");
  for (int k = 0; k < 6; ++k) EXPECT_LT(c[k].cwiseAbs().maxCoeff(), 1e-15);
}

TEST(EditWarp, NoConstraintsAndIdentityTimeWarpReturnTheInput) {
  const Skeleton s = BuiltinSkeleton();
  const Motion m = Walk(2.0);
  EXPECT_EQ(MaxChannelDiff(m, WarpMotion(s, m, WarpOptions{})), 0.0);
  WarpOptions o;
  o.times = {{0, 0}, {57, 57}, {130, 130}};
  const Motion w = WarpMotion(s, m, o);
  EXPECT_EQ(MaxChannelDiff(m, w), 0.0);
  // Angles past 90 degrees, which re-decomposition would turn into the other Euler
  // solution (as CMU 01_01's forearms): still the input's own values.
  Motion big = m;
  const int arm = s.joints[s.Find("LeftForeArm")].first_channel;
  for (int f = 0; f < big.num_frames; ++f) {
    big.frame(f)[arm] = Deg2Rad(154.4 + 0.01 * f);
    big.frame(f)[arm + 1] = Deg2Rad(-36.8);
    big.frame(f)[arm + 2] = Deg2Rad(-111.4);
  }
  EXPECT_EQ(MaxChannelDiff(big, WarpMotion(s, big, o)), 0.0);
}

TEST(EditWarp, EveryConstraintIsMetAndDetailKept) {
  const Skeleton s = BuiltinSkeleton();
  const Motion m = Walk(3.0);
  const int knee = s.joints[s.Find("LeftLeg")].first_channel;
  const int hip = s.joints[s.Find("RightUpLeg")].first_channel + 1;
  const int root_x = s.joints[0].first_channel;
  for (const std::string mode : {"offset", "scale"}) {
    WarpOptions o;
    o.mode = mode;
    // Slow the first second down to 1.5 s, then catch up.
    o.times = {{60, 90}, {200, 220}};
    o.keys = {{knee, 40, 0.9}, {knee, 150, 0.2}, {knee, 300, 0.6}, {hip, 100, -0.3}, {root_x, 250, 0.7}};
    WarpSummary sum;
    const Motion w = WarpMotion(s, m, o, &sum);
    EXPECT_EQ(w.num_frames, m.num_frames + 20);
    EXPECT_LT(sum.max_key_error, kConstraintTol) << mode;
    for (const KeyConstraint& k : o.keys) EXPECT_NEAR(w.frame(k.frame)[k.channel], k.value, kConstraintTol);
    // The time constraints: the pose of input frame 60 at output frame 90, 200 at 220 (on
    // channels without keys).
    for (const TimeConstraint& t : o.times) {
      const int src = static_cast<int>(t.source_frame), dst = static_cast<int>(t.target_frame);
      for (int j : {s.Find("Spine"), s.Find("LeftArm"), s.Find("RightFoot")})
        EXPECT_LT(RotationAngle(s.LocalRotation(j, m.frame(src)), s.LocalRotation(j, w.frame(dst))), kConstraintTol);
    }
  }
  // The offset mode keeps the detail: warped - time-warped input is a smooth curve.
  WarpOptions o;
  o.keys = {{knee, 60, 1.0}, {knee, 200, 0.1}};
  const Motion w = WarpMotion(s, m, o);
  double warp_acc = 0, motion_acc = 0;
  for (int f = 1; f + 1 < m.num_frames; ++f) {
    auto d = [&](int g) { return w.frame(g)[knee] - m.frame(g)[knee]; };
    warp_acc = std::max(warp_acc, std::abs(d(f + 1) - 2 * d(f) + d(f - 1)));
    motion_acc = std::max(motion_acc, std::abs(m.frame(f + 1)[knee] - 2 * m.frame(f)[knee] + m.frame(f - 1)[knee]));
  }
  EXPECT_LT(warp_acc, 0.2 * motion_acc);
  // Elsewhere in the channel the original detail is there: same frame-to-frame changes
  // up to the smooth offset's slope.
  EXPECT_GT(motion_acc, 0);
}

TEST(EditWarp, TimeWarpIsMonotoneAndC1) {
  const TimeWarp g = MakeTimeWarp({{30, 10}, {100, 150}, {110, 160}}, 200);
  double prev = g(0.01), prev_slope = g(0.01) - g(0);
  for (double t = 0.02; t < g.output_frames - 1; t += 0.01) {
    const double v = g(t);
    EXPECT_GE(v, prev - 1e-12);
    const double slope = v - prev;
    EXPECT_LT(std::abs(slope - prev_slope), 2e-3) << t;  // no kinks
    prev = v;
    prev_slope = slope;
  }
  EXPECT_NEAR(g(10), 30, 1e-12);
  EXPECT_NEAR(g(160), 110, 1e-12);
  EXPECT_EQ(g.output_frames, 160 + 89 + 1);
}

// The largest frame-to-frame change of angular velocity (radians per frame^2) over
// rotation joints and root position at output frames [f0, f1).
double MaxAcceleration(const Skeleton& s, const Motion& m, int f0, int f1) {
  const ChannelLayout L = LayoutOf(s);
  const RootChannels root = FindRoot(s);
  double a = 0;
  for (int f = std::max(1, f0); f < std::min(f1, m.num_frames - 1); ++f) {
    for (const RotationJoint& r : L.rotations) {
      const Eigen::Vector3d w0 = QuatLog(JointQuat(r, m.frame(f - 1)).conjugate() * JointQuat(r, m.frame(f)));
      const Eigen::Vector3d w1 = QuatLog(JointQuat(r, m.frame(f)).conjugate() * JointQuat(r, m.frame(f + 1)));
      a = std::max(a, (w1 - w0).norm());
    }
    const Eigen::Vector3d p0 = RootPosition(root, m.frame(f - 1)), p1 = RootPosition(root, m.frame(f)),
                          p2 = RootPosition(root, m.frame(f + 1));
    a = std::max(a, (p2 - 2 * p1 + p0).norm());
  }
  return a;
}

TEST(EditBlend, AlignsRootsAndIsC1AcrossTheWindow) {
  const Skeleton s = BuiltinSkeleton();
  const Motion a = Walk(2.0, 1, 1.2);
  const Motion b = Walk(2.0, 5, 3.0);  // another gait phase, heading and place
  const RootChannels root = FindRoot(s);
  BlendOptions o;
  o.window = 36;
  BlendSummary sum;
  const Motion out = BlendMotions(s, a, b, o, &sum);
  EXPECT_EQ(out.num_frames, a.num_frames + b.num_frames - o.window);
  const int a0 = a.num_frames - o.window;
  // B moved onto A's root at the window start (floor position and heading).
  Motion bm = b;
  TransformRoot(root, sum.moved, &bm, 0, bm.num_frames);
  EXPECT_LT((RootPosition(root, bm.frame(0)) - RootPosition(root, a.frame(a0))).head<2>().norm(), kExact);
  EXPECT_LT(std::abs(YawOf(JointQuat(root.rot, a.frame(a0)) * JointQuat(root.rot, bm.frame(0)).conjugate())), kExact);
  // After the window the output is B (moved) exactly.
  for (int f = o.window; f < b.num_frames; f += 17)
    EXPECT_LT(RotationAngle(s.LocalRotation(0, bm.frame(f)), s.LocalRotation(0, out.frame(a0 + f))), kExact);
  // C1: the seams are no rougher than the rest of the motion.
  const double seam = std::max(MaxAcceleration(s, out, a0 - 1, a0 + 2),
                               MaxAcceleration(s, out, a.num_frames - 1, a.num_frames + 2));
  const double rest = std::max(MaxAcceleration(s, out, 0, a0 - 1),
                               std::max(MaxAcceleration(s, out, a0 + 2, a.num_frames - 1),
                                        MaxAcceleration(s, out, a.num_frames + 2, out.num_frames)));
  EXPECT_LT(seam, kSeamFactor * rest);
  // The same blend with a linear ramp has kinks at the seams: the check can tell.
  o.ease = "linear";
  const Motion lin = BlendMotions(s, a, b, o);
  const double lin_seam = std::max(MaxAcceleration(s, lin, a0 - 1, a0 + 2),
                                   MaxAcceleration(s, lin, a.num_frames - 1, a.num_frames + 2));
  EXPECT_GT(lin_seam, kSeamFactor * rest);
  EXPECT_GT(sum.similarity.sum, 0);
}

// Two clips spinning about the vertical at different rates (3 and 9 degrees a frame):
// over a 60-frame window their headings drift a whole turn apart. The root's heading is
// blended as an angle, so the output turns smoothly through the window; a slerp of the
// whole root rotation would jump to the other way round (161 degrees in one frame).
TEST(EditBlend, ClipsSpinningApartBlendWithoutAJump) {
  const Skeleton s = BuiltinSkeleton();
  const RootChannels root = FindRoot(s);
  auto spun = [&](Motion m, double deg_per_frame) {
    for (int f = 0; f < m.num_frames; ++f) TransformRoot(root, FloorTransform{Deg2Rad(deg_per_frame * f), {0, 0}}, &m, f, f + 1);
    UnrollEuler(s, &m);
    return m;
  };
  const Motion a = spun(Walk(2.0, 1, 1.2), 3), b = spun(Walk(2.0, 5, 3.0), 9);
  BlendOptions o;
  o.window = 60;
  const Motion out = BlendMotions(s, a, b, o);
  // Largest heading rate in the window: b's 9 degrees a frame, plus the ease's steepest
  // slope (1.5 / 61 per frame) times the heading gap (6 degrees a frame x 60 frames),
  // plus the walks' own turning.
  constexpr double kMaxStepDeg = 9 + 1.5 / 61 * 360 + 4;
  double worst = 0;
  for (int f = 1; f < out.num_frames; ++f)
    worst = std::max(worst, Rad2Deg(RotationAngle(s.LocalRotation(0, out.frame(f - 1)), s.LocalRotation(0, out.frame(f)))));
  EXPECT_LT(worst, kMaxStepDeg);
}

TEST(EditBlend, SimilarityIsZeroForAClipWithItselfAndTimeAlignmentRuns) {
  const Skeleton s = BuiltinSkeleton();
  const Motion a = Walk(2.0);
  EXPECT_LT(WindowSimilarity(s, a, 30, a, 30, 40).sum, 1e-9);
  EXPECT_GT(WindowSimilarity(s, a, 30, a, 90, 40).sum, 1.0);
  BlendOptions o;
  o.window = 30;
  o.time_align = true;
  BlendSummary sum;
  const Motion out = BlendMotions(s, a, a, o, &sum);
  EXPECT_GE(sum.warp_path_length, o.window);
  EXPECT_EQ(out.num_frames, 2 * a.num_frames - o.window);
}

TEST(EditResample, ARoundedFrameTimeKeepsEveryFrame) {
  // CMU's BVH files print 1/120 s as .0083333: resampling such a take to 120 Hz must give
  // back every frame, the last one included, each exactly.
  const Skeleton s = BuiltinSkeleton();
  Motion m = Walk(2.0);
  m.frame_time = 0.0083333;
  for (const std::string interp : {"linear", "cubic"}) {
    ResampleOptions o;
    o.interpolation = interp;
    const Motion same = ResampleMotionTo(s, m, 120.0, o);
    ASSERT_EQ(same.num_frames, m.num_frames) << interp;
    EXPECT_LT(MaxRotationDiff(s, m, same), kExact) << interp;
    EXPECT_EQ(ResampleMotionTo(s, m, 60.0, o).num_frames, (m.num_frames - 1) / 2 + 1) << interp;
  }
}

}  // namespace
}  // namespace mocap::edit
