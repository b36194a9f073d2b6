// Functional joint centres and axes from marker motion, and the plane-normal offset
// for joints a trial does not exercise.
//  - Cluster frames: the rigid motion of a segment's markers (three or more) relative
//    to their shape in a reference frame.
//  - SCoRE (Ehrig et al. 2006, symmetrical centre of rotation estimation): the point
//    fixed in both the parent's and the child's frame, by linear least squares over
//    R_p c_p + t_p = R_c c_c + t_c.
//  - Sphere fit: when only one side has a frame, the other side's markers expressed in
//    it move on spheres about the centre (a shared centre, one radius per marker).
//  - SARA (Ehrig et al. 2007, symmetrical axis of rotation approach): the hinge axis
//    fixed in both frames, from the same linear system's nullspace.
//  - Plane normal: a joint lies a measured distance from its marker along the normal of
//    the plane of three markers; where the three are collinear (a straight limb) the
//    normal is interpolated from the frames around.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "core/markers.h"

namespace mocap {

// Rigid frames of the markers `columns` (3+): frame f maps the reference shape (their
// positions in the first frame where all are seen, in that frame's world coordinates)
// to frame f. valid[f] is 0 where a marker is missing.
void ClusterFrames(const MarkerTrajectories& m, const std::vector<int>& columns,
                   std::vector<Eigen::Isometry3d>* frames, std::vector<char>* valid);

struct CentreEstimate {
  Eigen::Vector3d in_parent = Eigen::Vector3d::Zero();  // in the parent frame's coordinates
  Eigen::Vector3d in_child = Eigen::Vector3d::Zero();   // in the child frame's (SCoRE only)
  double rms = 0;       // metres: disagreement of the two sides (SCoRE) or sphere residual
  int frames = 0;       // frames used
  double conditioning = 0;  // smallest / largest singular value: near 0 = not exercised
  double standard_error = 0;  // metres, sphere fit only: the centre's along its weakest axis
};

CentreEstimate ScoreCentre(const std::vector<Eigen::Isometry3d>& parent,
                           const std::vector<Eigen::Isometry3d>& child, const std::vector<char>& valid);
// `points[k][f]`: marker k of the moving side in frame f, already in the fixed side's
// coordinates (NaN where missing).
CentreEstimate SphereCentre(const std::vector<std::vector<Eigen::Vector3d>>& points);

struct AxisEstimate {
  Eigen::Vector3d axis_in_parent = Eigen::Vector3d::UnitZ(), axis_in_child = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d point_in_parent = Eigen::Vector3d::Zero();  // a point of the axis
  double hinge_ratio = 0;  // smallest / second smallest singular value: near 0 = a clean hinge
};
AxisEstimate SaraAxis(const std::vector<Eigen::Isometry3d>& parent,
                      const std::vector<Eigen::Isometry3d>& child, const std::vector<char>& valid);

// joint[f] = marker[f] + distance * n[f], n the unit normal of (a, b, c) oriented as
// (b - a) x (c - a). Frames where sin(angle at b) < min_sine take n interpolated
// (normalised lerp) from the nearest good frames on each side. NaN where undefined.
std::vector<Eigen::Vector3d> PlaneNormalJoint(const std::vector<Eigen::Vector3d>& a,
                                              const std::vector<Eigen::Vector3d>& b,
                                              const std::vector<Eigen::Vector3d>& c,
                                              const std::vector<Eigen::Vector3d>& marker,
                                              double distance, double min_sine = 0.05);

}  // namespace mocap
