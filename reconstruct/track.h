// Tracking 3D points over frames into trajectories: constant-velocity prediction and
// association of the closest pairs first, trajectories surviving short gaps.
#pragma once
#include <string>
#include <utility>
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

// TrackPoints frame by frame (the same trajectories), with the predictions that seed
// the next frame's correspondence.
class PointTracker {
 public:
  explicit PointTracker(const TrackOptions& opt);
  // Frames in increasing order; a skipped frame is a frame without points.
  void Add(int frame, const std::vector<Point3D>& points);
  // Where the tracks seen in the last frame added expect their points in `frame`
  // (constant velocity).
  void Predict(int frame, std::vector<Eigen::Vector3d>* out) const;
  // The trajectories so far (the tracker is left empty).
  std::vector<Track> Finish();

 private:
  struct Active {
    int track;
    int last;  // last frame seen
    Eigen::Vector3d p, v;
    bool has_v = false;
  };
  struct Cand {
    double d;
    int a, p;
  };
  TrackOptions opt_;
  std::vector<Track> tracks_;
  std::vector<Active> active_;
  std::vector<Cand> cands_;
  std::vector<char> a_used_, p_used_;
  std::vector<std::pair<double, int>> by_x_;  // the frame's points by x (finite ones)
  std::vector<int> bucket_start_, bucket_pts_, cursor_;  // or bucketed by x
  std::vector<int> a_count_, p_count_;  // candidates per track and per point
  int last_frame_ = -1;
};

}  // namespace mocap
