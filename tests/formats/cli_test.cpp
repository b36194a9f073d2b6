// `mocap convert` and `mocap info` as a user runs them: outputs, exit codes, messages.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "core/fileio.h"
#include "formats/bvh.h"
#include "formats/c3d.h"
#include "test_util.h"

namespace mocap {
namespace {

struct Result {
  int status;
  std::string out;
};
Result RunCli(const std::string& args) {
  const std::string cmd = std::string(MOCAP_CLI) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  const int st = pclose(p);
  return {WEXITSTATUS(st), out};
}

TEST(Cli, ConvertAndInfoOnPublicSamples) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  testing::TempDir tmp("cli");
  Result r = RunCli("convert " + data + "/cmu/01_01.amc " + tmp / "walk.bvh --skeleton " + data + "/cmu/01.asf");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(ReadBvh(tmp / "walk.bvh").motion.num_frames, 2751);
  r = RunCli("convert " + tmp / "walk.bvh " + tmp / "walk.amc --order ZXY --fps 60");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(std::filesystem::exists(tmp / "walk.asf"));
  r = RunCli("info " + tmp / "walk.amc");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("frames:   1376"), std::string::npos) << r.out;
  r = RunCli("convert " + data + "/c3d/Vicon.c3d " + tmp / "v.trc");
  ASSERT_EQ(r.status, 0) << r.out;
  r = RunCli("convert " + tmp / "v.trc " + tmp / "v.c3d");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(ReadC3d(tmp / "v.c3d").num_markers(), 51);
  r = RunCli("info " + data + "/c3d/Vicon.c3d");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("gaps:     34 in"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("longest 71"), std::string::npos) << r.out;
  r = RunCli("info " + data + "/cmu/01_01.bvh");
  EXPECT_NE(r.out.find("frames:   2752"), std::string::npos) << r.out;
  for (const auto& e : std::filesystem::directory_iterator(tmp.str()))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(Cli, ErrorsAndUsage) {
  testing::TempDir tmp("cli-err");
  WriteFileAtomic(tmp / "bad.bvh", "HIERARCHY\nROOT a\n{\nOFFSET 0 0 nan\n");
  Result r = RunCli("convert " + tmp / "bad.bvh " + tmp / "out.bvh");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("error: " + tmp / "bad.bvh:4:"), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(tmp / "out.bvh"));
  WriteFileAtomic(tmp / "bad.c3d", std::string(600, '\x01'));
  r = RunCli("info " + tmp / "bad.c3d");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("byte "), std::string::npos) << r.out;
  r = RunCli("convert " + tmp / "bad.bvh " + tmp / "out.c3d");
  EXPECT_EQ(r.status, 2) << r.out;
  r = RunCli("convert " + tmp / "bad.bvh " + tmp / "out.bvh --order QQQ");
  EXPECT_EQ(r.status, 2) << r.out;
  r = RunCli("convert");
  EXPECT_EQ(r.status, 2) << r.out;
}

}  // namespace
}  // namespace mocap
