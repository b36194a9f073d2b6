// C3D reader/writer: conformance on the public samples, round trips, hostile input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "core/error.h"
#include "core/fileio.h"
#include "formats/c3d.h"
#include "test_util.h"

namespace mocap {
namespace {

constexpr double kFloatMetres = 1e-9;     // same float data read through other byte orders
constexpr double kFloatRoundTrip = 1e-12;  // float mm -> metres -> float mm: exact
constexpr double kFloatStorage = 2.5e-7;   // a double below 4.096 m stored as float mm: half an ulp

double MaxPointDiff(const MarkerTrajectories& a, const MarkerTrajectories& b, bool* same_gaps) {
  double d = 0;
  *same_gaps = a.points.size() == b.points.size();
  for (size_t i = 0; *same_gaps && i < a.points.size(); ++i) {
    const bool ga = std::isnan(a.points[i].x()), gb = std::isnan(b.points[i].x());
    if (ga != gb) *same_gaps = false;
    if (!ga && !gb) d = std::max(d, (a.points[i] - b.points[i]).cwiseAbs().maxCoeff());
  }
  return d;
}

TEST(C3d, EveryPublicSampleReads) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(data + "/c3d")) {
    std::string ext = e.path().extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(c));
    if (ext != ".c3d") continue;
    SCOPED_TRACE(e.path().string());
    const C3dFile f = ReadC3dFile(e.path().string());
    EXPECT_GT(f.markers.num_markers(), 0);
    EXPECT_GT(f.markers.num_frames, 0);
    ++n;
  }
  EXPECT_EQ(n, 16);
}

TEST(C3d, Eb015AllSixVariantsAgree) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const C3dFile ref = ReadC3dFile(data + "/c3d/Eb015pr.c3d");
  EXPECT_EQ(ref.markers.num_markers(), 26);
  EXPECT_EQ(ref.markers.num_frames, 450);
  EXPECT_DOUBLE_EQ(ref.markers.fps, 50.0);
  const double scale_m = std::abs(ref.point_scale) * 1e-3;
  for (const char* v : {"pi", "si", "sr", "vi", "vr"}) {
    SCOPED_TRACE(v);
    const C3dFile f = ReadC3dFile(data + "/c3d/Eb015" + v + ".c3d");
    EXPECT_EQ(f.markers.labels, ref.markers.labels);
    bool same_gaps;
    const double d = MaxPointDiff(f.markers, ref.markers, &same_gaps);
    EXPECT_TRUE(same_gaps);
    // Integer files hold round(value / scale): within half a scale step of the floats.
    const double tol = f.float_data ? kFloatMetres : 0.5 * scale_m + kFloatMetres;
    EXPECT_LE(d, tol);
    EXPECT_EQ(f.markers.residual, ref.markers.residual);
    EXPECT_EQ(f.markers.cameras, ref.markers.cameras);
    ASSERT_EQ(f.analog.values.size(), ref.analog.values.size());
    double ad = 0;
    for (size_t i = 0; i < f.analog.values.size(); ++i)
      ad = std::max(ad, std::abs(f.analog.values[i] - ref.analog.values[i]));
    EXPECT_LE(ad, 1e-3);  // analog counts times scales: equal to float precision
  }
}

TEST(C3d, Sample02VariantsAgree) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const C3dFile ref = ReadC3dFile(data + "/c3d/sample02-pc_real.c3d");
  const double scale_m = std::abs(ref.point_scale) * 1e-3;
  for (const char* v : {"sample02-DEC_INT.C3D", "sample02-Dec_real.c3d", "sample02-pc_int.c3d",
                        "sample02-sgi_int.c3d", "sample02-sgi_real.c3d"}) {
    SCOPED_TRACE(v);
    const C3dFile f = ReadC3dFile(data + "/c3d/" + v);
    bool same_gaps;
    const double d = MaxPointDiff(f.markers, ref.markers, &same_gaps);
    EXPECT_TRUE(same_gaps);
    // These integer files were truncated rather than rounded: within one scale step.
    EXPECT_LE(d, f.float_data ? kFloatMetres : scale_m + kFloatMetres);
  }
}

