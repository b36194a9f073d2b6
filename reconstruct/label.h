// Labelling trajectories against a marker set. Early in the take, the frame with the
// most points is fitted by the marker set's template: posed by the skeleton's rest pose
// (heading search + rigid ICP; a T-pose fits as it is), then segment by segment about
// the joints, and each trajectory takes the nearest template label. When that fit is
// rejected (the take does not start in a pose the template fits), the trajectories are
// labelled from the segment structure instead: over a window of frames, trajectories on
// one rigid segment keep their distances, so each segment of the marker set is matched
// to a group of trajectories whose distances (mean and spread) agree with the
// template's, the trunk first, then segment by segment across the joints, each joint
// holding the child to its parent; only unambiguous matches are kept. A trajectory that
// starts later takes the label of a missing marker whose position, predicted from the
// labelled markers of its segment (or its nearest labelled neighbour), lies within a gate;
// then, after either start, from the segments posed frame by frame from their labelled
// markers and joints: by a trajectory's whole course, and by its first and last points.
#pragma once
#include <string>
#include <vector>

#include "core/markers.h"
#include "core/markerset.h"
#include "core/skeleton.h"
#include "reconstruct/track.h"

namespace mocap {

struct LabelOptions {
  double tpose_gate = 0.06;    // metres: template-to-point distance accepted at the T-pose
  double gate = 0.03;          // metres: prediction-to-point distance accepted later
  double search_seconds = 1.0; // the T-pose frame is sought in this much of the take's start
  int min_unlabelled_samples = 10;  // shorter unlabelled trajectories are dropped as noise
  // The start-up fit must find this share of the template's markers within tpose_gate,
  // at this RMS or better, or nothing is labelled (another marker set, no body in view).
  double min_fit_fraction = 0.9;
  double max_fit_rms = 0.03;   // metres
  // Labelling from the segment structure (when the start-up fit is rejected).
  bool structure = true;              // off: a rejected fit labels nothing
  double structure_seconds = 1.5;     // window the distances are measured over
  double rigid_sd = 0.012;            // metres: largest spread of a same-segment distance
  double distance_tolerance = 0.02;   // metres, plus distance_tolerance_rel of the distance:
  double distance_tolerance_rel = 0.2;  // template (scaled) vs measured mean distance
  double min_scale = 0.75, max_scale = 1.35;  // subject size vs the template
  double joint_gate = 0.04;           // metres: median residual of a segment's fit with its joint
  double ambiguity_margin = 4.0;      // a rival match must cost this much more (squared sigmas)
  double leftover_gate = 0.05;        // metres: marker within this of its segment's posed template
  bool IsValid(std::string* error) const;
};

struct LabelSummary {
  int tpose_frame = -1;         // frame the template was fitted at, -1 if none (or rejected)
  double tpose_fit_rms = 0;     // metres
  double fit_fraction = 0;      // share of the template's markers the fit found
  bool articulated = false;     // the articulated fit (limbs posed) beat the rigid template
  bool fit_accepted = false;    // the fit passed min_fit_fraction and max_fit_rms
  bool structure = false;       // labelled from the segment structure instead
  int structure_frame = -1;     // first frame of the window it was measured over
  double structure_scale = 0;   // subject size vs the template found there
  int structure_segments = 0;   // segments matched (of those carrying markers)
  int labelled_tracks = 0;
  int relabelled_tracks = 0;    // labelled after the T-pose by prediction
  int unlabelled_tracks = 0;    // kept as "*N"
  int dropped_tracks = 0;       // short unlabelled ones
};

// Labels `tracks` in place (Track::label) and returns the trajectories: one per marker of
// the set (in its order), then the unlabelled ones named "*0", "*1", ...
MarkerTrajectories LabelTracks(std::vector<Track>* tracks, int num_frames, double fps,
                               const MarkerSet& ms, const Skeleton& skel, const LabelOptions& opt,
                               LabelSummary* summary);

// Rigid transform (R, t) minimising sum |R a_i + t - b_i|^2 (Kabsch).
void FitRigid(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b,
              Eigen::Matrix3d* R, Eigen::Vector3d* t);

}  // namespace mocap
