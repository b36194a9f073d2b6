// Reprojection residuals of one wand observation for the bundle adjustment: the markers
// of one frame's wand seen by one camera. Parameter blocks, in this order:
//   pose   6: angle-axis rvec and tvec, cam_from_world (x_cam = R(rvec) x + tvec)
//   wand   6: marker 0's point and the wand's direction (3 for a single LED: the point)
//   intr   9: fx fy cx cy and the five distortion terms (only when intrinsics are free)
// Marker i is at point + offsets[i] * direction. The direction is differentiated as an
// ambient 3-vector: the adjustment puts it on the unit sphere (SphereManifold).
//
// Two implementations: WandReprojection<N> is the templated functor (automatic or numeric
// differentiation, and the reference in the tests); NewWandCost(..., kAnalytic) returns
// a cost function with hand-written Jacobians, which the adjustment uses.
#pragma once
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "calibrate/wand_bundle.h"
#include "core/camera.h"

namespace mocap::calib {

inline constexpr int kWandIntrSize = 9;  // fx fy cx cy k[5]

template <int N>
struct WandReprojection {
  static constexpr int kWandSize = N == 1 ? 3 : 6;
  LensModel model = LensModel::kPinholeRadtan;
  double intr[kWandIntrSize] = {};  // used when the intrinsics are not a parameter block
  double off[3] = {};
  double obs[2 * N] = {};

  template <typename T>
  bool operator()(const T* pose, const T* wand, T* r) const {
    return Residuals(pose, wand, intr, r);
  }
  template <typename T>
  bool operator()(const T* pose, const T* wand, const T* k, T* r) const {
    return Residuals(pose, wand, k, r);
  }

 private:
  template <typename T, typename K>
  bool Residuals(const T* pose, const T* wand, const K* k, T* r) const {
    for (int i = 0; i < N; ++i) {
      T X[3], p[3];
      for (int a = 0; a < 3; ++a) X[a] = N == 1 ? wand[a] : wand[a] + off[i] * wand[3 + a];
      ceres::AngleAxisRotatePoint(pose, X, p);
      for (int a = 0; a < 3; ++a) p[a] += pose[3 + a];
      const T x = p[0] / p[2], y = p[1] / p[2];
      T xd, yd;
      Intrinsics::DistortWith(model, k + 4, x, y, &xd, &yd);
      r[2 * i] = k[0] * xd + k[2] - obs[2 * i];
      r[2 * i + 1] = k[1] * yd + k[3] - obs[2 * i + 1];
    }
    return true;
  }
};

// A new cost function (the caller owns it) for an observation of n = 1, 2 or 3 markers:
// `offsets` of the markers along the wand, `observed` their distorted pixels (2n values),
// `intr` the camera's packed intrinsics (read only when !free_intrinsics).
ceres::CostFunction* NewWandCost(WandDerivatives how, LensModel model, int n, const double* offsets,
                                 const double* observed, const double* intr, bool free_intrinsics);

}  // namespace mocap::calib
