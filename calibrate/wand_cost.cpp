// Hand-written Jacobians of the wand reprojection residuals. Per marker i:
//   X = point + o_i d,  p = R(w) X + t,  (x, y) = (p.x / p.z, p.y / p.z),
//   (xd, yd) = distort(x, y),  px = (fx xd + cx, fy yd + cy)
// so with A = diag(fx, fy) J_distort d(x, y)/dp (2 x 3):
//   d px / d t = A,  d px / d w = A (-[R X]x) J_l(w),  d px / d point = A R,  d px / d d = o_i A R,
// J_l being the left Jacobian of SO(3): d(R(w) X)/dw = -[R(w) X]x J_l(w).
#include "calibrate/wand_cost.h"

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <type_traits>

namespace mocap::calib {

namespace {

using Mat23 = Eigen::Matrix<double, 2, 3, Eigen::RowMajor>;
using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;

Mat3 Skew(const Vec3& v) {
  Mat3 S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

// R(w) and J_l(w). Below Ceres' threshold (theta^2 <= epsilon) ceres::AngleAxisRotatePoint
// uses R X = X + w x X, whose derivative is -[X]x: the same first order is used here, so
// that the Jacobian is that of the function evaluated; returns true in that case.
bool RotationAndLeftJacobian(const double* w, Mat3* R, Mat3* Jl) {
  const Vec3 v(w[0], w[1], w[2]);
  const double th2 = v.squaredNorm();
  const Mat3 W = Skew(v);
  if (th2 <= std::numeric_limits<double>::epsilon()) {
    *R = Mat3::Identity() + W;
    *Jl = Mat3::Identity();
    return true;
  }
  const double th = std::sqrt(th2);
  const double s = std::sin(th), c = std::cos(th);
  const double sh = std::sin(0.5 * th);
  const double one_minus_c = 2 * sh * sh;  // 1 - cos, without cancellation
  const Vec3 k = v / th;
  *R = c * Mat3::Identity() + one_minus_c * k * k.transpose() + s * Skew(k);
  // J_l = I + (1 - cos)/th^2 W + (th - sin)/th^3 W^2, by series where they cancel.
  double a, b;
  if (th < 1e-3) {
    a = 0.5 - th2 / 24;
    b = 1.0 / 6 - th2 / 120;
  } else {
    a = one_minus_c / th2;
    b = (th - s) / (th2 * th);
  }
  *Jl = Mat3::Identity() + a * W + b * W * W;
  return false;
}

// Distortion of normalized (x, y) as Intrinsics::DistortWith, with its Jacobian J
// (d(xd, yd)/d(x, y)) and, when dk is given, the derivatives with respect to the five
// terms (dk[0][j] of xd, dk[1][j] of yd).
void DistortWithJacobians(LensModel model, const double* k, double x, double y, double* xd,
                          double* yd, Eigen::Matrix2d* J, double (*dk)[5]) {
  const double r2 = x * x + y * y;
  if (model == LensModel::kPinholeRadtan) {
    const double radial = 1 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
    const double dradial = k[0] + r2 * (2 * k[1] + 3 * r2 * k[4]);
    const double xy2 = 2 * x * y;
    *xd = x * radial + k[2] * xy2 + k[3] * (r2 + 2 * x * x);
    *yd = y * radial + k[2] * (r2 + 2 * y * y) + k[3] * xy2;
    (*J)(0, 0) = radial + 2 * x * x * dradial + 2 * k[2] * y + 6 * k[3] * x;
    (*J)(0, 1) = xy2 * dradial + 2 * k[2] * x + 2 * k[3] * y;
    (*J)(1, 0) = (*J)(0, 1);
    (*J)(1, 1) = radial + 2 * y * y * dradial + 6 * k[2] * y + 2 * k[3] * x;
    if (dk) {
      const double r4 = r2 * r2;
      dk[0][0] = x * r2, dk[0][1] = x * r4, dk[0][2] = xy2, dk[0][3] = r2 + 2 * x * x, dk[0][4] = x * r4 * r2;
      dk[1][0] = y * r2, dk[1][1] = y * r4, dk[1][2] = r2 + 2 * y * y, dk[1][3] = xy2, dk[1][4] = y * r4 * r2;
    }
    return;
  }
  // Kannala-Brandt: xd = x thd(th) / r, th = atan(r).
  if (r2 < 1e-18) {
    *xd = x, *yd = y;
    J->setIdentity();
    if (dk)
      for (int j = 0; j < 5; ++j) dk[0][j] = dk[1][j] = 0;
    return;
  }
  const double r = std::sqrt(r2);
  const double th = std::atan(r);
  const double th2 = th * th;
  const double thd = th * (1 + th2 * (k[0] + th2 * (k[1] + th2 * (k[2] + th2 * k[3]))));
  const double dthd = 1 + th2 * (3 * k[0] + th2 * (5 * k[1] + th2 * (7 * k[2] + th2 * 9 * k[3])));
  const double s = thd / r;
  const double ds_dr = (dthd / (1 + r2) * r - thd) / r2;
  *xd = x * s;
  *yd = y * s;
  (*J)(0, 0) = s + x * x * ds_dr / r;
  (*J)(0, 1) = x * y * ds_dr / r;
  (*J)(1, 0) = (*J)(0, 1);
  (*J)(1, 1) = s + y * y * ds_dr / r;
  if (dk) {
    double thp = th * th2;  // th^3, th^5, th^7, th^9
    for (int j = 0; j < 4; ++j, thp *= th2) {
      dk[0][j] = x * thp / r;
      dk[1][j] = y * thp / r;
    }
    dk[0][4] = dk[1][4] = 0;
  }
}

template <int N, bool kFreeIntr>
using AnalyticBase =
    std::conditional_t<kFreeIntr,
                       ceres::SizedCostFunction<2 * N, 6, WandReprojection<N>::kWandSize, kWandIntrSize>,
                       ceres::SizedCostFunction<2 * N, 6, WandReprojection<N>::kWandSize>>;

template <int N, bool kFreeIntr>
class AnalyticWandCost final : public AnalyticBase<N, kFreeIntr> {
 public:
  static constexpr int W = WandReprojection<N>::kWandSize;
  explicit AnalyticWandCost(const WandReprojection<N>& f) : f_(f) {}

  bool Evaluate(double const* const* params, double* res, double** jac) const override {
    const double* pose = params[0];
    const double* wand = params[1];
    const double* k = kFreeIntr ? params[2] : f_.intr;
    Mat3 R, Jl;
    const bool first_order = RotationAndLeftJacobian(pose, &R, &Jl);
    const Vec3 t(pose[3], pose[4], pose[5]);
    const Vec3 P(wand[0], wand[1], wand[2]);
    const Vec3 d = N == 1 ? Vec3::Zero() : Vec3(wand[3], wand[4], wand[5]);
    const bool want_pose = jac && jac[0], want_wand = jac && jac[1];
    const bool want_intr = kFreeIntr && jac && jac[2];
    for (int i = 0; i < N; ++i) {
      const Vec3 X = P + f_.off[i] * d;
      const Vec3 RX = R * X;
      const Vec3 p = RX + t;
      if (!(p.z() > 1e-12)) return false;  // behind the camera: the step is rejected
      const double iz = 1 / p.z();
      const double x = p.x() * iz, y = p.y() * iz;
      double xd, yd, dk[2][5];
      Eigen::Matrix2d Jd;
      DistortWithJacobians(f_.model, k + 4, x, y, &xd, &yd, &Jd, want_intr ? dk : nullptr);
      res[2 * i] = k[0] * xd + k[2] - f_.obs[2 * i];
      res[2 * i + 1] = k[1] * yd + k[3] - f_.obs[2 * i + 1];
      if (!jac) continue;
      // A = diag(fx, fy) Jd [iz 0 -x iz; 0 iz -y iz]
      Mat23 A;
      for (int r = 0; r < 2; ++r) {
        const double fr = k[r] * iz;
        A(r, 0) = fr * Jd(r, 0);
        A(r, 1) = fr * Jd(r, 1);
        A(r, 2) = -fr * (Jd(r, 0) * x + Jd(r, 1) * y);
      }
      if (want_pose) {
        Eigen::Map<Eigen::Matrix<double, 2 * N, 6, Eigen::RowMajor>> Jp(jac[0]);
        // d(R X)/dw = -[R X]x J_l, or -[X]x for the first-order rotation.
        Jp.template block<2, 3>(2 * i, 0) = (A * Skew(first_order ? -X : -RX)) * Jl;
        Jp.template block<2, 3>(2 * i, 3) = A;
      }
      if (want_wand) {
        Eigen::Map<Eigen::Matrix<double, 2 * N, W, Eigen::RowMajor>> Jw(jac[1]);
        const Mat23 AR = A * R;
        Jw.template block<2, 3>(2 * i, 0) = AR;
        if constexpr (N > 1) Jw.template block<2, 3>(2 * i, 3) = f_.off[i] * AR;
      }
      if constexpr (kFreeIntr) {
        if (want_intr) {
          double* r0 = jac[2] + 2 * i * kWandIntrSize;
          double* r1 = r0 + kWandIntrSize;
          r0[0] = xd, r0[1] = 0, r0[2] = 1, r0[3] = 0;
          r1[0] = 0, r1[1] = yd, r1[2] = 0, r1[3] = 1;
          for (int j = 0; j < 5; ++j) {
            r0[4 + j] = k[0] * dk[0][j];
            r1[4 + j] = k[1] * dk[1][j];
          }
        }
      }
    }
    return true;
  }

 private:
  WandReprojection<N> f_;
};

template <int N>
ceres::CostFunction* New(WandDerivatives how, LensModel model, const double* offsets,
                         const double* observed, const double* intr, bool free_intr) {
  constexpr int W = WandReprojection<N>::kWandSize;
  WandReprojection<N> f;
  f.model = model;
  for (int i = 0; i < N; ++i) f.off[i] = offsets[i];
  for (int i = 0; i < 2 * N; ++i) f.obs[i] = observed[i];
  if (!free_intr)
    for (int i = 0; i < kWandIntrSize; ++i) f.intr[i] = intr[i];
  using F = WandReprojection<N>;
  switch (how) {
    case WandDerivatives::kAnalytic:
      if (free_intr) return new AnalyticWandCost<N, true>(f);
      return new AnalyticWandCost<N, false>(f);
    case WandDerivatives::kAutomatic:
      if (free_intr) return new ceres::AutoDiffCostFunction<F, 2 * N, 6, W, kWandIntrSize>(new F(f));
      return new ceres::AutoDiffCostFunction<F, 2 * N, 6, W>(new F(f));
    case WandDerivatives::kNumeric:
      if (free_intr)
        return new ceres::NumericDiffCostFunction<F, ceres::CENTRAL, 2 * N, 6, W, kWandIntrSize>(new F(f));
      return new ceres::NumericDiffCostFunction<F, ceres::CENTRAL, 2 * N, 6, W>(new F(f));
  }
  return nullptr;
}

}  // namespace

ceres::CostFunction* NewWandCost(WandDerivatives how, LensModel model, int n, const double* offsets,
                                 const double* observed, const double* intr, bool free_intrinsics) {
  if (n == 1) return New<1>(how, model, offsets, observed, intr, free_intrinsics);
  if (n == 2) return New<2>(how, model, offsets, observed, intr, free_intrinsics);
  return New<3>(how, model, offsets, observed, intr, free_intrinsics);
}

}  // namespace mocap::calib
