// Correspondence by pairwise ray proximity, support gathering by reprojection into the
// other cameras, and greedy selection of the best-supported hypotheses: the plain
// reference (CorrespondFrame) and the seeded, allocation-free FrameMatcher.
#include "reconstruct/triangulate.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace mocap {

namespace {

// The shared-image test's squared radius of a detection's blob of `area` pixels (at least
// lim pixels).
inline double BlobRadius2(double lim, double area) { return std::max(lim * lim, area > 0 ? area / M_PI : 0.0); }

// Of two points found twice over (the shared-image test), whether point j (rays_j rays,
// RMS residual res_j) is the better copy of point i: more rays, then a smaller residual,
// then the lower index.
inline bool BetterCopy(size_t rays_j, double res_j, int j, size_t rays_i, double res_i, int i) {
  return rays_j != rays_i ? rays_j > rays_i : res_j != res_i ? res_j < res_i : j < i;
}

// The shared-image test (CorrespondOptions::shared_px) over a frame's accepted points.
// Point i lies at X(i) and has rays(i) rays, its k-th in camera cam(i, k) through the
// detection at px(i, k); project(c, X, &px) projects into camera c. Sets (*shared)[r]
// for each ray r (numbered point after point) whose detection another point, one with
// no ray in that camera, projects onto: within the radius of the detection's blob of
// area(i, k) pixels, and at least `lim` pixels. Of two points within `same_m` of each
// other, only the better (more rays, then a smaller RMS residual(i)) takes rays from
// the other: they are one marker found twice through disjoint cameras, and must not
// take each other's rays (the better copy stays). Cameras from the 64th on are not
// tested. `proj` and `has` are scratch.
template <typename XFn, typename RaysFn, typename ResFn, typename CamFn, typename PxFn, typename AreaFn,
          typename ProjectFn>
bool MarkSharedRays(int n, int nc, double lim, double same_m, XFn X, RaysFn rays, ResFn residual, CamFn cam,
                    PxFn px, AreaFn area, ProjectFn project, std::vector<Eigen::Vector2d>* proj,
                    std::vector<uint64_t>* has, std::vector<char>* shared) {
  nc = std::min(nc, 64);
  has->assign(n, 0);
  int total = 0;
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < rays(i); ++k)
      if (cam(i, k) < nc) (*has)[i] |= 1ull << cam(i, k);
    total += rays(i);
  }
  shared->assign(total, 0);
  if (!(lim > 0) || n < 2) return false;
  // Each point projected into the cameras it has no ray in; per camera, the points that
  // project into it (a ray need only be tested against those: about one in four).
  // The projections are kept with the list, contiguous per camera.
  struct Lacking {
    Eigen::Vector2d px;
    int j;
  };
  thread_local std::vector<Lacking> lacking;
  thread_local std::vector<int> lacking_start;
  proj->resize(static_cast<size_t>(n) * nc);
  lacking.clear();
  lacking_start.assign(static_cast<size_t>(nc) + 1, 0);
  for (int c = 0; c < nc; ++c) {
    lacking_start[c] = static_cast<int>(lacking.size());
    for (int j = 0; j < n; ++j) {
      Eigen::Vector2d& pj = (*proj)[static_cast<size_t>(j) * nc + c];
      if (!((*has)[j] >> c & 1u) && project(c, X(j), &pj) && pj.allFinite()) lacking.push_back({pj, j});
    }
  }
  lacking_start[nc] = static_cast<int>(lacking.size());
  bool any = false;
  for (int i = 0, r = 0; i < n; ++i)
    for (int k = 0; k < rays(i); ++k, ++r) {
      const int c = cam(i, k);
      if (c >= nc) continue;
      const Eigen::Vector2d q = px(i, k);
      const double a = area(i, k);
      const double r2 = BlobRadius2(lim, a);
      for (int t = lacking_start[c]; t < lacking_start[c + 1] && !(*shared)[r]; ++t) {
        const Lacking& L = lacking[t];
        const int j = L.j;  // never i: i has a ray in c
        if ((L.px - q).squaredNorm() >= r2) continue;
        const bool better = BetterCopy(rays(j), residual(j), j, rays(i), residual(i), i);
        if (!better && (X(j) - X(i)).squaredNorm() < same_m * same_m) continue;
        (*shared)[r] = 1;
      }
      any |= (*shared)[r] != 0;
    }
  return any;
}

}  // namespace

bool CorrespondOptions::IsValid(std::string* e) const {
  if (!(max_ray_distance > 0)) return *e = "max ray distance must be positive", false;
  if (!(max_reprojection > 0)) return *e = "max reprojection must be positive", false;
  if (min_rays < 2) return *e = "min rays must be at least 2", false;
  if (!(outlier_px >= 0)) return *e = "outlier px must be >= 0", false;
  if (!(outlier_ratio >= 1)) return *e = "outlier ratio must be >= 1", false;
  if (!(shared_px >= 0 && shared_px < 100)) return *e = "shared px must be in [0, 100)", false;
  if (!(seed_gate_px > 0 && seed_gate_px < 1000)) return *e = "seed gate must be in (0, 1000) px", false;
  return true;
}

bool TriangulateRays(const std::vector<const Observation*>& obs, Eigen::Vector3d* point) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Observation* o : obs) {
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - o->dir * o->dir.transpose();
    A += P;
    b += P * o->origin;
  }
  Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
  if (ldlt.info() != Eigen::Success) return false;
  // Near-parallel rays leave A nearly singular: refuse rather than return a far point.
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(A).eigenvalues();
  if (ev[0] < 1e-6 * std::max(1.0, ev[2])) return false;
  *point = ldlt.solve(b);
  return point->allFinite();
}

double RefinePoint(const Rig& rig, const std::vector<const Observation*>& obs, Eigen::Vector3d* X,
                   int iterations) {
  double rms = 0;
  for (int it = 0; it <= iterations; ++it) {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    double sq = 0;
    int n = 0;
    for (const Observation* o : obs) {
      const Camera& c = rig.cameras[o->camera];
      const Eigen::Matrix3d R = c.pose.R();
      const Eigen::Vector3d pc = R * *X + c.pose.tvec;
      Eigen::Vector2d px;
      Eigen::Matrix<double, 2, 3> J;
      if (!c.intrinsics.ProjectCam(pc, &px, &J)) continue;
      const Eigen::Vector2d r = px - o->px;
      const Eigen::Matrix<double, 2, 3> Jw = J * R;
      H += Jw.transpose() * Jw;
      g += Jw.transpose() * r;
      sq += r.squaredNorm();
      ++n;
    }
    rms = n ? std::sqrt(sq / n) : 0;
    if (it == iterations || n < 2) break;
    const Eigen::Vector3d dx = H.ldlt().solve(-g);
    if (!dx.allFinite()) break;
    *X += dx;
    if (dx.norm() < 1e-9) {
      iterations = it + 1;  // one more pass to report the residual at the new point
    }
  }
  return rms;
}

std::vector<std::vector<Observation>> PrepareObservations(
    const Rig& rig, const std::vector<std::vector<Centroid>>& cents) {
  std::vector<std::vector<Observation>> obs(rig.cameras.size());
  for (size_t c = 0; c < rig.cameras.size() && c < cents.size(); ++c) {
    const Camera& cam = rig.cameras[c];
    const Eigen::Matrix3d Rt = cam.pose.R().transpose();
    const Eigen::Vector3d centre = cam.pose.CentreInWorld();
    obs[c].reserve(cents[c].size());
    for (size_t i = 0; i < cents[c].size(); ++i) {
      Observation o;
      o.camera = static_cast<int>(c);
      o.index = static_cast<int>(i);
      o.px = Eigen::Vector2d(cents[c][i].x, cents[c][i].y);
      o.area = cents[c][i].area;
      const Eigen::Vector2d xn = cam.intrinsics.Undistort(o.px);
      o.origin = centre;
      o.dir = (Rt * Eigen::Vector3d(xn.x(), xn.y(), 1.0)).normalized();
      obs[c].push_back(o);
    }
  }
  return obs;
}

