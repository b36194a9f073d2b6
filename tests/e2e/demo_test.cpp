// End to end: the demo pipeline on a short synthetic walk meets the foundation's
// accuracy figures, and the command line behaves as CONTRACT.md says.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "apps/pipeline/demo.h"
#include "formats/bvh.h"
#include "formats/c3d.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

// The foundation's figures (issue: 3D error under 1 mm RMS, 95 % reconstructed).
constexpr double kMax3dErrorMm = 1.0;
constexpr double kMinReconstructedPct = 95.0;
constexpr double kMinLabelledCorrectPct = 99.0;
constexpr double kMaxCentroidErrorPx = 0.1;
constexpr double kMaxJointAngleDeg = 1.0;

double Fig(const Report& r, const char* stage, const char* name) {
  const auto v = r.Get(stage, name);
  EXPECT_TRUE(v.has_value()) << stage << " / " << name;
  return v.value_or(NAN);
}

TEST(Demo, ShortWalkMeetsTheFigures) {
  testing::TempDir dir("demo");
  DemoOptions o;
  o.out_dir = dir.str();
  o.synth.performance.seconds = 2.0;
  const DemoResult r = RunDemo(o);
  const Report& rep = r.report;
  EXPECT_LT(Fig(rep, "detect", "centroid error RMS"), kMaxCentroidErrorPx);
  EXPECT_LT(Fig(rep, "reconstruct", "3D error RMS"), kMax3dErrorMm);
  EXPECT_GE(Fig(rep, "reconstruct", "samples seen by 2+ cameras reconstructed"), kMinReconstructedPct);
  EXPECT_GE(Fig(rep, "label", "labelled samples correct"), kMinLabelledCorrectPct);
  EXPECT_LT(Fig(rep, "solve", "joint-angle error RMS"), kMaxJointAngleDeg);
  // The outputs read back.
  const MarkerTrajectories m = ReadC3d(r.markers_path);
  EXPECT_EQ(m.num_frames, 240);
  EXPECT_GE(m.num_markers(), 41);
  const BvhFile b = ReadBvh(r.motion_path);
  EXPECT_EQ(b.motion.num_frames, 240);
  EXPECT_TRUE(fs::exists(fs::path(r.session_dir) / "session.json"));
  EXPECT_TRUE(fs::exists(fs::path(r.session_dir) / "detections.csv"));
}

TEST(Demo, SameSeedSameResult) {
  testing::TempDir a("demo-a"), b("demo-b");
  DemoOptions o;
  o.synth.performance.seconds = 0.5;
  o.out_dir = a.str();
  const DemoResult ra = RunDemo(o);
  o.out_dir = b.str();
  const DemoResult rb = RunDemo(o);
  std::ifstream fa(ra.markers_path), fb(rb.markers_path);
  std::stringstream sa, sb;
  sa << fa.rdbuf();
  sb << fb.rdbuf();
  EXPECT_EQ(sa.str(), sb.str());
}

struct CliRun {
  int status;
  std::string out, err;
};

CliRun Cli(const std::string& args) {
  const std::string base = (fs::path(MOCAP_TEST_BINARY_DIR) / "cli-out").string();
  const std::string cmd = std::string(MOCAP_CLI) + " " + args + " >" + base + ".stdout 2>" + base + ".stderr";
  const int rc = std::system(cmd.c_str());
  CliRun r;
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::ifstream o(base + ".stdout"), e(base + ".stderr");
  std::stringstream so, se;
  so << o.rdbuf();
  se << e.rdbuf();
  r.out = so.str();
  r.err = se.str();
  return r;
}

TEST(Cli, UsageErrorsExitTwo) {
  EXPECT_EQ(Cli("").status, 2);
  EXPECT_EQ(Cli("no-such-command").status, 2);
  EXPECT_EQ(Cli("demo --seconds").status, 2);
  EXPECT_EQ(Cli("--help").status, 0);
  EXPECT_EQ(Cli("demo --help").status, 0);
}

TEST(Cli, BadInputExitsOneAndNamesTheFile) {
  testing::TempDir dir("cli-bad");
  const CliRun r = Cli("reconstruct " + dir.str() + "/nothing --out " + dir.str() + "/m.trc");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("error: "), std::string::npos);
  EXPECT_NE(r.err.find("nothing"), std::string::npos);
  // A session.json that is not JSON: the error names the file and the byte.
  fs::create_directories(dir / "s");
  std::ofstream(dir / "s/session.json") << "{\"format\": \"mocap-session/1\", \"fps\": 120,,}";
  const CliRun r2 = Cli("detect " + dir / "s");
  EXPECT_EQ(r2.status, 1);
  EXPECT_NE(r2.err.find("session.json: byte"), std::string::npos) << r2.err;
  EXPECT_FALSE(fs::exists(dir / "m.trc"));
}

TEST(Cli, SynthDetectReconstructSolveEval) {
  testing::TempDir dir("cli-chain");
  const std::string s = dir / "take";
  ASSERT_EQ(Cli("synth walk --out " + s + " --seconds 0.6").status, 0);
  EXPECT_TRUE(fs::exists(fs::path(s) / "frames/cam0/000000.png"));
  ASSERT_EQ(Cli("detect " + s).status, 0);
  ASSERT_EQ(Cli("reconstruct " + s + " --out " + dir / "m.c3d" + " --report-html " + dir / "r.html").status, 0);
  EXPECT_GT(fs::file_size(dir / "r.html"), 1000u);
  ASSERT_EQ(Cli("solve " + dir / "m.c3d" + " --out " + dir / "m.bvh").status, 0);
  const CliRun e = Cli("eval " + s + " --markers " + dir / "m.c3d" + " --motion " + dir / "m.bvh" +
                    " --report " + dir / "eval.json");
  ASSERT_EQ(e.status, 0) << e.err;
  EXPECT_NE(e.out.find("3D error RMS"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir / "eval.json"));
}

}  // namespace
}  // namespace mocap
