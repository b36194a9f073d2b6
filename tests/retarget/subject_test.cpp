// Subject calibration against a synthetic subject whose proportions and marker
// placements differ from the template's: the range-of-motion trial must give back its
// bone lengths, and the walk solved with the calibrated subject its joint angles.
// Also the functional joint-centre methods on their own.
#include <gtest/gtest.h>

#include "retarget/motion_compare.h"

#include <random>

#include "core/body_model.h"
#include "data-synth/performer.h"
#include "retarget/functional.h"
#include "retarget/ik.h"
#include "retarget/subject.h"

namespace mocap {
namespace {

constexpr double kNoiseM = 0.0005;          // per axis, the synthetic studio's order
constexpr double kBoneLengthTolM = 0.002;   // issue goal: within 2 mm of truth
constexpr double kAngleGoalDeg = 1.0;       // issue goal: under 1 deg RMS
constexpr double kResidualRatio = 1.10;     // issue goal: residual within 10 % of the noise
constexpr double kResidualVsTrueModel = 1.2;  // measured 1.14: what calibration leaves
constexpr double kCentreTolM = 0.002;       // functional centre from exact markers
constexpr double kPlaneNormalTolM = 1e-9;   // plane-normal construction, exact data
constexpr double kNearJointM = 0.08;        // a marker this close to a joint is "over" it
// Joints a walk leaves to their anatomical place (measured 4.8 mm at worst; without the
// anatomical places 57 mm, the left wrist, and 18-20 mm, hips to lower spine): the
// truth's markers sit up to 8 mm per axis from the template's, which is what such a
// place can be off by.
constexpr double kAnatomicalPlaceTolM = 0.008;

// The built-in body with other proportions and markers placed a little differently.
void MakeTruthSubject(Skeleton* s, MarkerSet* ms) {
  *s = BuiltinSkeleton();
  *ms = BuiltinMarkerSet();
  auto scale_of = [](const std::string& seg) {
    if (seg.find("UpLeg") != std::string::npos || seg.find("Leg") != std::string::npos ||
        seg.find("Foot") != std::string::npos || seg.find("Toe") != std::string::npos)
      return 1.06;
    if (seg.find("Arm") != std::string::npos || seg.find("Hand") != std::string::npos) return 0.93;
    return 1.03;
  };
  for (Joint& j : s->joints)
    if (j.parent >= 0) j.offset *= scale_of(s->joints[j.parent].name == "Hips" ? j.name : s->joints[j.parent].name);
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-0.008, 0.008);
  for (MarkerDef& m : ms->markers) {
    m.offset_in_segment *= scale_of(m.segment);
    m.offset_in_segment += Eigen::Vector3d(u(rng), u(rng), u(rng));
  }
}

MarkerTrajectories Noisy(MarkerTrajectories m, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, kNoiseM);
  for (auto& p : m.points) p += Eigen::Vector3d(g(rng), g(rng), g(rng));
  return m;
}

using testing::AngleRmsDeg;