namespace {

struct Hypothesis {
  Eigen::Vector3d X;
  std::vector<const Observation*> obs;
  double residual = 0;
};

// Closest approach of two rays; false when nearly parallel or behind a camera.
bool RayMidpoint(const Observation& a, const Observation& b, double min_depth, Eigen::Vector3d* mid,
                 double* dist) {
  const Eigen::Vector3d w = a.origin - b.origin;
  const double bb = a.dir.dot(b.dir);
  const double den = 1 - bb * bb;
  if (den < 1e-8) return false;
  const double d = a.dir.dot(w), e = b.dir.dot(w);
  const double s = (bb * e - d) / den, t = (e - bb * d) / den;
  if (s < min_depth || t < min_depth) return false;
  const Eigen::Vector3d pa = a.origin + s * a.dir, pb = b.origin + t * b.dir;
  *dist = (pa - pb).norm();
  *mid = 0.5 * (pa + pb);
  return true;
}

// Adds every other camera's nearest detection that reprojects within the limit.
void GatherSupport(const Rig& rig, const std::vector<std::vector<Observation>>& obs,
                   const CorrespondOptions& o, Hypothesis* h) {
  uint64_t have = 0;
  for (const Observation* x : h->obs) have |= 1ull << x->camera;
  for (size_t c = 0; c < obs.size(); ++c) {
    if (have & (1ull << c)) continue;
    Eigen::Vector2d px;
    if (!rig.cameras[c].Project(h->X, &px)) continue;
    const Observation* best = nullptr;
    double bd = o.max_reprojection * o.max_reprojection;
    for (const Observation& x : obs[c]) {
      const double d = (x.px - px).squaredNorm();
      if (d < bd) {
        bd = d;
        best = &x;
      }
    }
    if (best) h->obs.push_back(best);
  }
}

// Triangulates, refines, and drops the worst ray while any exceeds the limit.
bool Solve(const Rig& rig, const CorrespondOptions& o, Hypothesis* h) {
  while (static_cast<int>(h->obs.size()) >= o.min_rays) {
    if (!TriangulateRays(h->obs, &h->X)) return false;
    h->residual = RefinePoint(rig, h->obs, &h->X);
    double worst = 0;
    size_t wi = 0;
    for (size_t i = 0; i < h->obs.size(); ++i) {
      Eigen::Vector2d px;
      const Camera& c = rig.cameras[h->obs[i]->camera];
      if (!c.Project(h->X, &px)) return false;
      const double e = (px - h->obs[i]->px).norm();
      if (e > worst) {
        worst = e;
        wi = i;
      }
    }
    if (worst <= o.max_reprojection) return true;
    h->obs.erase(h->obs.begin() + wi);
  }
  return false;
}

// Drops, one at a time, the ray that lies farthest from the point triangulated from
// the other rays, while it is an outlier (see CorrespondOptions::outlier_px).
void RejectOutlierRays(const Rig& rig, const CorrespondOptions& o, Hypothesis* h) {
  if (!(o.outlier_px > 0)) return;
  const size_t keep = static_cast<size_t>(std::max(o.min_rays, 2));
  std::vector<const Observation*> others;
  while (h->obs.size() > keep) {
    double worst = -1, worst_others = 0;
    size_t wi = 0;
    for (size_t i = 0; i < h->obs.size(); ++i) {
      others.clear();
      for (size_t j = 0; j < h->obs.size(); ++j)
        if (j != i) others.push_back(h->obs[j]);
      Eigen::Vector3d Y = h->X;  // already close: two Gauss-Newton steps suffice
      const double rms = RefinePoint(rig, others, &Y, 2);
      Eigen::Vector2d px;
      if (!rig.cameras[h->obs[i]->camera].Project(Y, &px)) continue;
      const double e = (px - h->obs[i]->px).norm();
      if (e > worst) {
        worst = e;
        worst_others = rms;
        wi = i;
      }
    }
    if (worst <= std::max(o.outlier_px, o.outlier_ratio * worst_others)) return;
    h->obs.erase(h->obs.begin() + wi);
    h->residual = RefinePoint(rig, h->obs, &h->X);
  }
}

}  // namespace

std::vector<Point3D> CorrespondFrame(const Rig& rig, const std::vector<std::vector<Observation>>& obs,
                                     const CorrespondOptions& o) {
  std::vector<Hypothesis> hyps;
  const size_t nc = obs.size();
  // A pair already inside an earlier hypothesis would only find that hypothesis again.
  std::vector<std::vector<std::vector<int>>> member(nc);
  for (size_t c = 0; c < nc; ++c) member[c].resize(obs[c].size());
  auto covered = [&](const Observation& x, const Observation& y) {
    for (int i : member[x.camera][x.index])
      for (int j : member[y.camera][y.index])
        if (i == j) return true;
    return false;
  };
  for (size_t a = 0; a < nc; ++a)
    for (size_t b = a + 1; b < nc; ++b)
      for (const Observation& oa : obs[a])
        for (const Observation& ob : obs[b]) {
          if (covered(oa, ob)) continue;
          Eigen::Vector3d mid;
          double dist;
          if (!RayMidpoint(oa, ob, o.min_depth, &mid, &dist) || dist > o.max_ray_distance) continue;
          Hypothesis h;
          h.X = mid;
          h.obs = {&oa, &ob};
          GatherSupport(rig, obs, o, &h);
          if (!Solve(rig, o, &h)) continue;
          const int id = static_cast<int>(hyps.size());
          for (const Observation* x : h.obs) member[x->camera][x->index].push_back(id);
          hyps.push_back(std::move(h));
        }
  // Most rays first, then smallest residual.
  std::sort(hyps.begin(), hyps.end(), [](const Hypothesis& x, const Hypothesis& y) {
    if (x.obs.size() != y.obs.size()) return x.obs.size() > y.obs.size();
    return x.residual < y.residual;
  });
  std::vector<std::vector<char>> used(nc);
  for (size_t c = 0; c < nc; ++c) used[c].assign(obs[c].size(), 0);
  std::vector<Hypothesis*> accepted;
  for (Hypothesis& h : hyps) {
    std::vector<const Observation*> free;
    for (const Observation* x : h.obs)
      if (!used[x->camera][x->index]) free.push_back(x);
    if (static_cast<int>(free.size()) < o.min_rays) continue;
    if (free.size() != h.obs.size()) {
      h.obs = free;
      if (!Solve(rig, o, &h)) continue;
    }
    RejectOutlierRays(rig, o, &h);
    for (const Observation* x : h.obs) used[x->camera][x->index] = 1;
    accepted.push_back(&h);
  }
  // The shared-image test: rays through another point's image are dropped.
  std::vector<Eigen::Vector2d> proj;
  std::vector<uint64_t> has;
  std::vector<char> shared;
  const int n = static_cast<int>(accepted.size());
  if (MarkSharedRays(
          n, static_cast<int>(nc), o.shared_px, o.max_ray_distance, [&](int i) { return accepted[i]->X; },
          [&](int i) { return static_cast<int>(accepted[i]->obs.size()); },
          [&](int i) { return accepted[i]->residual; }, [&](int i, int k) { return accepted[i]->obs[k]->camera; },
          [&](int i, int k) { return accepted[i]->obs[k]->px; }, [&](int i, int k) { return accepted[i]->obs[k]->area; },
          [&](int c, const Eigen::Vector3d& X, Eigen::Vector2d* px) { return rig.cameras[c].Project(X, px); }, &proj,
          &has, &shared)) {
    std::vector<Hypothesis*> kept;
    for (int i = 0, r = 0; i < n; ++i) {
      Hypothesis& h = *accepted[i];
      std::vector<const Observation*> rest;
      for (const Observation* x : h.obs)
        if (!shared[r++]) rest.push_back(x);
      if (rest.size() != h.obs.size()) {
        if (static_cast<int>(rest.size()) < o.min_rays) continue;
        h.obs = rest;
        if (!Solve(rig, o, &h)) continue;
        RejectOutlierRays(rig, o, &h);
      }
      kept.push_back(&h);
    }
    accepted.swap(kept);
  }
  std::vector<Point3D> out;
  for (const Hypothesis* hp : accepted) {
    const Hypothesis& h = *hp;
    Point3D p;
    p.position = h.X;
    p.residual_px = h.residual;
    double rsq = 0;
    for (const Observation* x : h.obs) {
      const Eigen::Vector3d v = h.X - x->origin;
      rsq += (v - v.dot(x->dir) * x->dir).squaredNorm();
    }
    p.residual_m = std::sqrt(rsq / h.obs.size());
    p.rays = static_cast<int>(h.obs.size());
    for (const Observation* x : h.obs)
      if (x->camera < 32) p.cameras |= 1u << x->camera;
    out.push_back(p);
  }
  return out;
}

