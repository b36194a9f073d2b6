// TRC and marker CSV: public samples, round trips, hostile input; resampling.
#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "core/fileio.h"
#include "formats/markers_csv.h"
#include "formats/resample.h"
#include "formats/trc.h"
#include "test_util.h"

namespace mocap {
namespace {

constexpr double kPrinted5 = 6e-9;  // metres: 5 decimals of millimetres, half a step plus rounding

MarkerTrajectories SyntheticTrc() {
  MarkerTrajectories m;
  m.fps = 100;
  m.Resize(50, {"Male:LFWT", "RFWT", "with space"});
  for (int f = 0; f < 50; ++f)
    for (int k = 0; k < 3; ++k) {
      if (k == 1 && f > 10 && f < 20) continue;
      m.at(f, k) = Eigen::Vector3d(0.123456789 * f, -1.5 + k, 0.9 + 0.001 * f);
      m.residual[m.index(f, k)] = 0.0f;
    }
  return m;
}

double MaxDiff(const MarkerTrajectories& a, const MarkerTrajectories& b) {
  EXPECT_EQ(a.points.size(), b.points.size());
  double d = 0;
  for (size_t i = 0; i < a.points.size() && i < b.points.size(); ++i) {
    EXPECT_EQ(std::isnan(a.points[i].x()), std::isnan(b.points[i].x())) << i;
    if (!std::isnan(a.points[i].x())) d = std::max(d, (a.points[i] - b.points[i]).cwiseAbs().maxCoeff());
  }
  return d;
}

TEST(Trc, PublicSamplesRead) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const MarkerTrajectories a = ReadTrc(data + "/trc/Anto.trc");
  EXPECT_EQ(a.num_markers(), 34);
  EXPECT_EQ(a.num_frames, 128);
  EXPECT_DOUBLE_EQ(a.fps, 100.0);
  EXPECT_NEAR(a.at(0, 0).x(), -0.20079666, 1e-12);
  TrcReadInfo info;
  const MarkerTrajectories g = ParseTrc(ReadFile(data + "/trc/Gait.trc"), "Gait.trc", &info);
  EXPECT_EQ(g.num_frames, 487);
  EXPECT_EQ(g.labels[0], "R.Shoulder");
  EXPECT_FALSE(info.warnings.empty());  // its header under-counts names and columns
  EXPECT_NEAR(g.at(0, 66).x(), 4.01205127, 1e-12);  // row 1's first value, column 201
}

TEST(Trc, RoundTripIsLosslessToPrintPrecision) {
  const MarkerTrajectories m = SyntheticTrc();
  const MarkerTrajectories r = ParseTrc(TrcToString(m, "x.trc"), "x.trc");
  EXPECT_EQ(r.labels, m.labels);
  EXPECT_LE(MaxDiff(m, r), kPrinted5);
  // And a file read, written and read again gives the very same numbers.
  MOCAP_REQUIRE_SHARED_DATA(data);
  for (const char* n : {"/trc/Anto.trc", "/trc/Gait.trc"}) {
    const MarkerTrajectories a = ReadTrc(data + n);
    const MarkerTrajectories b = ParseTrc(TrcToString(a, "rt.trc"), "rt.trc");
    EXPECT_LE(MaxDiff(a, b), 1e-12) << n;
  }
}

TEST(Trc, WriterEmitsWhatOpenSimReads) {
  const std::string t = TrcToString(SyntheticTrc(), "x.trc");
  EXPECT_EQ(t.rfind("PathFileType\t4\t(X/Y/Z)\tx.trc\n", 0), 0u);
  EXPECT_NE(t.find("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"),
            std::string::npos);
  EXPECT_NE(t.find("\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3\n"), std::string::npos);
}

void ExpectLine(const std::string& text, const std::string& where) {
  try {
    (void)ParseTrc(text, "bad.trc");
    FAIL() << "no error, expected " << where;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
  }
}

TEST(Trc, BadInputNamesTheLine) {
  const std::string h =
      "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
      "OrigDataStartFrame\tOrigNumFrames\n100\t100\t2\t1\tmm\t100\t1\t2\nFrame#\tTime\tA\t\t\n\t\tX1\tY1\tZ1\n\n";
  ExpectLine(h + "1\t0\t1\t2\t3\n2\t0.01\t1\tnan\t3\n", "bad.trc:8:");  // one NaN: a partial sample
  ExpectLine(h + "1\t0\t1\t2\t3\n2\t0.01\t1\tinf\t3\n", "bad.trc:8:");
  // A marker missing as three NaN (as OpenSim writes it) is a gap, as three empty cells.
  const MarkerTrajectories gap = ParseTrc(h + "1\t0\t1\t2\t3\n2\t0.01\tNaN\tNaN\tNaN\n", "nan.trc");
  EXPECT_TRUE(gap.valid(0, 0));
  EXPECT_FALSE(gap.valid(1, 0));
  ExpectLine(h + "1\t0\t1\t2\t3\n2\t0.01\t1\t\t3\n", "bad.trc:8:");  // partial sample
  ExpectLine(h + "1\t0\t1\t2\t3\n", "NumFrames says 2");
  ExpectLine(h + "1\t0\t1\t2\t3\n2\t0\t1\t2\t3\n3\t0\t1\t2\t3\n", "bad.trc:9:");
  std::string big = h;
  big.replace(big.find("100\t100\t2"), 9, "100\t100\t999999999");
  ExpectLine(big, "bad.trc:3:");
  std::string units = h;
  units.replace(units.find("\tmm\t"), 4, "\tfurlong\t");
  ExpectLine(units + "1\t0\t1\t2\t3\n2\t0.01\t1\t2\t3\n", "bad.trc:3:");
}

TEST(MarkersCsv, RoundTripAndLayout) {
  const MarkerTrajectories m = SyntheticTrc();
  const std::string t = MarkersCsvToString(m);
  EXPECT_EQ(t.substr(0, t.find('\n')),
            "frame,time_s,Male:LFWT_x_mm,Male:LFWT_y_mm,Male:LFWT_z_mm,RFWT_x_mm,RFWT_y_mm,RFWT_z_mm,"
            "with space_x_mm,with space_y_mm,with space_z_mm");
  const MarkerTrajectories r = ParseMarkersCsv(t, "x.csv");
  EXPECT_EQ(r.labels, m.labels);
  EXPECT_DOUBLE_EQ(r.fps, 100.0);
  EXPECT_LE(MaxDiff(m, r), kPrinted5);
  EXPECT_THROW(ParseMarkersCsv(t + "50,0.5,1,2,3,,,\n", "x.csv"), Error);  // wrong cell count
  try {
    (void)ParseMarkersCsv("frame,time_s,A_x_mm,A_y_mm,A_z_mm\n0,0,1,2,inf\n", "bad.csv");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.csv:2:"), std::string::npos) << e.what();
  }
}

TEST(Resample, MarkersKeepTheirPathAndGaps) {
  const MarkerTrajectories m = SyntheticTrc();
  const MarkerTrajectories up = ResampleMarkers(m, 200);
  EXPECT_EQ(up.num_frames, 99);
  EXPECT_DOUBLE_EQ(up.fps, 200);
  // Linear paths stay exact; frames between two samples next to a gap are gaps.
  EXPECT_NEAR(up.at(3, 0).x(), 0.123456789 * 1.5, 1e-12);
  EXPECT_FALSE(up.valid(21, 1));
  EXPECT_TRUE(up.valid(40, 1));
}

TEST(Resample, MotionSlerpsRotations) {
  Skeleton s;
  Joint j;
  j.name = "r";
  j.channels = {Channel::kXpos, Channel::kZrot, Channel::kXrot, Channel::kYrot};
  s.Add(j);
  s.Finalize();
  Motion m;
  m.frame_time = 0.1;
  m.Resize(2, 4);
  // Two rotations about one oblique axis: the halfway pose is half the angle about it.
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 3).normalized();
  for (int f = 0; f < 2; ++f) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(f ? 2.0 : 0.4, axis).toRotationMatrix();
    const Eigen::Vector3d e = MatrixToEuler(R, EulerOrder::kZXY);
    m.frame(f)[0] = f;
    for (int i = 0; i < 3; ++i) m.frame(f)[1 + i] = e[i];
  }
  const Motion o = ResampleMotion(s, m, 20);
  ASSERT_EQ(o.num_frames, 3);
  EXPECT_NEAR(o.frame(1)[0], 0.5, 1e-12);
  const Eigen::Matrix3d mid = s.LocalRotation(0, o.frame(1));
  EXPECT_LE(RotationAngle(mid, Eigen::AngleAxisd(1.2, axis).toRotationMatrix()), 1e-12);
}

}  // namespace
}  // namespace mocap
