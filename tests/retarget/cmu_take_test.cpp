// Real motion through the whole pipeline: CMU subject 01, trial 01 (ASF/AMC), wearing the
// built-in 41-marker set placed on the CMU skeleton, rendered by the synthetic studio
// (studio-8), detected, reconstructed and labelled, the subject calibrated from the take
// and the take solved with the built-in 15-joint skeleton. The solved joints' world
// positions are compared with the AMC's own forward kinematics of the CMU joints they
// map to (the root's origin excepted: where it sits is a convention no marker sees).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/body_model.h"
#include "core/rotation.h"
#include "data-synth/marker_transfer.h"
#include "data-synth/performer.h"
#include "formats/asf_amc.h"
#include "reconstruct/reconstruct.h"
#include "retarget/frame_solver.h"
#include "retarget/ik.h"
#include "retarget/subject.h"
#include "test_util.h"

namespace mocap {
namespace {

constexpr double kJointPositionGoalM = 0.010;  // issue goal: 10 mm RMS over the solved joints
constexpr double kLabelledShare = 0.99;        // labelled samples of the take (measured 100 %)
// What the excerpt holds today (docs/solving.md): hips, knees and elbows within the
// issue's 10 mm (measured 1.9-7.0 mm RMS), wrists measured 1.3 and 1.8 mm RMS. The
// trunk, neck, shoulders and feet are further off on the excerpt (its 0.5 s leave them
// unexercised); over the whole trial the goal is met.
constexpr double kHipKneeElbowTolM = kJointPositionGoalM;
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

// CMU trial 01_01 on its own skeleton: the first `amc_frames` frames (all when 0).
void LoadCmuTrial(const std::string& data, int amc_frames, Skeleton* cmu, Motion* trial) {
  const AsfSkeleton asf = ReadAsf(data + "/cmu/01.asf");
  AmcMotion amc = ReadAmc(data + "/cmu/01_01.amc", asf);
  if (amc_frames > 0 && amc_frames < amc.num_frames) {
    amc.num_frames = amc_frames;
    amc.values.resize(size_t(amc_frames) * amc.num_values);
  }
  AsfAmcToMotion(asf, amc, AsfConvertOptions{}, cmu, trial);
}

// The trial with the built-in marker set placed on the CMU skeleton and a T-pose
// lead-in (the trial starts at frame `first` of `take`).
struct CmuStudioTake {
  Skeleton cmu, builtin;
  MarkerSet builtin_ms;
  synth::TransferredBody body;
  Motion take;
  int first = 0;
  synth::LeadInOptions lead;
};

CmuStudioTake MakeCmuStudioTake(const std::string& data, int amc_frames) {
  CmuStudioTake st;
  Motion trial;
  LoadCmuTrial(data, amc_frames, &st.cmu, &trial);
  st.builtin = BuiltinSkeleton();
  st.builtin_ms = BuiltinMarkerSet();
  st.body = synth::TransferBody(st.builtin, st.builtin_ms, BuiltinCapsules(), st.cmu, synth::BuiltinToCmuJointMap());
  st.take = synth::WithTposeLeadIn(st.cmu, st.body, trial, st.lead);
  st.first = synth::LeadInFrames(trial, st.lead);
  return st;
}

// Runs the first `amc_frames` frames of the trial (all when 0) through the pipeline,
// calibrating from `max_frames` frames of the take (0: the calibration's default).
TakeResult RunCmuTake(const std::string& data, int amc_frames, int max_frames) {
  const CmuStudioTake st = MakeCmuStudioTake(data, amc_frames);
  const Skeleton &cmu = st.cmu, &builtin = st.builtin;
  const MarkerSet& builtin_ms = st.builtin_ms;
  const synth::TransferredBody& body = st.body;
  const Motion& take = st.take;
  const int first = st.first;
  const synth::LeadInOptions& lead = st.lead;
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
  for (const std::string& j : r.subject.anatomical) std::printf("  anatomical %s\n", j.c_str());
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
  for (const char* j : {"LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg", "LeftForeArm", "RightForeArm"})
    EXPECT_LT(JointRms(r, j), kHipKneeElbowTolM) << j;
  for (const char* j : {"LeftHand", "RightHand"}) EXPECT_LT(JointRms(r, j), kWristTolM) << j;
}

// The figure: the whole trial (2751 frames, minutes), against the 10 mm goal
// (measured 7.22 mm, docs/solving.md). Run with --gtest_also_run_disabled_tests.
TEST(CmuTake, DISABLED_Trial01Full) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const TakeResult r = RunCmuTake(data, 0, 0);
  Print(r);
  EXPECT_GT(r.labelled, kLabelledShare);
  EXPECT_LT(r.rms_m, kJointPositionGoalM);
}

// Where the errors come from. The same take on its true marker trajectories (no
// rendering: the reconstruction is 0.08 mm off and labels every sample right), solved
//  - with the transferred subject: the built-in hierarchy with the offsets TransferBody
//    itself used, read off the CMU T-pose (what a perfect calibration would give), so
//    what is left is the built-in skeleton's own misfit to CMU's (a rigid trunk and
//    head against five spine and neck joints);
//  - the same from a warm start at the true pose in every frame: a wrong minimum of the
//    per-frame solve would show as a difference;
//  - with the subject calibrated from the take, as the pipeline does.
constexpr double kTransferredSubjectTolM = 0.008;  // measured 6.56 (excerpt), 6.95 mm (trial)
constexpr double kWarmStartTolM = 0.002;  // measured 0.0 (excerpt), up to 1.1 mm (trial): no wrong minima

// Joint j's local rotation L written into its rotation channels (a two-channel joint
// takes the first two angles of the order completed by the missing axis).
void WriteRotation(const Skeleton& s, int j, const Eigen::Matrix3d& L, double* v) {
  const Joint& J = s.joints[j];
  std::vector<int> idx, axes;
  for (size_t c = 0; c < J.channels.size(); ++c)
    if (IsRotation(J.channels[c])) {
      idx.push_back(J.first_channel + static_cast<int>(c));
      axes.push_back(ChannelAxis(J.channels[c]));
    }
  if (axes.size() == 2) axes.push_back(3 - axes[0] - axes[1]);
  EulerOrder order;
  if (axes.size() != 3 || !EulerOrderFromAxes(axes[0], axes[1], axes[2], &order)) return;
  const Eigen::Vector3d e = MatrixToEuler(L, order);
  for (size_t k = 0; k < idx.size(); ++k) v[idx[k]] = e[k];
}

struct Diagnosis {
  TakeResult transferred, warm, calibrated;
};

Diagnosis DiagnoseOnTrueMarkers(const std::string& data, int amc_frames, int max_frames) {
  const CmuStudioTake st = MakeCmuStudioTake(data, amc_frames);
  const Skeleton &cmu = st.cmu, &builtin = st.builtin;
  const MarkerSet& builtin_ms = st.builtin_ms;
  const synth::TransferredBody& body = st.body;
  const Motion& take = st.take;
  const int first = st.first;
  const synth::LeadInOptions& lead = st.lead;
  const MarkerTrajectories markers = synth::MarkerTrajectoriesOf(cmu, body.markerset, take);
  const int J = builtin.num_joints(), F = take.num_frames;
  std::vector<Eigen::Isometry3d> Tpose;
  cmu.ForwardKinematics(body.tpose.data(), &Tpose);
  const Eigen::Matrix3d R0 = body.target_from_source;
  auto target = [&](int j) { return body.joint_of_source[j]; };

  // The transferred subject: rest pose = the CMU T-pose, the root's origin on CMU's.
  Subject transferred{builtin, builtin_ms};
  for (int j = 1; j < J; ++j)
    transferred.skeleton.joints[j].offset =
        R0.transpose() * (Tpose[target(j)].translation() - Tpose[target(builtin.joints[j].parent)].translation());
  std::vector<std::vector<int>> carriers(J);
  for (MarkerDef& m : transferred.markerset.markers) {
    const MarkerDef& t = body.markerset.markers[body.markerset.Find(m.name)];
    const int c = cmu.Find(t.segment), s = builtin.Find(m.segment);
    m.offset_in_segment = R0.transpose() * (Tpose[c] * t.offset_in_segment - Tpose[target(s)].translation());
    carriers[s].push_back(c);
  }
  // The true pose in the built-in's channels: each segment turns as the CMU bone that
  // carries most of its markers (its mapped joint where it has none).
  std::vector<int> drive(J);
  for (int j = 0; j < J; ++j) {
    drive[j] = target(j);
    long best = 0;
    for (int c : carriers[j]) {
      const long n = std::count(carriers[j].begin(), carriers[j].end(), c);
      if (n > best) best = n, drive[j] = c;
    }
  }
  Motion truth;
  truth.frame_time = take.frame_time;
  truth.Resize(F, builtin.num_channels());
  std::vector<Eigen::Isometry3d> T;
  std::vector<Eigen::Matrix3d> W(J);
  for (int f = 0; f < F; ++f) {
    cmu.ForwardKinematics(take.frame(f), &T);
    double* v = truth.frame(f);
    for (int j = 0; j < J; ++j) {
      if (builtin.joints[j].end_site) continue;
      W[j] = T[drive[j]].linear() * Tpose[drive[j]].linear().transpose() * R0;
      const int p = builtin.joints[j].parent;
      WriteRotation(builtin, j, p < 0 ? W[j] : Eigen::Matrix3d(W[p].transpose() * W[j]), v);
    }
    const Joint& root = builtin.joints[0];
    for (size_t c = 0; c < root.channels.size(); ++c)
      if (!IsRotation(root.channels[c])) v[root.first_channel + c] = T[0].translation()[ChannelAxis(root.channels[c])];
  }

  auto measure = [&](const Skeleton& s, const Motion& m) {
    TakeResult r;
    std::vector<double> sq(J, 0.0);
    std::vector<Eigen::Isometry3d> Ts, Tt;
    for (int f = first; f < F; ++f) {
      s.ForwardKinematics(m.frame(f), &Ts);
      cmu.ForwardKinematics(take.frame(f), &Tt);
      for (int j = 1; j < J; ++j) sq[j] += (Ts[j].translation() - Tt[target(j)].translation()).squaredNorm();
    }
    r.frames = F - first;
    double all = 0;
    int n = 0;
    for (int j = 1; j < J; ++j) {
      if (builtin.joints[j].end_site) continue;
      r.joints.push_back({builtin.joints[j].name, std::sqrt(sq[j] / r.frames)});
      all += sq[j];
      ++n;
    }
    r.rms_m = std::sqrt(all / (double(n) * r.frames));
    return r;
  };
  // Every frame solved on its own from `init` (no smoothness, no prediction).
  auto solve_from = [&](const Subject& s, const Motion& init) {
    const KinematicModel model(s.skeleton);
    FrameSolver solver(model);
    const std::vector<MarkerBinding> bind = BindMarkers(s.skeleton, s.markerset, markers);
    Motion out = init;
    std::vector<PointTarget> targets;
    for (int f = 0; f < F; ++f) {
      targets.clear();
      for (const MarkerBinding& b : bind)
        if (markers.valid(f, b.column)) targets.push_back({{b.joint, b.offset}, markers.at(f, b.column), 1.0});
      solver.Solve(targets, nullptr, FrameSolveOptions{}, out.frame(f));
    }
    return out;
  };

  Diagnosis d;
  IKSummary ik;
  d.transferred = measure(transferred.skeleton,
                          SolveIK(transferred.skeleton, transferred.markerset, markers, IKOptions{}, &ik));
  d.transferred.ik = ik;
  d.warm = measure(transferred.skeleton, solve_from(transferred, truth));
  SubjectOptions so;
  so.tpose_seconds = lead.hold_seconds;
  if (max_frames > 0) so.max_frames = max_frames;
  SubjectSummary sum;
  const Subject calibrated = CalibrateSubject(builtin, builtin_ms, markers, so, &sum);
  d.calibrated = measure(calibrated.skeleton,
                         SolveIK(calibrated.skeleton, calibrated.markerset, markers, IKOptions{}, &ik));
  d.calibrated.ik = ik;
  d.calibrated.subject = sum;
  return d;
}

void Print(const Diagnosis& d) {
  std::printf("%-14s %12s %12s %12s\n", "joint (mm RMS)", "transferred", "warm start", "calibrated");
  for (size_t k = 0; k < d.transferred.joints.size(); ++k)
    std::printf("%-14s %12.1f %12.1f %12.1f\n", d.transferred.joints[k].joint.c_str(), 1000 * d.transferred.joints[k].rms_m,
                1000 * d.warm.joints[k].rms_m, 1000 * d.calibrated.joints[k].rms_m);
  std::printf("%-14s %12.2f %12.2f %12.2f\n", "all", 1000 * d.transferred.rms_m, 1000 * d.warm.rms_m, 1000 * d.calibrated.rms_m);
  std::printf("marker residual: transferred %.3f mm, calibrated %.3f mm; calibration %.1f s over %d frames\n",
              1000 * d.transferred.ik.rms_residual_m, 1000 * d.calibrated.ik.rms_residual_m, d.calibrated.subject.seconds,
              d.calibrated.subject.frames_used);
}

void CheckDiagnosis(const Diagnosis& d) {
  EXPECT_LT(d.transferred.rms_m, kTransferredSubjectTolM);
  for (size_t k = 0; k < d.transferred.joints.size(); ++k)
    EXPECT_NEAR(d.warm.joints[k].rms_m, d.transferred.joints[k].rms_m, kWarmStartTolM) << d.warm.joints[k].joint;
}

TEST(CmuTake, DISABLED_DiagnoseExcerptOnTrueMarkers) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const Diagnosis d = DiagnoseOnTrueMarkers(data, 60, 60);
  Print(d);
  CheckDiagnosis(d);
}

TEST(CmuTake, DISABLED_DiagnoseTrial01OnTrueMarkers) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const Diagnosis d = DiagnoseOnTrueMarkers(data, 0, 0);
  Print(d);
  CheckDiagnosis(d);
}

}  // namespace
}  // namespace mocap