TEST(Subject, RecoversBoneLengthsAndJointAnglesFromTheRangeOfMotion) {
  Skeleton truth;
  MarkerSet truth_ms;
  MakeTruthSubject(&truth, &truth_ms);
  synth::PerformanceOptions rom;
  rom.kind = "rom";
  rom.seconds = 0;
  const MarkerTrajectories trial = Noisy(synth::MarkerTrajectoriesOf(truth, truth_ms, synth::MakePerformance(truth, rom)), 31);

  // The subject's measurements (Plug-in Gait's knee, ankle, elbow and wrist widths):
  // how far each joint centre is from the marker over it.
  SubjectOptions so;
  for (const MarkerDef& m : truth_ms.markers) {
    const int seg = truth.Find(m.segment);
    for (int c : truth.Children(seg))
      if (!truth.joints[c].end_site && (m.offset_in_segment - truth.joints[c].offset).norm() < kNearJointM)
        so.distances.push_back({m.name, truth.joints[c].name, (m.offset_in_segment - truth.joints[c].offset).norm()});
  }
  SubjectSummary sum;
  const Subject got = CalibrateSubject(BuiltinSkeleton(), BuiltinMarkerSet(), trial, so, &sum);
  std::printf("scale %.4f, %d frames, %d iterations, fit RMS %.3f mm, %.2f s\n", sum.template_scale,
              sum.frames_used, sum.iterations, 1000 * sum.rms_residual_m, sum.seconds);
  for (const auto& c : sum.functional)
    std::printf("  functional %-14s %-6s rms %.2f mm (%d)\n", c.joint.c_str(), c.method.c_str(), 1000 * c.rms_m, c.frames);
  double worst = 0;
  // The root's children's bones start at the root's origin, a convention no marker sees;
  // between them the distances are the subject's: pelvis width, hip to lower spine.
  const int hl = truth.Find("LeftUpLeg"), hr = truth.Find("RightUpLeg"), sp = truth.Find("Spine");
  for (auto [a, b] : {std::pair{hl, hr}, std::pair{hl, sp}, std::pair{hr, sp}}) {
    const double e = std::abs((got.skeleton.joints[a].offset - got.skeleton.joints[b].offset).norm() -
                              (truth.joints[a].offset - truth.joints[b].offset).norm());
    std::printf("  %s-%s err %.2f mm\n", truth.joints[a].name.c_str(), truth.joints[b].name.c_str(), 1000 * e);
    worst = std::max(worst, e);
  }
  for (size_t j = 1; j < truth.joints.size(); ++j) {
    // No marker sees an end site; root children are measured between themselves above.
    if (truth.joints[j].end_site || truth.joints[j].parent == 0) continue;
    const double e = std::abs(got.skeleton.joints[j].offset.norm() - truth.joints[j].offset.norm());
    const Eigen::Vector3d d = 1000 * (got.skeleton.joints[j].offset - truth.joints[j].offset);
    std::printf("  %-14s truth %.4f got %.4f  err %.2f mm  (%.1f %.1f %.1f)\n", truth.joints[j].name.c_str(),
                truth.joints[j].offset.norm(), got.skeleton.joints[j].offset.norm(), 1000 * e, d.x(), d.y(), d.z());
    // Every bone, the forearm to the wrist centre too (found from the finger marker's
    // arcs while the range of motion turns each wrist both ways about both axes).
    worst = std::max(worst, e);
  }
  EXPECT_LT(worst, kBoneLengthTolM);

  // The walk of the same subject, solved with the calibrated and with the true model.
  synth::PerformanceOptions wo;
  wo.seconds = 3.0;
  const Motion walk = synth::MakePerformance(truth, wo);
  const MarkerTrajectories wm = Noisy(synth::MarkerTrajectoriesOf(truth, truth_ms, walk), 32);
  IKSummary s_got, s_true;
  const Motion m_got = SolveIK(got.skeleton, got.markerset, wm, IKOptions{}, &s_got);
  SolveIK(truth, truth_ms, wm, IKOptions{}, &s_true);
  const double angle = AngleRmsDeg(truth, walk, m_got);
  std::printf("walk: angle RMS %.3f deg, residual %.3f mm (true model %.3f mm)\n", angle,
              1000 * s_got.rms_residual_m, 1000 * s_true.rms_residual_m);
  EXPECT_LT(angle, kAngleGoalDeg);
  // Against the marker noise (3D RMS), the goal; and against the true model's residual.
  EXPECT_LT(s_got.rms_residual_m, kResidualRatio * kNoiseM * std::sqrt(3.0));
  EXPECT_LT(s_got.rms_residual_m, kResidualVsTrueModel * s_true.rms_residual_m);
}

