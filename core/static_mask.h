// Static bright spots in a camera's view (reflections, lamps, other cameras' strobes): a
// detection that stays put, to a fraction of a pixel, for nearly the whole take is no
// marker on a performer or a wand. Reconstruction removes them before correspondence,
// the wand calibration before it looks for the wand.
#pragma once
#include <string>
#include <vector>

#include "core/detections.h"

namespace mocap {

struct StaticMaskOptions {
  bool enabled = true;
  double radius_px = 0.3;     // detections this close to a spot's mean position belong to it
  double min_fraction = 0.9;  // share of the take's frames a spot must be seen in
  double min_seconds = 2.0;   // shorter takes are not masked (a performer may hold still)
  bool IsValid(std::string* error) const;
};

struct StaticSpot {
  int camera = 0;
  double x = 0, y = 0;  // mean position, distorted pixels
  int frames = 0;       // frames it was seen in
};

// Finds the static spots of every camera and removes their detections from `det`.
std::vector<StaticSpot> MaskStaticDetections(Detections* det, double fps, const StaticMaskOptions& opt,
                                             long* removed = nullptr);

}  // namespace mocap
