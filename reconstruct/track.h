// Tracking 3D points over frames into trajectories: constant-velocity prediction and
// association of the closest pairs first, trajectories surviving short gaps.
#pragma once
#include <string>
#include <vector>

#include "reconstruct/triangulate.h"

namespace mocap {

struct TrackOptions {
  double gate = 0.025;  // metres: the farthest a point may lie from a track's prediction
  int max_gap = 4;      // frames a track may go unseen before it ends
  bool IsValid(std::string* error) const;
};

struct Track {
  int start = 0;                       // first frame
  std::vector<Eigen::Vector3d> pos;    // one per frame from start; NaN in gaps
  std::vector<float> residual;         // metres from the rays, -1 in gaps
  std::vector<uint32_t> cameras;
  int label = -1;                      // marker-set index once labelled
  int end() const { return start + static_cast<int>(pos.size()); }  // one past the last frame
  bool has(int f) const;
  int samples() const;                 // frames with a point
};

std::vector<Track> TrackPoints(const std::vector<std::vector<Point3D>>& frames,
                               const TrackOptions& opt);

}  // namespace mocap
