// Retargeting the synthetic walk onto a skeleton with 20 % longer legs and 10 %
// shorter arms whose joints have other names (through a joint map file): feet stay
// planted and joint angles stay close to the source's.
#include <gtest/gtest.h>

#include "core/body_model.h"
#include "core/error.h"
#include "core/fileio.h"
#include "data-synth/performer.h"
#include "retarget/retarget.h"
#include "test_util.h"

namespace mocap {
namespace {

constexpr double kSlidePerPlantM = 0.005;  // issue goal: skate under 5 mm per plant
constexpr double kRetargetAngleGoalDeg = 5.0;      // issue goal: within 5 deg RMS of the source

Skeleton LongLegsShortArms() {
  Skeleton s = BuiltinSkeleton();
  for (Joint& j : s.joints) {
    const std::string& p = j.parent >= 0 ? s.joints[j.parent].name : "";
    if (p.find("UpLeg") != std::string::npos || p.find("Leg") != std::string::npos) j.offset *= 1.2;
    if (p.find("ForeArm") != std::string::npos || p.find("Arm") != std::string::npos) j.offset *= 0.9;
  }
  for (Joint& j : s.joints) j.name = "t_" + j.name;
  return s;
}

TEST(Retarget, LongerLegsShorterArmsKeepFeetPlantedAndAngles) {
  const Skeleton src = BuiltinSkeleton();
  synth::PerformanceOptions po;
  po.seconds = 4.0;
  const Motion walk = synth::MakePerformance(src, po);
  const Skeleton dst = LongLegsShortArms();

  testing::TempDir tmp("retarget");
  std::string text = "# builtin -> renamed\n";
  for (const Joint& j : src.joints)
    if (!j.end_site) text += j.name + " t_" + j.name + "\n";
  WriteFileAtomic(tmp / "map.txt", text);
  const JointMap map = ReadJointMap(tmp / "map.txt");

  RetargetSummary sum;
  const Motion out = Retarget(src, walk, dst, map, RetargetOptions{}, &sum);
  std::printf("root scale %.3f, plants %d, slide max %.2f mm (before lock %.2f), below floor %d\n",
              sum.root_scale, sum.feet.plants, 1000 * sum.feet.after.max_slide_m,
              1000 * sum.feet.before.max_slide_m, sum.feet.after.frames_below_floor);
  EXPECT_GT(sum.feet.plants, 3);
  EXPECT_LT(sum.feet.after.max_slide_m, kSlidePerPlantM);
  EXPECT_EQ(sum.feet.after.frames_below_floor, 0);
  // Same joint frames on both sides here, so local rotations compare directly.
  double sq = 0;
  long n = 0;
  for (int f = 0; f < walk.num_frames; ++f)
    for (int j = 1; j < src.num_joints(); ++j) {
      if (src.joints[j].end_site) continue;
      const double e = RotationAngle(src.LocalRotation(j, walk.frame(f)), dst.LocalRotation(j, out.frame(f)));
      sq += e * e;
      ++n;
    }
  const double rms = Rad2Deg(std::sqrt(sq / n));
  std::printf("joint angles vs source: %.2f deg RMS\n", rms);
  EXPECT_LT(rms, kRetargetAngleGoalDeg);
}

TEST(Retarget, SameSkeletonIsTheIdentityWithoutLocking) {
  const Skeleton s = BuiltinSkeleton();
  synth::PerformanceOptions po;
  po.seconds = 1.0;
  const Motion walk = synth::MakePerformance(s, po);
  RetargetOptions o;
  o.lock_feet = false;
  const Motion out = Retarget(s, walk, s, SameNameJointMap(s, s), o);
  std::vector<Eigen::Isometry3d> a, b;
  for (int f = 0; f < walk.num_frames; f += 7) {
    s.ForwardKinematics(walk.frame(f), &a);
    s.ForwardKinematics(out.frame(f), &b);
    for (int j = 0; j < s.num_joints(); ++j) EXPECT_LT((a[j].translation() - b[j].translation()).norm(), 1e-9);
  }
}

TEST(Retarget, JointMapErrorsNameTheLine) {
  try {
    ParseJointMap("Hips root\nLeftLeg\n", "map.txt");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("map.txt:2:"), std::string::npos);
  }
  // A joint mapped twice, either side: which line wins would be left to their order.
  for (const char* text : {"Hips root\nSpine chest\nHips pelvis\n", "Hips root\nSpine root\n"}) {
    try {
      ParseJointMap(text, "dup.txt");
      ADD_FAILURE() << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("is mapped already (line 1)"), std::string::npos) << e.what();
    }
  }
  // A byte order mark before the first line is not part of the joint's name.
  const JointMap m = ParseJointMap("\xEF\xBB\xBFHips root\r\n", "bom.txt");
  ASSERT_EQ(m.pairs.size(), 1u);
  EXPECT_EQ(m.pairs[0].first, "Hips");
}

}  // namespace
}  // namespace mocap
