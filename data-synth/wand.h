// Synthetic calibration captures with ground truth: wand waves (a wand of 1, 2 or 3
// collinear markers waved through the volume, seen as unlabelled, noisy 2D centroids
// with missing and gross detections) and static L-frame / floor-marker captures.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/detections.h"
#include "core/rig.h"

namespace mocap::synth {

struct WandWaveOptions {
  int frames = 3000;                       // frames of the wave
  double fps = 120;                        // frame rate written to session.json
  std::vector<double> spacings{0.5};       // metres between consecutive markers; {0}: one LED
  double noise_px = 0.1;                   // Gaussian centroid noise, per axis, pixels
  double missing_fraction = 0;             // detections dropped at random
  double outlier_fraction = 0;             // detections moved by 3..30 px (reflections, merges)
  double spurious_per_frame = 0;           // mean count of extra blobs per camera and frame
  int reflections = 0;                     // static bright spots per camera, in every frame (noise_px jitter)
  double merge_px = 4;                     // markers closer than this in an image are not detected
  Eigen::Vector3d volume_min{-2.3, -2.3, 0.1};  // the wand's centre stays in this box, metres
  Eigen::Vector3d volume_max{2.3, 2.3, 2.5};
  double speed = 1.0;                      // how fast the wave sweeps the volume (1: ~0.8 m/s)
  uint64_t seed = 1;
  bool IsValid(std::string* error) const;
};

struct WandWave {
  Detections detections;                               // shuffled per camera and frame: unlabelled
  std::vector<std::vector<Eigen::Vector3d>> markers;   // frames x wand markers, world, metres
};

WandWave SynthesizeWandWave(const Rig& rig, const WandWaveOptions& opt);

// Writes a wand session: session.json, detections.csv, intrinsics.json (the rig's
// intrinsics, no poses), truth/rig.json, truth/wand.csv and truth/wand.json.
void WriteWandSession(const std::string& dir, const Rig& rig, const WandWave& wave,
                      const WandWaveOptions& opt);

struct StaticMarkersOptions {
  int frames = 60;              // frames of the capture
  double fps = 120;
  double noise_px = 0.1;        // per axis
  uint64_t seed = 1;
  bool IsValid(std::string* error) const;
};

// Detections of static markers (an L-frame, markers on the floor) over some frames.
Detections SynthesizeStaticMarkers(const Rig& rig, const std::vector<Eigen::Vector3d>& points_in_world,
                                   const StaticMarkersOptions& opt);

}  // namespace mocap::synth
