// `mocap convert` and `mocap info` as a user runs them: outputs, exit codes, messages.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/fileio.h"
#include "formats/bvh.h"
#include "formats/c3d.h"
#include "formats/session.h"
#include "formats/trc.h"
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
  EXPECT_EQ(r.out.rfind("error: ", 0), 0u) << r.out;  // usage errors read like the others
}

// A tiny Y-up BVH, 3 frames at 100 Hz.
const char* kTinyBvh =
    "HIERARCHY\nROOT a\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "  End Site\n  {\n    OFFSET 0 10 0\n  }\n}\nMOTION\nFrames: 3\nFrame Time: 0.01\n"
    "0 90 0 10 20 30\n1 90 0 11 21 31\n2 90 0 12 22 32\n";

TEST(Cli, OutputsNeverReplaceInputs) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  testing::TempDir tmp("cli-inputs");
  // AMC to AMC: the input's ASF is read, the output's goes beside the output.
  std::filesystem::copy_file(data + "/cmu/01.asf", tmp / "s.asf");
  std::filesystem::copy_file(data + "/cmu/01_01.amc", tmp / "m.amc");
  const std::string asf_before = ReadFile(tmp / "s.asf");
  Result r = RunCli("convert " + tmp / "m.amc " + tmp / "out.amc --skeleton " + tmp / "s.asf");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(ReadFile(tmp / "s.asf"), asf_before);
  EXPECT_TRUE(std::filesystem::exists(tmp / "out.asf"));
  // In place, the output's ASF would be the input's: refused.
  std::filesystem::copy_file(data + "/cmu/01.asf", tmp / "m.asf");
  r = RunCli("convert " + tmp / "m.amc " + tmp / "m.amc");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_EQ(ReadFile(tmp / "m.asf"), asf_before);
  // A graph written over a clip, a report written over the motion it reports on.
  WriteFileAtomic(tmp / "a.bvh", kTinyBvh);
  WriteFileAtomic(tmp / "b.bvh", kTinyBvh);
  r = RunCli("graph build " + tmp / "a.bvh " + tmp / "b.bvh --out " + tmp / "b.bvh");
  EXPECT_EQ(r.status, 2) << r.out;
  r = RunCli("edit filter " + tmp / "a.bvh --out " + tmp / "f.bvh --report " + tmp / "a.bvh");
  EXPECT_EQ(r.status, 2) << r.out;
  r = RunCli("retarget " + tmp / "a.bvh --skeleton " + tmp / "b.bvh --out " + tmp / "b.bvh");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_EQ(ReadFile(tmp / "a.bvh"), kTinyBvh);
  EXPECT_EQ(ReadFile(tmp / "b.bvh"), kTinyBvh);
  // No command's report replaces its output, another input, or a session's own files.
  r = RunCli("edit filter " + tmp / "a.bvh --out " + tmp / "f.bvh --report " + tmp / "f.bvh");
  EXPECT_EQ(r.status, 2) << r.out;
  r = RunCli("retarget " + tmp / "a.bvh --skeleton " + tmp / "b.bvh --out " + tmp / "r.bvh --report " + tmp / "r.bvh");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_FALSE(std::filesystem::exists(tmp / "r.bvh"));
  r = RunCli("capture record --cameras synth:0 --synth-rig ring:1:64x48 --seconds 0.05 --out " + tmp / "rec" +
             " --report " + tmp / "rec/session.json");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_FALSE(std::filesystem::exists(tmp / "rec"));
  std::filesystem::create_directory(tmp / "dir");
  r = RunCli("edit filter " + tmp / "a.bvh --out " + tmp / "f.bvh --report " + tmp / "dir");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("is a folder"), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(tmp / "f.bvh"));
}

TEST(Cli, OrderNamesTheFileAxesAndRatesAreChecked) {
  testing::TempDir tmp("cli-order");
  WriteFileAtomic(tmp / "t.bvh", kTinyBvh);
  Result r = RunCli("convert " + tmp / "t.bvh " + tmp / "o.bvh --order ZXY");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(ReadFile(tmp / "o.bvh").find("Zrotation Xrotation Yrotation"), std::string::npos);
  r = RunCli("convert " + tmp / "t.bvh " + tmp / "o.bvh --order XYZ --up Z");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(ReadFile(tmp / "o.bvh").find("Xrotation Yrotation Zrotation"), std::string::npos);
  for (const char* bad : {"0", "inf", "nan", "-5"}) {
    r = RunCli("convert " + tmp / "t.bvh " + tmp / "r.bvh --fps " + bad);
    EXPECT_EQ(r.status, 2) << bad << ": " << r.out;
  }
  // Blending clips of different rates is refused, naming the second clip.
  r = RunCli("convert " + tmp / "t.bvh " + tmp / "t50.bvh --fps 50");
  ASSERT_EQ(r.status, 0) << r.out;
  r = RunCli("edit blend " + tmp / "t.bvh " + tmp / "t50.bvh --window 1 --out " + tmp / "b.bvh");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("error: " + tmp / "t50.bvh: its frame rate (50 Hz)"), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(tmp / "b.bvh"));
}

