// End to end: the demo pipeline on a short synthetic walk meets the foundation's
// accuracy figures, and the command line behaves as CONTRACT.md says.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include <unistd.h>

#include "apps/pipeline/demo.h"
#include "core/fileio.h"
#include "formats/bvh.h"
#include "formats/c3d.h"
#include "formats/image_io.h"
#include "formats/markerset_json.h"
#include "formats/rig_json.h"
#include "formats/session.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

// The reconstruction issue's figures (docs/accuracy.md, "Robustness"): 3D error under
// 0.3 mm RMS and within 1.2x of triangulating the true correspondences from the same
// centroids, 99.5 % of samples seen by 2+ cameras reconstructed and labelled correctly,
// no swaps, no ghost lasting more than 2 frames, centroids under 0.05 px RMS; with and
// without 10 static reflections per camera and 5 % random dropouts.
constexpr double kMax3dErrorMm = 0.3;
constexpr double kMaxRatioToTrueCorrespondences = 1.2;
constexpr double kMinReconstructedPct = 99.5;
constexpr double kMinLabelledCorrectPct = 99.5;
constexpr double kMaxCentroidErrorPx = 0.05;
constexpr double kMaxGhostRunFrames = 2;
constexpr double kMaxJointAngleDeg = 1.0;

double Fig(const Report& r, const char* stage, const char* name) {
  const auto v = r.Get(stage, name);
  EXPECT_TRUE(v.has_value()) << stage << " / " << name;
  return v.value_or(NAN);
}

void ExpectReconstructionFigures(const Report& rep) {
  EXPECT_LT(Fig(rep, "detect", "centroid error RMS"), kMaxCentroidErrorPx);
  const double err = Fig(rep, "reconstruct", "3D error RMS");
  EXPECT_LT(err, kMax3dErrorMm);
  EXPECT_LE(err, kMaxRatioToTrueCorrespondences * Fig(rep, "reconstruct", "3D error RMS, true correspondences"));
  EXPECT_GE(Fig(rep, "reconstruct", "samples seen by 2+ cameras reconstructed"), kMinReconstructedPct);
  EXPECT_GE(Fig(rep, "label", "labelled samples correct"), kMinLabelledCorrectPct);
  EXPECT_EQ(Fig(rep, "label", "swapped samples"), 0);
  EXPECT_LE(Fig(rep, "reconstruct", "longest ghost run"), kMaxGhostRunFrames);
}

