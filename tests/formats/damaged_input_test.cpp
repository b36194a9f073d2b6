// Damaged and unusual files that once read without a word: shifted BVH rows, AMC frames
// missing a bone, corrupt C3D parameters, unevenly timed CSV rows. Each must now fail at
// its place, or read what is there and warn.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <sys/stat.h>
#include <zlib.h>

#include "core/error.h"
#include "core/fileio.h"
#include "core/markerset.h"
#include "core/warn.h"
#include "formats/asf_amc.h"
#include "formats/bvh.h"
#include "formats/c3d.h"
#include "formats/convert.h"
#include "formats/image_io.h"
#include "formats/markers_csv.h"
#include "formats/markerset_json.h"
#include "formats/rig_json.h"
#include "formats/session.h"
#include "formats/trc.h"
#include "test_util.h"

namespace mocap {
namespace {

// Runs F and returns the message of the Error it throws ("" when it throws none).
template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Collects warnings while alive.
struct CaptureWarnings {
  std::vector<std::string> got;
  WarningSink old;
  CaptureWarnings() {
    old = SetWarningSink([this](const std::string& m) { got.push_back(m); });
  }
  ~CaptureWarnings() { SetWarningSink(old); }
};

const char* kTwoJoints =
    "HIERARCHY\nROOT a\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n"
    "  JOINT b\n  {\n    OFFSET 0 1 0\n    CHANNELS 2 Zrotation Xrotation\n"
    "    End Site\n    {\n      OFFSET 0 1 0\n    }\n  }\n}\nMOTION\nFrames: 3\nFrame Time: 0.01\n";

TEST(DamagedBvh, ARowWithTooFewValuesIsAnErrorAtItsLine) {
  // Line 20 is one value short and line 21 one too long: the totals balance, but the
  // values would shift into the wrong channels.
  const std::string text = std::string(kTwoJoints) + "1 2 3 4 5\n1 2 3 4\n1 2 3 4 5 99\n";
  const std::string e = ErrorOf([&] { ParseBvh(text, "shift.bvh"); });
  EXPECT_NE(e.find("shift.bvh:20:"), std::string::npos) << e;
  EXPECT_NE(e.find("has 4 values"), std::string::npos) << e;
  // Blank lines between frames and a missing final newline are fine.
  const BvhFile f = ParseBvh(std::string(kTwoJoints) + "1 2 3 4 5\n\n1 2 3 4 5\n1 2 3 4 5", "ok.bvh");
  EXPECT_EQ(f.motion.num_frames, 3);
}

TEST(DamagedBvh, AnEmptyFileIsReportedAtLineOne) {
  const std::string e = ErrorOf([&] { ParseBvh("", "empty.bvh"); });
  EXPECT_NE(e.find("empty.bvh:1:"), std::string::npos) << e;
}

const char* kAsf =
    ":version 1.10\n:name t\n:units\n  mass 1.0\n  length 1.0\n  angle deg\n:root\n"
    "  order TX TY TZ RX RY RZ\n  axis XYZ\n  position 0 0 0\n  orientation 0 0 0\n"
    ":bonedata\n  begin\n    id 1\n    name b\n    direction 0 1 0\n    length 1\n"
    "    axis 0 0 0 XYZ\n    dof rx rz\n  end\n:hierarchy\n  begin\n    root b\n  end\n";

TEST(DamagedAmc, AFullySpecifiedFrameWithoutABoneIsAnError) {
  const AsfSkeleton asf = ParseAsf(kAsf, "t.asf");
  const std::string amc =
      ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 0 0 0\nb 10 20\n2\nb 11 21\n3\nroot 1 2 3 0 0 0\nb 12 22\n";
  const std::string e = ErrorOf([&] { ParseAmc(amc, "t.amc", asf); });
  EXPECT_NE(e.find("t.amc:6:"), std::string::npos) << e;  // frame 2 starts at line 6
  EXPECT_NE(e.find("no line for bone 'root'"), std::string::npos) << e;
  // A file cut off inside its last frame.
  const std::string cut = ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 0 0 0\nb 10 20\n2\nroot 1 2 3 0 0 0\n";
  const std::string e2 = ErrorOf([&] { ParseAmc(cut, "cut.amc", asf); });
  EXPECT_NE(e2.find("ends inside"), std::string::npos) << e2;
}

TEST(DamagedAmc, WithoutFullySpecifiedAMissingBoneKeepsItsLastValues) {
  const AsfSkeleton asf = ParseAsf(kAsf, "t.asf");
  const AmcMotion m =
      ParseAmc(":DEGREES\n1\nroot 1 2 3 0 0 0\nb 10 20\n2\nroot 4 5 6 0 0 0\n", "t.amc", asf);
  ASSERT_EQ(m.num_frames, 2);
  const double* f1 = m.values.data() + m.num_values;
  EXPECT_DOUBLE_EQ(f1[0], 4.0);
  EXPECT_NEAR(f1[6], Deg2Rad(10.0), 1e-15);  // b held from frame 1
  EXPECT_NEAR(f1[7], Deg2Rad(20.0), 1e-15);
}

// A small float C3D, and the byte offsets of its parameters' values.
std::string SmallC3d(int frames = 5) {
  MarkerTrajectories m;
  m.fps = 100;
  m.Resize(frames, {"A", "B", "C"});
  for (int f = 0; f < frames; ++f)
    for (int k = 0; k < 3; ++k) {
      m.at(f, k) = Eigen::Vector3d(0.1 * k, 0.01 * f, 1.0);
      m.residual[m.index(f, k)] = 0.001f;
    }
  return C3dToBytes(m);
}
// Offset of the first byte of parameter NAME's record (its name length byte).
size_t ParamRecord(const std::string& b, const std::string& name) {
  const size_t pstart = size_t(uint8_t(b[0]) - 1) * 512;
  size_t p = pstart + 4;
  while (p + 2 < b.size()) {
    const int n = std::abs(int(int8_t(b[p])));
    if (n == 0) break;
    if (b.compare(p + 2, n, name) == 0 && int8_t(b[p + 1]) > 0) return p;
    int16_t off;
    std::memcpy(&off, b.data() + p + 2 + n, 2);
    if (off <= 0) break;
    p = p + 2 + n + off;
  }
  ADD_FAILURE() << "no parameter " << name;
  return 0;
}
size_t ParamData(const std::string& b, const std::string& name) {
  const size_t p = ParamRecord(b, name);
  const int n = std::abs(int(int8_t(b[p])));
  const size_t q = p + 2 + n;
  return q + 4 + uint8_t(b[q + 3]);
}

TEST(DamagedC3d, AZeroScaleOnIntegerDataIsAnErrorAtTheParameter) {
  // The header's scale positive (integer data) and POINT:SCALE 0.
  std::string b = SmallC3d();
  const float one = 1, zero = 0;
  std::memcpy(&b[12], &one, 4);
  const size_t at = ParamData(b, "SCALE");
  std::memcpy(&b[at], &zero, 4);
  const std::string e = ErrorOf([&] { ParseC3d(b, "z.c3d"); });
  EXPECT_NE(e.find("z.c3d: byte " + std::to_string(at)), std::string::npos) << e;
  EXPECT_NE(e.find("POINT:SCALE is 0"), std::string::npos) << e;
}

TEST(DamagedC3d, AZeroScaleOnFloatDataFallsBackToTheHeaderAndWarns) {
  std::string b = SmallC3d();
  const float zero = 0;
  std::memcpy(&b[ParamData(b, "SCALE")], &zero, 4);
  const C3dFile f = ParseC3d(b, "z.c3d");
  EXPECT_NEAR(f.markers.at(3, 1).x(), 0.1, 1e-7);
  EXPECT_NEAR(f.markers.at(3, 1).y(), 0.03, 1e-7);
  ASSERT_FALSE(f.warnings.empty());
}

TEST(DamagedC3d, APointCountThatDoesNotFitGivesWayToTheHeaders) {
  std::string b = SmallC3d();
  const int16_t used = -5;  // 65531 as unsigned
  std::memcpy(&b[ParamData(b, "USED")], &used, 2);
  const C3dFile f = ParseC3d(b, "u.c3d");
  EXPECT_EQ(f.markers.num_markers(), 3);
  EXPECT_EQ(f.markers.num_frames, 5);
  EXPECT_NEAR(f.markers.at(4, 2).x(), 0.2, 1e-7);
  ASSERT_FALSE(f.warnings.empty());
  EXPECT_NE(f.warnings[0].find("header's count is used"), std::string::npos) << f.warnings[0];
}

TEST(DamagedC3d, ABackwardNextRecordPointerIsAnError) {
  std::string b = SmallC3d();
  const size_t p = ParamRecord(b, "USED");
  const int n = std::abs(int(int8_t(b[p])));
  const int16_t back = -8;
  std::memcpy(&b[p + 2 + n], &back, 2);
  const std::string e = ErrorOf([&] { ParseC3d(b, "n.c3d"); });
  EXPECT_NE(e.find("n.c3d: byte " + std::to_string(p + 2 + n)), std::string::npos) << e;
  EXPECT_NE(e.find("points backwards"), std::string::npos) << e;
}

TEST(DamagedC3d, ATruncatedFileIsReadAndWarnedOf) {
  testing::TempDir tmp("c3d-trunc");
  const std::string b = SmallC3d(400);
  const size_t data_at = size_t(uint8_t(b[16]) | (uint8_t(b[17]) << 8)) * 512 - 512;
  const size_t frame_bytes = 3 * 4 * 4;
  WriteFileAtomic(tmp / "t.c3d", b.substr(0, data_at + 100 * frame_bytes + 7));
  CaptureWarnings w;
  const MarkerTrajectories m = ReadC3d(tmp / "t.c3d");
  EXPECT_EQ(m.num_frames, 100);
  ASSERT_EQ(w.got.size(), 1u);
  EXPECT_NE(w.got[0].find("t.c3d: header claims 400 frames, file holds 100"), std::string::npos) << w.got[0];
}

TEST(DamagedCsv, UnevenTimeStepsAreAnErrorAtTheirLine) {
  const std::string head = "frame,time_s,A_x_mm,A_y_mm,A_z_mm\n";
  const std::string e = ErrorOf([&] {
    ParseMarkersCsv(head + "0,0,1,2,3\n1,0.01,1,2,3\n2,0.02,1,2,3\n3,0.5,1,2,3\n4,0.51,1,2,3\n", "p.csv");
  });
  EXPECT_NE(e.find("p.csv:5:"), std::string::npos) << e;
  // Printed times that jitter about an even clock give its rate.
  const MarkerTrajectories m =
      ParseMarkersCsv(head + "0,0,1,2,3\n1,0.011,1,2,3\n2,0.02,1,2,3\n3,0.031,1,2,3\n4,0.04,1,2,3\n", "j.csv");
  EXPECT_DOUBLE_EQ(m.fps, 100.0);
}

// One marker "A" moving 1 mm a frame along x.
MarkerTrajectories OneMarkerTake(double fps, int frames) {
  MarkerTrajectories m;
  m.fps = fps;
  m.Resize(frames, {"A"});
  for (int f = 0; f < frames; ++f) m.at(f, 0) = Eigen::Vector3d(0.001 * f, 0, 0);
  return m;
}

TEST(DamagedTrc, AByteOrderMarkAndTheFirstFrameNumberAreRead) {
  const MarkerTrajectories m = OneMarkerTake(50, 3);
  TrcWriteOptions o;
  o.first_frame = 100;
  const std::string text = "\xEF\xBB\xBF" + TrcToString(m, "x.trc", o);
  EXPECT_NE(text.find("\t100\t3\n"), std::string::npos);        // OrigDataStartFrame
  EXPECT_NE(text.find("\n100\t1.980000\t"), std::string::npos);  // Frame# 100 at (100 - 1) / 50 s
  TrcReadInfo info;
  const MarkerTrajectories r = ParseTrc(text, "x.trc", &info);
  EXPECT_EQ(r.num_frames, 3);
  EXPECT_EQ(info.first_frame, 100);
  EXPECT_NEAR(r.at(2, 0).x(), 0.002, 1e-12);
}

TEST(DamagedTrc, TheTimeColumnIsKept) {
  const MarkerTrajectories m = OneMarkerTake(100, 4);
  // A take starting 2.5 s in: its first Time is read and written back.
  TrcWriteOptions o;
  o.first_time = 2.5;
  std::string text = TrcToString(m, "x.trc", o);
  TrcReadInfo info;
  ParseTrc(text, "x.trc", &info);
  ASSERT_TRUE(info.first_time.has_value());
  EXPECT_DOUBLE_EQ(*info.first_time, 2.5);
  EXPECT_TRUE(info.warnings.empty());
  o.first_time = info.first_time;
  EXPECT_EQ(TrcToString(m, "x.trc", o), text);
  // Frames numbered from 0 (Pose2Sim) at time 0: never a negative time.
  TrcWriteOptions z;
  z.first_frame = 0;
  text = TrcToString(m, "z.trc", z);
  EXPECT_NE(text.find("\n0\t0.000000\t"), std::string::npos) << text;
  // A Time off the DataRate's grid is said, naming its line.
  const std::string on_grid = "\n2\t0.020000";
  text.replace(text.find(on_grid), on_grid.size(), "\n2\t0.030000");
  info = TrcReadInfo();
  ParseTrc(text, "z.trc", &info);
  ASSERT_EQ(info.warnings.size(), 1u);
  EXPECT_NE(info.warnings[0].find("line 9: Time 0.030000"), std::string::npos) << info.warnings[0];
}

TEST(DamagedTrc, ASkippedOrRepeatedFrameNumberIsAnErrorAtItsRow) {
  const MarkerTrajectories m = OneMarkerTake(100, 4);
  TrcWriteOptions o;
  o.first_frame = 500;
  const std::string text = TrcToString(m, "x.trc", o);
  for (const auto& [from, to] : std::vector<std::pair<std::string, std::string>>{
           {"\n502\t", "\n503\t"}, {"\n502\t", "\n501\t"}, {"\n502\t", "\n502.5\t"}}) {
    std::string bad = text;
    bad.replace(bad.find(from), from.size(), to);
    const std::string e = ErrorOf([&] { ParseTrc(bad, "x.trc"); });
    EXPECT_NE(e.find("x.trc:9:"), std::string::npos) << to << ": " << e;  // the third row
  }
}

TEST(SessionJson, CameraNamesMustBeFolderNames) {
  testing::TempDir tmp("session-names");
  // A comma too: detections.csv, which names cameras, does not quote its fields.
  for (const char* name : {"../x", "a/b", "..", "", "a,b"}) {
    WriteFileAtomic(tmp / "session.json", std::string(R"({"format":"mocap-session/1","fps":100,"frame_count":1,"cameras":[")") +
                                              name + "\"]}");
    EXPECT_THROW(ReadSessionInfo(tmp.str()), Error) << name;
  }
  WriteFileAtomic(tmp / "session.json", R"({"format":"mocap-session/1","fps":100,"frame_count":1,"cameras":["cam 0"]})");
  EXPECT_EQ(ReadSessionInfo(tmp.str()).cameras[0], "cam 0");
}

TEST(SessionJson, RatesOutsideWhatAFileCanHoldAndNoCamerasAreErrors) {
  testing::TempDir tmp("session-rates");
  const auto with = [&](const std::string& fps, const std::string& cams) {
    WriteFileAtomic(tmp / "session.json", R"({"format":"mocap-session/1","fps":)" + fps +
                                              R"(,"frame_count":1,"cameras":)" + cams + "}");
    return ErrorOf([&] { ReadSessionInfo(tmp.str()); });
  };
  EXPECT_NE(with("1e300", R"(["c"])").find("'fps'"), std::string::npos);
  EXPECT_NE(with("1e-300", R"(["c"])").find("'fps'"), std::string::npos);
  EXPECT_NE(with("120", "[]").find("'cameras' is empty"), std::string::npos);
  EXPECT_EQ(with("0.5", R"(["c"])"), "");
  EXPECT_EQ(with("10000", R"(["c"])"), "");
}

TEST(Json, ADuplicateKeyAndAnOverflowingNumberAreErrorsWithTheirPlace) {
  testing::TempDir tmp("json-place");
  const std::string cam = R"("name":"c","width":640,"height":480,"model":"pinhole-radtan","fy":500,"cx":319.5,"cy":239.5,"dist":[0,0,0,0,0])";
  const std::string dup = R"({"format":"mocap-rig/1","cameras":[{)" + cam + R"(,"fx":500,"fx":2000}]})";
  WriteFileAtomic(tmp / "dup.json", dup);
  EXPECT_NE(ErrorOf([&] { ReadRigJson(tmp / "dup.json"); }).find("'fx' appears twice"), std::string::npos);
  const std::string big = R"({"format":"mocap-rig/1","cameras":[{)" + cam + R"(,"fx":1e400}]})";
  WriteFileAtomic(tmp / "big.json", big);
  EXPECT_NE(ErrorOf([&] { ReadRigJson(tmp / "big.json"); }).find("byte " + std::to_string(big.find("1e400"))),
            std::string::npos)
      << ErrorOf([&] { ReadRigJson(tmp / "big.json"); });
  // A finite pose beyond any rig (it would turn into NaNs) is refused.
  WriteFileAtomic(tmp / "far.json", R"({"format":"mocap-rig/1","cameras":[{)" + cam +
                                        R"(,"fx":500,"rvec":[1e300,0,0],"tvec":[0,0,0]}]})");
  EXPECT_NE(ErrorOf([&] { ReadRigJson(tmp / "far.json"); }).find("'rvec'"), std::string::npos);
  // Finite intrinsics beyond any lens: a focal length under a pixel, a huge coefficient.
  WriteFileAtomic(tmp / "tiny.json", R"({"format":"mocap-rig/1","cameras":[{)" + cam + R"(,"fx":1e-300}]})");
  EXPECT_NE(ErrorOf([&] { ReadRigJson(tmp / "tiny.json"); }).find("at least 1 pixel"), std::string::npos);
  std::string huge = R"({"format":"mocap-rig/1","cameras":[{)" + cam + R"(,"fx":500}]})";
  huge.replace(huge.find("[0,0,0,0,0]"), 11, "[1e300,0,0,0,0]");
  WriteFileAtomic(tmp / "huge.json", huge);
  EXPECT_NE(ErrorOf([&] { ReadRigJson(tmp / "huge.json"); }).find("dist[0] = 1e+300 is beyond any lens"), std::string::npos);
  // The same key in two objects is fine, and a byte order mark is skipped.
  WriteFileAtomic(tmp / "ok.json", "\xEF\xBB\xBF" + std::string(R"({"format":"mocap-rig/1","cameras":[{)") + cam +
                                       R"(,"fx":500},{)" + cam + R"(,"fx":510}]})");
  EXPECT_THROW(ReadRigJson(tmp / "ok.json"), Error);  // two cameras named "c"
  std::string two = R"({"format":"mocap-rig/1","cameras":[{)" + cam + R"(,"fx":500},{)" + cam + R"(,"fx":510}]})";
  two.replace(two.rfind(R"("name":"c")"), 10, R"("name":"d")");
  WriteFileAtomic(tmp / "two.json", "\xEF\xBB\xBF" + two);
  EXPECT_EQ(ReadRigJson(tmp / "two.json").rig.cameras[1].intrinsics.fx, 510);
}

TEST(DetectionsCsv, ARepeatedRowIsReadOnceAndWarnedOfAndABomAndEmptyOptionalFieldsAreRead) {
  testing::TempDir tmp("detections");
  SessionInfo info;
  info.fps = 100;
  info.frame_count = 3;
  info.cameras = {"cam0", "cam1"};
  WriteFileAtomic(tmp / "d.csv",
                  "\xEF\xBB\xBF" "frame,camera,x,y,area,intensity\n"
                  "0,cam0,10.5,20.25,12,200\n0,cam0,30,40,,\n1,cam1,5,6\n"
                  "0,cam0,10.5,20.25,12,200\n1,cam1,5,6,3,4\n0,cam1,10.5,20.25\n");
  CaptureWarnings w;
  const Detections d = ReadDetectionsCsv(tmp / "d.csv", info);
  EXPECT_EQ(d.frames[0][0].size(), 2u);
  EXPECT_EQ(d.frames[0][1].size(), 1u);  // the same position in another camera is not a repeat
  EXPECT_EQ(d.frames[1][1].size(), 1u);
  EXPECT_EQ(d.frames[0][0][1].area, 0.0f);
  ASSERT_EQ(w.got.size(), 1u);
  EXPECT_NE(w.got[0].find("2 rows repeat"), std::string::npos) << w.got[0];
  EXPECT_NE(w.got[0].find("frame 0, camera cam0"), std::string::npos) << w.got[0];
}

TEST(Convert, TheFirstFrameNumberCrossesFormats) {
  testing::TempDir tmp("first-frame");
  MarkerTrajectories m;
  m.fps = 100;
  m.Resize(4, {"A", "B"});
  for (int f = 0; f < 4; ++f) m.at(f, 0) = Eigen::Vector3d(0.001 * f, 0.5, 1.0);  // B: all gaps
  C3dWriteOptions o;
  o.first_frame = 500;
  WriteC3d(tmp / "a.c3d", m, o);
  ConvertFile(tmp / "a.c3d", tmp / "a.trc", ConvertOptions());
  const std::string trc = ReadFile(tmp / "a.trc");
  EXPECT_NE(trc.find("\t500\t4\n"), std::string::npos) << trc;  // OrigDataStartFrame
  EXPECT_NE(trc.find("\n503\t5.020000\t"), std::string::npos) << trc;
  ConvertFile(tmp / "a.trc", tmp / "b.c3d", ConvertOptions());
  const C3dFile b = ReadC3dFile(tmp / "b.c3d");
  EXPECT_EQ(b.first_frame, 500);
  ASSERT_EQ(b.markers.num_frames, 4);
  EXPECT_NEAR(b.markers.at(3, 0).x(), 0.003, 1e-7);
  EXPECT_FALSE(b.markers.valid(2, 1));
  // Beyond the header's 16 bits, from TRIAL:ACTUAL_START_FIELD.
  o.first_frame = 70000;
  WriteC3d(tmp / "far.c3d", m, o);
  EXPECT_EQ(ReadC3dFile(tmp / "far.c3d").first_frame, 70000);
  // A C3D in metres converts to a TRC in millimetres, at the TRC's full precision.
  C3dWriteOptions om;
  om.units = "m";
  WriteC3d(tmp / "m.c3d", m, om);
  ConvertFile(tmp / "m.c3d", tmp / "m.trc", ConvertOptions());
  TrcReadInfo info;
  const MarkerTrajectories t = ParseTrc(ReadFile(tmp / "m.trc"), "m.trc", &info);
  EXPECT_EQ(info.units, "mm");
  EXPECT_NEAR(t.at(1, 0).x(), 0.001, 1e-9);
}

TEST(DamagedMarkerSet, AMarkerOnASegmentNeedsItsOffsetAndASetNeedsMarkers) {
  const std::string e = ErrorOf([&] {
    ParseMarkerSetJson(R"({"format":"mocap-markerset/1","markers":[{"name":"A","segment":"Hips"}]})", "m.json");
  });
  EXPECT_NE(e.find("m.json: marker 0: 'A' rides on 'Hips' but has no 'offset'"), std::string::npos) << e;
  const std::string e2 =
      ErrorOf([&] { ParseMarkerSetJson(R"({"format":"mocap-markerset/1","markers":[]})", "e.json"); });
  EXPECT_NE(e2.find("e.json: the marker set has no markers"), std::string::npos) << e2;
}

TEST(Subjects, TwoSubjectsInOneTakeAreFoundAndSeparated) {
  MarkerSet ms;
  ms.markers = {{"LFWT", "Hips", {}}, {"RFWT", "Hips", {}}};
  MarkerTrajectories m;
  m.Resize(2, {"A:LFWT", "A:RFWT", "B:LFWT", "B:RFWT", "stray"});
  for (int k = 0; k < 5; ++k) m.at(1, k) = Eigen::Vector3d(k, 0, 0);
  EXPECT_EQ(SubjectsOf(m, ms), (std::vector<std::string>{"A", "B"}));
  const MarkerTrajectories b = SelectSubject(m, "B");
  ASSERT_EQ(b.labels, (std::vector<std::string>{"B:LFWT", "B:RFWT"}));
  EXPECT_EQ(b.at(1, 1).x(), 3.0);
  EXPECT_FALSE(b.valid(0, 0));
}

TEST(AtomicWrite, ThroughALinkTheTargetIsReplacedAndTheModeKept) {
  testing::TempDir tmp("atomic");
  WriteFileAtomic(tmp / "real.txt", "old");
  ::chmod((tmp / "real.txt").c_str(), 0640);
  std::filesystem::create_symlink("real.txt", tmp / "link.txt");
  WriteFileAtomic(tmp / "link.txt", "new");
  EXPECT_TRUE(std::filesystem::is_symlink(tmp / "link.txt"));
  EXPECT_EQ(ReadFile(tmp / "real.txt"), "new");
  struct stat st;
  ASSERT_EQ(::stat((tmp / "real.txt").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0640u);
  for (const auto& e : std::filesystem::directory_iterator(tmp.str()))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
}

// A truncated or damaged PNG frame is an error at its byte, before the decoder sees it;
// a header claiming an absurd size is refused by that size.
TEST(DamagedPng, CutShortDamagedAndOversizedFramesAreErrorsAtTheirByte) {
  testing::TempDir tmp("png");
  Image img(64, 48, 8);
  for (size_t i = 0; i < img.data.size(); ++i) img.data[i] = uint8_t(i * 7);
  WriteImage(tmp / "ok.png", img);
  EXPECT_EQ(ReadImage(tmp / "ok.png").data, img.data);
  const std::string good = ReadFile(tmp / "ok.png");
  // IHDR (8 + 25 bytes) is followed by the image data chunk at byte 33.
  WriteFileAtomic(tmp / "short.png", good.substr(0, good.size() - 20));
  EXPECT_NE(ErrorOf([&] { ReadImage(tmp / "short.png"); }).find("cut short"), std::string::npos);
  std::string bad = good;
  bad[45] = char(bad[45] ^ 0x55);  // inside the IDAT chunk's data
  WriteFileAtomic(tmp / "bad.png", bad);
  const std::string e = ErrorOf([&] { ReadImage(tmp / "bad.png"); });
  EXPECT_NE(e.find("bad.png: byte 33: PNG chunk 'IDAT' fails its checksum"), std::string::npos) << e;
  // 100000 x 100000 pixels, with a valid checksum.
  std::string huge = good.substr(0, 33);
  for (int k : {16, 20}) {
    huge[k] = 0, huge[k + 1] = 0x01, huge[k + 2] = char(0x86), huge[k + 3] = char(0xa0);
  }
  const uLong crc = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(huge.data() + 12), 17);
  for (int k = 0; k < 4; ++k) huge[29 + k] = char((crc >> (24 - 8 * k)) & 0xff);
  WriteFileAtomic(tmp / "huge.png", huge + good.substr(33));
  EXPECT_NE(ErrorOf([&] { ReadImage(tmp / "huge.png"); }).find("100000x100000 pixels"), std::string::npos)
      << ErrorOf([&] { ReadImage(tmp / "huge.png"); });
}

// Found by fuzzing: bytes that are no frame format reached a decoder that aborts (DICOM),
// and a marker set's segment given as an array escaped as a JSON library error.
TEST(DamagedPng, BytesOfNoFrameFormatAreRefusedBeforeAnyDecoder) {
  const std::string dicomish = std::string("\x89PNG\r\0\0\0", 8) + std::string(120, '\0') + "DICM";
  EXPECT_NE(ErrorOf([&] { DecodeImage(dicomish, "x.png"); }).find("x.png: not a PNG, PGM or JPEG file"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { DecodeImage(std::string(132, '\0') + "DICM", "y.png"); }).find("not a PNG"), std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              ParseMarkerSetJson(R"({"format":"mocap-markerset/1","markers":[{"name":"A","segment":[0,1]}]})", "m.json");
            }).find("m.json: "),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ParseMarkerSetJson(R"({"format":5})", "n.json"); }).find("n.json: "), std::string::npos);
  // A PNM header announcing more pixels than the file holds (the decoder would allocate
  // them first), and one within the bounds but cut short.
  EXPECT_NE(ErrorOf([&] { DecodeImage("P6 1177\n777777*1`", "big.pgm"); }).find("over the 2^28 pixels"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { DecodeImage("P5\n# a comment\n4000 3000\n255\n" + std::string(100, 'x'), "short.pgm"); })
                .find("PNM cut short"),
            std::string::npos);
  EXPECT_EQ(DecodeImage("P5\n3 2\n255\n" + std::string("abcdef"), "ok.pgm").data[5], 'f');
}

// A JPEG cut short decodes, the missing part grey, with only libjpeg's warning on stderr:
// a calibration then said "target not found". It is an error at the file's end.
TEST(DamagedJpeg, AFileCutShortIsAnError) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const std::string good = ReadFile(data + "/calib/opencv-left/left01.jpg");
  EXPECT_EQ(DecodeImage(good, "left01.jpg").width, 640);
  const std::string cut = good.substr(0, good.size() / 2);
  const std::string e = ErrorOf([&] { DecodeImage(cut, "cut.jpg"); });
  EXPECT_NE(e.find("cut.jpg: byte " + std::to_string(cut.size()) + ": JPEG cut short"), std::string::npos) << e;
  // Bytes after the end-of-image marker (as some cameras append) are no damage.
  EXPECT_EQ(DecodeImage(good + std::string(64, '\0'), "padded.jpg").width, 640);
}

}  // namespace
}  // namespace mocap
