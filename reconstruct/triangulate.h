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
  double area = 0;                  // the detection's area, pixels (0: unknown)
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
  // Shared images: when another accepted point that has no ray in camera c projects
  // onto a point's detection in c (within the blob's radius, sqrt(area / pi), and at
  // least shared_px), that detection is (also) the other marker's image: markers'
  // images merged into one blob, or a ray of a ghost that crosses a real marker's. The
  // ray is dropped (its centroid lies between the markers); a point left with fewer
  // than min_rays is dropped. 0: no test.
  double shared_px = 1.0;          // pixels
  // Seeding from the tracks (FrameMatcher, Reconstruct): each track seen in the previous
  // frame claims, in every camera, the detection nearest its predicted position within
  // seed_gate_px; the claims are triangulated and verified as a proposal is. Only the
  // detections left unclaimed go through the all-pairs matching. false: all-pairs only.
  bool seed = true;
  double seed_gate_px = 4;         // pixels around a prediction's projection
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
// detection is used by at most one point; points seen by more cameras win. This is the
// plain all-pairs reference (options seed and seed_gate_px are ignored); FrameMatcher
// computes the same with precomputed cameras, no per-frame allocation and seeding.
std::vector<Point3D> CorrespondFrame(const Rig& rig,
                                     const std::vector<std::vector<Observation>>& obs,
                                     const CorrespondOptions& opt);

// Correspondence and triangulation frame after frame, for one rig. The cameras'
// rotations, centres and a coarse grid over each image are prepared once; the working
// memory is kept from frame to frame. Not thread-safe: one matcher per thread.
//  1. Seeds: each prediction (a track's expected position in this frame) is projected
//     into every camera and claims the nearest detection within seed_gate_px; with
//     three or more claims it is a proposal like an all-pairs one: refined (from the
//     prediction, which is about as close as the rays' triangulation), stripped of rays
//     over max_reprojection, completed with the nearest detection within
//     max_reprojection in the cameras it lacks. Seeded proposals of three or more rays are
//     accepted greedily (most rays first, then smallest residual), each detection once.
//  2. The detections no seeded point took are matched all-pairs, as CorrespondFrame
//     does, among themselves.
// Every accepted point gets the leave-one-out ray test (CorrespondOptions::outlier_px),
// linearised at the point: each ray's left-out position is one Gauss-Newton step from it.
//  3. The shared-image test over all accepted points (CorrespondOptions::shared_px).
// Rays are computed (detections undistorted) only where a path needs them: the
// detections left to the all-pairs matching, and a point triangulated from its rays.
// A point's residual_m is then taken from its rays' reprojection residuals and
// Jacobians (first order: relative error about the distance over the depth).
class FrameMatcher {
 public:
  FrameMatcher(const Rig& rig, const CorrespondOptions& opt);
  // centroids: one list per camera of the rig (missing cameras have none);
  // predictions: where points are expected in this frame (none: all-pairs only).
  void Match(const std::vector<std::vector<Centroid>>& centroids,
             const std::vector<Eigen::Vector3d>& predictions, std::vector<Point3D>* out);

