// Synthetic performers: procedural motions of the built-in skeleton (a walk along a
// circle, a range-of-motion trial), and the world positions of markers and body
// capsules for any pose.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/body_model.h"
#include "core/markers.h"
#include "core/markerset.h"
#include "core/skeleton.h"
#include "data-synth/render.h"

namespace mocap::synth {

struct PerformanceOptions {
  std::string kind = "walk";  // "walk" or "rom"
  double seconds = 2.0;       // duration; for "rom" 0 means the whole trial
  double fps = 120.0;         // frames per second
  double tpose_seconds = 0.3; // T-pose held at the start (what labelling starts from)
  double speed = 1.2;         // walking speed, m/s
  double path_radius = 1.2;   // the walk follows a circle of this radius, metres
  uint64_t seed = 1;          // small per-take variations of the gait
  bool IsValid(std::string* error) const;
};

// A motion of BuiltinSkeleton(). Its feet never go below the floor (z = 0), and the
// lowest sole point stays within a centimetre of it.
Motion MakePerformance(const Skeleton& skel, const PerformanceOptions& opt);

// World positions of every marker of `ms` for one frame of `motion`.
std::vector<Eigen::Vector3d> MarkerPositions(const Skeleton& skel, const MarkerSet& ms,
                                             const double* frame_values);
// All frames as marker trajectories (labels from the marker set, no gaps).
MarkerTrajectories MarkerTrajectoriesOf(const Skeleton& skel, const MarkerSet& ms,
                                        const Motion& motion);
// The body's capsules in the world for one frame.
std::vector<WorldCapsule> CapsulesInWorld(const Skeleton& skel,
                                          const std::vector<BodyCapsule>& capsules,
                                          const double* frame_values);

}  // namespace mocap::synth