// A walk turns the trunk little on the pelvis and the elbows about one axis: no
// trustworthy functional centre there, so those joints come from their anatomical place
// (the template's relative to the markers over them), not from wherever the marker fit
// slides them.
TEST(Subject, HoldsJointsAWalkDoesNotExerciseAtTheirAnatomicalPlace) {
  Skeleton truth;
  MarkerSet truth_ms;
  MakeTruthSubject(&truth, &truth_ms);
  synth::PerformanceOptions wo;
  wo.seconds = 3.0;
  const MarkerTrajectories trial = Noisy(synth::MarkerTrajectoriesOf(truth, truth_ms, synth::MakePerformance(truth, wo)), 33);
  SubjectOptions so;
  so.tpose_seconds = wo.tpose_seconds;
  so.max_frames = 120;
  // Joints whose place the walk leaves to the priors, as distances between joints.
  const std::vector<std::pair<std::string, std::string>> pairs = {
      {"LeftArm", "LeftForeArm"}, {"RightArm", "RightForeArm"}, {"LeftForeArm", "LeftHand"},
      {"RightForeArm", "RightHand"}, {"LeftUpLeg", "Spine"}, {"RightUpLeg", "Spine"}, {"Spine", "Neck"}};
  auto worst = [&](const Subject& got, const SubjectSummary& sum) {
    double w = 0;
    for (const auto& [a, b] : pairs) {
      const int ia = truth.Find(a), ib = truth.Find(b);
      Eigen::Vector3d ta = Eigen::Vector3d::Zero(), tb = ta, ga = ta, gb = ta;
      for (int j = ia; j >= 0; j = truth.joints[j].parent) ta += truth.joints[j].offset, ga += got.skeleton.joints[j].offset;
      for (int j = ib; j >= 0; j = truth.joints[j].parent) tb += truth.joints[j].offset, gb += got.skeleton.joints[j].offset;
      const double e = std::abs((ga - gb).norm() - (ta - tb).norm());
      std::printf("  %s-%s err %.2f mm\n", a.c_str(), b.c_str(), 1000 * e);
      w = std::max(w, e);
    }
    for (const auto& c : sum.functional)
      std::printf("  functional %-14s %-6s rms %.2f mm (%d)\n", c.joint.c_str(), c.method.c_str(), 1000 * c.rms_m, c.frames);
    for (const std::string& j : sum.anatomical) std::printf("  anatomical %s\n", j.c_str());
    std::printf("  %.1f s\n", sum.seconds);
    return w;
  };
  SubjectSummary sum;
  const double err = worst(CalibrateSubject(BuiltinSkeleton(), BuiltinMarkerSet(), trial, so, &sum), sum);
  EXPECT_FALSE(sum.anatomical.empty());
  EXPECT_LT(err, kAnatomicalPlaceTolM);
}

// Calibrated from a take with no T-pose (a walk that starts walking): nothing in the
// markers fixes a segment's frame against its offsets (a segment turned one way and its
// markers and child joints the other fit the same), so the rest pose's bone directions
// must come from the template's gauge: each segment's points kept unturned against the
// template's. The truth subject has other proportions and markers worn up to 8 mm
// elsewhere; its bone directions are the template's.
// Rest-pose bone directions against the truth: measured 1.26 deg at worst, 0.56 deg RMS
// (without the gauge 4.59 and 2.39 deg).
constexpr double kNoTposeBoneDirectionDeg = 2.5;
constexpr double kNoTposeResidualM = 0.001;  // marker fit over the frames used: measured 0.697 mm

TEST(Subject, CalibratesWithoutATposeKeepingTheRestPose) {
  Skeleton truth;
  MarkerSet truth_ms;
  MakeTruthSubject(&truth, &truth_ms);
  synth::PerformanceOptions wo;
  wo.seconds = 3.0;
  wo.tpose_seconds = 0;
  const MarkerTrajectories trial = Noisy(synth::MarkerTrajectoriesOf(truth, truth_ms, synth::MakePerformance(truth, wo)), 34);
  SubjectOptions so;
  so.tpose_seconds = 0;
  so.max_frames = 120;
  SubjectSummary sum;
  const Subject got = CalibrateSubject(BuiltinSkeleton(), BuiltinMarkerSet(), trial, so, &sum);
  double worst = 0, sq = 0;
  int count = 0;
  for (int j = 1; j < truth.num_joints(); ++j) {
    if (truth.joints[j].end_site || truth.joints[j].offset.norm() < 1e-6) continue;
    const double e = Rad2Deg(std::acos(std::clamp(
        got.skeleton.joints[j].offset.normalized().dot(truth.joints[j].offset.normalized()), -1.0, 1.0)));
    std::printf("  %-14s bone direction off by %.2f deg\n", truth.joints[j].name.c_str(), e);
    worst = std::max(worst, e);
    sq += e * e;
    ++count;
  }
  std::printf("bone directions: worst %.2f deg, RMS %.2f deg; fit %.3f mm; %.1f s\n", worst, std::sqrt(sq / count),
              1000 * sum.rms_residual_m, sum.seconds);
  EXPECT_LT(worst, kNoTposeBoneDirectionDeg);
  EXPECT_LT(sum.rms_residual_m, kNoTposeResidualM);
}