// ---- FrameMatcher ----

namespace {

constexpr int kSeedMinRays = 3;  // fewer claims are left to the all-pairs matching
constexpr double kCellPx = 64;   // grid cell over each image, pixels
// Gauss-Newton refinement (FrameMatcher::Refine) stops once a step is under kStepM, or
// the estimated distance left to the minimum is under kRemainingM. Where RefinePoint
// converges the points agree to about 1e-12 m (on the benchmark's take, 2.5e-10 m at
// worst, on two-ray points that converge slowly).
constexpr double kStepM = 1e-9;
constexpr double kRemainingM = 1e-12;

// True when the smallest eigenvalue of the symmetric positive semi-definite A is below
// 1e-6 x max(1, largest): near-parallel rays. The determinant bounds it from below
// (lambda_min >= det / (trace / 2)^2), which settles almost every case without the
// eigen-solver.
bool NearlySingular(const Eigen::Matrix3d& A) {
  const double tr = A.trace();
  const double det = A.determinant();
  if (tr > 0 && det / (0.25 * tr * tr) >= 1e-6 * std::max(1.0, tr)) return false;
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(A, Eigen::EigenvaluesOnly).eigenvalues();
  return ev[0] < 1e-6 * std::max(1.0, ev[2]);
}

// Solves the symmetric 3x3 system A x = b through the adjugate (the normal equations
// here are small and well conditioned; an LDLT costs several times more). False when
// A is singular or the solution not finite.
inline bool SolveSymmetric3(const Eigen::Matrix3d& A, const Eigen::Vector3d& b, Eigen::Vector3d* x) {
  const double a00 = A(0, 0), a01 = A(0, 1), a02 = A(0, 2), a11 = A(1, 1), a12 = A(1, 2), a22 = A(2, 2);
  const double c00 = a11 * a22 - a12 * a12, c01 = a02 * a12 - a01 * a22, c02 = a01 * a12 - a02 * a11;
  const double det = a00 * c00 + a01 * c01 + a02 * c02;
  if (!(std::abs(det) > 0)) return false;
  const double c11 = a00 * a22 - a02 * a02, c12 = a01 * a02 - a00 * a12, c22 = a00 * a11 - a01 * a01;
  const double id = 1.0 / det;
  *x = Eigen::Vector3d((c00 * b[0] + c01 * b[1] + c02 * b[2]) * id, (c01 * b[0] + c11 * b[1] + c12 * b[2]) * id,
                       (c02 * b[0] + c12 * b[1] + c22 * b[2]) * id);
  return x->allFinite();
}

// Radial-tangential distortion (Intrinsics::Distort for kPinholeRadtan) of the normalized
// point (x, y), written out; r2 = x^2 + y^2 and radial are returned for the Jacobian.
inline void RadtanDistort(const double* k, double x, double y, double* xd, double* yd, double* r2,
                          double* radial) {
  *r2 = x * x + y * y;
  *radial = 1 + *r2 * (k[0] + *r2 * (k[1] + *r2 * k[4]));
  const double xy2 = 2 * x * y;
  *xd = x * *radial + k[2] * xy2 + k[3] * (*r2 + 2 * x * x);
  *yd = y * *radial + k[2] * (*r2 + 2 * y * y) + k[3] * xy2;
}

// d(distorted)/d(normalized) of RadtanDistort at (x, y), as Intrinsics::DistortJacobian
// without the focal lengths: [a b; b d] (the matrix is symmetric for this model).
inline void RadtanJacobian(const double* k, double x, double y, double r2, double radial, double* a, double* b,
                           double* d) {
  const double dr = k[0] + r2 * (2 * k[1] + 3 * r2 * k[4]);  // d radial / d r2
  *a = radial + 2 * x * x * dr + 2 * k[2] * y + 6 * k[3] * x;
  *b = 2 * x * y * dr + 2 * k[2] * x + 2 * k[3] * y;
  *d = radial + 2 * y * y * dr + 6 * k[2] * y + 2 * k[3] * x;
}

// Intrinsics::ProjectCam of the camera point pc (no Jacobian), the radtan model written
// out (the other goes through ProjectCam).
inline bool ProjectPoint(const Intrinsics& in, const Eigen::Vector3d& pc, Eigen::Vector2d* px) {
  if (in.model != LensModel::kPinholeRadtan) return in.ProjectCam(pc, px);
  if (pc.z() <= 1e-12) return false;
  const double iz = 1.0 / pc.z();
  double xd, yd, r2, radial;
  RadtanDistort(in.dist.data(), pc.x() * iz, pc.y() * iz, &xd, &yd, &r2, &radial);
  *px = Eigen::Vector2d(in.fx * xd + in.cx, in.fy * yd + in.cy);
  return true;
}

// Intrinsics::ProjectCam with its Jacobian, for the pinhole-radtan model written out
// (the other model goes through ProjectCam): pixel and d(pixel)/d(world point) for the
// camera point pc = R X + t. With u = (R.row(0) - x R.row(2)) / z and v likewise for y
// (d(x, y)/d(X)), the rows are fx (a u + b v) and fy (b u + d v).
inline bool ProjectWithJacobian(const Intrinsics& in, const Eigen::Matrix3d& R, const Eigen::Vector3d& pc,
                                Eigen::Vector2d* px, Eigen::Matrix<double, 2, 3>* Jw) {
  if (in.model != LensModel::kPinholeRadtan) {
    Eigen::Matrix<double, 2, 3> J;
    if (!in.ProjectCam(pc, px, &J)) return false;
    Jw->noalias() = J * R;
    return true;
  }
  if (pc.z() <= 1e-12) return false;
  const double* k = in.dist.data();
  const double iz = 1.0 / pc.z();
  const double x = pc.x() * iz, y = pc.y() * iz;
  double xd, yd, r2, radial, a, b, d;
  RadtanDistort(k, x, y, &xd, &yd, &r2, &radial);
  RadtanJacobian(k, x, y, r2, radial, &a, &b, &d);
  *px = Eigen::Vector2d(in.fx * xd + in.cx, in.fy * yd + in.cy);
  const double fa = in.fx * a * iz, fb = in.fx * b * iz, gb = in.fy * b * iz, gd = in.fy * d * iz;
  for (int j = 0; j < 3; ++j) {
    const double u = R(0, j) - x * R(2, j), v = R(1, j) - y * R(2, j);
    (*Jw)(0, j) = fa * u + fb * v;
    (*Jw)(1, j) = gb * u + gd * v;
  }
  return true;
}

// The undistortion of four normalized points (tx, ty), lane l through the radtan lens of
// coefficients k[l], at once: Undistort's iteration (below) with the distortion and its
// Jacobian written out in one pass, no pixel scaling. The lanes run in lockstep, a lane
// that has converged (or met a singular Jacobian) is left as it is, so the four
// dependency chains interleave instead of running one after the other.
void UndistortRadtan4(const double* const* k, const double* tx, const double* ty, double* x, double* y) {
  bool active[4];
  for (int l = 0; l < 4; ++l) {
    double xd, yd, r2, radial;
    RadtanDistort(k[l], tx[l], ty[l], &xd, &yd, &r2, &radial);
    x[l] = 2 * tx[l] - xd;
    y[l] = 2 * ty[l] - yd;
    if (!std::isfinite(x[l]) || !std::isfinite(y[l])) x[l] = tx[l], y[l] = ty[l];
    active[l] = true;
  }
  for (int it = 0; it < 20; ++it) {
    bool any = false;
    for (int l = 0; l < 4; ++l) {
      double xd, yd, r2, radial, a, b, d;
      RadtanDistort(k[l], x[l], y[l], &xd, &yd, &r2, &radial);
      const double ex = xd - tx[l], ey = yd - ty[l];
      RadtanJacobian(k[l], x[l], y[l], r2, radial, &a, &b, &d);
      const double det = a * d - b * b;
      const bool step = active[l] && !(ex * ex + ey * ey < 1e-24) && !(std::abs(det) < 1e-12);
      const double id = 1.0 / det;
      const double nx = x[l] - (d * ex - b * ey) * id, ny = y[l] - (a * ey - b * ex) * id;
      x[l] = step ? nx : x[l];
      y[l] = step ? ny : y[l];
      active[l] = step;
      any |= step;
    }
    if (!any) break;
  }
}

// Intrinsics::Undistort's Newton iteration, started one fixed-point step closer
// (x = target - (distort(x) - x)), which saves an iteration or two on a mild lens; for
// the lens models other than radtan, which UndistortRadtan4 writes out.
Eigen::Vector2d Undistort(const Intrinsics& in, const Eigen::Vector2d& px) {
  const Eigen::Vector2d target((px.x() - in.cx) / in.fx, (px.y() - in.cy) / in.fy);
  double xd, yd;
  in.Distort(target.x(), target.y(), &xd, &yd);
  Eigen::Vector2d xn(2 * target.x() - xd, 2 * target.y() - yd);
  if (!xn.allFinite()) xn = target;
  for (int it = 0; it < 20; ++it) {
    in.Distort(xn.x(), xn.y(), &xd, &yd);
    const Eigen::Vector2d err(xd - target.x(), yd - target.y());
    if (err.squaredNorm() < 1e-24) break;
    Eigen::Matrix2d J = in.DistortJacobian(xn);
    J.row(0) /= in.fx;
    J.row(1) /= in.fy;
    if (std::abs(J.determinant()) < 1e-12) break;
    xn -= J.inverse() * err;
  }
  return xn;
}

}  // namespace

