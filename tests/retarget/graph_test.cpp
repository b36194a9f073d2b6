// Motion graphs: the tiled all-pairs distances against the per-pair closed form, the
// aligning transform, transitions and pruning on synthetic walks and the CMU clips, the
// graph file round trip, and walks: a requested length, a path followed within 10 cm on
// average, no large joint jumps and no foot sliding introduced at transitions; and the
// CMU take re-rested and retargeted onto the built-in performer, in one graph with
// synthetic walks.
#include <gtest/gtest.h>

#include <array>
#include <cstdlib>
#include <limits>
#include <random>

#include "core/body_model.h"
#include "core/error.h"
#include "data-synth/performer.h"
#include "formats/asf_amc.h"
#include "formats/bvh.h"
#include "retarget/graph_build.h"
#include "retarget/graph_clips.h"
#include "retarget/graph_distance.h"
#include "retarget/graph_walk.h"
#include "test_util.h"

namespace mocap::graph {
namespace {

// Tiled (single-precision products on per-tile centred coordinates) vs the per-pair
// double closed form: 1e-6 m^2, i.e. 0.01 mm of RMS distance at the 5 cm threshold.
constexpr double kDistanceTolM2 = 1e-6;
constexpr double kPathMeanM = 0.10;           // path following: mean root distance to the path
constexpr double kMaxJumpDeg = 5.0;           // per frame, at any transition (raw or discontinuity)
constexpr double kSkateMarginMps = 0.02;      // planted feet at transitions vs in the clips
constexpr double kGraphCmuUnitsPerMetre = 1.0 / (0.0254 / 0.45);

Motion GraphWalkClip(double seconds, uint64_t seed, double radius) {
  synth::PerformanceOptions o;
  o.seconds = seconds;
  o.tpose_seconds = 0;
  o.seed = seed;
  o.path_radius = radius;
  return synth::MakePerformance(BuiltinSkeleton(), o);
}

// A library of walks along circles of several radii (all turning left).
std::vector<Motion> WalkLibrary(double seconds) {
  std::vector<Motion> clips;
  const double radii[] = {1.5, 2.5, 4.0, 8.0, 25.0};
  for (int i = 0; i < 5; ++i) clips.push_back(GraphWalkClip(seconds, 10 + i, radii[i]));
  return clips;
}

TEST(GraphDistance, TiledMatchesPerPairClosedForm) {
  const Skeleton s = BuiltinSkeleton();
  const std::vector<Motion> clips = {GraphWalkClip(1.5, 1, 1.2), GraphWalkClip(1.0, 2, 3.0)};
  const PointClouds pc = MakePointClouds(s, clips);
  DistanceOptions o;
  o.window = 20;
  o.tile = 64;  // several tiles, diagonal and off-diagonal
  const Eigen::MatrixXd D = DistanceMatrix(pc, o);
  std::mt19937 rng(4);
  std::uniform_int_distribution<int> u(0, pc.frames - 1);
  int checked = 0;
  for (int i = 0; i < 400; ++i) {
    const int a = u(rng), b = u(rng);
    const double naive = WindowDistanceNaive(pc, o.window, a, b);
    if (std::isinf(naive)) {
      EXPECT_TRUE(std::isinf(D(a, b)));
      continue;
    }
    EXPECT_NEAR(D(a, b), naive, kDistanceTolM2) << a << " " << b;
    ++checked;
  }
  EXPECT_GT(checked, 200);
  EXPECT_NEAR(D(10, 10), 0.0, kDistanceTolM2);
  EXPECT_TRUE(std::isinf(D(175, 0)));  // frames 175..194 straddle the two clips
}

TEST(GraphDistance, AlignmentRecoversAKnownFloorMotion) {
  const Skeleton s = BuiltinSkeleton();
  const Motion a = GraphWalkClip(1.0, 3, 2.0);
  Motion b = a;
  const edit::RootChannels root = edit::FindRoot(s);
  const edit::FloorTransform moved{0.7, Eigen::Vector2d(3.0, -1.0)};
  edit::TransformRoot(root, moved, &b, 0, b.num_frames);
  const PointClouds pc = MakePointClouds(s, {a, b});
  edit::FloorTransform T;
  const double d = WindowDistanceNaive(pc, 30, 20, a.num_frames + 20, &T);
  EXPECT_LT(d, 1e-18);
  // T takes b onto a: the inverse of the motion applied to b.
  EXPECT_NEAR(T.yaw, -0.7, 1e-9);
  const Eigen::Vector3d p(0.3, 0.4, 1.0);
  EXPECT_LT((T.Apply(moved.Apply(p)) - p).norm(), 1e-9);
}

TEST(GraphBuild, SyntheticWalksFindTransitionsAndPrune) {
  const Skeleton s = BuiltinSkeleton();
  const std::vector<Motion> clips = WalkLibrary(4.0);
  GraphOptions o;
  GraphBuildSummary sum;
  const MotionGraph g = BuildMotionGraph(s, clips, {}, o, &sum);
  EXPECT_EQ(sum.frames, 5 * 480);
  EXPECT_GT(sum.local_minima, 10);
  EXPECT_GT(sum.transitions_kept, 10);
  EXPECT_LE(sum.transitions_kept, sum.transitions_found);
  for (const GraphTransition& t : g.transitions) EXPECT_LT(t.rms_m, o.threshold_m);
  // The clip ends are dead ends: pruning cuts them.
  EXPECT_FALSE(sum.pruned.empty());
  // What is left is one strongly connected component.
  const CompiledGraph cg = CompileGraph(g, true);
  int with_edges = 0, start = -1;
  for (size_t n = 0; n < cg.nodes.size(); ++n)
    if (!cg.nodes[n].out.empty()) {
      ++with_edges;
      if (start < 0) start = static_cast<int>(n);
    }
  EXPECT_GT(with_edges, 10);
  // Every node with edges reaches every other (and so is reached): no dead ends.
  for (int from : {start, static_cast<int>(cg.nodes.size()) - 1}) {
    while (cg.nodes[from].out.empty()) --from;
    std::vector<char> seen(cg.nodes.size(), 0);
    std::vector<int> todo{from};
    seen[from] = 1;
    while (!todo.empty()) {
      const int u = todo.back();
      todo.pop_back();
      for (const GraphEdge& e : cg.nodes[u].out)
        if (!seen[e.to]) seen[e.to] = 1, todo.push_back(e.to);
    }
    for (size_t n = 0; n < cg.nodes.size(); ++n)
      if (!cg.nodes[n].out.empty()) {
        EXPECT_TRUE(seen[n]) << "node " << n << " from " << from;
      }
  }
  std::cout << "synthetic walks: " << sum.frames << " frames, " << sum.local_minima << " minima, "
            << sum.transitions_found << " transitions, " << sum.transitions_kept << " kept, "
            << sum.pruned.size() << " pruned ranges, distances " << sum.distance_seconds << " s\n";
}

TEST(GraphBuild, FileRoundTrip) {
  const Skeleton s = BuiltinSkeleton();
  const MotionGraph g = BuildMotionGraph(s, {GraphWalkClip(3.0, 1, 2.0), GraphWalkClip(3.0, 2, 3.0)}, {"a", "b"}, GraphOptions{});
  ::mocap::testing::TempDir dir("graph");
  SaveMotionGraph(dir / "g.json", g);
  const MotionGraph h = LoadMotionGraph(dir / "g.json");
  ASSERT_EQ(h.clips.size(), 2u);
  EXPECT_EQ(h.clip_names[1], "b");
  EXPECT_EQ(h.window, g.window);
  ASSERT_EQ(h.transitions.size(), g.transitions.size());
  for (size_t t = 0; t < g.transitions.size(); ++t) {
    EXPECT_EQ(h.transitions[t].from_frame, g.transitions[t].from_frame);
    EXPECT_EQ(h.transitions[t].to_clip, g.transitions[t].to_clip);
    EXPECT_NEAR(h.transitions[t].b_onto_a.yaw, g.transitions[t].b_onto_a.yaw, 1e-12);
  }
  double diff = 0;
  for (size_t i = 0; i < g.clips[0].values.size(); ++i)
    diff = std::max(diff, std::abs(g.clips[0].values[i] - h.clips[0].values[i]));
  EXPECT_LT(diff, 1e-12);
  EXPECT_THROW(LoadMotionGraph(dir / "missing.json"), ::mocap::Error);
}

void ExpectTransitionsIn(const Skeleton& s, const Motion& m, const std::string& what, double threshold) {
  GraphOptions o;
  o.threshold_m = threshold;
  GraphBuildSummary sum;
  const MotionGraph g = BuildMotionGraph(s, {m}, {what}, o, &sum);
  EXPECT_GT(sum.transitions_found, 0) << what;
  EXPECT_GT(sum.transitions_kept, 0) << what;
  const TransitionJumpSummary j = MeasureTransitionJumps(g);
  EXPECT_LT(j.max_discontinuity_deg, kMaxJumpDeg) << what;
  std::cout << what << ": " << sum.frames << " frames, " << sum.local_minima << " minima, "
            << sum.transitions_found << " transitions, " << sum.transitions_kept << " kept, "
            << sum.frames_kept << " frames kept, " << sum.pruned.size() << " ranges pruned; discontinuity at most "
            << j.max_discontinuity_deg << " deg/frame, raw change " << j.max_raw_deg << " (the joined frames' own "
            << j.max_source_raw_deg << ")\n";
}

TEST(GraphBuild, CmuClips) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  BvhOptions b;
  b.file_units_per_metre = kGraphCmuUnitsPerMetre;
  const BvhFile f = ReadBvh(data + "/cmu/01_01.bvh", b);
  ExpectTransitionsIn(f.skeleton, f.motion, "01_01.bvh", 0.05);
  const BvhFile sine = ReadBvh(data + "/cmu/sinusoidal.bvh");
  ExpectTransitionsIn(sine.skeleton, sine.motion, "sinusoidal.bvh", 0.05);
  const AsfSkeleton asf = ReadAsf(data + "/cmu/01.asf");
  const AmcMotion amc = ReadAmc(data + "/cmu/01_01.amc", asf);
  Skeleton s;
  Motion m;
  AsfAmcToMotion(asf, amc, AsfConvertOptions{}, &s, &m);
  ExpectTransitionsIn(s, m, "01.asf + 01_01.amc", 0.05);
}

TEST(GraphWalk, RandomWalkHasTheRequestedLength) {
  const Skeleton s = BuiltinSkeleton();
  const MotionGraph g = BuildMotionGraph(s, WalkLibrary(3.0), {}, GraphOptions{});
  WalkOptions o;
  o.seconds = 12;
  WalkSummary sum;
  const Motion m = WalkMotionGraph(g, o, &sum);
  EXPECT_EQ(m.num_frames, 12 * 120);
  EXPECT_GT(sum.transitions, 0);
  EXPECT_LT(sum.max_jump_transition_deg, kMaxJumpDeg);
}

TEST(GraphWalk, FollowsAPathForAMinute) {
  const Skeleton s = BuiltinSkeleton();
  const MotionGraph g = BuildMotionGraph(s, WalkLibrary(6.0), {}, GraphOptions{});
  // An ellipse walked anticlockwise (the library only turns left): radii of curvature
  // from 1.6 to 6.4 m.
  WalkOptions o;
  o.seconds = 60;  // fast enough to run every time (about a second)
  for (int i = 0; i <= 200; ++i) {
    const double t = 2 * kPi * i / 200;
    o.path.push_back({4.0 * std::cos(t), 2.5 * std::sin(t)});
  }
  WalkSummary sum;
  const Motion m = WalkMotionGraph(g, o, &sum);
  EXPECT_EQ(m.num_frames, static_cast<int>(o.seconds * 120));
  EXPECT_LT(sum.mean_path_error_m, kPathMeanM);
  EXPECT_LT(sum.max_jump_transition_deg, kMaxJumpDeg);
  EXPECT_LT(sum.max_discontinuity_deg, kMaxJumpDeg);
  EXPECT_LE(sum.skate_transition_mps, sum.skate_clips_mps + kSkateMarginMps);
  EXPECT_GT(sum.transitions, 0);
  std::cout << o.seconds << " s walk: path error mean " << sum.mean_path_error_m << " m, max "
            << sum.max_path_error_m << " m, travelled " << sum.path_length_m << " m, " << sum.transitions
            << " transitions, jumps " << sum.max_jump_transition_deg << " deg/frame (clips "
            << sum.max_jump_clips_deg << "), discontinuity " << sum.max_discontinuity_deg << " deg/frame, skate "
            << sum.skate_transition_mps << " m/s (clips "
            << sum.skate_clips_mps << "), " << sum.searches << " searches, " << sum.expansions
            << " expansions, " << sum.search_seconds << " s\n";
}

// CMU subject 01's ASF joints on the built-in performer's (docs/editing.md): the chest
// (thorax) drives the one-bone spine, the head the neck; clavicles, hip bones, toes and
// fingers have no counterpart.
constexpr const char* kCmuToBuiltinMap = R"(
root Hips
lfemur LeftUpLeg
ltibia LeftLeg
lfoot LeftFoot
rfemur RightUpLeg
rtibia RightLeg
rfoot RightFoot
thorax Spine
head Neck
lhumerus LeftArm
lradius LeftForeArm
lwrist LeftHand
rhumerus RightArm
rradius RightForeArm
rwrist RightHand
)";