 private:
  struct Cam {
    Eigen::Matrix3d R, Rt;  // cam_from_world and its transpose
    Eigen::Vector3d t, centre;
    Intrinsics in;
    bool posed = true;
  };
  struct Obs {
    Eigen::Vector2d px;
    Eigen::Vector3d dir;  // unit ray, world (where ray > 0)
    int ray;              // 0: not computed yet (Rays), 1: dir holds it, -1: none (undistortion failed)
    int camera;
    double area;
  };
  // A ray's reprojection residual and its Jacobian with respect to the point.
  struct Lin {
    Eigen::Vector2d r;
    Eigen::Matrix<double, 2, 3> J;
    bool ok;
  };
  struct Hyp {
    Eigen::Vector3d X;
    std::vector<int> obs;  // into obs_
    std::vector<Lin> lin;  // per ray of obs, at X (as Refine left them)
    Eigen::Matrix3d H;     // Refine's last normal equations (zero: none)
    double residual = 0;
    bool seeded = false;
  };
  bool Project(int c, const Eigen::Vector3d& X, Eigen::Vector2d* px) const;
  // fn(i) for every detection i of camera c in the grid cells within gate of px.
  template <typename Fn>
  void ForCells(int c, const Eigen::Vector2d& px, double gate, Fn fn) const;
  int Nearest(int c, const Eigen::Vector2d& px, double gate, bool unused_only) const;
  void Rays(const int* idx, size_t n);
  bool Triangulate(const std::vector<int>& obs, Eigen::Vector3d* X);
  double Refine(Hyp* h, int iterations);
  enum class StepResult { kSingular, kConverged, kMoved };
  StepResult Step(Hyp* h, const Eigen::Vector3d& g, int it, int m, double* prev_step, double* rms);
  double RefineAny(Hyp* h, int iterations);
  double RefineRadtan(Hyp* h, int iterations);
  bool Solve(Hyp* h, bool from_x = false);
  void Gather(Hyp* h, bool unused_only) const;
  void RejectOutliers(Hyp* h);
  Hyp& NewHyp();
  Point3D MakePoint(const Hyp& h);
  void Select(size_t first, std::vector<Point3D>* out);
  void AllPairs(std::vector<Point3D>* out);
  bool MarkShared();
  void DropSharedRays(std::vector<Point3D>* out);

  CorrespondOptions opt_;
  std::vector<Cam> cams_;
  // Per camera, R (row after row), t, fx fy cx cy and the radtan k1 k2 p1 p2 k3, which
  // RefineRadtan loads two cameras at a time.
  static constexpr size_t kParams = 21;
  std::vector<double> cam_par_;
  // The frame's detections, camera after camera (obs_start_[c] .. obs_start_[c + 1]), and
  // each camera's grid: cell k holds grid_obs_[cell_start_[c][k] .. cell_start_[c][k + 1]].
  std::vector<Obs> obs_;
  std::vector<int> obs_start_;
  uint64_t frame_cams_ = 0;  // bit c: camera c has detections this frame (the first 64)
  std::vector<char> used_;
  int cell_w_ = 0, cell_h_ = 0;
  double cell_px_ = 0, inv_cell_px_ = 0;
  // The grid column (n = cell_w_) or row (n = cell_h_) of pixel coordinate v, clamped to
  // the grid: floor(v / cell_px_) through the reciprocal (monotonic in v, so a gate's
  // cells always hold every detection within it; exact for the power-of-two cell).
  int Cell(double v, int n) const {
    const double q = v * inv_cell_px_;
    return !(q >= 0) ? 0 : q >= n - 1 ? n - 1 : static_cast<int>(q);
  }
  std::vector<std::vector<int>> cell_start_;
  std::vector<int> grid_obs_;
  std::vector<int> obs_cell_, cursor_;  // scratch of the grid's counting sort
  // Proposals (a pool reused across frames) and scratch space.
  std::vector<Hyp> pool_;
  size_t hyps_ = 0;
  std::vector<size_t> order_;
  std::vector<size_t> accepted_;          // per output point: its proposal
  // Scratch of MarkShared: per accepted point, its cameras (bit c); per detection, its
  // ray's number or -1; per ray, its point; per camera, the largest squared blob radius.
  std::vector<uint64_t> shared_has_;
  std::vector<int> shared_ray_, shared_point_;
  std::vector<double> shared_gate2_;
  std::vector<char> shared_;  // per ray: its detection is another point's image too
  std::vector<std::vector<int>> member_;  // per detection: proposals containing it
  std::vector<int> free_;
  std::vector<int> leftover_start_, leftover_;
  std::vector<double> leftover_dir_;  // the leftover rays' directions, x y z after another
  std::vector<int> leftover_pass_;    // scratch of AllPairs
};

}  // namespace mocap