TEST(Cli, ATakeWithTwoSubjectsNeedsOneChosen) {
  testing::TempDir tmp("cli-subjects");
  Result r = RunCli("synth walk --out " + tmp / "s --seconds 0.2 --no-frames");
  ASSERT_EQ(r.status, 0) << r.out;
  // The truth markers twice, as subjects A and B (B 2 m to the side).
  const std::string trc = ReadFile(tmp / "s/truth/markers.trc");
  MarkerTrajectories m = ParseTrc(trc, "markers.trc");
  MarkerTrajectories two;
  std::vector<std::string> labels;
  for (const std::string& l : m.labels) labels.push_back("A:" + l);
  for (const std::string& l : m.labels) labels.push_back("B:" + l);
  two.fps = m.fps;
  two.Resize(m.num_frames, labels);
  const int K = m.num_markers();
  for (int f = 0; f < m.num_frames; ++f)
    for (int k = 0; k < K; ++k) {
      two.at(f, k) = m.at(f, k);
      two.at(f, K + k) = m.at(f, k) + Eigen::Vector3d(2, 0, 0);
    }
  WriteTrc(tmp / "two.trc", two);
  r = RunCli("solve " + tmp / "two.trc --out " + tmp / "m.bvh");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("2 subjects ('A', 'B'); choose one with --subject"), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(tmp / "m.bvh"));
  r = RunCli("solve " + tmp / "two.trc --subject B --out " + tmp / "b.bvh");
  ASSERT_EQ(r.status, 0) << r.out;
  const BvhFile b = ReadBvh(tmp / "b.bvh");
  r = RunCli("solve " + tmp / "two.trc --subject A --out " + tmp / "a.bvh");
  ASSERT_EQ(r.status, 0) << r.out;
  const BvhFile a = ReadBvh(tmp / "a.bvh");
  // The root's X: B's 2 m further along (BVH Y-up centimetres keep X).
  EXPECT_NEAR(b.motion.frame(0)[0] - a.motion.frame(0)[0], 2.0, 1e-3);
}

TEST(Cli, ReconstructRefusesToWriteOverTheSession) {
  testing::TempDir tmp("cli-session");
  Result r = RunCli("synth walk --out " + tmp / "s --seconds 0.1 --no-frames --rig ring:4:640x512");
  ASSERT_EQ(r.status, 0) << r.out;
  WriteFileAtomic(tmp / "s/detections.csv", "frame,camera,x,y\n0,cam0,10,10\n");
  const std::string before = ReadFile(tmp / "s/detections.csv");
  for (const char* out : {"s/detections.csv", "s/session.json", "s/rig.json", "s/truth/m.c3d"}) {
    r = RunCli("reconstruct " + tmp / "s --out " + tmp / out);
    EXPECT_EQ(r.status, 2) << out << ": " << r.out;
    EXPECT_NE(r.out.find("would"), std::string::npos) << r.out;
  }
  r = RunCli("reconstruct " + tmp / "s --out " + tmp / "m.c3d --report " + tmp / "s/session.json");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_EQ(ReadFile(tmp / "s/detections.csv"), before);
}

TEST(Cli, LiveRecordingThatLabelsNothingSaysWhy) {
  testing::TempDir tmp("cli-live");
  // A first take gives the synthetic cameras' rig.
  Result r = RunCli("capture record --cameras all --synth-rig ring:6 --synth-fast --seconds 0.1 --out " +
                    tmp / "first");
  ASSERT_EQ(r.status, 0) << r.out;
  const std::string live = " --cameras all --synth-rig ring:6 --synth-fast --seconds 0.6 --live --rig " +
                           tmp / "first/rig.json";
  // No blob over the threshold: nothing triangulated.
  r = RunCli("capture record" + live + " --threshold 255 --out " + tmp / "dark");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("warning: live: no marker was triangulated"), std::string::npos) << r.out;
  // A marker set the performer does not wear: nothing labelled.
  {
    std::ofstream f(tmp / "other.json");
    f << R"({"format": "mocap-markerset/1", "markers": [)"
         R"({"name": "A", "offset": [1.5, 0, 0], "segment": "Hips"},)"
         R"({"name": "B", "offset": [0, 1.5, 0], "segment": "Hips"},)"
         R"({"name": "C", "offset": [0, 0, 1.5], "segment": "Hips"},)"
         R"({"name": "D", "offset": [-1.5, 0, 0], "segment": "Hips"}]})";
  }
  r = RunCli("capture record" + live + " --markerset " + tmp / "other.json --out " + tmp / "other");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("warning: live: no marker was labelled"), std::string::npos) << r.out;
  // A marker on a segment the skeleton lacks: refused before recording, as reconstruct does.
  {
    std::ofstream f(tmp / "tail.json");
    f << R"({"format": "mocap-markerset/1", "markers": [{"name": "A", "offset": [0, 0, 0], "segment": "Tail"}]})";
  }
  r = RunCli("capture record" + live + " --markerset " + tmp / "tail.json --out " + tmp / "tail");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("tail.json: marker 'A' is on segment 'Tail'"), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(tmp / "tail"));
  // Replays shorter than the take: one message saying what was kept, exit 1.
  const std::string first = tmp / "first";
  r = RunCli("capture record --cameras replay:" + first + ":cam0,replay:" + first + ":cam1 --seconds 1 --out " +
             tmp / "again");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("every camera's source ended before the take did: " + tmp / "again" + " holds 1 of the 30 frames"),
            std::string::npos) << r.out;
  // session.json says so too, and holds what was recorded.
  const SessionInfo again = ReadSessionInfo(tmp / "again");
  EXPECT_EQ(again.extra["capture"]["state"], "sources-ended");
  EXPECT_EQ(again.frame_count, 1);
  // The synthetic performer in its set: labelled, no warning.
  r = RunCli("capture record" + live + " --out " + tmp / "ok");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(r.out.find("warning: live"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace mocap
