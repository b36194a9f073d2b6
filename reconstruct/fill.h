// Gap filling of marker trajectories. Three methods, each filled sample marked with
// residual 0 (C3D's convention for interpolated data):
//  - spline: a cubic Hermite curve between the samples that bound the gap, with end
//    velocities from the neighbouring samples (short gaps);
//  - rigid: the marker follows the rigid motion of three donor markers that keep their
//    distances to it (learned from the take itself), with the offsets at both ends of
//    the gap blended across it;
//  - pca: low-rank reconstruction of all markers together (iterated truncated SVD on
//    the frames x coordinates matrix, the gaps re-estimated each pass).
// "auto" uses spline up to `spline_max_gap`, rigid where good donors exist, else pca.
#pragma once
#include <string>

#include "core/markers.h"

namespace mocap {

struct FillOptions {
  std::string method = "auto";    // auto | spline | rigid | pca | none
  int max_gap = 240;              // frames; longer gaps stay open
  int spline_max_gap = 10;        // frames: auto uses the spline up to this length
  double donor_max_std = 0.004;   // metres: donors keep their distance within this (std)
  double donor_fallback_std = 0.02;  // metres: else the three most rigid within this
  double pca_energy = 0.995;      // fraction of variance kept by the low-rank model
  int pca_iterations = 60;
  bool fill_unlabelled = false;   // also fill "*N" trajectories
  bool IsValid(std::string* error) const;
};

struct FillSummary {
  int gaps_found = 0;
  int gaps_filled = 0;
  long samples_filled = 0;
  int by_spline = 0, by_rigid = 0, by_pca = 0;
  int left_open = 0;  // too long, at an end of the take, or no method applied
};

// Fills gaps in place. Gaps that touch the first or last frame are left open (there is
// nothing to interpolate towards).
void FillGaps(MarkerTrajectories* m, const FillOptions& opt, FillSummary* summary = nullptr);

}  // namespace mocap
