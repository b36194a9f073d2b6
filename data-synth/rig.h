// Synthetic camera rigs: the default studio ("studio-8") and generated rigs of any
// camera count, resolution, lens and layout.
#pragma once
#include <cstdint>
#include <string>

#include "core/rig.h"

namespace mocap::synth {

struct StudioOptions {
  int cameras = 8;                // how many cameras on the ring
  int width = 1280;               // pixels
  int height = 1024;              // pixels
  double radius = 4.5;            // ring radius, metres
  double mount_height = 2.5;      // mean camera height, metres
  double height_jitter = 0.15;    // +- metres, alternating, so that centres are not coplanar
  double azimuth_jitter_deg = 4;  // +- degrees of deterministic jitter around the ring
  double aim_height = 0.9;        // cameras aim at (0, 0, aim_height): the performer's middle
  double fx = 1000;               // focal length in pixels (fy = fx); 65 x 54 deg field of view
  LensModel model = LensModel::kPinholeRadtan;
  double k1 = -0.06;              // mild radial distortion (radtan k1 / fisheye k1)
  double k2 = 0.012;
  uint64_t seed = 1;              // jitter of azimuths and principal points
  // Returns false (and says why) when a field is out of range.
  bool IsValid(std::string* error) const;
};

Rig MakeStudioRig(const StudioOptions& opt = {});

// Parses "studio-8" / "ring:N[:WxH][:fisheye]"; throws UsageError on a bad spec.
StudioOptions ParseRigSpec(const std::string& spec);

// The cam_from_world pose of a camera at `centre` looking at `target`, image y pointing
// down towards the world's -Z.
CameraPose LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target);

}  // namespace mocap::synth