TEST(Functional, ScoreAndSphereFindAJointCentre) {
  // A child segment turning about a point c in a moving parent.
  std::mt19937 rng(41);
  std::uniform_real_distribution<double> u(-1, 1);
  const Eigen::Vector3d c_parent(0.1, -0.05, 0.2), c_child(0.0, 0.02, 0.3);
  std::vector<Eigen::Isometry3d> P, C;
  std::vector<std::vector<Eigen::Vector3d>> pts(2);
  const Eigen::Vector3d m0(0.05, 0.0, -0.1), m1(-0.02, 0.04, -0.25);  // child markers
  for (int f = 0; f < 200; ++f) {
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.linear() = RodriguesToMatrix(Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.5);
    p.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng));
    const Eigen::Matrix3d Rc = p.linear() * RodriguesToMatrix(Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.8);
    Eigen::Isometry3d c = Eigen::Isometry3d::Identity();
    c.linear() = Rc;
    c.translation() = p * c_parent - Rc * c_child;
    P.push_back(p);
    C.push_back(c);
    pts[0].push_back(p.inverse() * (c * m0));
    pts[1].push_back(p.inverse() * (c * m1));
  }
  const CentreEstimate s = ScoreCentre(P, C, std::vector<char>(P.size(), 1));
  EXPECT_LT((s.in_parent - c_parent).norm(), kCentreTolM);
  EXPECT_LT((s.in_child - c_child).norm(), kCentreTolM);
  const CentreEstimate sp = SphereCentre(pts);
  EXPECT_LT((sp.in_parent - c_parent).norm(), kCentreTolM);
}

TEST(Functional, SaraFindsAHingeAxis) {
  const Eigen::Vector3d axis_p = Eigen::Vector3d(0.2, 1.0, 0.1).normalized(), point_p(0.0, 0.0, -0.4);
  std::vector<Eigen::Isometry3d> P, C;
  for (int f = 0; f < 100; ++f) {
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.linear() = RodriguesToMatrix(Eigen::Vector3d(0.3 * std::sin(0.1 * f), 0.2 * std::cos(0.07 * f), 0.1));
    p.translation() = Eigen::Vector3d(0.01 * f, 0, 1);
    const Eigen::Matrix3d Rh = Eigen::AngleAxisd(1.2 * std::sin(0.05 * f), axis_p).toRotationMatrix();
    Eigen::Isometry3d c = Eigen::Isometry3d::Identity();
    c.linear() = p.linear() * Rh;
    c.translation() = p * point_p - c.linear() * Eigen::Vector3d::Zero();
    P.push_back(p);
    C.push_back(c);
  }
  const AxisEstimate a = SaraAxis(P, C, std::vector<char>(P.size(), 1));
  EXPECT_GT(std::abs(a.axis_in_parent.dot(axis_p)), 1 - 1e-8);
  EXPECT_LT(a.hinge_ratio, 1e-3);
  // The point found lies on the true axis.
  const Eigen::Vector3d d = a.point_in_parent - point_p;
  EXPECT_LT((d - d.dot(axis_p) * axis_p).norm(), kCentreTolM);
}

TEST(Functional, PlaneNormalOffsetsAndInterpolatesStraightFrames) {
  // Hip, knee marker, ankle in a plane with normal +Y; the joint 5 cm along the normal.
  std::vector<Eigen::Vector3d> a, b, c, m;
  for (int f = 0; f < 21; ++f) {
    const double bend = std::abs(f - 10) * 0.05;  // straight at frame 10
    a.push_back({0, 0, 1});
    b.push_back({-std::sin(bend) * 0.4, 0, 1 - 0.4 * std::cos(bend)});
    c.push_back({0, 0, 0.2});
    m.push_back(b.back());
  }
  const auto j = PlaneNormalJoint(a, b, c, m, 0.05);
  for (int f = 0; f < 21; ++f) {
    ASSERT_FALSE(std::isnan(j[f].x())) << f;
    // The sign of the normal flips with the bend's side; |y| is the offset either way.
    EXPECT_NEAR(std::abs(j[f].y()), 0.05, kPlaneNormalTolM) << f;
    EXPECT_NEAR(j[f].x(), m[f].x(), kPlaneNormalTolM);
  }
}

}  // namespace
}  // namespace mocap
