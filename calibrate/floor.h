// The world frame from a static L-frame (origin, axes and floor height) or from markers
// resting on the floor (floor plane only). The L-frame's markers are triangulated from
// unlabelled 2D detections with the rig, then matched to a layout by their distances.
//
// Layouts (marker centres in the frame's own coordinates, metres, Z up):
//   cs200     3 markers (OptiTrack CS-200-like): vertex (0,0), long arm end (0,0.20) on +Y,
//             short arm end (0.15,0) on +X; centres 0.010 above the floor.
//   lframe4   4 markers (Qualisys L-frame-like): vertex (0,0), long arm (0.20,0) and
//             (0.50,0) on +X, short arm (0,0.30) on +Y; centres 0.010 above the floor.
//   custom    "x,y,z;x,y,z;x,y,z[;...]": any 3+ markers, given in the world they define.
#pragma once
#include <string>
#include <vector>

#include "calibrate/geometry.h"
#include "core/detections.h"
#include "core/rig.h"

namespace mocap::calib {

struct LFrameLayout {
  std::string name;
  std::vector<Eigen::Vector3d> markers;  // where the markers are in the world they define
  // "cs200", "lframe4" or a custom list; throws UsageError.
  static LFrameLayout Parse(const std::string& text);
};

struct FloorOptions {
  LFrameLayout layout = LFrameLayout::Parse("cs200");  // the L-frame
  double match_tol_m = 0.008;   // a layout distance may differ by this in the reconstruction
  bool with_scale = false;      // also fix the rig's scale from the L-frame (one-LED rigs)
  double cluster_px = 2.0;      // a static marker's detections stay within this over frames
  double max_reproj_px = 3.0;   // a camera supports a 3D point within this
  double marker_radius = 0.007; // floor markers: centre height above the floor
  bool IsValid(std::string* error) const;
};

struct FloorSummary {
  std::string method;                     // "lframe" or "floor-plane"
  std::vector<Eigen::Vector3d> points;    // triangulated static markers, the new world
  double fit_rms_mm = 0;                  // layout fit / plane fit residual
  double scale = 1;                       // applied to the rig (1 unless with_scale)
  int cameras = 0;                        // cameras that saw the markers
  Similarity new_from_old;                // the change of world frame applied
  std::vector<std::string> warnings;      // cameras that do not see the frame where the rig puts it
};

// Static markers, unlabelled, triangulated with the rig: points seen by >= 2 cameras.
std::vector<Eigen::Vector3d> TriangulateStaticMarkers(const Detections& det, const Rig& rig,
                                                      const FloorOptions& opt, int* cameras_used);

// Re-expresses the rig in the L-frame's world. Throws Error when the layout is not found.
FloorSummary SetFloorFromLFrame(const Detections& det, const FloorOptions& opt, Rig* rig);
// Levels the rig on the plane of >= 3 markers resting on the floor (Z up, floor at z = 0,
// origin below their centroid, X kept as close to the old X as the plane allows).
FloorSummary SetFloorFromMarkers(const Detections& det, const FloorOptions& opt, Rig* rig);

}  // namespace mocap::calib
