// 2D marker centroids per frame and camera, in raw (distorted) pixel coordinates.
#pragma once
#include <vector>

namespace mocap {

struct Centroid {
  double x = 0, y = 0;    // pixels, (0,0) the centre of the top-left pixel
  float area = 0;         // pixels above threshold
  float intensity = 0;    // summed intensity above the background
};

// frames x cameras x centroids.
struct Detections {
  int num_cameras = 0;
  std::vector<std::vector<std::vector<Centroid>>> frames;

  void Resize(int num_frames, int cameras) {
    num_cameras = cameras;
    frames.assign(num_frames, std::vector<std::vector<Centroid>>(cameras));
  }
  int num_frames() const { return static_cast<int>(frames.size()); }
};

}  // namespace mocap
