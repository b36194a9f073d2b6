// Walks of a motion graph: a motion of a requested length, either a random walk or one
// that follows a path on the floor (Kovar et al. 2002: the error of a walk is the sum
// over its frames of the squared distance between the root on the floor and the path
// point at the same travelled arc length; a branch-and-bound search over the walks of
// a look-ahead horizon picks the best, the first part of it is kept, and the search
// repeats from there). Transitions are blended over the graph's window with the C1 ease
// curve; feet planted during a blend are held in place by moving the root (and the rest
// of the walk with it), so that no sliding is introduced at transitions.
//
// Joint jumps. The raw figure of a pair of consecutive frames is the largest rotation of
// any joint from one to the next (3-axis joints: the angle of the relative rotation;
// other rotation channels: the change of the angle). A fast clip has large raw changes
// of its own, so a transition is judged by its discontinuity: per joint, the rotation
// between the output's change from the previous frame and the change the played source
// frames make themselves (inside a blend, A's and B's own changes interpolated at the
// blend weight; a clip's first frame uses its change to the second). Played straight from
// a clip it is zero; across a transition it is what the transition adds to the motion.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "retarget/graph_build.h"

namespace mocap::graph {

struct WalkOptions {
  double seconds = 10.0;                  // length of the output
  std::vector<Eigen::Vector2d> path;      // floor polyline to follow (world XY, metres); empty: random
  bool closed_path = false;               // arc length wraps around (also when the ends coincide)
  double horizon_seconds = 2.0;           // look-ahead of each search
  double commit_seconds = 0.25;           // motion kept from each search
  long max_expansions = 100000;           // search budget per step (then the best so far)
  uint64_t seed = 1;                      // random walks: the choices; path walks: unused
  bool lock_feet = true;                  // hold planted feet during transition blends
  std::vector<std::string> feet;          // contact joints (empty: names with "toe" or "foot")
  double contact_height_m = 0.03;         // above a foot joint's lowest height in its clip
  double contact_speed_mps = 0.4;         // horizontal speed below which a low foot is planted
  bool IsValid(std::string* error) const;
};

struct WalkSummary {
  int frames = 0;
  int transitions = 0;                  // taken
  int searches = 0;
  long expansions = 0;                  // search nodes visited
  double mean_path_error_m = 0;         // root on the floor vs the path at the same arc length
  double max_path_error_m = 0;
  double path_length_m = 0;             // travelled by the root on the floor
  double max_jump_transition_deg = 0;   // raw: largest joint rotation change per frame at transitions
  double max_jump_clips_deg = 0;        // raw: the same over the frames played from the clips
  double max_discontinuity_deg = 0;     // largest discontinuity per frame at transitions (above)
  double skate_transition_mps = 0;      // mean horizontal speed of planted feet in transition blends
  double skate_clips_mps = 0;           // the same over the frames played from the clips
  double search_seconds = 0;
};

// Throws Error for an unusable graph (no component) or path. `progress` (optional) is
// told the frames written so far and the frames asked for, after each search step.
Motion WalkMotionGraph(const MotionGraph& g, const WalkOptions& opt, WalkSummary* summary = nullptr,
                       const std::function<void(long done, long total)>& progress = {});

// Every transition of a graph played on its own (A's frame a-1, the blend, B's frame
// b+k, feet not locked: that moves the root, not the joints), measured as above.
struct TransitionJump {
  int transition = 0;             // index into the graph's transitions
  double discontinuity_deg = 0;   // largest over the frame pairs across the transition
  double raw_deg = 0;             // largest raw change per frame across the transition
  double source_raw_deg = 0;      // largest raw change per frame in the source frames it joins
};
struct TransitionJumpSummary {
  std::vector<TransitionJump> transitions;
  int worst = -1;                       // the transition with the largest discontinuity
  double max_discontinuity_deg = 0;
  double max_raw_deg = 0;               // over every transition
  double max_source_raw_deg = 0;
};
TransitionJumpSummary MeasureTransitionJumps(const MotionGraph& g);

// A path file: one point per line, "x y" or "x,y" in metres on the floor (world X and Y,
// Z up), '#' starts a comment. Throws Error naming the file and line.
std::vector<Eigen::Vector2d> ReadPathFile(const std::string& path);

}  // namespace mocap::graph
