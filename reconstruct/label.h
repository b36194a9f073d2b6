// Labelling trajectories against a marker set. Early in the take, the frame with the
// most points is fitted by the marker set's template: posed by the skeleton's rest pose
// (heading search + rigid ICP; a T-pose fits as it is), then segment by segment about
// the joints (so any standing pose fits), and each trajectory takes the nearest
// template label. A fit that finds too few markers labels nothing. A trajectory that starts later takes
// the label of a missing marker whose position, predicted from the labelled markers
// of its segment (or its nearest labelled neighbour), lies within a gate.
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
  bool IsValid(std::string* error) const;
};

struct LabelSummary {
  int tpose_frame = -1;         // frame the template was fitted at, -1 if none (or rejected)
  double tpose_fit_rms = 0;     // metres
  double fit_fraction = 0;      // share of the template's markers the fit found
  bool articulated = false;     // the articulated fit (limbs posed) beat the rigid template
  bool fit_accepted = false;    // the fit passed min_fit_fraction and max_fit_rms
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
