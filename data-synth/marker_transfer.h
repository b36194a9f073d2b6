// A marker set (and body capsules) moved from one skeleton onto another through a joint
// map, and synthetic takes of any skeleton's motion: how a recorded motion (an ASF/AMC
// trial, a BVH) is driven through the synthetic studio wearing the built-in markers.
//
// Placement. Every source joint S whose children are mapped gets a transform from its
// rest-pose frame to the target's T-pose world:
//  - along its axis (the mean of its children's offsets): the axis turned onto the
//    target's (joint to mapped children), lengths along it scaled by the ratio of the
//    two axes, lengths across it by the skeletons' overall scale;
//  - where the children's mean is short (a pelvis: legs left and right, spine up): the
//    children's centroid is matched and offsets from it are scaled by the overall scale.
// A marker then rides the target bone nearest to it among the bones between the mapped
// joint and its mapped children (the trunk's markers spread over lowerback, upperback and
// thorax; the wrist markers on the radius, the finger marker on the hand).
//
// The T-pose: the source's rest pose is its T-pose; the target's rest pose need not be
// (the CMU skeleton stands with its legs 20 degrees apart). Joints with three rotation
// channels are turned, parents first, so that each mapped axis points as the source's
// does. Markers are placed on the target in that posture.
#pragma once
#include <string>
#include <vector>

#include "core/body_model.h"
#include "core/markerset.h"
#include "core/skeleton.h"
#include "data-synth/render.h"
#include "data-synth/rig.h"
#include "data-synth/session_synth.h"

namespace mocap::synth {

struct JointPair {
  std::string source, target;
};

// The built-in skeleton's joints (end sites included) on the CMU ASF skeleton as
// AsfAmcToMotion names its joints (the joint at each bone's start, "root", "<bone>_End").
std::vector<JointPair> BuiltinToCmuJointMap();

// A body capsule whose two ends ride different segments (a trunk bending between them).
struct LinkedCapsule {
  std::string segment_a, segment_b;
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();  // in each segment
  double radius = 0;
};

struct TransferredBody {
  MarkerSet markerset;                   // the source's markers on target segments
  std::vector<LinkedCapsule> capsules;   // the source's body capsules on the target
  std::vector<double> tpose;             // target channel values of the source's rest posture
  Eigen::Matrix3d target_from_source = Eigen::Matrix3d::Identity();  // rest-pose axes
  double scale = 1;                      // target size / source size (across the axes)
  std::vector<int> joint_of_source;      // per source joint: the target joint, -1 unmapped
};

// Throws Error when a map entry names a joint that is not there, or when the map lacks
// the two hip joints (LeftUpLeg, RightUpLeg) that give the body's heading.
TransferredBody TransferBody(const Skeleton& source, const MarkerSet& markers,
                             const std::vector<BodyCapsule>& capsules, const Skeleton& target,
                             const std::vector<JointPair>& map);

std::vector<WorldCapsule> LinkedCapsulesInWorld(const Skeleton& skel,
                                                const std::vector<LinkedCapsule>& capsules,
                                                const double* frame_values);

struct LeadInOptions {
  double hold_seconds = 0.5;   // the T-pose held (what labelling starts from)
  double blend_seconds = 1.0;  // then blended (smoothstep) into the motion's first frame
  bool centre = true;          // move the path's mean (horizontal) to the studio's centre
};

// `motion` of `target` preceded by the T-pose lead-in: the T-pose takes the first frame's
// heading and horizontal place, and the height that keeps its lowest joint where the
// first frame's lowest joint is. The motion's own frames follow unchanged (except for
// the horizontal shift when centring); they start at frame LeadInFrames(...).
Motion WithTposeLeadIn(const Skeleton& target, const TransferredBody& body, const Motion& motion,
                       const LeadInOptions& opt);
int LeadInFrames(const Motion& motion, const LeadInOptions& opt);

// The truth of a synthetic take of `motion` (already with its lead-in) in the studio:
// marker trajectories, each camera's views of them, the body capsules per frame.
SynthTruth MakeTakeTruth(const Skeleton& target, const TransferredBody& body, const Motion& motion,
                         const StudioOptions& rig, const RenderOptions& render);

}  // namespace mocap::synth