FrameMatcher::FrameMatcher(const Rig& rig, const CorrespondOptions& opt) : opt_(opt) {
  std::string why;
  if (!opt_.IsValid(&why)) throw UsageError("correspond: " + why);
  cams_.resize(rig.cameras.size());
  int max_w = 1, max_h = 1;
  for (size_t c = 0; c < cams_.size(); ++c) {
    const Camera& cam = rig.cameras[c];
    Cam& k = cams_[c];
    k.R = cam.pose.R();
    k.Rt = k.R.transpose();
    k.t = cam.pose.tvec;
    k.centre = -(k.Rt * k.t);
    k.in = cam.intrinsics;
    const Intrinsics& in = cam.intrinsics;
    const double par[kParams] = {k.R(0, 0), k.R(0, 1), k.R(0, 2), k.R(1, 0), k.R(1, 1), k.R(1, 2), k.R(2, 0),
                                 k.R(2, 1), k.R(2, 2), k.t.x(), k.t.y(), k.t.z(), in.fx, in.fy, in.cx, in.cy,
                                 in.dist[0], in.dist[1], in.dist[2], in.dist[3], in.dist[4]};
    cam_par_.insert(cam_par_.end(), par, par + kParams);
    max_w = std::max(max_w, cam.intrinsics.width);
    max_h = std::max(max_h, cam.intrinsics.height);
  }
  cell_px_ = kCellPx;
  inv_cell_px_ = 1.0 / kCellPx;
  cell_w_ = static_cast<int>(std::ceil(max_w / cell_px_)) + 1;
  cell_h_ = static_cast<int>(std::ceil(max_h / cell_px_)) + 1;
  cell_start_.resize(cams_.size());
  for (auto& v : cell_start_) v.assign(static_cast<size_t>(cell_w_) * cell_h_ + 1, 0);
}

inline bool FrameMatcher::Project(int c, const Eigen::Vector3d& X, Eigen::Vector2d* px) const {
  const Cam& k = cams_[c];
  return ProjectPoint(k.in, k.R * X + k.t, px);
}

template <typename Fn>
inline void FrameMatcher::ForCells(int c, const Eigen::Vector2d& px, double gate, Fn fn) const {
  const int x0 = Cell(px.x() - gate, cell_w_), x1 = Cell(px.x() + gate, cell_w_);
  const int y0 = Cell(px.y() - gate, cell_h_), y1 = Cell(px.y() + gate, cell_h_);
  const std::vector<int>& start = cell_start_[c];
  for (int y = y0; y <= y1; ++y)
    for (int k = start[y * cell_w_ + x0], e = start[y * cell_w_ + x1 + 1]; k < e; ++k) fn(grid_obs_[k]);
}

inline int FrameMatcher::Nearest(int c, const Eigen::Vector2d& px, double gate, bool unused_only) const {
  if (!px.allFinite()) return -1;
  double bd = gate * gate;
  int best = -1;
  ForCells(c, px, gate, [&](int i) {
    if (unused_only && used_[i]) return;
    const double d = (obs_[i].px - px).squaredNorm();
    if (d < bd) {
      bd = d;
      best = i;
    }
  });
  return best;
}

// The rays (Obs::dir) of the detections idx[0..n) that have none yet: those through
// radtan lenses undistorted four at a time (UndistortRadtan4; a lane's result does not
// depend on the others, so a detection's ray is the same whatever it is computed with).
// Obs::ray becomes 1, or -1 where the undistortion gives no finite ray.
void FrameMatcher::Rays(const int* idx, size_t n) {
  // The ray through the undistorted normalized point (x, y) of o's camera.
  auto set_ray = [&](Obs* o, double x, double y) {
    o->dir = (cams_[o->camera].Rt * Eigen::Vector3d(x, y, 1.0)).normalized();
    o->ray = o->dir.allFinite() ? 1 : -1;
  };
  int lane[4];
  int m = 0;
  auto flush = [&] {
    double tx[4], ty[4], x[4], y[4];
    const double* k[4];
    for (int l = 0; l < 4; ++l) {
      const Obs& o = obs_[lane[std::min(l, m - 1)]];
      const Intrinsics& in = cams_[o.camera].in;
      tx[l] = (o.px.x() - in.cx) / in.fx;
      ty[l] = (o.px.y() - in.cy) / in.fy;
      k[l] = in.dist.data();
    }
    UndistortRadtan4(k, tx, ty, x, y);
    for (int l = 0; l < m; ++l) set_ray(&obs_[lane[l]], x[l], y[l]);
    m = 0;
  };
  for (size_t i = 0; i < n; ++i) {
    Obs& o = obs_[idx[i]];
    if (o.ray != 0) continue;
    const Intrinsics& in = cams_[o.camera].in;
    if (in.model != LensModel::kPinholeRadtan) {
      const Eigen::Vector2d xn = Undistort(in, o.px);
      set_ray(&o, xn.x(), xn.y());
      continue;
    }
    o.ray = 2;  // queued (a detection listed twice goes once)
    lane[m++] = idx[i];
    if (m == 4) flush();
  }
  if (m > 0) flush();
}