TEST(C3d, ViconFactsFromTheSourceList) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const C3dFile f = ReadC3dFile(data + "/c3d/Vicon.c3d");
  const MarkerTrajectories& m = f.markers;
  EXPECT_EQ(m.num_markers(), 51);
  EXPECT_EQ(m.num_frames, 580);
  EXPECT_DOUBLE_EQ(m.fps, 100.0);
  EXPECT_DOUBLE_EQ(f.point_scale, -0.01f);
  EXPECT_GT(f.analog.num_channels(), 0);
  int gaps = 0, markers_with_gaps = 0, longest = 0;
  for (int k = 0; k < m.num_markers(); ++k) {
    int run = 0, g = 0;
    for (int fr = 0; fr < m.num_frames; ++fr) {
      if (!m.valid(fr, k)) {
        if (run++ == 0) ++g;
        longest = std::max(longest, run);
        EXPECT_EQ(m.residual[m.index(fr, k)], -1.0f);
      } else {
        run = 0;
      }
    }
    gaps += g;
    markers_with_gaps += g > 0;
  }
  EXPECT_EQ(gaps, 34);
  EXPECT_EQ(markers_with_gaps, 13);
  EXPECT_EQ(longest, 71);
  for (const std::string& l : m.labels) EXPECT_NE(l.find(':'), std::string::npos) << l;
}

TEST(C3d, CmuFileMatchesTheBuiltInMarkerSet) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const MarkerTrajectories m = ReadC3d(data + "/c3d/cmu-85_02.c3d");
  EXPECT_EQ(m.num_markers(), 41);
  EXPECT_EQ(m.num_frames, 810);
  EXPECT_DOUBLE_EQ(m.fps, 120.0);
  for (const char* l : {"LFWT", "RFWT", "LBWT", "RBWT", "C7", "T10", "LFIN", "RFIN"})
    EXPECT_GE(m.Find(l), 0) << l;
  for (size_t i = 0; i < m.points.size(); ++i) ASSERT_FALSE(std::isnan(m.points[i].x()));
}

TEST(C3d, OptotrakHeaderClaimsMoreFramesThanStored) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const C3dFile f = ReadC3dFile(data + "/c3d/Optotrak.c3d");
  EXPECT_EQ(f.header_frames, 1149);
  EXPECT_EQ(f.markers.num_frames, 29);
  EXPECT_FALSE(f.warnings.empty());
}

TEST(C3d, RoundTripOfEverySampleIsLossless) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  testing::TempDir tmp("c3d-rt");
  for (const char* name : {"Vicon.c3d", "BTS.c3d", "Eb015pi.c3d", "Eb015vr.c3d", "Eb015sr.c3d", "cmu-85_02.c3d",
                           "Optotrak.c3d"}) {
    SCOPED_TRACE(name);
    const C3dFile a = ReadC3dFile(data + "/c3d/" + name);
    WriteC3dFile(tmp / "out.c3d", a);
    const C3dFile b = ReadC3dFile(tmp / "out.c3d");
    EXPECT_EQ(b.processor, "Intel");
    EXPECT_TRUE(b.float_data);
    EXPECT_EQ(b.markers.labels, a.markers.labels);
    EXPECT_EQ(b.descriptions, a.descriptions);
    EXPECT_DOUBLE_EQ(b.markers.fps, a.markers.fps);
    bool same_gaps;
    // Float sources come back bit for bit; integer ones once stored as float.
    EXPECT_LE(MaxPointDiff(a.markers, b.markers, &same_gaps), a.float_data ? kFloatRoundTrip : kFloatStorage);
    EXPECT_TRUE(same_gaps);
    EXPECT_EQ(b.markers.residual, a.markers.residual);
    EXPECT_EQ(b.markers.cameras, a.markers.cameras);
    EXPECT_EQ(b.analog.labels, a.analog.labels);
    EXPECT_EQ(b.analog.units, a.analog.units);
    ASSERT_EQ(b.analog.values.size(), a.analog.values.size());
    for (size_t i = 0; i < a.analog.values.size(); ++i)
      ASSERT_NEAR(b.analog.values[i], a.analog.values[i], 1e-6 * (1 + std::abs(a.analog.values[i])));
    // Every parameter the writer does not make itself comes through with its values
    // (force plates, events, subjects; DEC and MIPS values re-encoded for Intel).
    EXPECT_GE(b.other_parameters.size(), a.other_parameters.size());  // + POINT's screen axes
    for (const C3dGroup& g : a.other_parameters)
      for (const C3dParameter& p : g.parameters) {
        const std::string key = g.name + ":" + p.name;
        ASSERT_TRUE(b.parameters.count(key)) << key;
        EXPECT_EQ(b.parameters.at(key), a.parameters.at(key)) << key;
      }
    // A second trip is bit-exact.
    WriteC3dFile(tmp / "out2.c3d", b);
    EXPECT_EQ(ReadFile(tmp / "out.c3d"), ReadFile(tmp / "out2.c3d"));
  }
  // The Vicon file's force plates, events and subject survive by name.
  const C3dFile v = ReadC3dFile(tmp / "out.c3d");
  const C3dFile vicon = ReadC3dFile(data + "/c3d/Vicon.c3d");
  for (const char* key : {"FORCE_PLATFORM:CORNERS", "FORCE_PLATFORM:CHANNEL", "EVENT:TIMES", "EVENT:LABELS",
                          "SUBJECTS:NAMES"}) {
    ASSERT_TRUE(vicon.parameters.count(key)) << key;
    EXPECT_EQ(ParseC3d(C3dToBytes(vicon.markers, [&] {
                         C3dWriteOptions o;
                         o.other_parameters = &vicon.other_parameters;
                         o.analog = &vicon.analog;
                         return o;
                       }()),
                       "x")
                  .parameters.at(key),
              vicon.parameters.at(key))
        << key;
  }
  EXPECT_FALSE(v.other_parameters.empty());
}

