// Rig look-ups.
#include "core/rig.h"

namespace mocap {

int Rig::Find(const std::string& name) const {
  for (size_t i = 0; i < cameras.size(); ++i)
    if (cameras[i].name == name) return static_cast<int>(i);
  return -1;
}

}  // namespace mocap
