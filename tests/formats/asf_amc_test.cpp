// ASF/AMC: the Acclaim conventions on hand-checked cases, conformance with the CMU
// files, exact conversion to BVH and back, hostile input.
#include <gtest/gtest.h>

#include <map>

#include "core/error.h"
#include "formats/asf_amc.h"
#include "formats/bvh.h"
#include "formats/convert.h"
#include "test_util.h"

namespace mocap {
namespace {

constexpr double kExact = 1e-12;           // file units, doubles only
constexpr double kConformance = 1e-3;      // file units: the requirement for CMU -> BVH
constexpr double kThirdPartyAgree = 1e-4;  // file units: 01_01.bvh on legs and lower spine
constexpr double kAsfPrinted = 1e-9;       // metres: ASF directions and lengths carry 10 digits
constexpr double kResampledOnFrameRad = 1e-9;  // a value re-solved for its bone's dofs, 8 digits printed

const char* kTiny =
    ":version 1.10\n:name tiny\n:units\n  mass 1.0\n  length 1\n  angle deg\n"
    ":root\n  order TX TY TZ RX RY RZ\n  axis XYZ\n  position 0 0 0\n  orientation 0 0 0\n"
    ":bonedata\n  begin\n    id 1\n    name arm\n    direction 1 0 0\n    length 2\n"
    "    axis 0 0 90 XYZ\n    dof rx\n    limits (-inf inf)\n  end\n"
    "  begin\n    id 2\n    name hand\n    direction 0 0 1\n    length 1\n    axis 0 0 0 XYZ\n  end\n"
    ":hierarchy\n  begin\n    root arm\n    arm hand\n  end\n";

TEST(AsfAmc, AcclaimConventionOnAHandCheckedCase) {
  const AsfSkeleton a = ParseAsf(kTiny, "tiny.asf");
  ASSERT_EQ(a.bones.size(), 2u);
  const AmcMotion m = ParseAmc(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\narm 90\nhand\n", "t.amc", a);
  ASSERT_EQ(m.num_frames, 1);
  std::vector<Eigen::Matrix3d> R;
  std::vector<Eigen::Vector3d> tip;
  AsfForwardKinematics(a, m.frame(0), &R, &tip);
  // rx is about the bone's local x axis, which its axis (Rz 90) turns onto world y:
  // a quarter turn about y takes the bone (2, 0, 0) to (0, 0, -2).
  EXPECT_LE((tip[1] - Eigen::Vector3d(0, 0, -2)).norm(), kExact);
  // The hand (0, 0, 1) turns with it to (1, 0, 0).
  EXPECT_LE((tip[2] - Eigen::Vector3d(1, 0, -2)).norm(), kExact);
}

TEST(AsfAmc, RootAnglesBeyond180AndRootOrder) {
  std::string asf = kTiny;
  asf.replace(asf.find("order TX TY TZ RX RY RZ"), 23, "order RZ TX RY TY RX TZ");
  const AsfSkeleton a = ParseAsf(asf, "tiny.asf");
  const AmcMotion m1 = ParseAmc("1\nroot 400 1 -190 2 30 3\narm 0\n", "a.amc", a);
  const AmcMotion m2 = ParseAmc("1\nroot 40 1 170 2 30 3\narm 0\n", "b.amc", a);
  std::vector<Eigen::Matrix3d> R1, R2;
  std::vector<Eigen::Vector3d> t1, t2;
  AsfForwardKinematics(a, m1.frame(0), &R1, &t1);
  AsfForwardKinematics(a, m2.frame(0), &R2, &t2);
  EXPECT_LE((t1[0] - Eigen::Vector3d(1, 2, 3)).norm(), kExact);
  for (size_t i = 0; i < t1.size(); ++i) EXPECT_LE((t1[i] - t2[i]).norm(), 1e-9);
}

TEST(AsfAmc, UnitsInRadiansAndPartialDofs) {
  std::string asf = kTiny;
  asf.replace(asf.find("angle deg"), 9, "angle rad");
  asf.replace(asf.find("axis 0 0 90 XYZ"), 15, "axis 0 0 1.5707963267948966 XYZ");
  const AsfSkeleton a = ParseAsf(asf, "tiny.asf");
  const AmcMotion m = ParseAmc("1\nroot 0 0 0 0 0 0\narm 1.5707963267948966\n", "t.amc", a);
  std::vector<Eigen::Matrix3d> R;
  std::vector<Eigen::Vector3d> tip;
  AsfForwardKinematics(a, m.frame(0), &R, &tip);
  EXPECT_LE((tip[1] - Eigen::Vector3d(0, 0, -2)).norm(), 1e-12);
}

// World positions of every bone's tip from the BVH conversion, in ASF units and axes.
double MaxBvhVsAcclaim(const AsfSkeleton& asf, const AmcMotion& amc, const BvhFile& raw) {
  std::vector<Eigen::Matrix3d> R;
  std::vector<Eigen::Vector3d> tip;
  std::vector<Eigen::Isometry3d> W;
  double d = 0;
  for (int f = 0; f < amc.num_frames; ++f) {
    AsfForwardKinematics(asf, amc.frame(f), &R, &tip);
    raw.skeleton.ForwardKinematics(raw.motion.frame(f), &W);
    d = std::max(d, (W[0].translation() - tip[0]).norm());
    for (size_t i = 0; i < asf.bones.size(); ++i) {
      const int j = raw.skeleton.Find(asf.bones[i].name);
      EXPECT_GE(j, 0);
      const std::vector<int> kids = raw.skeleton.Children(j);
      EXPECT_FALSE(kids.empty());
      d = std::max(d, (W[kids[0]].translation() - tip[i + 1]).norm());
    }
  }
  return d;
}

TEST(AsfAmc, CmuToBvhGivesTheAcclaimWorldPositions) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const AsfSkeleton asf = ReadAsf(data + "/cmu/01.asf");
  const AmcMotion amc = ReadAmc(data + "/cmu/01_01.amc", asf);
  EXPECT_EQ(asf.bones.size(), 30u);
  EXPECT_EQ(amc.num_frames, 2751);
  EXPECT_DOUBLE_EQ(asf.length_unit, 0.45);
  Skeleton s;
  Motion m;
  AsfAmcToMotion(asf, amc, {}, &s, &m);
  const std::string bvh = BvhToString(s, m);  // centimetres, Y up, 8 digits
  BvhOptions raw;                            // read back in ASF units and axes
  raw.file_units_per_metre = 100.0 * 0.0254 / asf.length_unit;
  raw.up = 'Z';
  const BvhFile b = ParseBvh(bvh, "cmu.bvh", raw);
  const double d = MaxBvhVsAcclaim(asf, amc, b);
  EXPECT_LE(d, kConformance);
  RecordProperty("max_error_units", std::to_string(d));
  // Back to ASF/AMC: the same world positions again.
  AsfConvertOptions o;
  o.length_unit = asf.length_unit;
  AsfSkeleton a2;
  AmcMotion m2;
  MotionToAsfAmc(s, m, o, &a2, &m2);
  EXPECT_EQ(a2.bones.size(), asf.bones.size());
  const AsfSkeleton a3 = ParseAsf(AsfToString(a2), "rt.asf");
  const AmcMotion m3 = ParseAmc(AmcToString(a3, m2), "rt.amc", a3);
  std::vector<Eigen::Matrix3d> R1, R3;
  std::vector<Eigen::Vector3d> t1, t3;
  double back = 0;
  for (int f = 0; f < amc.num_frames; f += 7) {
    AsfForwardKinematics(asf, amc.frame(f), &R1, &t1);
    AsfForwardKinematics(a3, m3.frame(f), &R3, &t3);
    for (size_t i = 0; i < asf.bones.size(); ++i) {
      const int k = a3.Find(asf.bones[i].name);
      ASSERT_GE(k, 0) << asf.bones[i].name;
      back = std::max(back, (t3[k + 1] - t1[i + 1]).norm());
    }
  }
  EXPECT_LE(back, kConformance);
}

TEST(AsfAmc, AsfAmcRoundTripIsLossless) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const AsfSkeleton asf = ReadAsf(data + "/cmu/01.asf");
  const AmcMotion amc = ReadAmc(data + "/cmu/01_01.amc", asf);
  const AsfSkeleton a2 = ParseAsf(AsfToString(asf), "rt.asf");
  const AmcMotion m2 = ParseAmc(AmcToString(a2, amc), "rt.amc", a2);
  ASSERT_EQ(a2.bones.size(), asf.bones.size());
  for (size_t i = 0; i < asf.bones.size(); ++i) {
    EXPECT_EQ(a2.bones[i].name, asf.bones[i].name);
    EXPECT_EQ(a2.bones[i].dofs, asf.bones[i].dofs);
    EXPECT_EQ(a2.bones[i].parent, asf.bones[i].parent);
    EXPECT_NEAR(a2.bones[i].length, asf.bones[i].length, 1e-9);
    EXPECT_LE((a2.bones[i].axis - asf.bones[i].axis).norm(), 1e-9);
    ASSERT_EQ(a2.bones[i].limits.size(), asf.bones[i].limits.size());
  }
  ASSERT_EQ(m2.values.size(), amc.values.size());
  double d = 0;
  for (size_t i = 0; i < amc.values.size(); ++i) d = std::max(d, std::abs(amc.values[i] - m2.values[i]));
  EXPECT_LE(d, 1e-12);  // the file's 6-digit values survive 8-digit printing exactly
}

// The third-party 01_01.bvh: its frame k + 1 is AMC frame k; joint -> ASF bone whose
// start it marks.
TEST(AsfAmc, ThirdPartyCmuBvhDropsThoraxAndWrists) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const AsfSkeleton asf = ReadAsf(data + "/cmu/01.asf");
  const AmcMotion amc = ReadAmc(data + "/cmu/01_01.amc", asf);
  BvhOptions raw;
  raw.file_units_per_metre = 1;
  raw.up = 'Z';
  const BvhFile b = ReadBvh(data + "/cmu/01_01.bvh", raw);
  ASSERT_EQ(b.motion.num_frames, amc.num_frames + 1);
  const std::map<std::string, std::string> lower = {
      {"LeftUpLeg", "lfemur"}, {"LeftLeg", "ltibia"}, {"LeftFoot", "lfoot"}, {"LeftToeBase", "ltoes"},
      {"RightUpLeg", "rfemur"}, {"RightLeg", "rtibia"}, {"RightFoot", "rfoot"}, {"RightToeBase", "rtoes"},
      {"LowerBack", "lowerback"}, {"Spine", "upperback"}, {"Spine1", "thorax"}};
  std::vector<Eigen::Matrix3d> R;
  std::vector<Eigen::Vector3d> tip;
  std::vector<Eigen::Isometry3d> W;
  double legs = 0, neck_low = 0, hand_short = 0;
  for (int f = 0; f < amc.num_frames; ++f) {
    AsfForwardKinematics(asf, amc.frame(f), &R, &tip);
    b.skeleton.ForwardKinematics(b.motion.frame(f + 1), &W);
    auto start = [&](const std::string& bone) {
      const int i = asf.Find(bone);
      return asf.bones[i].parent < 0 ? tip[0] : tip[asf.bones[i].parent + 1];
    };
    for (auto& [joint, bone] : lower)
      legs = std::max(legs, (W[b.skeleton.Find(joint)].translation() - start(bone)).norm());
    neck_low = std::max(neck_low, (W[b.skeleton.Find("Neck")].translation() - start("lowerneck")).norm());
    // The hand's wrist segment: zero long in the BVH, the lwrist bone in the ASF.
    const Eigen::Vector3d bvh_wrist =
        W[b.skeleton.Find("LeftFingerBase")].translation() - W[b.skeleton.Find("LeftHand")].translation();
    hand_short = std::max(hand_short, ((start("lhand") - start("lwrist")) - bvh_wrist).norm());
  }
  EXPECT_LE(legs, kThirdPartyAgree);
  // The dropped bones' lengths are the size of the disagreement.
  EXPECT_NEAR(neck_low, asf.bones[asf.Find("thorax")].length, 1e-3);
  EXPECT_NEAR(hand_short, asf.bones[asf.Find("lwrist")].length, 1e-3);
  RecordProperty("legs", std::to_string(legs));
}

