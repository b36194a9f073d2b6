// Changing the frame rate of marker trajectories and skeleton motions. The output
// covers the same time span: frame i is at time i / fps of the input's clock.
#pragma once
#include "core/markers.h"
#include "core/skeleton.h"

namespace mocap {

// Linear interpolation of each coordinate; a sample next to a gap is a gap.
MarkerTrajectories ResampleMarkers(const MarkerTrajectories& m, double fps);
// Rotations by quaternion slerp of each joint's local rotation, re-expressed in the
// joint's own channel order and kept continuous; positions by linear interpolation.
// Joints with one rotation channel interpolate the angle (the same as slerp about a
// fixed axis); joints with two, or with a repeated axis, interpolate the channels.
Motion ResampleMotion(const Skeleton& skel, const Motion& motion, double fps);

}  // namespace mocap
