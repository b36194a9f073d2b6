// Marker set look-ups.
#include "core/markerset.h"

namespace mocap {

std::string StripSubjectPrefix(const std::string& label) {
  const size_t c = label.rfind(':');
  return c == std::string::npos ? label : label.substr(c + 1);
}

int MarkerSet::Find(const std::string& label) const {
  for (size_t i = 0; i < markers.size(); ++i)
    if (markers[i].name == label) return static_cast<int>(i);
  const std::string bare = StripSubjectPrefix(label);
  for (size_t i = 0; i < markers.size(); ++i)
    if (markers[i].name == bare) return static_cast<int>(i);
  return -1;
}

std::vector<std::string> MarkerSet::Labels() const {
  std::vector<std::string> l;
  for (const auto& m : markers) l.push_back(m.name);
  return l;
}

}  // namespace mocap