struct CmuClip {
  Skeleton skeleton;
  Motion motion;
};
CmuClip ReadCmu01(const std::string& data) {
  const AsfSkeleton asf = ReadAsf(data + "/cmu/01.asf");
  const AmcMotion amc = ReadAmc(data + "/cmu/01_01.amc", asf);
  CmuClip c;
  AsfAmcToMotion(asf, amc, AsfConvertOptions{}, &c.skeleton, &c.motion);
  return c;
}

// World angle between the bone from joint a to b in one pose and from c to d in another.
double BoneAngleDeg(const std::vector<Eigen::Isometry3d>& P, int a, int b, const std::vector<Eigen::Isometry3d>& Q,
                    int c, int d) {
  const Eigen::Vector3d u = (P[b].translation() - P[a].translation()).normalized();
  const Eigen::Vector3d v = (Q[d].translation() - Q[c].translation()).normalized();
  return Rad2Deg(std::acos(std::clamp(u.dot(v), -1.0, 1.0)));
}

TEST(GraphBuild, RestOnTargetKeepsJointPositionsAndTakesTheTargetsRest) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const CmuClip cmu = ReadCmu01(data);
  const Skeleton target = BuiltinSkeleton();
  const JointMap map = ParseJointMap(kCmuToBuiltinMap, "map");
  Skeleton rested;
  Motion m;
  RestOnTarget(cmu.skeleton, cmu.motion, target, map, &rested, &m);
  ASSERT_EQ(m.num_frames, cmu.motion.num_frames);
  // Re-expressing the motion changes no joint position (rounding only).
  constexpr double kSamePositionM = 1e-9;
  double worst = 0;
  std::vector<Eigen::Isometry3d> P, Q;
  for (int f = 0; f < m.num_frames; f += 7) {
    cmu.skeleton.ForwardKinematics(cmu.motion.frame(f), &P);
    rested.ForwardKinematics(m.frame(f), &Q);
    for (int j = 0; j < rested.num_joints(); ++j) worst = std::max(worst, (P[j].translation() - Q[j].translation()).norm());
  }
  EXPECT_LT(worst, kSamePositionM);
  // At rest, each mapped one-bone chain points where the target's does (the CMU thigh
  // starts 20 degrees out; the minimal turn is exact up to rounding).
  constexpr double kSameDirectionDeg = 1e-6;
  std::vector<double> zr(rested.num_channels(), 0.0), zt(target.num_channels(), 0.0);
  rested.ForwardKinematics(zr.data(), &P);
  target.ForwardKinematics(zt.data(), &Q);
  for (const auto& [a, b, c, d] : std::vector<std::array<const char*, 4>>{{"lfemur", "ltibia", "LeftUpLeg", "LeftLeg"},
                                                                        {"rtibia", "rfoot", "RightLeg", "RightFoot"},
                                                                        {"lhumerus", "lradius", "LeftArm", "LeftForeArm"},
                                                                        {"rradius", "rwrist", "RightForeArm", "RightHand"}})
    EXPECT_LT(BoneAngleDeg(P, rested.Find(a), rested.Find(b), Q, target.Find(c), target.Find(d)), kSameDirectionDeg) << a;
}

