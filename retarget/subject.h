// Subject calibration: from a range-of-motion trial (starting with a T-pose), the
// subject's bone lengths, joint centres and every marker's offset in its segment —
// what makes the per-frame solve fit the person instead of a template.
//
// 1. Scale the template to the subject (its rest markers against the T-pose's).
// 2. Solve the trial with the scaled template (analytic IK) for starting poses.
// 3. Functional joint centres where the markers allow (SCoRE between two tracked
//    segments, a sphere fit when only one side has three markers).
// 4. One Ceres problem over frames spread across the trial: every frame's pose, every
//    joint's offset in its parent, every marker's offset in its segment, fitting the
//    markers (Cauchy loss) and the functional centres, with the T-pose frames held at
//    zero joint angles (the skeleton's rest pose is the subject's T-pose; without a
//    T-pose each segment's points are kept unturned against the template's), weak priors
//    to the template, measured marker-to-joint distances where a hinge leaves the
//    joint's place along its axis unseen (the knee inside its knee marker), and, for
//    the joints the trial leaves without a trustworthy functional centre, their
//    anatomical place: where the template has the joint relative to the markers over
//    it (the elbow beside its elbow marker, the wrist between the wrist markers, the
//    lumbar joint ahead of the posterior pelvis markers), as firm as a marker.
#pragma once
#include <string>
#include <vector>

#include "core/markers.h"
#include "core/markerset.h"
#include "core/skeleton.h"

namespace mocap {

// A measurement taken on the subject: how far a joint centre is from a marker (for
// example half the knee width plus the marker's radius).
struct MarkerJointDistance {
  std::string marker;
  std::string joint;
  double distance = 0;  // metres
};

struct SubjectOptions {
  int max_frames = 480;              // frames of the trial used, spread evenly over it
  double tpose_seconds = 0.2;        // the trial starts with a T-pose this long (0: none)
  double marker_prior_m = 0.03;      // marker offsets move this far from the template freely
  double bone_prior_m = 0.10;        // joint offsets likewise
  double distance_sigma_m = 0.002;   // how firmly the measured distances hold
  double functional_sigma_m = 0.01;  // how firmly functional joint centres pull
  double robust_scale = 0.02;        // metres: Cauchy scale on marker residuals
  bool scale_template = true;        // scale the template to the subject first
  bool functional_centres = true;    // use SCoRE / sphere-fit centres
  // A functional centre is only trusted where the motion determines it: SCoRE's
  // conditioning (smallest / largest singular value) at least this (below it the two
  // segments turned about little more than one axis), and every cluster it rests on
  // rigid, its markers within this RMS of their shape (skin or a second bone under the
  // markers bias the centre).
  double min_score_conditioning = 0.02;
  double max_cluster_rms_m = 0.002;
  double max_sphere_error_m = 0.002;  // a sphere-fit centre's standard error at most this
  // Joints without a functional centre held at the template's place relative to the
  // markers around them (within anchor_radius_m; else the parent's two nearest), in
  // every frame used, with a sigma of this share of the markers' distance from the
  // joint (4.5 mm for an elbow under its marker, 12 mm for the lumbar joint).
  bool anatomical_priors = true;
  double anatomical_sigma_ratio = 0.1;
  double anchor_radius_m = 0.08;
  // Measured distances; empty means the template's own (after scaling) for the joints
  // that a hinge leaves unseen: knees and ankles of the built-in marker set.
  std::vector<MarkerJointDistance> distances;
  // Without a T-pose (tpose_seconds 0) each segment whose joint turns about three axes
  // keeps its points (markers and child joints) unturned against the template's, within
  // this (radians, as firm as a marker in every frame used): the rest pose keeps the
  // template's bone directions. 0: not held.
  double rest_gauge_sigma_rad = 0.01;
  int max_iterations = 100;          // of the Ceres solve
  bool IsValid(std::string* error) const;
};

struct SubjectSummary {
  double template_scale = 1;         // applied in step 1
  int frames_used = 0;
  double rms_residual_m = 0;         // marker residual of the final fit over the frames used
  int iterations = 0;
  bool converged = false;
  struct Centre {
    std::string joint, method;       // "score" or "sphere"
    double rms_m = 0;
    int frames = 0;
  };
  std::vector<Centre> functional;    // joints given a functional centre
  std::vector<std::string> anatomical;  // joints held at their anatomical place instead
  double seconds = 0;
};

struct Subject {
  Skeleton skeleton;   // the template's hierarchy and channels with the subject's offsets
  MarkerSet markerset; // the template's markers with the subject's offsets
};

Subject CalibrateSubject(const Skeleton& template_skeleton, const MarkerSet& template_markers,
                         const MarkerTrajectories& trial, const SubjectOptions& opt,
                         SubjectSummary* summary = nullptr);

// Length of each joint's bone (|offset|) by joint name, end sites included.
std::vector<std::pair<std::string, double>> BoneLengths(const Skeleton& skel);

}  // namespace mocap
