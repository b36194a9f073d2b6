// Real motion through the whole pipeline: CMU subject 01, trial 01 (ASF/AMC), wearing the
// built-in 41-marker set placed on the CMU skeleton, rendered by the synthetic studio
// (studio-8), detected, reconstructed and labelled, the subject calibrated from the take
// and the take solved with the built-in 15-joint skeleton. The solved joints' world
// positions are compared with the AMC's own forward kinematics of the CMU joints they
// map to (the root's origin excepted: where it sits is a convention no marker sees).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "core/body_model.h"
#include "data-synth/marker_transfer.h"
#include "formats/asf_amc.h"
#include "reconstruct/reconstruct.h"
#include "retarget/ik.h"
#include "retarget/subject.h"
#include "test_util.h"

namespace mocap {
namespace {

constexpr double kJointPositionGoalM = 0.010;  // issue goal: 10 mm RMS over the solved joints
constexpr double kLabelledShare = 0.99;        // labelled samples of the take (measured 100 %)
// What the excerpt holds today (docs/solving.md): hips and knees within the issue's
// 10 mm (measured 2.2-7.8 mm RMS), wrists measured 1.5 and 2.5 mm RMS. The trunk, neck,
// shoulders, right elbow and feet are further off: the goal is not met.
constexpr double kHipKneeTolM = kJointPositionGoalM;
constexpr double kWristTolM = 0.003;

struct JointError {
  std::string joint;
  double rms_m = 0;
};
struct TakeResult {
  std::vector<JointError> joints;
  double rms_m = 0;
  double labelled = 0;  // share of the true samples the reconstruction labelled
  int frames = 0;
  SubjectSummary subject;
  IKSummary ik;
};

// Runs the first `amc_frames` frames of the trial (all when 0) through the pipeline,
// calibrating from `max_frames` frames of the take (0: the calibration's default).
TakeResult RunCmuTake(const std::string& data, int amc_frames, int max_frames) {
  const AsfSkeleton asf = ReadAsf(data + "/cmu/01.asf");
  AmcMotion amc = ReadAmc(data + "/cmu/01_01.amc", asf);
  if (amc_frames > 0 && amc_frames < amc.num_frames) {
    amc.num_frames = amc_frames;
    amc.values.resize(size_t(amc_frames) * amc.num_values);
  }
  Skeleton cmu;
  Motion trial;
  AsfAmcToMotion(asf, amc, AsfConvertOptions{}, &cmu, &trial);
  const Skeleton builtin = BuiltinSkeleton();
  const MarkerSet builtin_ms = BuiltinMarkerSet();
  const auto map = synth::BuiltinToCmuJointMap();
  const synth::TransferredBody body = synth::TransferBody(builtin, builtin_ms, BuiltinCapsules(), cmu, map);
  const synth::LeadInOptions lead;
  const Motion take = synth::WithTposeLeadIn(cmu, body, trial, lead);
  const int first = synth::LeadInFrames(trial, lead);
  const synth::SynthTruth truth = synth::MakeTakeTruth(cmu, body, take, synth::StudioOptions{}, synth::RenderOptions{});

  // Render and detect every camera's frames, reconstruct and label with the template.
  const int F = take.num_frames, C = truth.rig.size();
  Detections det;
  det.Resize(F, C);
  ParallelFor(F * C, 0, [&](int i) {
    det.frames[i / C][i % C] = DetectMarkers(synth::RenderTruthFrame(truth, synth::RenderOptions{}, i / C, i % C), DetectOptions{});
  });
  ReconstructSummary rs;
  const MarkerTrajectories markers =
      Reconstruct(truth.rig, det, truth.fps(), builtin_ms, builtin, ReconstructOptions{}, &rs);

  TakeResult r;
  long seen = 0, right = 0;
  for (int k = 0; k < truth.markers.num_markers(); ++k) {
    const int col = markers.Find(truth.markers.labels[k]);
    for (int f = 0; f < F; ++f) {
      ++seen;
      if (col >= 0 && markers.valid(f, col) && (markers.at(f, col) - truth.markers.at(f, k)).norm() < 0.01) ++right;
    }
  }
  r.labelled = double(right) / seen;
  // Calibrate the subject from the take (its T-pose and motion), then solve.
  SubjectOptions so;
  so.tpose_seconds = lead.hold_seconds;
  if (max_frames > 0) so.max_frames = max_frames;
  const Subject subject = CalibrateSubject(builtin, builtin_ms, markers, so, &r.subject);
  const Motion solved = SolveIK(subject.skeleton, subject.markerset, markers, IKOptions{}, &r.ik);

  // Joint world positions over the trial's own frames.
  std::vector<double> sq(builtin.num_joints(), 0.0);
  std::vector<Eigen::Isometry3d> Ts, Tt;
  for (int f = first; f < F; ++f) {
    subject.skeleton.ForwardKinematics(solved.frame(f), &Ts);
    cmu.ForwardKinematics(take.frame(f), &Tt);
    for (int j = 1; j < builtin.num_joints(); ++j) {
      const int t = body.joint_of_source[j];
      if (builtin.joints[j].end_site || t < 0) continue;
      sq[j] += (Ts[j].translation() - Tt[t].translation()).squaredNorm();
    }
  }
  r.frames = F - first;
  double all = 0;
  int n = 0;
  for (int j = 1; j < builtin.num_joints(); ++j) {
    if (builtin.joints[j].end_site || body.joint_of_source[j] < 0) continue;
    r.joints.push_back({builtin.joints[j].name, std::sqrt(sq[j] / r.frames)});
    all += sq[j];
    ++n;
  }
  r.rms_m = std::sqrt(all / (double(n) * r.frames));
  return r;
}

void Print(const TakeResult& r) {
  std::printf("%d frames; labelled %.2f %%; calibration: scale %.4f, fit %.3f mm, %.1f s; solve residual %.3f mm\n",
              r.frames, 100 * r.labelled, r.subject.template_scale, 1000 * r.subject.rms_residual_m,
              r.subject.seconds, 1000 * r.ik.rms_residual_m);
  for (const auto& c : r.subject.functional)
    std::printf("  functional %-14s %-6s rms %.2f mm (%d)\n", c.joint.c_str(), c.method.c_str(), 1000 * c.rms_m, c.frames);
  for (const JointError& e : r.joints) std::printf("  %-14s %6.2f mm RMS\n", e.joint.c_str(), 1000 * e.rms_m);
  std::printf("joint positions: %.2f mm RMS\n", 1000 * r.rms_m);
}

double JointRms(const TakeResult& r, const std::string& name) {
  for (const JointError& e : r.joints)
    if (e.joint == name) return e.rms_m;
  ADD_FAILURE() << "no joint " << name;
  return 0;
}

// The trial's first 0.5 s (after the 1.5 s lead-in), in the default run.
TEST(CmuTake, Trial01ExcerptLabelsAndSolvesLegsAndWrists) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const TakeResult r = RunCmuTake(data, 60, 60);
  Print(r);
  EXPECT_GT(r.labelled, kLabelledShare);
  for (const char* j : {"LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg"}) EXPECT_LT(JointRms(r, j), kHipKneeTolM) << j;
  for (const char* j : {"LeftHand", "RightHand"}) EXPECT_LT(JointRms(r, j), kWristTolM) << j;
}

// The figure: the whole trial (2751 frames, minutes), against the 10 mm goal,
// which is not met yet (docs/solving.md). Run with --gtest_also_run_disabled_tests.
TEST(CmuTake, DISABLED_Trial01Full) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const TakeResult r = RunCmuTake(data, 0, 0);
  Print(r);
  EXPECT_GT(r.labelled, kLabelledShare);
  EXPECT_LT(r.rms_m, kJointPositionGoalM);
}

}  // namespace
}  // namespace mocap