void ExpectLineError(const std::string& asf, const std::string& amc, const std::string& where) {
  try {
    const AsfSkeleton a = ParseAsf(asf, "bad.asf");
    (void)ParseAmc(amc, "bad.amc", a);
    FAIL() << "no error, expected " << where;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
  }
}

TEST(AsfAmc, BadInputNamesTheFileAndLine) {
  const std::string t = kTiny;
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = t;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  const std::string amc = "1\nroot 0 0 0 0 0 0\narm 0\n";
  ExpectLineError(with("dof rx", "dof rq"), amc, "bad.asf:19:");
  ExpectLineError(with("arm hand", "hand arm"), amc, "bad.asf:");               // cycle / missing parent
  ExpectLineError(with("root arm\n", "root\n"), amc, "not connected to the root");
  ExpectLineError(with("arm hand", "arm hand ghost"), amc, "bad.asf:32:");      // unknown bone
  ExpectLineError(with("length 2", "length nan"), amc, "bad.asf:17:");
  ExpectLineError(with("limits (-inf inf)", "limits (-1 1) (2 3)"), amc, "bad.asf:");
  ExpectLineError(t, "1\nroot 0 0 0 0 0\n", "bad.amc:2:");                     // wrong count
  ExpectLineError(t, "1\nroot 0 0 0 0 0 0\narm inf\n", "bad.amc:3:");
  ExpectLineError(t, "1\nroot 0 0 0 0 0 0\nleg 1\n", "bad.amc:3:");
  ExpectLineError(t, "1\nroot 0 0 0 0 0 0\n3\n", "bad.amc:3:");                // frame out of sequence
  ExpectLineError(t, "root 0 0 0 0 0 0\n", "bad.amc:1:");
}

}  // namespace
}  // namespace mocap

