// The synthetic IR camera: renders 8-bit frames of retro-reflective markers as a
// motion-capture camera sees them (dark background with sensor noise, each marker a
// sphere of real diameter drawn anti-aliased at its projected size with a brightness
// falloff, hidden by the performer's body and by nearer markers), and the per-camera
// ground truth of what is visible. Deterministic for a seed.
#pragma once
#include <cstdint>
#include <vector>

#include "core/camera.h"
#include "core/image.h"

namespace mocap::synth {

struct RenderOptions {
  double marker_diameter = 0.014;  // metres
  double noise_sigma = 1.5;        // grey levels of Gaussian sensor noise
  int black_level = 6;             // mean background grey level
  double peak = 200;               // grey level of a marker's centre at 4 m
  double flicker = 0.0;            // relative random brightness change per marker and frame
  int reflections = 0;             // static bright spots per camera (not markers)
  int supersample = 4;             // subsamples per pixel along each axis
  uint64_t seed = 1;
  bool IsValid(std::string* error) const;
};

// A capsule of the body in world coordinates.
struct WorldCapsule {
  Eigen::Vector3d a, b;
  double radius;
};

// Where one marker falls in one camera, and whether the camera sees it cleanly.
struct MarkerView {
  Eigen::Vector2d px{0, 0};  // projection of the sphere's centre (distorted pixels)
  double depth = 0;          // metres along the optical axis
  double radius_px = 0;      // apparent radius
  bool in_front = false;     // in front of the camera and inside the image
  bool occluded = false;     // hidden by the body
  bool merged = false;       // its image overlaps a nearer or farther marker's
  bool visible() const { return in_front && !occluded && !merged; }
};

// Sets `merged` on the markers of one camera whose images touch (closer than the sum of
// their radii plus a pixel): they merge into one blob, neither cleanly visible. Markers
// not in front or occluded take no part.
void MarkMergedViews(std::vector<MarkerView>* views);

// Projects markers into a camera and decides visibility. `markers` may hold NaN points
// (absent markers), which are never visible.
std::vector<MarkerView> ViewMarkers(const Camera& cam, const std::vector<Eigen::Vector3d>& markers,
                                    const std::vector<WorldCapsule>& body,
                                    const RenderOptions& opt);

// Renders one frame. `camera_index` and `frame` seed the noise, flicker and reflections.
Image RenderFrame(const Camera& cam, const std::vector<Eigen::Vector3d>& markers,
                  const std::vector<MarkerView>& views, const RenderOptions& opt,
                  int camera_index, int frame);

}  // namespace mocap::synth