TEST(C3d, OtherParametersRoundTripWithTheirDescriptions) {
  MarkerTrajectories m;
  m.fps = 100;
  m.Resize(2, {"A"});
  m.at(0, 0) = Eigen::Vector3d(0.1, 0.2, 0.3);
  C3dGroup plates{"FORCE_PLATFORM", "Force platforms", {}};
  C3dParameter used{"USED", "Number of plates", 2, {}, std::string("\x02\x00", 2)};
  C3dParameter corners{"CORNERS", "Corner positions", 4, {3, 4, 1}, std::string(48, '\0')};
  for (int i = 0; i < 12; ++i) {
    const float f = 100.5f * i;
    std::memcpy(corners.data.data() + 4 * i, &f, 4);
  }
  plates.parameters = {used, corners};
  C3dGroup point{"POINT", "", {{"X_SCREEN", "", -1, {2}, "+Y"}}};
  const std::vector<C3dGroup> others = {point, plates};
  C3dWriteOptions o;
  o.other_parameters = &others;
  const C3dFile f = ParseC3d(C3dToBytes(m, o), "mem.c3d");
  EXPECT_EQ(f.parameters.at("POINT:X_SCREEN"), "+Y");  // the carried axis, not the writer's own
  EXPECT_EQ(f.parameters.at("FORCE_PLATFORM:USED"), "2");
  EXPECT_EQ(f.parameters.at("FORCE_PLATFORM:CORNERS").substr(0, 17), "0, 100.5, 201, 30");
  ASSERT_EQ(f.other_parameters.size(), 2u);
  EXPECT_EQ(f.other_parameters[1].name, "FORCE_PLATFORM");
  EXPECT_EQ(f.other_parameters[1].description, "Force platforms");
  EXPECT_EQ(f.other_parameters[1].parameters[1].description, "Corner positions");
  EXPECT_EQ(f.other_parameters[1].parameters[1].dims, (std::vector<int>{3, 4, 1}));
  EXPECT_EQ(f.other_parameters[1].parameters[1].data, corners.data);
}

MarkerTrajectories Synthetic(int frames, int markers) {
  MarkerTrajectories m;
  m.fps = 240;
  std::vector<std::string> names;
  for (int k = 0; k < markers; ++k) names.push_back("M" + std::to_string(k));
  m.Resize(frames, names);
  for (int f = 0; f < frames; ++f)
    for (int k = 0; k < markers; ++k) {
      if ((f + k) % 7 == 3) continue;  // gaps
      m.at(f, k) = Eigen::Vector3d(0.001 * f, -0.5 + k, 1.25 + 1e-4 * (f % 13));
      m.residual[m.index(f, k)] = (f % 5 == 0) ? 0.0f : 0.25f + 0.01f * (f % 10);
      m.cameras[m.index(f, k)] = uint32_t((f + k) % 128);
    }
  return m;
}