bool FrameMatcher::Triangulate(const std::vector<int>& obs, Eigen::Vector3d* X) {
  Rays(obs.data(), obs.size());
  for (int i : obs)
    if (obs_[i].ray < 0) return false;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (int i : obs) {
    const Obs& o = obs_[i];
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - o.dir * o.dir.transpose();
    A += P;
    b += P * cams_[o.camera].centre;
  }
  if (NearlySingular(A)) return false;  // near-parallel rays: no far point
  return SolveSymmetric3(A, b, X);
}

// One Gauss-Newton step of a refinement pass: solves h->H dx = -g (the pass's normal
// equations, m rays) and moves h->X by dx. Converged: the step is under kStepM
// (RefinePoint's test), or the steps shrink so fast (by q = step / previous) that the
// rest of the way to the minimum, about step q / (1 - q), is under kRemainingM. The
// residuals at the moved point then follow from the pass to first order (the error is of
// order |dx|^2, under 1e-12 px for such steps), which saves the pass RefinePoint spends
// on them; *rms becomes theirs.
inline FrameMatcher::StepResult FrameMatcher::Step(Hyp* h, const Eigen::Vector3d& g, int it, int m,
                                                   double* prev_step, double* rms) {
  Eigen::Vector3d dx;
  if (!SolveSymmetric3(h->H, -g, &dx)) return StepResult::kSingular;
  h->X += dx;
  const double step = dx.norm();
  if (step < kStepM || (it > 0 && step < 0.5 * *prev_step && step * step < kRemainingM * (*prev_step - step))) {
    double sq = 0;
    for (Lin& l : h->lin) {
      if (!l.ok) continue;
      l.r.noalias() += l.J * dx;
      sq += l.r.squaredNorm();
    }
    *rms = std::sqrt(sq / m);
    return StepResult::kConverged;
  }
  *prev_step = step;
  return StepResult::kMoved;
}

// RefinePoint with the prepared cameras, of h's point from h's rays; h->lin is left
// holding each ray's residual at the returned point and its Jacobian there (after a
// converged step: at the point one step before, under 1e-9 m away). The normal
// equations are accumulated in their upper triangle. Rays all through radtan lenses
// (the usual case) go two at a time (RefineRadtan); this is the general path.
double FrameMatcher::Refine(Hyp* h, int iterations) {
  bool radtan = true;
  for (int x : h->obs) radtan = radtan && cams_[obs_[x].camera].in.model == LensModel::kPinholeRadtan;
  if (radtan) return RefineRadtan(h, iterations);
  return RefineAny(h, iterations);
}

double FrameMatcher::RefineAny(Hyp* h, int iterations) {
  h->H.setZero();
  double rms = 0;
  const size_t nobs = h->obs.size();
  h->lin.resize(nobs);
  Eigen::Vector3d& X = h->X;
  double prev_step = 0;
  for (int it = 0; it <= iterations; ++it) {
    double h00 = 0, h01 = 0, h02 = 0, h11 = 0, h12 = 0, h22 = 0, g0 = 0, g1 = 0, g2 = 0;
    double sq = 0;
    int n = 0;
    for (size_t i = 0; i < nobs; ++i) {
      const Obs& o = obs_[h->obs[i]];
      const Cam& k = cams_[o.camera];
      Eigen::Vector2d px;
      Lin& l = h->lin[i];
      l.ok = ProjectWithJacobian(k.in, k.R, k.R * X + k.t, &px, &l.J);
      if (!l.ok) continue;
      l.r = px - o.px;
      const Eigen::Matrix<double, 2, 3>& J = l.J;
      const double r0 = l.r[0], r1 = l.r[1];
      h00 += J(0, 0) * J(0, 0) + J(1, 0) * J(1, 0);
      h01 += J(0, 0) * J(0, 1) + J(1, 0) * J(1, 1);
      h02 += J(0, 0) * J(0, 2) + J(1, 0) * J(1, 2);
      h11 += J(0, 1) * J(0, 1) + J(1, 1) * J(1, 1);
      h12 += J(0, 1) * J(0, 2) + J(1, 1) * J(1, 2);
      h22 += J(0, 2) * J(0, 2) + J(1, 2) * J(1, 2);
      g0 += J(0, 0) * r0 + J(1, 0) * r1;
      g1 += J(0, 1) * r0 + J(1, 1) * r1;
      g2 += J(0, 2) * r0 + J(1, 2) * r1;
      sq += r0 * r0 + r1 * r1;
      ++n;
    }
    rms = n ? std::sqrt(sq / n) : 0;
    if (it == iterations || n < 2) break;
    h->H << h00, h01, h02, h01, h11, h12, h02, h12, h22;
    if (Step(h, Eigen::Vector3d(g0, g1, g2), it, n, &prev_step, &rms) != StepResult::kMoved) break;
  }
  return rms;
}

namespace {

// Two doubles, one per ray (an SSE2 register): GCC's vector extension.
using V2 = double __attribute__((vector_size(16)));
using M2 = long long __attribute__((vector_size(16)));
inline V2 Splat(double x) { return V2{x, x}; }
inline V2 Keep(M2 m, V2 v) { return reinterpret_cast<V2>(reinterpret_cast<M2>(v) & m); }
inline double Sum(V2 v) { return v[0] + v[1]; }

}  // namespace

