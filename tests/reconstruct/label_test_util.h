// Helpers of the labelling tests (label_test.cpp, real_motion_test.cpp): markers hidden
// for a while, and recorded trajectories handed over as shuffled tracks.
#pragma once
#include <algorithm>
#include <random>
#include <vector>

#include "core/markers.h"
#include "reconstruct/track.h"

namespace mocap::testing {

// Every marker k hidden 1 + k % 2 times, for 10 to 40 frames, starting anywhere from
// `first_frame` to 50 frames before the end.
inline void HideMarkers(MarkerTrajectories* mt, int first_frame, std::mt19937* rng) {
  std::uniform_int_distribution<int> at(first_frame, mt->num_frames - 50), len(10, 40);
  for (int k = 0; k < mt->num_markers(); ++k)
    for (int g = 0; g < 1 + k % 2; ++g) {
      const int f0 = at(*rng), n = len(*rng);
      for (int f = f0; f < f0 + n && f < mt->num_frames; ++f) mt->at(f, k) = MissingPoint();
    }
}

// One track per run of samples of each marker, in the order `rng` shuffles them to;
// `column[i]` is the marker (column of mt) track i follows.
inline std::vector<Track> TracksOf(const MarkerTrajectories& mt, std::mt19937* rng, std::vector<int>* column) {
  std::vector<Track> out;
  std::vector<int> col;
  for (int k = 0; k < mt.num_markers(); ++k) {
    Track t;
    for (int f = 0; f <= mt.num_frames; ++f) {
      if (f < mt.num_frames && mt.valid(f, k)) {
        if (t.pos.empty()) t.start = f;
        t.pos.push_back(mt.at(f, k));
        t.residual.push_back(1e-4f);
        t.cameras.push_back(3);
      } else if (!t.pos.empty()) {
        out.push_back(t);
        col.push_back(k);
        t = Track{};
      }
    }
  }
  std::vector<size_t> order(out.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), *rng);
  std::vector<Track> shuffled;
  column->clear();
  for (size_t i : order) {
    shuffled.push_back(out[i]);
    column->push_back(col[i]);
  }
  return shuffled;
}

}  // namespace mocap::testing
