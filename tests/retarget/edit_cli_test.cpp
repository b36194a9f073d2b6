// The `mocap edit` and `mocap graph` commands: msp without gains and warp without
// constraints give the motion back unchanged, usage errors exit 2, and a graph is built,
// described and walked from its file.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <sys/wait.h>

#include "core/body_model.h"
#include "core/rotation.h"
#include "data-synth/performer.h"
#include "formats/bvh.h"
#include "test_util.h"

namespace mocap {
namespace {

// Joint positions after retargeting onto the same bones turned at rest (BVH text, cm).
constexpr double kTurnedRestJointM = 1e-4;
// msp without gains through an AMC written with 10 significant digits: radians and metres.
constexpr double kAmcRoundTrip = 1e-6;
// B blended after retargeting from a scaled copy of its skeleton, against B blended as it is.
constexpr double kRetargetedBlendM = 0.01;

int RunCli(const std::string& args, std::string* out = nullptr) {
  const std::string cmd = std::string(MOCAP_CLI) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string text;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p)) text.append(buf, n);
  const int st = pclose(p);
  if (out) *out = text;
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// A synthetic walk written as a BVH in centimetres, Y up.
std::string WriteWalk(const testing::TempDir& dir, const std::string& name, uint64_t seed, double radius) {
  synth::PerformanceOptions o;
  o.seconds = 3;
  o.tpose_seconds = 0;
  o.seed = seed;
  o.path_radius = radius;
  const Skeleton s = BuiltinSkeleton();
  const std::string p = dir / name;
  WriteBvh(p, s, synth::MakePerformance(s, o));
  return p;
}

// The largest distance between the same joint (by index) of two motions on their own
// skeletons, every `step` frames.
double WorstJointDistance(const BvhFile& x, const BvhFile& y, int step) {
  EXPECT_EQ(x.motion.num_frames, y.motion.num_frames);
  std::vector<Eigen::Isometry3d> A, B;
  double worst = 0;
  for (int f = 0; f < std::min(x.motion.num_frames, y.motion.num_frames); f += step) {
    x.skeleton.ForwardKinematics(x.motion.frame(f), &A);
    y.skeleton.ForwardKinematics(y.motion.frame(f), &B);
    for (size_t j = 0; j < A.size() && j < B.size(); ++j) worst = std::max(worst, (A[j].translation() - B[j].translation()).norm());
  }
  return worst;
}

TEST(EditCli, IdentityOperationsReturnTheMotionUnchanged) {
  testing::TempDir dir("edit-cli");
  const std::string in = WriteWalk(dir, "walk.bvh", 1, 1.5);
  std::string log;
  ASSERT_EQ(RunCli("edit msp " + in + " --out " + dir / "msp.bvh", &log), 0) << log;
  ASSERT_EQ(RunCli("edit warp " + in + " --out " + dir / "warp.bvh", &log), 0) << log;
  // The files' motion values print the same (the writer's precision is at least the input's).
  const BvhFile a = ReadBvh(in), m = ReadBvh(dir / "msp.bvh"), w = ReadBvh(dir / "warp.bvh");
  double dm = 0, dw = 0;
  for (size_t i = 0; i < a.motion.values.size(); ++i) {
    dm = std::max(dm, std::abs(a.motion.values[i] - m.motion.values[i]));
    dw = std::max(dw, std::abs(a.motion.values[i] - w.motion.values[i]));
  }
  EXPECT_LT(dm, 1e-9);
  EXPECT_LT(dw, 1e-9);
}

TEST(RetargetCli, ARestPoseFacingAnotherWayKeepsThePose) {
  // The target is the walk's own skeleton with every bone turned 90 degrees about the
  // vertical: same lengths, rest pose facing another way. The pose must carry over as
  // the body's (every joint where the source's is), not as the raw angles.
  testing::TempDir dir("retarget-turned");
  const std::string in = WriteWalk(dir, "walk.bvh", 3, 1.5);
  Skeleton turned = BuiltinSkeleton();
  const Eigen::Matrix3d R = AxisRotation(2, kPi / 2);
  for (Joint& j : turned.joints)
    if (j.parent >= 0) j.offset = R * j.offset;
  Motion rest;
  rest.Resize(1, turned.num_channels());
  WriteBvh(dir / "turned.bvh", turned, rest);
  std::string log;
  ASSERT_EQ(RunCli("retarget " + in + " --skeleton " + dir / "turned.bvh --no-lock-feet --out " + dir / "out.bvh", &log), 0)
      << log;
  const BvhFile a = ReadBvh(in), b = ReadBvh(dir / "out.bvh");
  ASSERT_EQ(a.motion.num_frames, b.motion.num_frames);
  std::vector<Eigen::Isometry3d> A, B;
  double worst = 0;
  for (int f = 0; f < a.motion.num_frames; f += 10) {
    a.skeleton.ForwardKinematics(a.motion.frame(f), &A);
    b.skeleton.ForwardKinematics(b.motion.frame(f), &B);
    for (int j = 0; j < a.skeleton.num_joints(); ++j) {
      const int k = b.skeleton.Find(a.skeleton.joints[j].name);
      if (k >= 0) worst = std::max(worst, (A[j].translation() - B[k].translation()).norm());
    }
  }
  EXPECT_LT(worst, kTurnedRestJointM);
}

TEST(RetargetCli, ZUpFilesAreReadZUp) {
  // The same retarget of Y-up files and of their Z-up copies (--up Z): the same motion.
  testing::TempDir dir("retarget-zup");
  const std::string in = WriteWalk(dir, "walk.bvh", 4, 1.5);
  Skeleton longer = BuiltinSkeleton();
  for (Joint& j : longer.joints) j.offset *= 1.2;
  Motion rest;
  rest.Resize(1, longer.num_channels());
  WriteBvh(dir / "longer.bvh", longer, rest);
  const BvhFile walk = ReadBvh(in);
  BvhWriteOptions z;
  z.up = 'Z';
  WriteBvh(dir / "walk_z.bvh", walk.skeleton, walk.motion, z);
  WriteBvh(dir / "longer_z.bvh", longer, rest, z);
  std::string log;
  ASSERT_EQ(RunCli("retarget " + in + " --skeleton " + dir / "longer.bvh --out " + dir / "y.bvh", &log), 0) << log;
  ASSERT_EQ(RunCli("retarget " + dir / "walk_z.bvh --skeleton " + dir / "longer_z.bvh --up Z --out " + dir / "z.bvh", &log), 0)
      << log;
  BvhOptions zr;
  zr.up = 'Z';
  EXPECT_LT(WorstJointDistance(ReadBvh(dir / "y.bvh"), ReadBvh(dir / "z.bvh", zr), 10), kTurnedRestJointM);
}

TEST(EditCli, BlendPutsBOnASkeleton) {
  // B on a skeleton 1.25 times as large (bones and root path): blended as B retargeted
  // onto A's skeleton, which is B on A's own bones, so the joined clip matches the blend
  // of the two walks on one skeleton (feet held where they plant).
  testing::TempDir dir("edit-blend-tall");
  const std::string a = WriteWalk(dir, "a.bvh", 1, 1.5), b = WriteWalk(dir, "b.bvh", 2, 3.0);
  BvhFile tall = ReadBvh(b);
  for (Joint& j : tall.skeleton.joints) j.offset *= 1.25;
  for (int f = 0; f < tall.motion.num_frames; ++f)
    for (int c = 0; c < 3; ++c) tall.motion.frame(f)[c] *= 1.25;  // the root's position channels
  WriteBvh(dir / "tall.bvh", tall.skeleton, tall.motion);
  std::string log;
  ASSERT_EQ(RunCli("edit blend " + a + " " + b + " --out " + dir / "same.bvh", &log), 0) << log;
  ASSERT_EQ(RunCli("edit blend " + a + " " + dir / "tall.bvh --out " + dir / "tall_out.bvh", &log), 0) << log;
  EXPECT_NE(log.find("retargeted"), std::string::npos) << log;
  EXPECT_LT(WorstJointDistance(ReadBvh(dir / "same.bvh"), ReadBvh(dir / "tall_out.bvh"), 5), kRetargetedBlendM);
}

TEST(EditCli, AcclaimInAcclaimOut) {
  // An AMC with its ASF beside it (no --skeleton), edited into an AMC: the ASF is
  // written beside the output, and msp without gains gives the motion back.
  MOCAP_REQUIRE_SHARED_DATA(data);
  testing::TempDir dir("edit-amc");
  std::filesystem::copy_file(data + "/cmu/01.asf", dir / "take.asf");
  std::filesystem::copy_file(data + "/cmu/01_01.amc", dir / "take.amc");
  std::string log;
  ASSERT_EQ(RunCli("edit msp " + dir / "take.amc --out " + dir / "same.amc", &log), 0) << log;
  ASSERT_TRUE(std::filesystem::exists(dir / "same.asf"));
  ASSERT_EQ(RunCli("convert " + dir / "take.amc " + dir / "a.bvh --precision 12", &log), 0) << log;
  ASSERT_EQ(RunCli("convert " + dir / "same.amc " + dir / "b.bvh --precision 12", &log), 0) << log;
  const BvhFile a = ReadBvh(dir / "a.bvh"), b = ReadBvh(dir / "b.bvh");
  ASSERT_EQ(a.motion.values.size(), b.motion.values.size());
  double d = 0;
  for (size_t i = 0; i < a.motion.values.size(); ++i) d = std::max(d, std::abs(a.motion.values[i] - b.motion.values[i]));
  EXPECT_LT(d, kAmcRoundTrip);
}

TEST(EditCli, CommandsRunAndUsageErrorsExitTwo) {
  testing::TempDir dir("edit-cli2");
  const std::string a = WriteWalk(dir, "a.bvh", 1, 1.5), b = WriteWalk(dir, "b.bvh", 2, 3.0);
  std::string log;
  EXPECT_EQ(RunCli("edit filter " + a + " --out " + dir / "f.bvh --cutoff 4", &log), 0) << log;
  EXPECT_EQ(RunCli("edit filter " + a + " --out " + dir / "g.bvh --kind gaussian --sigma 0.05", &log), 0) << log;
  EXPECT_EQ(RunCli("edit resample " + a + " --out " + dir / "r.bvh --fps 30", &log), 0) << log;
  EXPECT_EQ(ReadBvh(dir / "r.bvh").motion.num_frames, 90);
  EXPECT_EQ(RunCli("edit warp " + a + " --out " + dir / "w.bvh --key LeftLeg.Yrotation:100:40 --time 50:80", &log), 0) << log;
  EXPECT_EQ(RunCli("edit blend " + a + " " + b + " --out " + dir / "ab.bvh --window 30", &log), 0) << log;
  EXPECT_EQ(ReadBvh(dir / "ab.bvh").motion.num_frames, 360 + 360 - 30);
  // No edit writes over what it reads.
  for (const std::string& op : {"filter " + a, "resample " + a + " --fps 30", "msp " + a, "warp " + a,
                                "blend " + a + " " + b})
    for (const std::string& out : {a, b}) {
      if (op.find(out) == std::string::npos) continue;
      EXPECT_EQ(RunCli("edit " + op + " --out " + out, &log), 2) << op << ": " << log;
      EXPECT_NE(log.find("the output would replace the input"), std::string::npos) << log;
    }
  EXPECT_EQ(ReadBvh(b).motion.num_frames, 360);
  EXPECT_EQ(RunCli("edit msp " + a + " --out " + dir / "m.bvh --gains 1,x", &log), 2) << log;
  EXPECT_EQ(RunCli("edit filter " + a + " --out " + dir / "f.bvh --kind median", &log), 2) << log;
  EXPECT_EQ(RunCli("edit warp " + a + " --out " + dir / "w.bvh --key Nose.Xrotation:1:2", &log), 2) << log;
  // A cutoff above the Nyquist rate: the error names the file and both rates.
  EXPECT_EQ(RunCli("edit filter " + a + " --out " + dir / "f2.bvh --cutoff 80", &log), 1) << log;
  EXPECT_NE(log.find(a + ": Butterworth: the cutoff (80 Hz)"), std::string::npos) << log;
  EXPECT_NE(log.find("half the frame rate (60 Hz)"), std::string::npos) << log;
  EXPECT_EQ(RunCli("edit filter " + dir / "missing.bvh --out " + dir / "f.bvh", &log), 1) << log;
  EXPECT_NE(log.find("missing.bvh"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir / "m.bvh"));
}

TEST(GraphCli, AGraphWithNothingToWalkIsAnError) {
  // Half a second of walk: too short for any transition loop, so every frame is cut.
  testing::TempDir dir("graph-short");
  BvhFile w = ReadBvh(WriteWalk(dir, "w.bvh", 5, 1.5));
  w.motion.num_frames = 60;  // the first 60 frames
  w.motion.values.resize(size_t(60) * w.motion.num_channels);
  WriteBvh(dir / "short.bvh", w.skeleton, w.motion);
  std::string log;
  EXPECT_EQ(RunCli("graph build " + dir / "short.bvh --out " + dir / "g.json", &log), 1) << log;
  EXPECT_NE(log.find("no frames are left to walk"), std::string::npos) << log;
  EXPECT_FALSE(std::filesystem::exists(dir / "g.json"));
}

TEST(GraphCli, BuildInfoWalk) {
  testing::TempDir dir("graph-cli");
  std::string clips;
  const double radii[] = {1.5, 2.5, 4.0};
  for (int i = 0; i < 3; ++i) clips += " " + WriteWalk(dir, "w" + std::to_string(i) + ".bvh", 20 + i, radii[i]);
  std::string log;
  ASSERT_EQ(RunCli("graph build" + clips + " --out " + dir / "g.json --report " + dir / "r.json", &log), 0) << log;
  ASSERT_EQ(RunCli("graph info " + dir / "g.json", &log), 0) << log;
  EXPECT_NE(log.find("3 clips"), std::string::npos) << log;
  {
    std::ofstream p(dir / "path.txt");
    p << "# a circle of radius 2 m\n";
    for (int i = 0; i <= 100; ++i) p << 2 * std::cos(2 * kPi * i / 100) << " " << 2 * std::sin(2 * kPi * i / 100) << "\n";
  }
  ASSERT_EQ(RunCli("graph walk " + dir / "g.json --seconds 8 --path " + dir / "path.txt --out " + dir / "o.bvh", &log), 0)
      << log;
  EXPECT_EQ(ReadBvh(dir / "o.bvh").motion.num_frames, 8 * 120);
  // The search shows its progress (stderr is not a terminal here: a line per step of 10 %).
  EXPECT_NE(log.find("walking 100%"), std::string::npos) << log;
  // A path that does not move is refused, naming its file.
  {
    std::ofstream p(dir / "still.txt");
    p << "1 1\n1 1\n";
  }
  EXPECT_EQ(RunCli("graph walk " + dir / "g.json --seconds 2 --path " + dir / "still.txt --out " + dir / "s.bvh", &log), 1)
      << log;
  EXPECT_NE(log.find("still.txt: the path has no length"), std::string::npos) << log;
  EXPECT_EQ(RunCli("graph walk " + dir / "g.json --seconds -1 --out " + dir / "o.bvh", &log), 2) << log;
}

}  // namespace
}  // namespace mocap
