// Walks of a motion graph: a motion of a requested length, either a random walk or one
// that follows a path on the floor (Kovar et al. 2002: the error of a walk is the sum
// over its frames of the squared distance between the root on the floor and the path
// point at the same travelled arc length; a branch-and-bound search over the walks of
// a look-ahead horizon picks the best, the first part of it is kept, and the search
// repeats from there). Transitions are blended over the graph's window with the C1 ease
// curve; feet planted during a blend are held in place by moving the root (and the rest
// of the walk with it), so that no sliding is introduced at transitions.
#pragma once
#include <Eigen/Core>
#include <cstdint>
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
  double max_jump_transition_deg = 0;   // largest joint rotation change per frame at transitions
  double max_jump_clips_deg = 0;        // the same over the frames played from the clips
  double skate_transition_mps = 0;      // mean horizontal speed of planted feet in transition blends
  double skate_clips_mps = 0;           // the same over the frames played from the clips
  double search_seconds = 0;
};

// Throws Error for an unusable graph (no component) or path.
Motion WalkMotionGraph(const MotionGraph& g, const WalkOptions& opt, WalkSummary* summary = nullptr);

// A path file: one point per line, "x y" or "x,y" in metres on the floor (world X and Y,
// Z up), '#' starts a comment. Throws Error naming the file and line.
std::vector<Eigen::Vector2d> ReadPathFile(const std::string& path);

}  // namespace mocap::graph
