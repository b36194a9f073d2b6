// Accuracy of each stage's result against a synthetic session's ground truth.
#pragma once
#include "core/detections.h"
#include "core/markers.h"
#include "core/skeleton.h"
#include "data-synth/session_synth.h"
#include "formats/report.h"

namespace mocap {

struct EvalOptions {
  double match_px = 1.5;       // a detection within this of a visible marker's true pixel matches it
  double match_m = 0.01;       // a 3D point within this of a true marker matches it
};

// Centroid error (px RMS), detection rate and false detections.
void EvaluateDetections(const synth::SynthTruth& truth, const Detections& det, const EvalOptions& opt,
                        Report* report);
// 3D error (mm RMS) of labelled markers, % of samples seen by 2+ cameras reconstructed,
// % labelled correctly, swapped samples (a label on another true marker), ghost samples
// and the longest run of consecutive ghost samples in one output trajectory.
void EvaluateMarkers(const synth::SynthTruth& truth, const MarkerTrajectories& m, const EvalOptions& opt,
                     Report* report);
// The reference for the 3D stage: every true marker triangulated (least squares, then
// Gauss-Newton on reprojection error, all rays kept) from the detections that truly
// belong to it, i.e. the nearest detection within match_px of its true pixel in every
// camera where it is in front and not hidden by the body. "3D error RMS, true
// correspondences" is over markers with 2+ such rays; "..., clean views" uses only the
// views that touch no other marker's image (the floor the centroid noise allows).
void EvaluateTrueCorrespondences(const synth::SynthTruth& truth, const Detections& det,
                                 const EvalOptions& opt, Report* report);
// Joint-angle error (deg RMS over non-root joints), root and joint position errors.
// Throws Error when the motion is not of the truth's frames (another rate within 0.1%,
// another frame count) or body (under half of its joint names).
void EvaluateMotion(const synth::SynthTruth& truth, const Skeleton& skel, const Motion& motion,
                    Report* report);

}  // namespace mocap
