// Online labelling of 3D points, frame by frame, for the live pipeline. The take starts
// as an offline one does (the performer in a T-pose): the first `label.search_seconds`
// of points are buffered and labelled with the offline tracker and labeller
// (TrackPoints + LabelTracks, so the start is labelled exactly as `mocap reconstruct`
// would), then every later frame is labelled as it comes:
//  1. each label seen in the last `track.max_gap` frames predicts itself with constant
//     velocity and takes the closest point within `track.gate` (widened per missed
//     frame as the offline tracker does), closest pairs first;
//  2. a label still without a point is predicted from the labels of its segment seen in
//     this frame (a rigid fit of their T-pose positions onto where they are now, with
//     three or more of them), or else from the labelled marker that was nearest when it
//     was last seen, and takes the closest remaining point within `label.gate`;
//  3. what is left is unlabelled.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "core/markerset.h"
#include "core/skeleton.h"
#include "reconstruct/label.h"
#include "reconstruct/track.h"
#include "reconstruct/triangulate.h"

namespace mocap {

// One frame's labelled markers.
struct LabelledFrame {
  int frame = 0;
  std::vector<Eigen::Vector3d> labelled;  // one per marker of the set; NaN when not seen
  std::vector<float> residual;            // metres from the rays; -1 when not seen
  std::vector<uint32_t> cameras;          // bit c: camera c saw it
  std::vector<Eigen::Vector3d> unlabelled;
  int num_labelled() const;
};

class LiveLabeller {
 public:
  LiveLabeller(const MarkerSet& ms, const Skeleton& skel, double fps, const TrackOptions& track,
               const LabelOptions& label);

  // Adds frame `frame` (frames come in increasing order; skipped frames are gaps) and
  // appends to `out` the frames labelled by it: none while the start is buffered, all
  // buffered frames when labelling begins, then this one.
  void Add(int frame, const std::vector<Point3D>& points, std::vector<LabelledFrame>* out);
  // Labels what is still buffered (a take shorter than the T-pose search).
  void Finish(std::vector<LabelledFrame>* out);

  bool started() const { return started_; }
  const LabelSummary& start_summary() const { return start_; }
  int relabelled() const { return relabelled_; }  // labels picked up again after a gap

 private:
  void Start(std::vector<LabelledFrame>* out);
  LabelledFrame Label(int frame, const std::vector<Point3D>& points);

  MarkerSet ms_;
  Skeleton skel_;
  double fps_;
  TrackOptions track_;
  LabelOptions label_;
  int nl_ = 0;
  int buffer_frames_ = 1;
  bool started_ = false;
  int first_frame_ = -1;
  std::vector<std::vector<Point3D>> buffer_;  // frames first_frame_.. while not started
  std::vector<std::vector<int>> same_segment_;
  std::vector<Eigen::Vector3d> ref_;  // every label at the T-pose
  struct State {
    Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
    bool has_v = false;
    int last = -1;  // frame last seen, -1 never
    std::vector<Eigen::Vector3d> others;  // every label's position when this one was last seen
  };
  std::vector<State> st_;
  LabelSummary start_;
  int relabelled_ = 0;
};

}  // namespace mocap
