// BVH reader/writer: odd but valid files, re-expression in other rotation orders,
// round trips, hostile input.
#include <gtest/gtest.h>

#include <map>
#include <sstream>

#include "core/error.h"
#include "formats/bvh.h"
#include "test_util.h"

namespace mocap {
namespace {

constexpr double kSamePosition = 1e-9;   // metres: exact re-expression, doubles only
constexpr double kPrintedPosition = 1e-6;  // metres: after printing 8 significant digits

std::map<std::string, Eigen::Vector3d> WorldPositions(const BvhFile& f, int frame) {
  std::vector<Eigen::Isometry3d> w;
  f.skeleton.ForwardKinematics(f.motion.frame(frame), &w);
  std::map<std::string, Eigen::Vector3d> out;
  for (size_t j = 0; j < w.size(); ++j) out[f.skeleton.joints[j].name] = w[j].translation();
  return out;
}
double MaxBvhDiff(const BvhFile& a, const BvhFile& b) {
  double d = 0;
  for (int f = 0; f < a.motion.num_frames; ++f) {
    auto pa = WorldPositions(a, f), pb = WorldPositions(b, f);
    for (auto& [n, p] : pa) {
      EXPECT_TRUE(pb.count(n)) << n;
      if (pb.count(n)) d = std::max(d, (p - pb[n]).norm());
    }
  }
  return d;
}

// Mixed orders per joint, 0/3/6 channels, positions between rotations, names with
// spaces, tabs and spaces, CRLF, ".0083333", exponents, "+" signs.
const char* kOdd =
    "HIERARCHY\r\n"
    "ROOT Hips\r\n{\r\n\tOFFSET 1 2 3\r\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\r\n"
    "\tJOINT Left Up Leg\r\n\t{\r\n    OFFSET 10 -5 0.5\r\n\t\tCHANNELS 3 Zrotation Yrotation Xrotation\r\n"
    "\t\tEnd Site\r\n\t\t{\r\n\t\t\tOFFSET 0 -40 0\r\n\t\t}\r\n\t}\r\n"
    "\tJOINT Spine\r\n\t{\r\n\t\tOFFSET 0 10 0\r\n\t\tCHANNELS 0\r\n"
    "\t\tJOINT Neck\r\n\t\t{\r\n\t\t\tOFFSET 0 1e1 0\r\n"
    "\t\t\tCHANNELS 6 Zrotation Xposition Xrotation Yposition Yrotation Zposition\r\n"
    "\t\t\tEnd Site\r\n\t\t\t{\r\n\t\t\t\tOFFSET 0 5 0\r\n\t\t\t}\r\n\t\t}\r\n\t}\r\n}\r\n"
    "MOTION\r\nFrames: 3\r\nFrame Time: .0083333\r\n"
    "1 2 3 10 20 30 -5 6.5e-1 7 1 2 3 4 5 6\r\n"
    "1.5 2 3 10 20 30 -5 6.5E-1 7 1 2 3 4 5 6\r\n"
    "+2 2 3 100 -20 190 -5 0.65 7 1 2 3 4 5 6\r\n";

TEST(Bvh, ReadsOddButValidFiles) {
  const BvhFile f = ParseBvh(kOdd, "odd.bvh");
  ASSERT_EQ(f.skeleton.num_joints(), 6);
  EXPECT_EQ(f.skeleton.joints[1].name, "Left Up Leg");
  EXPECT_EQ(f.skeleton.num_channels(), 15);
  EXPECT_EQ(f.motion.num_frames, 3);
  EXPECT_DOUBLE_EQ(f.motion.frame_time, 0.0083333);
  // Y-up centimetres: file (x, y, z) = world (X, Z, -Y) in metres.
  EXPECT_NEAR(f.skeleton.joints[0].offset.x(), 0.01, 1e-15);
  EXPECT_NEAR(f.skeleton.joints[0].offset.y(), -0.03, 1e-15);
  EXPECT_NEAR(f.skeleton.joints[0].offset.z(), 0.02, 1e-15);
  EXPECT_NEAR(f.motion.frame(1)[6 + 1], Deg2Rad(0.65), 1e-15);  // "6.5E-1" on Left Up Leg
  // Z up, file units: the same numbers as written.
  BvhOptions raw;
  raw.up = 'Z';
  raw.file_units_per_metre = 1;
  const BvhFile r = ParseBvh(kOdd, "odd.bvh", raw);
  EXPECT_DOUBLE_EQ(r.motion.frame(2)[0], 2.0);
  EXPECT_EQ(r.skeleton.joints[4].channels[1], Channel::kXpos);
}

TEST(Bvh, WritingInEveryOrderKeepsWorldPositions) {
  const BvhFile f = ParseBvh(kOdd, "odd.bvh");
  for (int o = 0; o < 6; ++o) {
    SCOPED_TRACE(EulerOrderName(EulerOrder(o)));
    BvhWriteOptions w;
    w.order = EulerOrder(o);
    w.precision = 17;
    const std::string text = BvhToString(f.skeleton, f.motion, w);
    const BvhFile g = ParseBvh(text, "out.bvh");
    EXPECT_LE(MaxBvhDiff(f, g), kSamePosition);
    // The order names the file's channel letters (this file is Y up).
    std::istringstream in(text);
    std::string line;
    int joints_with_rotations = 0;
    while (std::getline(in, line)) {
      if (line.find("CHANNELS") == std::string::npos) continue;
      std::string rots;
      for (size_t at = line.find("rotation"); at != std::string::npos; at = line.find("rotation", at + 1))
        rots += line[at - 1];
      if (rots.empty()) continue;
      ++joints_with_rotations;
      EXPECT_EQ(rots, EulerOrderName(EulerOrder(o))) << line;
    }
    EXPECT_GT(joints_with_rotations, 0);
  }
}

TEST(Bvh, WriterDoesNotNeedDepthFirstOrder) {
  // root, A, B, A's child: parents first but not depth first.
  Skeleton s;
  auto add = [&](const char* n, int p, Eigen::Vector3d off, std::vector<Channel> ch) {
    Joint j;
    j.name = n;
    j.parent = p;
    j.offset = off;
    j.channels = ch;
    return s.Add(j);
  };
  const std::vector<Channel> zxy = {Channel::kZrot, Channel::kXrot, Channel::kYrot};
  add("root", -1, {0, 0, 1}, {Channel::kXpos, Channel::kYpos, Channel::kZpos, Channel::kZrot, Channel::kXrot, Channel::kYrot});
  add("A", 0, {0.1, 0, 0}, zxy);
  add("B", 0, {-0.1, 0, 0}, zxy);
  add("A2", 1, {0, 0, -0.4}, zxy);
  s.Finalize();
  Motion m;
  m.Resize(2, s.num_channels());
  for (size_t i = 0; i < m.values.size(); ++i) m.values[i] = 0.1 * double(i % 7) - 0.2;
  const BvhFile g = ParseBvh(BvhToString(s, m), "x.bvh");
  const BvhFile f{s, m};
  EXPECT_LE(MaxBvhDiff(f, g), kPrintedPosition);
  EXPECT_EQ(g.skeleton.joints[1].name, "A");
  EXPECT_EQ(g.skeleton.joints[2].name, "A2");
}

TEST(Bvh, CmuFilesReadAndRoundTrip) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const BvhFile f = ReadBvh(data + "/cmu/01_01.bvh");
  EXPECT_EQ(f.skeleton.num_joints(), 38);
  EXPECT_EQ(f.skeleton.num_channels(), 96);
  EXPECT_EQ(f.motion.num_frames, 2752);
  EXPECT_DOUBLE_EQ(f.motion.frame_time, 0.0083333);
  const BvhFile g = ParseBvh(BvhToString(f.skeleton, f.motion), "rt.bvh");
  // Lossless to print precision: the file's 4-decimal values come back exactly.
  ASSERT_EQ(g.motion.values.size(), f.motion.values.size());
  double d = 0;
  for (size_t i = 0; i < f.motion.values.size(); ++i) d = std::max(d, std::abs(f.motion.values[i] - g.motion.values[i]));
  EXPECT_LE(d, 1e-12);
  const BvhFile s = ReadBvh(data + "/cmu/sinusoidal.bvh");
  EXPECT_GT(s.motion.num_frames, 0);
}

void ExpectBvhLineError(const std::string& text, const std::string& where) {
  try {
    (void)ParseBvh(text, "bad.bvh");
    FAIL() << "no error, expected " << where;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
  }
}

TEST(Bvh, BadInputNamesTheLine) {
  const std::string head =
      "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n";
  ExpectBvhLineError(head + "MOTION\nFrames: 2\nFrame Time: 0.1\n1.00000 2.00000 3.00000\n", "bad.bvh:14:");  // truncated
  ExpectBvhLineError(head + "MOTION\nFrames: 1\nFrame Time: 0.1\n1 2 3 4\n", "bad.bvh:14:");     // too many
  ExpectBvhLineError(head + "MOTION\nFrames: 1\nFrame Time: 0.1\n1 nan 3\n", "bad.bvh:14:");     // NaN
  ExpectBvhLineError(head + "MOTION\nFrames: 1\nFrame Time: 0.1\n1 inf 3\n", "bad.bvh:14:");     // inf
  ExpectBvhLineError(head + "MOTION\nFrames: 99999999\nFrame Time: 0.1\n1 2 3\n", "bad.bvh:12:");  // absurd
  ExpectBvhLineError(head + "MOTION\nFrames: 1\nFrame Time: -1\n1 2 3\n", "bad.bvh:13:");
  ExpectBvhLineError("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Wrotation\n}\n", "bad.bvh:5:");
  ExpectBvhLineError("HIERARCHY\nROOT a\n{\nOFFSET 0 0\n", "bad.bvh:4:");
  ExpectBvhLineError("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 7 Xrotation\n", "bad.bvh:5:");
  ExpectBvhLineError("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n", "bad.bvh:4:");  // ends inside a joint
  ExpectBvhLineError(std::string("HIERARCHY\n") + std::string(5000, '{'), "bad.bvh:");
}

}  // namespace
}  // namespace mocap