namespace mocap {
namespace {

// A BVH with positions on a non-root joint, zero-channel joints and mixed orders goes
// to ASF/AMC (translation dofs) and back with the same world positions.
TEST(AsfAmc, BvhWithTranslatingJointsRoundTrips) {
  const char* text =
      "HIERARCHY\nROOT Hips\n{\nOFFSET 1 2 3\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
      "JOINT LeftLeg\n{\nOFFSET 10 -5 0.5\nCHANNELS 3 Zrotation Yrotation Xrotation\nEnd Site\n{\nOFFSET 0 -40 0\n}\n}\n"
      "JOINT Spine\n{\nOFFSET 0 10 0\nCHANNELS 0\nJOINT Neck\n{\nOFFSET 0 10 0\n"
      "CHANNELS 6 Zrotation Xposition Xrotation Yposition Yrotation Zposition\n"
      "End Site\n{\nOFFSET 0 5 0\n}\n}\nJOINT Arm\n{\nOFFSET 4 9 0\nCHANNELS 1 Xrotation\nEnd Site\n{\nOFFSET 9 0 0\n}\n}\n}\n}\n"
      "MOTION\nFrames: 2\nFrame Time: 0.01\n"
      "1 2 3 10 20 30 -5 0.65 7 1 2 3 4 5 6 33\n"
      "1.5 2 3 100 -20 190 -5 0.65 7 1 2 3 4 5 6 -33\n";
  const BvhFile f = ParseBvh(text, "t.bvh");
  AsfSkeleton a;
  AmcMotion m;
  MotionToAsfAmc(f.skeleton, f.motion, {}, &a, &m);
  const AsfSkeleton a2 = ParseAsf(AsfToString(a), "t.asf");
  const AmcMotion m2 = ParseAmc(AmcToString(a2, m, 17), "t.amc", a2);
  Skeleton s;
  Motion mo;
  AsfAmcToMotion(a2, m2, {}, &s, &mo);
  // Every BVH joint position appears among the converted skeleton's joints.
  std::vector<Eigen::Isometry3d> W1, W2;
  for (int fr = 0; fr < 2; ++fr) {
    f.skeleton.ForwardKinematics(f.motion.frame(fr), &W1);
    s.ForwardKinematics(mo.frame(fr), &W2);
    for (size_t j = 0; j < W1.size(); ++j) {
      double best = 1e9;
      for (const auto& w : W2) best = std::min(best, (w.translation() - W1[j].translation()).norm());
      EXPECT_LE(best, kAsfPrinted) << f.skeleton.joints[j].name << " frame " << fr;
    }
  }
}

// AMC to AMC keeps the input's skeleton: every bone's dofs, axis and limits, and every
// value; resampled, the values land on the input's where the frames do, solved for the
// bones' own dofs (the knee stays a hinge).
TEST(AsfAmc, AmcToAmcKeepsTheAsfAndItsValues) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  testing::TempDir tmp("amc-to-amc");
  const std::string asf_in = data + "/cmu/01.asf", amc_in = data + "/cmu/01_01.amc";
  const AsfSkeleton asf = ReadAsf(asf_in);
  const AmcMotion amc = ReadAmc(amc_in, asf);
  ConvertOptions o;
  o.skeleton = asf_in;
  ConvertFile(amc_in, tmp / "same.amc", o);
  o.fps = 60;
  ConvertFile(amc_in, tmp / "half.amc", o);
  for (const char* name : {"same", "half"}) {
    SCOPED_TRACE(name);
    const AsfSkeleton a2 = ReadAsf(tmp / (std::string(name) + ".asf"));
    ASSERT_EQ(a2.bones.size(), asf.bones.size());
    for (size_t i = 0; i < asf.bones.size(); ++i) {
      EXPECT_EQ(a2.bones[i].dofs, asf.bones[i].dofs) << asf.bones[i].name;
      EXPECT_LE((a2.bones[i].axis - asf.bones[i].axis).norm(), 1e-9) << asf.bones[i].name;
      EXPECT_EQ(a2.bones[i].limits.size(), asf.bones[i].limits.size()) << asf.bones[i].name;
    }
    const AmcMotion m2 = ReadAmc(tmp / (std::string(name) + ".amc"), a2);
    const int step = std::string(name) == "same" ? 1 : 2;
    ASSERT_EQ(m2.num_frames, (amc.num_frames - 1) / step + 1);
    double d = 0;
    for (int f = 0; f < m2.num_frames; ++f)
      for (int k = 0; k < amc.num_values; ++k)
        d = std::max(d, std::abs(m2.frame(f)[k] - amc.frame(f * step)[k]));
    EXPECT_LE(d, step == 1 ? 1e-12 : kResampledOnFrameRad) << "largest value difference";
  }
}

}  // namespace
}  // namespace mocap
