// A rig: the cameras of a studio with their intrinsics and poses in the world frame
// (right-handed, Z up, metres).
#pragma once
#include <string>
#include <vector>

#include "core/camera.h"

namespace mocap {

struct Rig {
  std::vector<Camera> cameras;
  int Find(const std::string& name) const;  // -1 if absent
  int size() const { return static_cast<int>(cameras.size()); }
};

}  // namespace mocap