// Refine for rays all through radtan lenses: the projection, its Jacobian and the
// residual of two rays at a time, each pair of lanes loaded from the two cameras'
// parameters (cam_par_, kParams per camera). Each ray's residual and Jacobian come out
// as RefineAny's (the same expressions, ray by ray); only the normal equations' sums
// are taken in another order.
double FrameMatcher::RefineRadtan(Hyp* h, int iterations) {
  h->H.setZero();
  const size_t n = h->obs.size();
  h->lin.resize(n);
  Lin pad;  // the second lane of an odd last pair
  Eigen::Vector3d& X = h->X;
  double rms = 0, prev_step = 0;
  int m = 0;
  for (int it = 0; it <= iterations; ++it) {
    const V2 X0 = Splat(X.x()), X1 = Splat(X.y()), X2 = Splat(X.z());
    V2 a00{}, a01{}, a02{}, a11{}, a12{}, a22{}, b0{}, b1{}, b2{}, asq{}, acnt{};
    for (size_t q = 0; q < n; q += 2) {
      const bool two = q + 1 < n;
      const Obs& oa = obs_[h->obs[q]];
      const Obs& ob = obs_[h->obs[two ? q + 1 : q]];
      const double* A = &cam_par_[static_cast<size_t>(oa.camera) * kParams];
      const double* B = &cam_par_[static_cast<size_t>(ob.camera) * kParams];
      auto in = [&](size_t j) { return V2{A[j], B[j]}; };
      const V2 R00 = in(0), R01 = in(1), R02 = in(2), R10 = in(3), R11 = in(4), R12 = in(5), R20 = in(6),
               R21 = in(7), R22 = in(8);
      const V2 pcx = R00 * X0 + R01 * X1 + R02 * X2 + in(9);
      const V2 pcy = R10 * X0 + R11 * X1 + R12 * X2 + in(10);
      const V2 pcz = R20 * X0 + R21 * X1 + R22 * X2 + in(11);
      const M2 ok = (pcz > Splat(1e-12)) & M2{-1, two ? -1 : 0};
      const V2 fx = in(12), fy = in(13), cx = in(14), cy = in(15);
      const V2 k0 = in(16), k1 = in(17), k2 = in(18), k3 = in(19), k4 = in(20);
      const V2 iz = Splat(1.0) / pcz;
      const V2 x = pcx * iz, y = pcy * iz;
      // RadtanDistort and RadtanJacobian.
      const V2 r2 = x * x + y * y;
      const V2 radial = Splat(1.0) + r2 * (k0 + r2 * (k1 + r2 * k4));
      const V2 xy2 = Splat(2.0) * x * y;
      const V2 xd = x * radial + k2 * xy2 + k3 * (r2 + Splat(2.0) * x * x);
      const V2 yd = y * radial + k2 * (r2 + Splat(2.0) * y * y) + k3 * xy2;
      const V2 dr = k0 + r2 * (Splat(2.0) * k1 + Splat(3.0) * r2 * k4);
      const V2 a = radial + Splat(2.0) * x * x * dr + Splat(2.0) * k2 * y + Splat(6.0) * k3 * x;
      const V2 b = Splat(2.0) * x * y * dr + Splat(2.0) * k2 * x + Splat(2.0) * k3 * y;
      const V2 d = radial + Splat(2.0) * y * y * dr + Splat(6.0) * k2 * y + Splat(2.0) * k3 * x;
      const V2 rx = Keep(ok, (fx * xd + cx) - V2{oa.px.x(), ob.px.x()});
      const V2 ry = Keep(ok, (fy * yd + cy) - V2{oa.px.y(), ob.px.y()});
      const V2 fa = fx * a * iz, fb = fx * b * iz, gb = fy * b * iz, gd = fy * d * iz;
      const V2 u0 = R00 - x * R20, v0 = R10 - y * R20;
      const V2 u1 = R01 - x * R21, v1 = R11 - y * R21;
      const V2 u2 = R02 - x * R22, v2 = R12 - y * R22;
      const V2 j00 = Keep(ok, fa * u0 + fb * v0), j10 = Keep(ok, gb * u0 + gd * v0);
      const V2 j01 = Keep(ok, fa * u1 + fb * v1), j11 = Keep(ok, gb * u1 + gd * v1);
      const V2 j02 = Keep(ok, fa * u2 + fb * v2), j12 = Keep(ok, gb * u2 + gd * v2);
      Lin* l[2] = {&h->lin[q], two ? &h->lin[q + 1] : &pad};
      for (int e = 0; e < 2; ++e) {
        l[e]->J << j00[e], j01[e], j02[e], j10[e], j11[e], j12[e];
        l[e]->r = Eigen::Vector2d(rx[e], ry[e]);
        l[e]->ok = ok[e] != 0;
      }
      a00 += j00 * j00 + j10 * j10;
      a01 += j00 * j01 + j10 * j11;
      a02 += j00 * j02 + j10 * j12;
      a11 += j01 * j01 + j11 * j11;
      a12 += j01 * j02 + j11 * j12;
      a22 += j02 * j02 + j12 * j12;
      b0 += j00 * rx + j10 * ry;
      b1 += j01 * rx + j11 * ry;
      b2 += j02 * rx + j12 * ry;
      asq += rx * rx + ry * ry;
      acnt += Keep(ok, Splat(1.0));
    }
    m = static_cast<int>(Sum(acnt));
    double sq = Sum(asq);
    rms = m ? std::sqrt(sq / m) : 0;
    if (it == iterations || m < 2) break;
    const double h01 = Sum(a01), h02 = Sum(a02), h12 = Sum(a12);
    h->H << Sum(a00), h01, h02, h01, Sum(a11), h12, h02, h12, Sum(a22);
    if (Step(h, Eigen::Vector3d(Sum(b0), Sum(b1), Sum(b2)), it, m, &prev_step, &rms) != StepResult::kMoved) break;
  }
  return rms;
}

bool FrameMatcher::Solve(Hyp* h, bool from_x) {
  for (bool first = true; static_cast<int>(h->obs.size()) >= opt_.min_rays; first = false) {
    const bool start = first && from_x;
    if (!start && !Triangulate(h->obs, &h->X)) return false;
    h->residual = Refine(h, 5);
    // Triangulate's near-parallel test, on the normal equations of the reprojection
    // error (the same relative bound; those weigh each ray by about (f / depth)^2).
    if (start && NearlySingular(h->H)) return false;
    // The reprojection errors at the point are the residuals Refine leaves.
    double worst = 0;
    size_t wi = 0;
    for (size_t i = 0; i < h->obs.size(); ++i) {
      if (!h->lin[i].ok) return false;  // behind a camera
      const double e = h->lin[i].r.squaredNorm();
      if (e > worst) {
        worst = e;
        wi = i;
      }
    }
    if (worst <= opt_.max_reprojection * opt_.max_reprojection) return true;
    h->obs.erase(h->obs.begin() + static_cast<long>(wi));
  }
  return false;
}

void FrameMatcher::Gather(Hyp* h, bool unused_only) const {
  auto gather = [&](int c) {
    Eigen::Vector2d px;
    if (!Project(c, h->X, &px)) return;
    const int k = Nearest(c, px, opt_.max_reprojection, unused_only);
    if (k >= 0) h->obs.push_back(k);
  };
  const int nc = static_cast<int>(cams_.size());
  if (nc <= 64) {
    // The cameras with detections and no ray of h yet, in order, through a bit mask.
    uint64_t have = 0;
    for (int x : h->obs) have |= 1ull << obs_[x].camera;
    for (uint64_t todo = frame_cams_ & ~have; todo; todo &= todo - 1) gather(__builtin_ctzll(todo));
    return;
  }
  const size_t have = h->obs.size();
  for (int c = 0; c < nc; ++c) {
    if (obs_start_[c] == obs_start_[c + 1]) continue;
    bool seen = false;
    for (size_t j = 0; j < have && !seen; ++j) seen = obs_[h->obs[j]].camera == c;
    if (!seen) gather(c);
  }
}

// The leave-one-out test of CorrespondFrame's RejectOutlierRays, linearised at the
// point: the point without ray i is one Gauss-Newton step from it (the gradient of the
// other rays' error there is minus ray i's), and every ray's error at that point follows
// from its residual and Jacobian (to about 1e-5 px for the 0.1 mm such a step moves).
// The other rays' summed squared error at the moved point is a quadratic in the step,
// sum_j |r_j|^2 + 2 dx . g_i + dx' H_i dx over j != i, so each left-out ray costs O(1).
// h->lin holds the rays' residuals and Jacobians at h->X (every path that changes the
// rays or the point ends with Refine).
void FrameMatcher::RejectOutliers(Hyp* h) {
  if (!(opt_.outlier_px > 0)) return;
  const size_t keep = static_cast<size_t>(std::max(opt_.min_rays, 2));
  while (h->obs.size() > keep) {
    const size_t n = h->obs.size();
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    double S = 0;
    int m_all = 0;
    for (size_t i = 0; i < n; ++i) {
      const Lin& l = h->lin[i];
      if (!l.ok) continue;
      H.noalias() += l.J.transpose() * l.J;
      g.noalias() += l.J.transpose() * l.r;
      S += l.r.squaredNorm();
      ++m_all;
    }
    double worst = -1, worst_others = 0;
    size_t wi = 0;
    for (size_t i = 0; i < n; ++i) {
      const Lin& li = h->lin[i];
      if (!li.ok) continue;
      const Eigen::Matrix3d Hi = H - li.J.transpose() * li.J;
      const Eigen::Vector3d gi = g - li.J.transpose() * li.r;
      Eigen::Vector3d dx;
      if (!SolveSymmetric3(Hi, -gi, &dx)) dx.setZero();
      // Ray i's error and the others' residuals at the point moved by dx.
      const double e = (li.r + li.J * dx).norm();
      if (e > worst) {
        const int m = m_all - 1;
        const double sq = std::max(0.0, S - li.r.squaredNorm() + 2 * dx.dot(gi) + dx.dot(Hi * dx));
        worst = e;
        worst_others = m ? std::sqrt(sq / m) : 0;
        wi = i;
      }
    }
    if (worst <= std::max(opt_.outlier_px, opt_.outlier_ratio * worst_others)) return;
    h->obs.erase(h->obs.begin() + static_cast<long>(wi));
    h->residual = Refine(h, 5);
  }
}

