// Comparison of two motions of one skeleton, shared by the retarget tests.
#pragma once
#include <cmath>

#include "core/rotation.h"
#include "core/skeleton.h"

namespace mocap::testing {

// RMS geodesic angle between the local rotations of every non-root joint, degrees.
inline double AngleRmsDeg(const Skeleton& s, const Motion& a, const Motion& b) {
  double sq = 0;
  long n = 0;
  for (int f = 0; f < a.num_frames; ++f)
    for (int j = 1; j < s.num_joints(); ++j) {
      if (s.joints[j].end_site) continue;
      const double e = RotationAngle(s.LocalRotation(j, a.frame(f)), s.LocalRotation(j, b.frame(f)));
      sq += e * e;
      ++n;
    }
  return Rad2Deg(std::sqrt(sq / n));
}

}  // namespace mocap::testing
