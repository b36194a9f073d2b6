// Correspondence by pairwise ray proximity, support gathering by reprojection into the
// other cameras, and greedy selection of the best-supported hypotheses.
#include "reconstruct/triangulate.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace mocap {

bool CorrespondOptions::IsValid(std::string* e) const {
  if (!(max_ray_distance > 0)) return *e = "max ray distance must be positive", false;
  if (!(max_reprojection > 0)) return *e = "max reprojection must be positive", false;
  if (min_rays < 2) return *e = "min rays must be at least 2", false;
  if (!(outlier_px >= 0)) return *e = "outlier px must be >= 0", false;
  if (!(outlier_ratio >= 1)) return *e = "outlier ratio must be >= 1", false;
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
  std::vector<Point3D> out;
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
    for (const Observation* x : h.obs) {
      used[x->camera][x->index] = 1;
      if (x->camera < 32) p.cameras |= 1u << x->camera;
    }
    out.push_back(p);
  }
  return out;
}

}  // namespace mocap
