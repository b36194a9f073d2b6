// Marker trajectory storage.
#include "core/markers.h"

#include <map>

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

namespace {
std::string PrefixOf(const std::string& label) {
  const size_t c = label.rfind(':');
  return c == std::string::npos ? std::string() : label.substr(0, c);
}
}  // namespace

std::string RepeatedLabels(const std::vector<std::string>& labels) {
  std::map<std::string, std::vector<size_t>> at;
  for (size_t i = 0; i < labels.size(); ++i) at[labels[i]].push_back(i + 1);
  std::string out;
  int told = 0, more = 0;
  for (size_t i = 0; i < labels.size(); ++i) {
    auto it = at.find(labels[i]);
    if (it == at.end() || it->second.size() < 2) continue;
    if (told == 8) {
      ++more;
    } else {
      std::string cols;
      for (size_t k = 0; k < it->second.size(); ++k)
        cols += (k == 0 ? "" : k + 1 == it->second.size() ? " and " : ", ") + std::to_string(it->second[k]);
      out += (out.empty() ? "" : ", ") + labels[i] + " (columns " + cols + ")";
      ++told;
    }
    at.erase(it);
  }
  if (more > 0) out += " and " + std::to_string(more) + " more";
  return out;
}

std::vector<std::string> SubjectsOf(const MarkerTrajectories& m, const MarkerSet& set) {
  std::vector<std::string> subjects;
  for (const std::string& l : m.labels) {
    bool known = false;
    for (const MarkerDef& d : set.markers) known = known || d.name == StripSubjectPrefix(l);
    if (!known) continue;
    const std::string p = PrefixOf(l);
    bool seen = false;
    for (const std::string& s : subjects) seen = seen || s == p;
    if (!seen) subjects.push_back(p);
  }
  return subjects;
}

MarkerTrajectories SelectSubject(const MarkerTrajectories& m, const std::string& subject) {
  std::vector<int> keep;
  std::vector<std::string> names;
  for (int k = 0; k < m.num_markers(); ++k)
    if (PrefixOf(m.labels[k]) == subject) {
      keep.push_back(k);
      names.push_back(m.labels[k]);
    }
  MarkerTrajectories out;
  out.fps = m.fps;
  out.Resize(m.num_frames, names);
  for (int f = 0; f < m.num_frames; ++f)
    for (size_t j = 0; j < keep.size(); ++j) {
      const size_t from = m.index(f, keep[j]), to = out.index(f, int(j));
      out.points[to] = m.points[from];
      if (from < m.residual.size()) out.residual[to] = m.residual[from];
      if (from < m.cameras.size()) out.cameras[to] = m.cameras[from];
    }
  return out;
}

}  // namespace mocap
