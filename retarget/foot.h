// Floor and foot contact: detecting foot plants from the height and speed of each
// foot's contact points (its joint — the heel side — and its toe), locking the feet in
// place during plants by IK on the leg with a blend into and out of each lock, and
// keeping every contact point above the floor.
//
// A contact point's "clearance" is its height above the lowest contact point of the
// rest pose (the skeleton standing flat): the toe touches the floor at 0, the ankle
// stands its own height above it. A foot is below the floor when a point is lower
// than floor + clearance.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/skeleton.h"

namespace mocap {

struct FootOptions {
  // (foot joint, toe joint or end site) per foot; empty: every joint whose name ends in
  // "Foot" (any case) with its first child.
  std::vector<std::pair<std::string, std::string>> feet;
  double floor_z = 0.0;      // world height of the floor, metres
  double height_m = 0.04;    // a point this close to its floor height counts as down
  double speed_mps = 0.35;   // and this slow horizontally (metres per second)
  int min_frames = 8;        // shortest plant, frames
  int blend_frames = 10;     // frames to blend into and out of a lock
  double pose_weight = 0.02; // pull of the leg towards its original angles (per rad)
  bool IsValid(std::string* error) const;
};

struct FootPlant {
  int foot = 0;         // index into the feet
  int begin = 0, end = 0;  // frames [begin, end)
};

struct FootContactPoints {
  std::vector<std::pair<int, int>> feet;  // (foot joint, toe joint) indices
  std::vector<std::pair<double, double>> clearance;  // (foot point, toe point), metres
};
FootContactPoints FindFootContacts(const Skeleton& skel, const FootOptions& opt);

std::vector<FootPlant> DetectFootPlants(const Skeleton& skel, const Motion& motion,
                                        const FootOptions& opt);

struct FootSkate {
  double mean_speed_mps = 0;      // horizontal speed of contact points during the plants
  double max_slide_m = 0;         // largest horizontal travel of a point within one plant
  double mean_slide_m = 0;        // mean over plants of that travel
  int frames_below_floor = 0;     // frames with a contact point below floor + clearance
  double lowest_m = 0;            // lowest (point height - floor - clearance) over the take
};
FootSkate MeasureFootSkate(const Skeleton& skel, const Motion& motion,
                           const std::vector<FootPlant>& plants, const FootOptions& opt);

struct FootLockSummary {
  int plants = 0;
  FootSkate before, after;
  int frames_adjusted = 0;   // frames whose legs were re-solved
  int root_raised = 0;       // frames where the root was lifted to clear the floor
};

// Locks the feet during `plants` (detected on the input when empty) and lifts any
// point below the floor. The motion keeps its channels; only legs (and, if a leg cannot
// reach, the root's height) change.
Motion LockFeet(const Skeleton& skel, const Motion& motion, const FootOptions& opt,
                FootLockSummary* summary = nullptr, std::vector<FootPlant> plants = {});

}  // namespace mocap
