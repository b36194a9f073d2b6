// Marker trajectory storage.
#include "core/markers.h"

#include "core/markerset.h"

namespace mocap {

void MarkerTrajectories::Resize(int frames, const std::vector<std::string>& names) {
  num_frames = frames;
  labels = names;
  const size_t n = size_t(frames) * names.size();
  points.assign(n, MissingPoint());
  residual.assign(n, -1.0f);
  cameras.assign(n, 0u);
}

int MarkerTrajectories::Find(const std::string& label) const {
  for (size_t i = 0; i < labels.size(); ++i)
    if (labels[i] == label) return static_cast<int>(i);
  const std::string bare = StripSubjectPrefix(label);
  for (size_t i = 0; i < labels.size(); ++i)
    if (StripSubjectPrefix(labels[i]) == bare) return static_cast<int>(i);
  return -1;
}

}  // namespace mocap
