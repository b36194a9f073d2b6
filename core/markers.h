// 3D marker trajectories: a fixed set of labelled (or unlabelled) markers over frames,
// with gaps. What C3D and TRC files hold.
#pragma once
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace mocap {

struct MarkerTrajectories {
  double fps = 120.0;
  int num_frames = 0;
  std::vector<std::string> labels;  // one per marker; unlabelled ones are named "*<n>"
  // num_frames x num_markers, frame-major. A gap is NaN in all three coordinates.
  std::vector<Eigen::Vector3d> points;
  // Per sample: the residual in metres (>0; RMS distance of the point from the camera
  // rays that made it, as C3D's residual word), 0 for a filled sample, -1 for a gap.
  std::vector<float> residual;
  // Per sample: bit c set when camera c saw the marker (C3D's camera mask, cameras 0..6;
  // kept to 32 bits here).
  std::vector<uint32_t> cameras;

  int num_markers() const { return static_cast<int>(labels.size()); }
  void Resize(int frames, const std::vector<std::string>& names);
  size_t index(int frame, int marker) const { return size_t(frame) * labels.size() + marker; }
  Eigen::Vector3d& at(int f, int m) { return points[index(f, m)]; }
  const Eigen::Vector3d& at(int f, int m) const { return points[index(f, m)]; }
  bool valid(int f, int m) const { return !std::isnan(points[index(f, m)].x()); }
  int Find(const std::string& label) const;  // exact or after a subject prefix; -1 if none
};

struct MarkerSet;
// The subjects whose markers of SET the trajectories hold, in order of first appearance:
// the prefix of "Jane:LFWT" ("Jane"), "" for labels without one.
std::vector<std::string> SubjectsOf(const MarkerTrajectories& m, const MarkerSet& set);
// One subject's markers: the labels with that prefix ("" for none), the prefix kept.
MarkerTrajectories SelectSubject(const MarkerTrajectories& m, const std::string& subject);

// Labels given to more than one column, said as "LFWT (columns 3 and 9), ..." (columns
// from 1); empty when every label is unique. Find() takes the first of them.
std::string RepeatedLabels(const std::vector<std::string>& labels);

inline Eigen::Vector3d MissingPoint() {
  const double n = std::nan("");
  return Eigen::Vector3d(n, n, n);
}

}  // namespace mocap