TEST(C3d, BeyondThe65535FrameHeaderLimit) {
  const MarkerTrajectories m = Synthetic(70001, 2);
  const std::string bytes = C3dToBytes(m);
  const C3dFile f = ParseC3d(bytes, "long.c3d");
  EXPECT_EQ(f.markers.num_frames, 70001);
  bool same_gaps;
  EXPECT_LE(MaxPointDiff(m, f.markers, &same_gaps), kFloatStorage);
  EXPECT_TRUE(same_gaps);
  EXPECT_EQ(f.markers.cameras, m.cameras);
  // Residuals are stored in steps of |POINT:SCALE|.
  for (size_t i = 0; i < m.residual.size(); ++i)
    if (m.residual[i] > 0) ASSERT_NEAR(f.markers.residual[i], m.residual[i], 0.5 * std::abs(f.point_scale) + 1e-6);
    else ASSERT_EQ(f.markers.residual[i], m.residual[i]);
}

TEST(C3d, ManyMarkersUseLabels2) {
  const MarkerTrajectories m = Synthetic(3, 300);
  const C3dFile f = ParseC3d(C3dToBytes(m), "many.c3d");
  EXPECT_EQ(f.markers.labels, m.labels);
}

void ExpectByteError(const std::string& bytes, const std::string& what) {
  try {
    (void)ParseC3d(bytes, "bad.c3d");
    FAIL() << "no error for " << what;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.c3d: byte "), std::string::npos) << e.what();
  }
}

// Offset of the values of parameter NAME of group GROUP_ID (as this suite writes it).
size_t ParamData(const std::string& b, int group_id, const std::string& name) {
  const std::string key = std::string(1, char(name.size())) + char(group_id) + name;
  const size_t at = b.find(key, 512);
  if (at == std::string::npos) return 0;
  const size_t q = at + key.size();           // next-record offset (2), type, ndims
  return q + 4 + static_cast<unsigned char>(b[q + 3]);
}

void Put16(std::string* b, size_t at, int v) {
  (*b)[at] = char(v & 0xff);
  (*b)[at + 1] = char((v >> 8) & 0xff);
}

TEST(C3d, PaddingOfTheLastBlockIsNoFrame) {
  // 6 frames of 3 markers, float: 96 bytes a frame, so the last block holds 5 frames'
  // worth of zero padding. Header and POINT:FRAMES both claiming 100 frames (a take cut
  // short): the 6 stored frames, never padding read as markers at the origin.
  const MarkerTrajectories m = Synthetic(6, 3);
  std::string b = C3dToBytes(m);
  ASSERT_EQ(b.size() % 512, 0u);
  Put16(&b, 8, 100);
  const size_t frames_at = ParamData(b, 1, "FRAMES");
  ASSERT_GT(frames_at, 0u);
  Put16(&b, frames_at, 100);
  C3dFile f = ParseC3d(b, "cut.c3d");
  EXPECT_EQ(f.markers.num_frames, 6);
  ASSERT_FALSE(f.warnings.empty());
  EXPECT_NE(f.warnings[0].find("zero padding"), std::string::npos) << f.warnings[0];
  // POINT:FRAMES alone claiming 100 while the header's 6 are stored: the header's.
  b = C3dToBytes(m);
  Put16(&b, frames_at, 100);
  f = ParseC3d(b, "frames.c3d");
  EXPECT_EQ(f.markers.num_frames, 6);
  bool same_gaps;
  EXPECT_LE(MaxPointDiff(m, f.markers, &same_gaps), kFloatStorage);
  EXPECT_TRUE(same_gaps);
}

TEST(C3d, DataStartAmongTheParametersIsRefused) {
  const MarkerTrajectories m = Synthetic(6, 3);
  const std::string good = C3dToBytes(m);
  const int param_block = static_cast<unsigned char>(good[0]);
  // The header's data start at the parameter block: POINT:DATA_START stands in, said.
  std::string b = good;
  Put16(&b, 16, param_block);
  const C3dFile f = ParseC3d(b, "hdr.c3d");
  EXPECT_EQ(f.markers.num_frames, 6);
  ASSERT_FALSE(f.warnings.empty());
  EXPECT_NE(f.warnings[0].find("among the parameters"), std::string::npos) << f.warnings[0];
  // ... and with POINT:DATA_START there too: an error at the header's word.
  const size_t ds = ParamData(b, 1, "DATA_START");
  ASSERT_GT(ds, 0u);
  Put16(&b, ds, param_block);
  ExpectByteError(b, "data start among the parameters");
}

