// Triangulation of a point from several cameras' rays, and correspondence of
// indistinguishable markers across all cameras of one frame.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "core/detections.h"
#include "core/rig.h"

namespace mocap {

// One camera's view of one detection, prepared for matching.
struct Observation {
  int camera = 0;
  int index = 0;                    // into that camera's centroids of the frame
  Eigen::Vector2d px{0, 0};         // distorted pixel
  Eigen::Vector3d origin{0, 0, 0};  // camera centre, world
  Eigen::Vector3d dir{0, 0, 1};     // unit ray, world
};

// Least-squares point nearest to all rays (minimises the sum of squared distances).
bool TriangulateRays(const std::vector<const Observation*>& obs, Eigen::Vector3d* point);
// Gauss-Newton refinement of reprojection error; returns the RMS residual in pixels.
double RefinePoint(const Rig& rig, const std::vector<const Observation*>& obs, Eigen::Vector3d* point,
                   int iterations = 5);

struct CorrespondOptions {
  double max_ray_distance = 0.01;  // metres: two rays closer than this may see one marker
  double max_reprojection = 1.5;   // pixels: a camera supports a point within this distance
  int min_rays = 2;                // fewest cameras for a point
  double min_depth = 0.2;          // metres in front of every camera that sees the point
  // Leave-one-out test of each accepted point's rays: the ray farthest (in pixels) from
  // the point triangulated from the others is dropped while that distance exceeds both
  // outlier_px and outlier_ratio x the others' RMS residual (a merged or partly hidden
  // blob's centroid is off by a fraction of a pixel, too little for max_reprojection).
  double outlier_px = 0.15;        // pixels; 0: no test
  double outlier_ratio = 5;        // times the other rays' RMS reprojection residual
  bool IsValid(std::string* error) const;
};

struct Point3D {
  Eigen::Vector3d position{0, 0, 0};
  double residual_px = 0;  // RMS reprojection error, pixels
  double residual_m = 0;   // RMS distance from the rays, metres
  uint32_t cameras = 0;    // bit c: camera c saw it
  int rays = 0;
};

// Prepares a frame's centroids (one list per camera of the rig) for matching.
std::vector<std::vector<Observation>> PrepareObservations(
    const Rig& rig, const std::vector<std::vector<Centroid>>& centroids);

// Matches detections across all cameras at once and triangulates each group. Every
// detection is used by at most one point; points seen by more cameras win.
std::vector<Point3D> CorrespondFrame(const Rig& rig,
                                     const std::vector<std::vector<Observation>>& obs,
                                     const CorrespondOptions& opt);

}  // namespace mocap