// The CMU take retargeted onto the built-in performer and built into one graph with
// synthetic walks: transitions within and between the two, every transition's joint
// discontinuity, and a minute's walk along an ellipse.
TEST(GraphWalk, CmuAndSyntheticWalksInOneGraph) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  // Re-resting and retargeting carry each mapped bone's world direction over exactly;
  // the arms are not touched by the foot lock (measured 1e-6 deg).
  constexpr double kRetargetedArmDeg = 1e-3;
  const Skeleton s = BuiltinSkeleton();
  const CmuClip cmu = ReadCmu01(data);
  OntoSkeletonSummary onto;
  const Motion cmu_on_s =
      OntoGraphSkeleton(s, cmu.skeleton, cmu.motion, ParseJointMap(kCmuToBuiltinMap, "map"), "01_01.amc", &onto);
  ASSERT_TRUE(onto.retargeted);
  ASSERT_EQ(cmu_on_s.num_frames, cmu.motion.num_frames);
  double arm = 0, thigh = 0;
  std::vector<Eigen::Isometry3d> P, Q;
  const Skeleton& c = cmu.skeleton;
  for (int f = 0; f < cmu.motion.num_frames; f += 5) {
    c.ForwardKinematics(cmu.motion.frame(f), &P);
    s.ForwardKinematics(cmu_on_s.frame(f), &Q);
    arm = std::max(arm, BoneAngleDeg(P, c.Find("lhumerus"), c.Find("lradius"), Q, s.Find("LeftArm"), s.Find("LeftForeArm")));
    thigh = std::max(thigh, BoneAngleDeg(P, c.Find("rfemur"), c.Find("rtibia"), Q, s.Find("RightUpLeg"), s.Find("RightLeg")));
  }
  EXPECT_LT(arm, kRetargetedArmDeg);
  std::cout << "01_01 on the built-in skeleton: " << onto.mapped_joints << " joints mapped, root path x "
            << onto.root_scale << ", upper arm direction off by " << arm << " deg at most, thigh " << thigh << " deg\n";

  // The retargeted take on its own: transitions in its fast motion.
  GraphBuildSummary cs;
  const MotionGraph cg = BuildMotionGraph(s, {cmu_on_s}, {"01_01"}, GraphOptions{}, &cs);
  const TransitionJumpSummary cj = MeasureTransitionJumps(cg);
  EXPECT_GT(cs.transitions_kept, 0);
  EXPECT_LT(cj.max_discontinuity_deg, kMaxJumpDeg);
  std::cout << "01_01 retargeted, alone: " << cs.transitions_found << " transitions, " << cs.transitions_kept
            << " kept; discontinuity at most " << cj.max_discontinuity_deg << " deg/frame, raw change "
            << cj.max_raw_deg << " (the joined frames' own " << cj.max_source_raw_deg << ")\n";

  // With the walks.
  std::vector<Motion> clips = WalkLibrary(6.0);
  const int cmu_clip = static_cast<int>(clips.size());
  clips.push_back(cmu_on_s);
  GraphOptions o;
  GraphBuildSummary sum;
  const MotionGraph g = BuildMotionGraph(s, clips, {}, o, &sum);
  int within_walks = 0, between = 0;
  for (const GraphTransition& t : g.transitions)
    (t.from_clip == cmu_clip || t.to_clip == cmu_clip ? between : within_walks)++;
  double closest = std::numeric_limits<double>::infinity();
  for (int w = 0; w < cmu_clip; ++w) closest = std::min(closest, sum.Closest(cmu_clip, w));
  EXPECT_GT(within_walks, 10);
  // 01_01 (jumps and turns, no walking) comes no closer to a walk than 12.9 cm RMS, so
  // there is no transition between them; its own transitions form a smaller component
  // than the walks', which pruning cuts.
  EXPECT_GT(closest, o.threshold_m);
  EXPECT_EQ(between, 0);
  const TransitionJumpSummary jumps = MeasureTransitionJumps(g);
  EXPECT_LT(jumps.max_discontinuity_deg, kMaxJumpDeg);
  std::cout << "01_01 + 5 walks: " << sum.frames << " frames, " << sum.local_minima << " minima, "
            << sum.transitions_found << " transitions, " << sum.transitions_kept << " kept (" << between
            << " with 01_01; its closest window to a walk's " << closest << " m), " << sum.frames_kept
            << " frames kept; discontinuity at most " << jumps.max_discontinuity_deg << " deg/frame, raw change "
            << jumps.max_raw_deg << " (the joined frames' own " << jumps.max_source_raw_deg << ")\n";

  WalkOptions wo;
  wo.seconds = 60;
  for (int i = 0; i <= 200; ++i) {
    const double t = 2 * kPi * i / 200;
    wo.path.push_back({4.0 * std::cos(t), 2.5 * std::sin(t)});
  }
  WalkSummary w;
  const Motion m = WalkMotionGraph(g, wo, &w);
  EXPECT_EQ(m.num_frames, static_cast<int>(wo.seconds * 120));
  EXPECT_LT(w.mean_path_error_m, kPathMeanM);
  EXPECT_LT(w.max_discontinuity_deg, kMaxJumpDeg);
  EXPECT_GT(w.transitions, 0);
  std::cout << "60 s walk: path error mean " << w.mean_path_error_m << " m, max " << w.max_path_error_m << " m, "
            << w.transitions << " transitions, discontinuity " << w.max_discontinuity_deg << " deg/frame, raw "
            << w.max_jump_transition_deg << " (clips " << w.max_jump_clips_deg << "), " << w.search_seconds << " s\n";
}

}  // namespace
}  // namespace mocap::graph