TEST(C3d, FirstFrameFromTrialBeyondSixteenBits) {
  // First frame 70000: the header's word holds its low 16 bits (4464), TRIAL the whole.
  const MarkerTrajectories m = Synthetic(4, 2);
  C3dWriteOptions o;
  o.first_frame = 70000;
  std::string b = C3dToBytes(m, o);
  EXPECT_EQ(ParseC3d(b, "big.c3d").first_frame, 70000);
  Put16(&b, 6, 70000 & 0xffff);
  C3dFile f = ParseC3d(b, "wrapped.c3d");
  EXPECT_EQ(f.first_frame, 70000);
  EXPECT_TRUE(f.warnings.empty());
  // A header of 1 against TRIAL's 70000: TRIAL's, noted.
  Put16(&b, 6, 1);
  f = ParseC3d(b, "disagree.c3d");
  EXPECT_EQ(f.first_frame, 70000);
  ASSERT_FALSE(f.warnings.empty());
  EXPECT_NE(f.warnings[0].find("ACTUAL_START_FIELD"), std::string::npos);
}

TEST(C3d, NonFiniteAnalogScaleIsAnError) {
  const MarkerTrajectories m = Synthetic(4, 2);
  C3dAnalog a;
  a.samples_per_frame = 2;
  a.rate = 2 * m.fps;
  a.labels = {"F1"};
  a.values.assign(8, 0.5);
  C3dWriteOptions o;
  o.analog = &a;
  std::string b = C3dToBytes(m, o);
  ASSERT_EQ(ParseC3d(b, "analog.c3d").analog.num_channels(), 1);
  const size_t at = ParamData(b, 2, "SCALE");
  ASSERT_GT(at, 0u);
  const float nan = std::nanf("");
  std::memcpy(&b[at], &nan, 4);
  ExpectByteError(b, "NaN analog scale");
}

TEST(C3d, RepeatedLabelsAreSaid) {
  MarkerTrajectories m = Synthetic(3, 3);
  m.labels = {"LFWT", "RFWT", "LFWT"};
  const C3dFile f = ParseC3d(C3dToBytes(m), "twice.c3d");
  ASSERT_EQ(f.warnings.size(), 1u);
  EXPECT_NE(f.warnings[0].find("LFWT (columns 1 and 3)"), std::string::npos) << f.warnings[0];
  EXPECT_EQ(f.markers.Find("LFWT"), 0);
}

TEST(C3d, AbsurdParameterDimensionsAreRefused) {
  // A character parameter claiming 255 dimensions of 255 each must not be expanded.
  std::string b = C3dToBytes(Synthetic(2, 1));
  const size_t at = b.find("X_SCREEN");
  ASSERT_NE(at, std::string::npos);
  const size_t rec = at + 8 + 2;  // after the name and the next-record offset: type, ndims
  b[rec + 1] = char(255);
  for (int d = 0; d < 64; ++d) b[rec + 2 + d] = char(255);
  ExpectByteError(b, "dimensions");
}

TEST(C3d, HostileInputGivesByteOffsetErrors) {
  const std::string good = C3dToBytes(Synthetic(20, 3));
  ExpectByteError(good.substr(0, 300), "short header");
  std::string b = good;
  b[0] = char(200);  // parameter pointer past the end
  ExpectByteError(b, "parameter pointer");
  b = good;
  b[512 + 3] = 99;  // processor type
  ExpectByteError(b, "processor");
  b = good;
  b[16] = char(0xff), b[17] = char(0x7f);  // data start far away
  ExpectByteError(b, "data start");
  // Truncated data: fewer frames, never a read past the end.
  const C3dFile t = ParseC3d(good.substr(0, good.size() - 512), "cut.c3d");
  EXPECT_LT(t.markers.num_frames, 20);
  // A huge frame count claim is bounded by the file size.
  b = good;
  b[8] = char(0xff), b[9] = char(0xff);
  EXPECT_LE(ParseC3d(b, "claim.c3d").markers.num_frames, 20);
  // Every single-byte corruption of the header and parameters: an Error or a valid read.
  for (size_t i = 0; i < 1024; ++i) {
    std::string c = good;
    c[i] = static_cast<char>(c[i] ^ 0xa5);
    try {
      (void)ParseC3d(c, "flip.c3d");
    } catch (const Error&) {
    }
  }
}

}  // namespace
}  // namespace mocap
