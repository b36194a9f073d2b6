// The calibrate and synth commands end to end through the `mocap` binary: exit codes,
// outputs written, errors named.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "calibrate/geometry.h"
#include "core/fileio.h"
#include "formats/rig_json.h"
#include "test_util.h"

namespace mocap::calib {
namespace {

constexpr double kCentreTolM = 0.001;  // 600-frame wave through the CLI
constexpr double kTwoCameraAngleTolDeg = 0.05;  // two cameras, aligned by centres and axes

int RunCli(const std::string& args) {
  const int rc = std::system((std::string(MOCAP_CLI) + " " + args + " > /dev/null 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

struct Output {
  int status;
  std::string text;  // stdout and stderr
};
Output RunCliOutput(const std::string& args) {
  FILE* p = popen((std::string(MOCAP_CLI) + " " + args + " 2>&1").c_str(), "r");
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  const int st = pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

// What a calibration that cannot be right says: a wrong wand spacing, intrinsics the
// views cannot determine, an empty --out; and what a single LED's rig.json does not
// claim (a wand length of 0 mm).
TEST(CalibrateCli, SaysWhenTheResultCannotBeTrusted) {
  if (!std::filesystem::exists(MOCAP_CLI)) GTEST_SKIP() << "mocap binary not built";
  mocap::testing::TempDir tmp("calib-cli-warn");
  ASSERT_EQ(RunCli("synth wand --out " + (tmp / "w3") + " --rig ring:3 --wand 0.2,0.3 --frames 300"), 0);
  // 0.25,0.25 for a 0.2,0.3 wand: exit 0 (a rig is written) but the RMS is named.
  Output o = RunCliOutput("calibrate rig " + (tmp / "w3") + " --wand 0.25,0.25 --out " + (tmp / "wrong.json"));
  EXPECT_EQ(o.status, 0) << o.text;
  EXPECT_NE(o.text.find("is far above centroid noise: are the wand spacings (--wand 0.25,0.25)"), std::string::npos)
      << o.text;
  o = RunCliOutput("calibrate rig " + (tmp / "w3") + " --wand 0.2,0.3 --out " + (tmp / "right.json"));
  EXPECT_EQ(o.status, 0) << o.text;
  EXPECT_EQ(o.text.find("far above"), std::string::npos) << o.text;
  EXPECT_EQ(o.text.find("refining its intrinsics"), std::string::npos) << o.text;
  // An empty --out is a usage error, before any work.
  EXPECT_EQ(RunCli("calibrate rig " + (tmp / "w3") + " --wand 0.2,0.3 --out ''"), 2);
  // One LED, intrinsics refined from a wave that covers a fifth of each image: the
  // refinement moves them by tens of pixels (fy 6% off in the probe that found it).
  ASSERT_EQ(RunCli("synth wand --out " + (tmp / "led") + " --rig ring:4 --wand 0 --frames 300"), 0);
  o = RunCliOutput("calibrate rig " + (tmp / "led") + " --wand 0 --refine-intrinsics --out " + (tmp / "led.json"));
  EXPECT_EQ(o.status, 0) << o.text;
  EXPECT_NE(o.text.find("refining its intrinsics moved its projection by up to"), std::string::npos) << o.text;
  const auto q = nlohmann::json::parse(ReadFile(tmp / "led.json"))["calibration"];
  EXPECT_EQ(q["scale"], "arbitrary");
  EXPECT_FALSE(q.contains("wand_length_mean_mm"));
  EXPECT_FALSE(q.contains("wand_length_sd_mm"));
}

// A wave with static reflections through the CLI: they are masked (and counted in
// rig.json and the report); with --static-mask 0 the 2-marker wand is ambiguous in every
// frame and the error says why, writing nothing.
TEST(CalibrateCli, StaticReflectionsAreMaskedAndCounted) {
  if (!std::filesystem::exists(MOCAP_CLI)) GTEST_SKIP() << "mocap binary not built";
  mocap::testing::TempDir tmp("calib-cli-spots");
  ASSERT_EQ(RunCli("synth wand --out " + (tmp / "w") + " --rig ring:4 --wand 0.5 --frames 400 --reflections 2"), 0);
  Output o = RunCliOutput("calibrate rig " + (tmp / "w") + " --wand 0.5 --out " + (tmp / "rig.json") +
                          " --report " + (tmp / "r.json"));
  ASSERT_EQ(o.status, 0) << o.text;
  const auto q = nlohmann::json::parse(ReadFile(tmp / "rig.json"))["calibration"];
  EXPECT_EQ(q["static_spots"], 8);
  for (const auto& c : q["cameras"]) EXPECT_EQ(c["static_spots"], 2) << c.dump();
  const Rig rig = ReadRigJson(tmp / "rig.json").rig, truth = ReadRigJson(tmp / "w/truth/rig.json").rig;
  EXPECT_LT(CompareRigs(rig, truth, false).max_centre_error_m, kCentreTolM);
  EXPECT_NE(ReadFile(tmp / "r.json").find("static spots masked"), std::string::npos);
  o = RunCliOutput("calibrate rig " + (tmp / "w") + " --wand 0.5 --static-mask 0 --out " + (tmp / "no.json"));
  EXPECT_EQ(o.status, 1) << o.text;
  EXPECT_NE(o.text.find("frames with stray centroids"), std::string::npos) << o.text;
  EXPECT_FALSE(std::filesystem::exists(tmp / "no.json"));
}

// Floor markers set the floor only: --scale (which needs an L-frame's distances) is a
// usage error, and the truth is compared on what they set (heights and up).
TEST(CalibrateCli, FloorMarkersSetTheFloorOnly) {
  if (!std::filesystem::exists(MOCAP_CLI)) GTEST_SKIP() << "mocap binary not built";
  mocap::testing::TempDir tmp("calib-cli-floor");
  ASSERT_EQ(RunCli("synth lframe --out " + (tmp / "f") + " --rig ring:4 --floor-markers --frames 30"), 0);
  Output o = RunCliOutput("calibrate floor " + (tmp / "f") + " --rig " + (tmp / "f/rig.json") +
                          " --floor-markers --scale --out " + (tmp / "s.json"));
  EXPECT_EQ(o.status, 2) << o.text;
  EXPECT_NE(o.text.find("floor markers carry none"), std::string::npos) << o.text;
  EXPECT_FALSE(std::filesystem::exists(tmp / "s.json"));
  o = RunCliOutput("calibrate floor " + (tmp / "f") + " --rig " + (tmp / "f/rig.json") + " --floor-markers --out " +
                   (tmp / "floor.json") + " --report " + (tmp / "r.json"));
  ASSERT_EQ(o.status, 0) << o.text;
  const auto r = nlohmann::json::parse(ReadFile(tmp / "r.json"));
  const std::string text = r.dump();
  EXPECT_NE(text.find("camera height error max"), std::string::npos) << text;
  EXPECT_EQ(text.find("camera centre error max"), std::string::npos) << text;
}

TEST(CalibrateCli, TwoCamerasAndReorderedSessionsCompareWithTheTruth) {
  if (!std::filesystem::exists(MOCAP_CLI)) GTEST_SKIP() << "mocap binary not built";
  mocap::testing::TempDir tmp("calib-cli-two");
  ASSERT_EQ(RunCli("synth wand --out " + (tmp / "wave") + " --rig ring:2 --wand 0.2,0.3 --frames 600"), 0);
  ASSERT_EQ(RunCli("calibrate rig " + (tmp / "wave") + " --wand 0.2,0.3 --out " + (tmp / "rig.json") +
                " --report " + (tmp / "r.json")),
            0);
  // The CLI's own comparison (its report) must agree with the rig it wrote: the
  // orientation error is that of a good calibration, not 180 degrees.
  const std::string report = ReadFile(tmp / "r.json");
  const auto j = nlohmann::json::parse(report);
  double angle = -1;
  for (const auto& f : j["figures"])
    if (f["stage"] == "truth" && f["name"] == "orientation error max") angle = f["value"];
  EXPECT_GE(angle, 0);
  EXPECT_LT(angle, kTwoCameraAngleTolDeg);
  // The session's own files are never outputs.
  EXPECT_EQ(RunCli("calibrate rig " + (tmp / "wave") + " --wand 0.2,0.3 --out " + (tmp / "wave/session.json")), 2);
  // Nor are the intrinsics it reads, given or found in the session.
  EXPECT_EQ(RunCli("calibrate rig " + (tmp / "wave") + " --wand 0.2,0.3 --out " + (tmp / "wave/intrinsics.json")), 2);
  EXPECT_EQ(RunCli("calibrate rig " + (tmp / "wave") + " --wand 0.2,0.3 --intrinsics " + (tmp / "wave/intrinsics.json") +
                   " --out " + (tmp / "rig.json") + " --report " + (tmp / "wave/intrinsics.json")),
            2);
}

TEST(CalibrateCli, WandWaveToRigAndFloor) {
  if (!std::filesystem::exists(MOCAP_CLI)) GTEST_SKIP() << "mocap binary not built";
  mocap::testing::TempDir tmp("calib-cli");
  ASSERT_EQ(RunCli("synth wand --out " + (tmp / "wave") + " --wand 0.2,0.3 --frames 600"), 0);
  ASSERT_EQ(RunCli("calibrate rig " + (tmp / "wave") + " --wand 0.2,0.3 --out " + (tmp / "rig.json") +
                " --report " + (tmp / "r.json") + " --plots " + (tmp / "plots")),
            0);
  EXPECT_TRUE(std::filesystem::exists(tmp / "r.json"));
  EXPECT_TRUE(std::filesystem::exists(tmp / "plots/cam0_residuals.png"));
  const Rig est = ReadRigJson(tmp / "rig.json").rig;
  const Rig truth = ReadRigJson(tmp / "wave/truth/rig.json").rig;
  EXPECT_LT(CompareRigs(est, truth, false).max_centre_error_m, kCentreTolM);
  // Usage errors exit 2, failures 1 without leaving an output behind.
  EXPECT_EQ(RunCli("calibrate rig " + (tmp / "wave") + " --out " + (tmp / "x.json")), 2);
  EXPECT_EQ(RunCli("calibrate rig " + (tmp / "wave") + " --wand 0.2,0.3 --intrinsics " + (tmp / "none.json") +
                " --out " + (tmp / "x.json")),
            1);
  EXPECT_FALSE(std::filesystem::exists(tmp / "x.json"));
  ASSERT_EQ(RunCli("synth lframe --out " + (tmp / "lf") + " --lframe lframe4 --frames 120"), 0);
  ASSERT_EQ(RunCli("calibrate floor " + (tmp / "lf") + " --rig " + (tmp / "lf/rig.json") + " --lframe lframe4 --out " +
                (tmp / "floor.json")),
            0);
  const Rig fl = ReadRigJson(tmp / "floor.json").rig;
  const Rig ft = ReadRigJson(tmp / "lf/truth/rig.json").rig;
  for (int c = 0; c < ft.size(); ++c)
    EXPECT_LT((fl.cameras[c].pose.CentreInWorld() - ft.cameras[c].pose.CentreInWorld()).norm(), 0.002);
}

}  // namespace
}  // namespace mocap::calib