FrameMatcher::Hyp& FrameMatcher::NewHyp() {
  if (hyps_ == pool_.size()) pool_.emplace_back();
  Hyp& h = pool_[hyps_++];
  h.obs.clear();
  h.residual = 0;
  h.seeded = false;
  return h;
}

// Greedy acceptance of the proposals from `first` on (most rays first, then smallest residual),
// each detection used once, as CorrespondFrame does.
void FrameMatcher::Select(size_t first, std::vector<Point3D>* out) {
  order_.clear();
  for (size_t i = first; i < hyps_; ++i) order_.push_back(i);
  std::sort(order_.begin(), order_.end(), [&](size_t a, size_t b) {
    const Hyp &x = pool_[a], &y = pool_[b];
    if (x.obs.size() != y.obs.size()) return x.obs.size() > y.obs.size();
    return x.residual < y.residual;
  });
  for (size_t i : order_) {
    Hyp& h = pool_[i];
    const int need = h.seeded ? std::max(kSeedMinRays, opt_.min_rays) : opt_.min_rays;
    free_.clear();
    for (int x : h.obs)
      if (!used_[x]) free_.push_back(x);
    if (static_cast<int>(free_.size()) < need) continue;
    if (free_.size() != h.obs.size()) {
      h.obs.swap(free_);
      if (!Solve(&h) || static_cast<int>(h.obs.size()) < need) continue;
    }
    RejectOutliers(&h);
    for (int x : h.obs) used_[x] = 1;
    out->push_back(MakePoint(h));
    accepted_.push_back(i);
  }
}

Point3D FrameMatcher::MakePoint(const Hyp& h) {
  Point3D p;
  p.position = h.X;
  p.residual_px = h.residual;
  // Each ray's distance from the point, from its reprojection residual r and Jacobian J
  // there: the shortest move d with J d = -r, |d|^2 = r' (J J')^-1 r. That is first order:
  // the relative error is about the distance over the depth (on the benchmark's take 3e-6
  // at the median, 5e-4 at worst, for a ghost's 5 mm). The rays themselves are then only
  // needed where a path triangulates.
  double rsq = 0;
  for (size_t i = 0; i < h.obs.size(); ++i) {
    const Lin& l = h.lin[i];
    const double a = l.J.row(0).squaredNorm(), b = l.J.row(0).dot(l.J.row(1)), c = l.J.row(1).squaredNorm();
    const double det = a * c - b * b;
    if (l.ok && det > 0) {
      rsq += std::max(0.0, (c * l.r[0] * l.r[0] - 2 * b * l.r[0] * l.r[1] + a * l.r[1] * l.r[1]) / det);
      continue;
    }
    // No Jacobian (behind the camera after a refinement): the distance from the ray.
    const int x = h.obs[i];
    Rays(&x, 1);
    const Obs& o = obs_[x];
    const Eigen::Vector3d v = h.X - cams_[o.camera].centre;
    if (o.ray > 0) rsq += (v - v.dot(o.dir) * o.dir).squaredNorm();
  }
  p.residual_m = std::sqrt(rsq / static_cast<double>(h.obs.size()));
  p.rays = static_cast<int>(h.obs.size());
  for (int x : h.obs)
    if (obs_[x].camera < 32) p.cameras |= 1u << obs_[x].camera;
  return p;
}

// The shared-image test over every accepted point of the frame: MarkSharedRays (as
// CorrespondFrame runs it) with the same outcome, but each projection of a point into a
// camera it has no ray in looks up the detections near it in that camera's grid, rather
// than every ray of the camera being tested against every such projection. A ray is
// marked when some projection falls within its blob's radius; the order the pairs are
// met in does not change which rays are marked.
bool FrameMatcher::MarkShared() {
  const int n = static_cast<int>(accepted_.size());
  const int nc = std::min(static_cast<int>(cams_.size()), 64);
  auto hyp = [&](int i) -> const Hyp& { return pool_[accepted_[i]]; };
  const double lim = opt_.shared_px;
  // Per detection, the ray (numbered point after point) it is, or -1; per camera, the
  // largest squared radius of those rays' blobs (the gate of the grid look-up).
  shared_ray_.assign(obs_.size(), -1);
  shared_gate2_.assign(static_cast<size_t>(nc), 0.0);
  shared_has_.assign(static_cast<size_t>(n), 0);
  shared_point_.clear();
  int total = 0;
  for (int i = 0; i < n; ++i) {
    for (int x : hyp(i).obs) {
      shared_point_.push_back(i);
      const Obs& o = obs_[x];
      if (o.camera < nc) {
        shared_has_[i] |= 1ull << o.camera;
        shared_ray_[x] = total;
        shared_gate2_[o.camera] = std::max(shared_gate2_[o.camera], BlobRadius2(lim, o.area));
      }
      ++total;
    }
  }
  shared_.assign(static_cast<size_t>(total), 0);
  if (!(lim > 0) || n < 2) return false;
  bool any = false;
  uint64_t with_rays = 0;  // the cameras some point has a ray in
  for (int c = 0; c < nc; ++c)
    if (shared_gate2_[c] > 0) with_rays |= 1ull << c;
  for (int j = 0; j < n; ++j) {
    const Hyp& hj = hyp(j);
    for (uint64_t lacking = with_rays & ~shared_has_[j]; lacking; lacking &= lacking - 1) {
      const int c = __builtin_ctzll(lacking);
      Eigen::Vector2d pj;
      if (!Project(c, hj.X, &pj) || !pj.allFinite()) continue;
      ForCells(c, pj, std::sqrt(shared_gate2_[c]), [&](int x) {
        const int r = shared_ray_[x];
        if (r < 0 || shared_[r]) return;
        const Obs& o = obs_[x];
        if ((pj - o.px).squaredNorm() >= BlobRadius2(lim, o.area)) return;
        const Hyp& hi = hyp(shared_point_[r]);  // the point this ray belongs to
        if (!BetterCopy(hj.obs.size(), hj.residual, j, hi.obs.size(), hi.residual, shared_point_[r]) &&
            (hj.X - hi.X).squaredNorm() < opt_.max_ray_distance * opt_.max_ray_distance)
          return;
        shared_[r] = 1;
        any = true;
      });
    }
  }
  return any;
}

// The shared-image test over every accepted point of the frame (as CorrespondFrame).
void FrameMatcher::DropSharedRays(std::vector<Point3D>* out) {
  const int n = static_cast<int>(accepted_.size());
  auto hyp = [&](int i) -> Hyp& { return pool_[accepted_[i]]; };
  if (!MarkShared()) return;
  size_t kept = 0;
  for (int i = 0, r = 0; i < n; ++i) {
    Hyp& h = hyp(i);
    free_.clear();
    for (int x : h.obs)
      if (!shared_[r++]) free_.push_back(x);
    if (free_.size() != h.obs.size()) {
      if (static_cast<int>(free_.size()) < opt_.min_rays) continue;
      h.obs.swap(free_);
      if (!Solve(&h)) continue;
      RejectOutliers(&h);
      (*out)[i] = MakePoint(h);
    }
    (*out)[kept++] = (*out)[i];
  }
  out->resize(kept);
}