TEST(Demo, ShortWalkMeetsTheFigures) {
  testing::TempDir dir("demo");
  DemoOptions o;
  o.out_dir = dir.str();
  o.synth.performance.seconds = 2.0;
  const DemoResult r = RunDemo(o);
  const Report& rep = r.report;
  ExpectReconstructionFigures(rep);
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

TEST(Demo, ReflectionsAndDropoutsMeetTheFigures) {
  testing::TempDir dir("demo-refl");
  DemoOptions o;
  o.out_dir = dir.str();
  o.synth.performance.seconds = 2.0;  // the static mask needs 2 s (StaticMaskOptions)
  o.synth.render.reflections = 10;
  o.dropout = 0.05;
  const DemoResult r = RunDemo(o);
  ExpectReconstructionFigures(r.report);
  EXPECT_GE(Fig(r.report, "reconstruct", "static spots masked"), 8 * 10 * 0.8);  // most of 80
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
  // ctest runs the tests of this file as separate processes side by side: each run gets
  // its own output files, named by process and call, or they read each other's output.
  static int calls = 0;
  const std::string base = (fs::path(MOCAP_TEST_BINARY_DIR) /
                            ("cli-out-" + std::to_string(::getpid()) + "-" + std::to_string(calls++)))
                               .string();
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
  std::error_code ec;
  fs::remove(base + ".stdout", ec);
  fs::remove(base + ".stderr", ec);
  return r;
}

TEST(Cli, UsageErrorsExitTwo) {
  EXPECT_EQ(Cli("").status, 2);
  EXPECT_EQ(Cli("no-such-command").status, 2);
  EXPECT_EQ(Cli("demo --seconds").status, 2);
  EXPECT_EQ(Cli("--help").status, 0);
  EXPECT_EQ(Cli("demo --help").status, 0);
}

TEST(Cli, EveryCommandIsDescribed) {
  const CliRun r = Cli("--help");
  ASSERT_EQ(r.status, 0);
  const size_t at = r.out.find("Subcommands:");
  ASSERT_NE(at, std::string::npos);
  std::istringstream lines(r.out.substr(at));
  std::string line;
  std::getline(lines, line);
  int commands = 0;
  while (std::getline(lines, line)) {
    std::istringstream words(line);
    std::string name, first_word;
    if (!(words >> name)) continue;
    ++commands;
    EXPECT_TRUE(static_cast<bool>(words >> first_word)) << "no description for `mocap " << name << "`";
  }
  EXPECT_GE(commands, 10);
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

// A session with a camera short of frames, a black and an all-white frame, and a rig
// missing a camera: warnings and a result, or an error naming the file and camera.
TEST(Cli, BadSessionsWarnOrFailClearly) {
  testing::TempDir dir("cli-badsession");
  const std::string s = dir / "take";
  ASSERT_EQ(Cli("synth walk --out " + s + " --seconds 0.3").status, 0);
  for (int f = 30; f < 36; ++f) ASSERT_TRUE(fs::remove(FramePath(s, "cam1", f, "png")));
  Image black(1280, 1024, 8), white(1280, 1024, 8);
  std::fill(white.data.begin(), white.data.end(), 255);
  WriteImage(FramePath(s, "cam2", 5, "png"), black);
  WriteImage(FramePath(s, "cam3", 6, "png"), white);
  const CliRun d = Cli("detect " + s);
  ASSERT_EQ(d.status, 0) << d.err;
  EXPECT_NE(d.err.find("warning: frame 30 of cam1 is missing"), std::string::npos) << d.err;
  EXPECT_NE(d.err.find("000006.png: only oversized blobs"), std::string::npos) << d.err;
  const CliRun r = Cli("reconstruct " + s + " --out " + dir / "m.c3d");
  ASSERT_EQ(r.status, 0) << r.err;
  const MarkerTrajectories m = ReadC3d(dir / "m.c3d");
  EXPECT_EQ(m.num_frames, 36);
  EXPECT_GE(m.num_markers(), 41);
  // A marker set too small to fit labels nothing, and says so and why.
  MarkerSet three = ReadMarkerSetJson((fs::path(s) / "truth" / "markerset.json").string());
  three.markers.resize(3);
  WriteMarkerSetJson(dir / "three.json", three);
  const CliRun t = Cli("reconstruct " + s + " --markerset " + dir / "three.json --out " + dir / "m3.c3d");
  ASSERT_EQ(t.status, 0) << t.err;
  EXPECT_NE(t.err.find("(a set of 3 markers is too small to fit; it needs 4 or more)"), std::string::npos) << t.err;
  // The rig without cam7: a clear error naming the rig file and the camera.
  RigFile rf = ReadRigJson((fs::path(s) / "rig.json").string());
  rf.rig.cameras.pop_back();
  WriteRigJson(dir / "rig7.json", rf.rig);
  const CliRun e = Cli("reconstruct " + s + " --rig " + dir / "rig7.json" + " --out " + dir / "m7.c3d");
  EXPECT_EQ(e.status, 1);
  EXPECT_NE(e.err.find("rig7.json: no camera 'cam7'"), std::string::npos) << e.err;
  EXPECT_FALSE(fs::exists(dir / "m7.c3d"));
  // A rig whose camera is not the session's (its principal point far off): a result,
  // and the camera named.
  rf = ReadRigJson((fs::path(s) / "rig.json").string());
  rf.rig.cameras[2].intrinsics.cx = -5000;
  WriteRigJson(dir / "rigoff.json", rf.rig);
  const CliRun w = Cli("reconstruct " + s + " --rig " + dir / "rigoff.json" + " --out " + dir / "moff.c3d");
  ASSERT_EQ(w.status, 0) << w.err;
  EXPECT_NE(w.err.find("camera 'cam2': none of its"), std::string::npos) << w.err;
  EXPECT_EQ(r.err.find("none of its"), std::string::npos) << r.err;
  // A frame of another size than its camera's: an error naming the frame, no output.
  fs::remove(fs::path(s) / "detections.csv");
  WriteImage(FramePath(s, "cam4", 3, "png"), Image(640, 512, 8));
  const CliRun z = Cli("reconstruct " + s + " --out " + dir / "mz.c3d");
  EXPECT_EQ(z.status, 1);
  EXPECT_NE(z.err.find("000003.png: the image is 640x512, but"), std::string::npos) << z.err;
  EXPECT_FALSE(fs::exists(dir / "mz.c3d"));
  EXPECT_FALSE(fs::exists(fs::path(s) / "detections.csv"));
  // Without a rig the same frame is still refused: one camera's frames have one size.
  fs::remove(fs::path(s) / "rig.json");
  const CliRun y = Cli("detect " + s);
  EXPECT_EQ(y.status, 1);
  EXPECT_NE(y.err.find("(one camera's frames have one size)"), std::string::npos) << y.err;
  EXPECT_FALSE(fs::exists(fs::path(s) / "detections.csv"));
}

// A camera whose 16-bit frames hold 12-bit values (0..4095) detects nothing at the 16-bit
// thresholds: the camera is named with a hint, and --bits 12 detects what the 8-bit
// frames give.
TEST(Cli, TwelveBitDataInSixteenBitFrames) {
  testing::TempDir dir("cli-12bit");
  const std::string s = dir / "take";
  ASSERT_EQ(Cli("synth walk --out " + s + " --seconds 0.1 --rig studio-4").status, 0);
  ASSERT_EQ(Cli("detect " + s).status, 0);
  const std::string eight = ReadFile(fs::path(s) / "detections.csv");
  const SessionInfo info = ReadSessionInfo(s);
  for (int f = 0; f < info.frame_count; ++f) {
    const std::string p = FramePath(s, "cam1", f, "png");
    const Image img = ReadImage(p);
    Image wide(img.width, img.height, 16);
    for (size_t k = 0; k < img.data.size(); ++k) {
      const int v = img.data[k] * 4095 / 255;
      wide.data[2 * k] = uint8_t(v & 0xff);
      wide.data[2 * k + 1] = uint8_t(v >> 8);
    }
    WriteImage(p, wide);
  }
  const CliRun d = Cli("detect " + s);
  ASSERT_EQ(d.status, 0) << d.err;
  EXPECT_NE(d.err.find("camera 'cam1' gave no detections"), std::string::npos) << d.err;
  EXPECT_NE(d.err.find("--bits 12"), std::string::npos) << d.err;
  const CliRun b = Cli("detect " + s + " --bits 12");
  ASSERT_EQ(b.status, 0) << b.err;
  EXPECT_EQ(b.err.find("gave no detections"), std::string::npos) << b.err;
  // Each camera detects as many centroids as from its 8-bit frames.
  const auto count = [](const std::string& csv, const std::string& cam) {
    size_t n = 0, at = 0;
    while ((at = csv.find("," + cam + ",", at)) != std::string::npos) ++n, ++at;
    return n;
  };
  const std::string twelve = ReadFile(fs::path(s) / "detections.csv");
  EXPECT_GT(count(eight, "cam1"), 0u);
  EXPECT_EQ(count(twelve, "cam1"), count(eight, "cam1"));
  EXPECT_EQ(count(twelve, "cam0"), count(eight, "cam0"));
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
  // A report over an input, or into the session's truth, is a usage error and loses nothing.
  const auto size = fs::file_size(dir / "m.c3d");
  EXPECT_EQ(Cli("eval " + s + " --markers " + dir / "m.c3d" + " --report " + dir / "m.c3d").status, 2);
  EXPECT_EQ(fs::file_size(dir / "m.c3d"), size);
  EXPECT_EQ(Cli("eval " + s + " --markers " + dir / "m.c3d" + " --report " + s + "/truth/markers.trc").status, 2);
  // Detections are compared with the truth camera by camera name: a session whose
  // camera list is reordered gives the same figures.
  const CliRun before = Cli("eval " + s);
  SessionInfo info = ReadSessionInfo(s);
  std::reverse(info.cameras.begin(), info.cameras.end());
  const std::string r = dir / "reordered";
  fs::create_directories(r);
  fs::copy(fs::path(s) / "truth", fs::path(r) / "truth", fs::copy_options::recursive);
  WriteSessionInfo(r, info);
  std::string csv = ReadFile(fs::path(s) / "detections.csv");
  WriteFileAtomic(fs::path(r) / "detections.csv", csv);
  const CliRun after = Cli("eval " + r);
  ASSERT_EQ(before.status, 0) << before.err;
  ASSERT_EQ(after.status, 0) << after.err;
  const auto line = [](const std::string& out, const std::string& name) {
    const size_t at = out.find(name);
    return at == std::string::npos ? std::string() : out.substr(at, out.find('\n', at) - at);
  };
  EXPECT_FALSE(line(before.out, "centroid error RMS").empty()) << before.out;
  EXPECT_EQ(line(after.out, "centroid error RMS"), line(before.out, "centroid error RMS"));
  EXPECT_EQ(line(after.out, "visible markers detected"), line(before.out, "visible markers detected"));
}

// A figure of a report written with --report (NaN when absent).
double ReportFigure(const std::string& path, const std::string& stage, const std::string& name) {
  std::ifstream f(path);
  const nlohmann::json j = nlohmann::json::parse(f, nullptr, false);
  if (j.is_discarded() || !j.contains("figures")) return NAN;
  for (const auto& e : j["figures"])
    if (e.value("stage", "") == stage && e.value("name", "") == name && e.contains("value") && e["value"].is_number())
      return e["value"].get<double>();
  return NAN;
}

// The subject's own body, from `solve --calibrate`, labels a take through `reconstruct
// --markerset --skeleton`; a marker set on segments the skeleton lacks is refused.
TEST(Cli, ReconstructWithACalibratedSubject) {
  testing::TempDir dir("cli-subject");
  const std::string s = dir / "take";
  ASSERT_EQ(Cli("synth walk --out " + s + " --seconds 0.6").status, 0);
  ASSERT_EQ(Cli("reconstruct " + s + " --out " + dir / "m.c3d").status, 0);
  const CliRun c = Cli("solve " + dir / "m.c3d" + " --calibrate " + dir / "m.c3d" + " --out " + dir / "m.bvh" +
                       " --subject-markers " + dir / "subject.json" + " --subject-bvh " + dir / "subject.bvh");
  ASSERT_EQ(c.status, 0) << c.err;
  const CliRun r = Cli("reconstruct " + s + " --out " + dir / "s.c3d" + " --markerset " + dir / "subject.json" +
                       " --skeleton " + dir / "subject.bvh");
  ASSERT_EQ(r.status, 0) << r.err;
  ASSERT_EQ(Cli("eval " + s + " --markers " + dir / "s.c3d" + " --report " + dir / "eval.json").status, 0);
  EXPECT_GE(ReportFigure(dir / "eval.json", "label", "labelled samples correct"), kMinLabelledCorrectPct);
  EXPECT_GE(ReportFigure(dir / "eval.json", "label", "samples seen by 2+ cameras labelled"), kMinLabelledCorrectPct);
  EXPECT_EQ(ReportFigure(dir / "eval.json", "label", "swapped samples"), 0);
  // The same marker set with one marker moved to a segment no skeleton here has.
  MarkerSet ms = ReadMarkerSetJson(dir / "subject.json");
  ms.markers[0].segment = "Tail";
  WriteMarkerSetJson(dir / "tail.json", ms);
  const CliRun bad = Cli("reconstruct " + s + " --out " + dir / "t.c3d" + " --markerset " + dir / "tail.json" +
                         " --skeleton " + dir / "subject.bvh");
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.err.find("tail.json"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("'Tail'"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir / "t.c3d"));
  const CliRun missing = Cli("reconstruct " + s + " --out " + dir / "t.c3d" + " --markerset " + dir / "subject.json" +
                             " --skeleton " + dir / "no-such.bvh");
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.err.find("no-such.bvh"), std::string::npos) << missing.err;
}

// A session is synthesized into a new or empty folder only: into one that holds an older
// session, the old frames or detections would be read as the new session's. A rig.json's
// camera names become folders and must be folder names.
TEST(Cli, SynthWritesOnlyIntoANewFolder) {
  testing::TempDir dir("cli-synth-new");
  const std::string s = dir / "take";
  ASSERT_EQ(Cli("synth walk --out " + s + " --seconds 0.05 --rig studio-1 --no-frames").status, 0);
  const std::string before = ReadFile(fs::path(s) / "session.json");
  const CliRun again = Cli("synth wand --out " + s + " --frames 10");
  EXPECT_EQ(again.status, 1);
  EXPECT_NE(again.err.find("already holds files"), std::string::npos) << again.err;
  EXPECT_EQ(ReadFile(fs::path(s) / "session.json"), before);
  EXPECT_EQ(Cli("synth walk --out \"\" --seconds 0.05").status, 2);
  RigFile rf = ReadRigJson((fs::path(s) / "rig.json").string());
  rf.rig.cameras[0].name = "../escape";
  WriteRigJson(dir / "named.json", rf.rig);
  const CliRun b = Cli("synth board --rig " + dir / "named.json" + " --target chessboard:9x6:0.05 --views 1 --out " + dir / "b");
  EXPECT_EQ(b.status, 1) << b.err;
  EXPECT_FALSE(fs::exists(dir / "escape"));
}

}  // namespace
}  // namespace mocap
