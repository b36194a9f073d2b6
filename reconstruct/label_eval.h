// Scoring reconstructed, labelled trajectories against the true ones of a synthetic
// session (a performance or a rendered recording): 3D error next to what triangulating
// the true correspondences achieves, coverage, ghosts and their duration, label
// correctness and identity swaps. Works for labelled and unlabelled output alike: each
// output sample is identified with the true marker within `match_m` of it.
#pragma once
#include <string>
#include <vector>

#include "core/detections.h"
#include "core/markers.h"
#include "data-synth/session_synth.h"

namespace mocap {

struct TruthScoreOptions {
  double match_m = 0.01;   // an output sample within this of a true marker is that marker
  double match_px = 1.5;   // a detection within this of a visible marker's true pixel is its image
  bool IsValid(std::string* error) const;
};

struct TruthScore {
  // 3D accuracy over measured output samples (filled ones, residual 0, are left out).
  long measured_samples = 0;  // identified with a true marker
  double rms_mm = 0;
  double max_mm = 0;
  // The same samples triangulated from the true correspondences (every camera that sees
  // the marker cleanly, with its detection), and the ratio of the two RMS errors.
  long oracle_samples = 0;
  double oracle_rms_mm = 0;
  double rms_vs_oracle = 0;
  // Samples of true markers seen cleanly by two or more cameras, and how many of them
  // some output trajectory holds.
  long seen2 = 0, seen2_reconstructed = 0;
  double coverage_pct = 0;
  // Output samples near no true marker; the longest run of them in one trajectory.
  long ghost_samples = 0;
  int longest_ghost_frames = 0;
  // Samples of labelled trajectories (labels the truth has), correct when the sample is
  // that marker; a swap is a labelled trajectory changing which true marker it follows.
  long labelled_samples = 0, labelled_correct = 0;
  double label_correct_pct = 0;
  int swaps = 0;
  int labelled_trajectories = 0, unlabelled_trajectories = 0;
  // Unlabelled output: true markers that one output trajectory follows for most of
  // their seen samples.
  int true_markers_followed = 0;
};

// `out` must have the truth's frame count; `det` (optional, may be null) gives the
// oracle figures. Throws Error when the frame counts differ.
TruthScore ScoreAgainstTruth(const synth::SynthTruth& truth, const Detections* det,
                             const MarkerTrajectories& out, const TruthScoreOptions& opt = {});

}  // namespace mocap