// CorrespondFrame's pairwise proposals over the detections still unused.
void FrameMatcher::AllPairs(std::vector<Point3D>* out) {
  const int nc = static_cast<int>(cams_.size());
  leftover_.clear();
  leftover_start_.assign(static_cast<size_t>(nc) + 1, 0);
  for (int c = 0; c < nc; ++c)
    for (int i = obs_start_[c]; i < obs_start_[c + 1]; ++i)
      if (!used_[i]) leftover_.push_back(i);
  Rays(leftover_.data(), leftover_.size());
  size_t kept = 0;
  for (int c = 0, k = 0; c < nc; ++c) {
    leftover_start_[c] = static_cast<int>(kept);
    for (; k < static_cast<int>(leftover_.size()) && obs_[leftover_[k]].camera == c; ++k)
      if (obs_[leftover_[k]].ray > 0) leftover_[kept++] = leftover_[k];
  }
  leftover_.resize(kept);
  leftover_start_[nc] = static_cast<int>(leftover_.size());
  leftover_dir_.resize(3 * leftover_.size());
  for (size_t k = 0; k < leftover_.size(); ++k)
    for (int j = 0; j < 3; ++j) leftover_dir_[3 * k + j] = obs_[leftover_[k]].dir[j];
  leftover_pass_.resize(leftover_.size() + 1);
  if (member_.size() < obs_.size()) member_.resize(obs_.size());
  for (size_t i = 0; i < obs_.size(); ++i) member_[i].clear();
  auto covered = [&](int x, int y) {
    for (int i : member_[x])
      for (int j : member_[y])
        if (i == j) return true;
    return false;
  };
  const size_t first = hyps_;
  // Two unit rays a and b from centres w apart pass at |b . (w x a)| / |a x b|; the
  // exact test (RayMidpoint) runs on the pairs this cheap one lets through, with a
  // margin for rounding.
  const double lim = 1.001 * opt_.max_ray_distance;
  for (int a = 0; a < nc; ++a)
    for (int b = a + 1; b < nc; ++b) {
      const Eigen::Vector3d w = cams_[a].centre - cams_[b].centre;
      const int b0 = leftover_start_[b], nb = leftover_start_[b + 1] - b0;
      if (nb == 0) continue;
      for (int ka = leftover_start_[a]; ka < leftover_start_[a + 1]; ++ka) {
        const int ia = leftover_[ka];
        const Obs& oa = obs_[ia];
        const Eigen::Vector3d m = w.cross(oa.dir);
        // A looser first pass of the test below over all of b's rays at once (flat
        // arrays, no branches): only the rays it lets through are tested as before.
        const double ax = oa.dir.x(), ay = oa.dir.y(), az = oa.dir.z();
        const double mx = m.x(), my = m.y(), mz = m.z();
        const double* bx = &leftover_dir_[3 * static_cast<size_t>(b0)];
        int passed = 0;
        for (int j = 0; j < nb; ++j) {
          const double* u = bx + 3 * j;
          const double bb = ax * u[0] + ay * u[1] + az * u[2], num = mx * u[0] + my * u[1] + mz * u[2];
          const double den = 1 - bb * bb;
          leftover_pass_[passed] = b0 + j;
          passed += !(den < 0.999e-8 || num * num > 1.001 * lim * lim * den);
        }
        for (int q = 0; q < passed; ++q) {
          const int kb = leftover_pass_[q];
          const int ib = leftover_[kb];
          const Obs& ob = obs_[ib];
          const double bb = oa.dir.dot(ob.dir), num = ob.dir.dot(m);
          const double den = 1 - bb * bb;
          if (den < 1e-8 || num * num > lim * lim * den) continue;
          if (covered(ia, ib)) continue;
          // The closest approach (as RayMidpoint), for the exact distance and depths.
          const double d = oa.dir.dot(w), e = ob.dir.dot(w);
          const double s = (bb * e - d) / den, t = (e - bb * d) / den;
          if (s < opt_.min_depth || t < opt_.min_depth) continue;
          const Eigen::Vector3d pa = cams_[a].centre + s * oa.dir, pb = cams_[b].centre + t * ob.dir;
          if ((pa - pb).norm() > opt_.max_ray_distance) continue;
          Hyp& h = NewHyp();
          h.X = 0.5 * (pa + pb);
          h.obs.push_back(ia);
          h.obs.push_back(ib);
          Gather(&h, true);
          if (!Solve(&h)) {
            --hyps_;
            continue;
          }
          const int id = static_cast<int>(hyps_ - 1);
          for (int x : h.obs) member_[x].push_back(id);
        }
      }
    }
  Select(first, out);
}

void FrameMatcher::Match(const std::vector<std::vector<Centroid>>& cents,
                         const std::vector<Eigen::Vector3d>& predictions, std::vector<Point3D>* out) {
  out->clear();
  const int nc = static_cast<int>(cams_.size());
  // The frame's rays.
  obs_.clear();
  obs_start_.assign(static_cast<size_t>(nc) + 1, 0);
  for (int c = 0; c < nc; ++c) {
    obs_start_[c] = static_cast<int>(obs_.size());
    if (c >= static_cast<int>(cents.size())) continue;
    for (const Centroid& ce : cents[c]) {
      if (!std::isfinite(ce.x) || !std::isfinite(ce.y)) continue;
      Obs o;
      o.px = Eigen::Vector2d(ce.x, ce.y);
      o.dir.setZero();  // by Rays, when a path needs it
      o.ray = 0;
      o.camera = c;
      o.area = ce.area;
      obs_.push_back(o);
    }
  }
  obs_start_[nc] = static_cast<int>(obs_.size());
  frame_cams_ = 0;
  for (int c = 0; c < std::min(nc, 64); ++c)
    if (obs_start_[c] != obs_start_[c + 1]) frame_cams_ |= 1ull << c;
  used_.assign(obs_.size(), 0);
  // Each camera's grid (a counting sort of its detections by cell).
  grid_obs_.resize(obs_.size());
  obs_cell_.resize(obs_.size());
  const int ncell = cell_w_ * cell_h_;
  for (int c = 0; c < nc; ++c) {
    std::vector<int>& start = cell_start_[c];
    std::fill(start.begin(), start.end(), 0);
    for (int i = obs_start_[c]; i < obs_start_[c + 1]; ++i) {
      const Eigen::Vector2d& px = obs_[i].px;
      obs_cell_[i] = Cell(px.y(), cell_h_) * cell_w_ + Cell(px.x(), cell_w_);
      ++start[obs_cell_[i] + 1];
    }
    // start[k]: where cell k's detections begin in grid_obs_ (the camera's block first).
    start[0] = obs_start_[c];
    for (int k = 0; k < ncell; ++k) start[k + 1] += start[k];
    cursor_.assign(start.begin(), start.end() - 1);
    for (int i = obs_start_[c]; i < obs_start_[c + 1]; ++i) grid_obs_[cursor_[obs_cell_[i]]++] = i;
  }
  hyps_ = 0;
  accepted_.clear();
  // 1. Seeded proposals.
  if (opt_.seed) {
    for (const Eigen::Vector3d& P : predictions) {
      if (!P.allFinite()) continue;
      Hyp& h = NewHyp();
      h.seeded = true;
      for (int c = 0; c < nc; ++c) {
        Eigen::Vector2d px;
        if (!Project(c, P, &px)) continue;
        const int k = Nearest(c, px, opt_.seed_gate_px, false);
        if (k >= 0) h.obs.push_back(k);
      }
      const size_t before = h.obs.size();
      h.X = P;  // the refinement starts at the prediction (as close as the rays' triangulation)
      bool ok = static_cast<int>(before) >= std::max(kSeedMinRays, opt_.min_rays) && Solve(&h, true);
      if (ok) {
        const size_t solved = h.obs.size();
        Gather(&h, false);
        if (h.obs.size() != solved) ok = Solve(&h, true);
      }
      if (!ok || static_cast<int>(h.obs.size()) < std::max(kSeedMinRays, opt_.min_rays)) --hyps_;
    }
    Select(0, out);
  }
  // 2. The rest, all-pairs.
  AllPairs(out);
  // 3. Rays through another point's image.
  DropSharedRays(out);
}

}  // namespace mocap
