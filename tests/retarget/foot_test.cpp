// Foot plants and locking on the synthetic walk solved from noisy markers: plants are
// found, skate drops at least fivefold, and no frame has a foot below the floor.
#include <gtest/gtest.h>

#include <random>

#include "core/body_model.h"
#include "data-synth/performer.h"
#include "retarget/foot.h"
#include "retarget/ik.h"

namespace mocap {
namespace {

constexpr double kFootNoiseM = 0.0005;
constexpr double kSkateReduction = 5.0;  // issue goal: at least 5x lower after locking
constexpr double kMaxAngleChangeDeg = 15.0;  // locking bends legs, never wildly (measured 12)

TEST(Feet, LockingRemovesSkateAndKeepsFeetAboveTheFloor) {
  const Skeleton s = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  synth::PerformanceOptions po;
  po.seconds = 4.0;
  const Motion truth = synth::MakePerformance(s, po);
  MarkerTrajectories m = synth::MarkerTrajectoriesOf(s, ms, truth);
  std::mt19937 rng(51);
  std::normal_distribution<double> g(0, kFootNoiseM);
  for (auto& p : m.points) p += Eigen::Vector3d(g(rng), g(rng), g(rng));
  const Motion solved = SolveIK(s, ms, m, IKOptions{}, nullptr);

  FootOptions fo;
  const std::vector<FootPlant> plants = DetectFootPlants(s, solved, fo);
  // A 4 s walk at 0.9 strides/s after the T-pose: each foot plants at least twice.
  int left = 0, right = 0;
  for (const FootPlant& p : plants) (p.foot == 0 ? left : right)++;
  EXPECT_GE(left, 2);
  EXPECT_GE(right, 2);
  FootLockSummary sum;
  const Motion locked = LockFeet(s, solved, fo, &sum, plants);
  std::printf("plants %d, skate %.4f -> %.4f m/s, slide max %.1f -> %.1f mm, below floor %d -> %d, lowest %.2f mm\n",
              sum.plants, sum.before.mean_speed_mps, sum.after.mean_speed_mps, 1000 * sum.before.max_slide_m,
              1000 * sum.after.max_slide_m, sum.before.frames_below_floor, sum.after.frames_below_floor,
              1000 * sum.after.lowest_m);
  EXPECT_GT(sum.before.mean_speed_mps, kSkateReduction * sum.after.mean_speed_mps);
  EXPECT_EQ(sum.after.frames_below_floor, 0);
  // Only the legs move, and not far.
  double worst = 0;
  for (int f = 0; f < solved.num_frames; ++f)
    for (int j = 1; j < s.num_joints(); ++j)
      if (!s.joints[j].end_site)
        worst = std::max(worst, RotationAngle(s.LocalRotation(j, solved.frame(f)), s.LocalRotation(j, locked.frame(f))));
  EXPECT_LT(Rad2Deg(worst), kMaxAngleChangeDeg);
}

}  // namespace
}  // namespace mocap
