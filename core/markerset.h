// A marker set: named markers attached to skeleton segments with offsets in the
// segment's frame (metres).
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

namespace mocap {

struct MarkerDef {
  std::string name;
  std::string segment;  // joint name the marker moves with
  Eigen::Vector3d offset_in_segment = Eigen::Vector3d::Zero();
};

struct MarkerSet {
  std::string name;
  std::vector<MarkerDef> markers;
  int Find(const std::string& label) const;  // exact, or after a "Subject:" prefix; -1 if none
  std::vector<std::string> Labels() const;
};

// Strips a "Subject:" prefix from a C3D label ("Male:LFWT" -> "LFWT").
std::string StripSubjectPrefix(const std::string& label);

}  // namespace mocap
