// L-frame and floor-plane world frames.
#include "calibrate/floor.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numeric>
#include <sstream>

#include "core/error.h"

namespace mocap::calib {

namespace {
// Markers of a layout closer than this cannot be told apart in a reconstruction.
constexpr double kLayoutMinSpacingM = 0.02;
// The layout's second extent (RMS distance from its best line) must be at least this.
constexpr double kLayoutMinWidthM = 0.02;
// Two layout distances closer than this may be confused (twice the match tolerance).
constexpr double kLayoutDistinctM = 0.016;
// Static markers searched for the L-frame, those seen by most cameras first.
constexpr int kMaxFloorCandidates = 24;
// A floor marker lies within this of the floor plane (floors are not quite flat).
constexpr double kFloorPlaneTolM = 0.01;

// A layout must fix origin and axes: markers apart, not on one line, and no relabelling
// of them keeps every distance (a square, an isosceles triangle: the fit could turn or
// flip the frame).
void CheckLayout(const std::vector<Eigen::Vector3d>& m, const std::string& text) {
  const size_t n = m.size();
  if (n > 8) throw UsageError("L-frame '" + text + "': at most 8 markers");
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j)
      if ((m[i] - m[j]).norm() < kLayoutMinSpacingM)
        throw UsageError("L-frame '" + text + "': markers " + std::to_string(i + 1) + " and " + std::to_string(j + 1) +
                         " are closer than 20 mm");
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : m) mean += p / double(n);
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (const auto& p : m) S += (p - mean) * (p - mean).transpose();
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(S / double(n)).eigenvalues();
  if (std::sqrt(std::max(ev(1), 0.0)) < kLayoutMinWidthM)
    throw UsageError("L-frame '" + text + "': the markers lie (nearly) on one line, which leaves the turn about it free");
  std::vector<int> perm(n);
  for (size_t i = 0; i < n; ++i) perm[i] = int(i);
  while (std::next_permutation(perm.begin(), perm.end())) {
    bool same = true;
    for (size_t i = 0; i < n && same; ++i)
      for (size_t j = i + 1; j < n && same; ++j)
        same = std::abs((m[i] - m[j]).norm() - (m[perm[i]] - m[perm[j]]).norm()) < kLayoutDistinctM;
    if (same)
      throw UsageError("L-frame '" + text + "': the markers' distances are symmetric (relabelled, the layout looks "
                       "the same), so its axes are ambiguous; make the arms differ by 2 cm or more");
  }
}
}  // namespace

LFrameLayout LFrameLayout::Parse(const std::string& text) {
  LFrameLayout l;
  l.name = text;
  constexpr double h = 0.010;
  if (text == "cs200") {
    l.markers = {{0, 0, h}, {0, 0.20, h}, {0.15, 0, h}};
  } else if (text == "lframe4") {
    l.markers = {{0, 0, h}, {0.20, 0, h}, {0.50, 0, h}, {0, 0.30, h}};
  } else {
    l.name = "custom";
    std::stringstream ss(text);
    std::string item;
    while (std::getline(ss, item, ';')) {
      Eigen::Vector3d p;
      char c1, c2;
      std::stringstream is(item);
      if (!(is >> p.x() >> c1 >> p.y() >> c2 >> p.z()) || c1 != ',' || c2 != ',')
        throw UsageError("L-frame '" + text + "': expected cs200, lframe4 or x,y,z;x,y,z;x,y,z");
      l.markers.push_back(p);
    }
    if (l.markers.size() < 3) throw UsageError("L-frame '" + text + "': needs at least 3 markers");
    CheckLayout(l.markers, text);
  }
  return l;
}

bool FloorOptions::IsValid(std::string* e) const {
  if (layout.markers.size() < 3) return *e = "the L-frame needs 3 or more markers", false;
  if (!(match_tol_m > 0)) return *e = "match_tol_m must be positive", false;
  if (!(cluster_px > 0 && max_reproj_px > 0)) return *e = "pixel tolerances must be positive", false;
  return true;
}

namespace {

// Static points of one camera: detections clustered over frames, kept when present in
// at least half of the frames, at their median position.
std::vector<Eigen::Vector2d> StaticPoints(const Detections& det, int cam, double tol) {
  struct Cluster {
    std::vector<double> x, y;
    Eigen::Vector2d c;
  };
  std::vector<Cluster> cl;
  for (const auto& frame : det.frames)
    for (const Centroid& p : frame[cam]) {
      const Eigen::Vector2d q(p.x, p.y);
      Cluster* best = nullptr;
      for (Cluster& c : cl)
        if ((c.c - q).norm() < tol) best = &c;
      if (!best) {
        cl.push_back({{}, {}, q});
        best = &cl.back();
      }
      best->x.push_back(q.x());
      best->y.push_back(q.y());
    }
  std::vector<Eigen::Vector2d> out;
  for (Cluster& c : cl) {
    if (static_cast<int>(c.x.size()) * 2 < det.num_frames()) continue;
    // The mean of the detections near the median: as efficient as the mean, as robust
    // as the median.
    std::vector<double> sx = c.x, sy = c.y;
    std::nth_element(sx.begin(), sx.begin() + sx.size() / 2, sx.end());
    std::nth_element(sy.begin(), sy.begin() + sy.size() / 2, sy.end());
    const Eigen::Vector2d med(sx[sx.size() / 2], sy[sy.size() / 2]);
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    int n = 0;
    for (size_t i = 0; i < c.x.size(); ++i)
      if ((Eigen::Vector2d(c.x[i], c.y[i]) - med).norm() < 0.5 * tol) sum += Eigen::Vector2d(c.x[i], c.y[i]), ++n;
    out.push_back(n ? Eigen::Vector2d(sum / n) : med);
  }
  return out;
}

}  // namespace

std::vector<Eigen::Vector3d> TriangulateStaticMarkers(const Detections& det, const Rig& rig,
                                                      const FloorOptions& opt, int* cameras_used) {
  const int C = rig.size();
  std::vector<std::vector<Eigen::Vector2d>> pts(C);
  int used = 0;
  for (int c = 0; c < C; ++c) {
    pts[c] = StaticPoints(det, c, opt.cluster_px);
    used += !pts[c].empty();
  }
  if (cameras_used) *cameras_used = used;
  struct Cand {
    Eigen::Vector3d X;
    int support;
  };
  std::vector<Cand> cands;
  const int need = std::min(3, used);
  for (int a = 0; a < C; ++a)
    for (int b = a + 1; b < C; ++b)
      for (const auto& pa : pts[a])
        for (const auto& pb : pts[b]) {
          Eigen::Vector3d X;
          if (!TriangulatePixels({&rig.cameras[a], &rig.cameras[b]}, {pa, pb}, &X)) continue;
          // Gather every camera with a point near the projection, then re-triangulate.
          std::vector<const Camera*> cs;
          std::vector<Eigen::Vector2d> ps;
          for (int c = 0; c < C; ++c) {
            Eigen::Vector2d proj;
            if (!rig.cameras[c].Project(X, &proj)) continue;
            double best = opt.max_reproj_px;
            const Eigen::Vector2d* hit = nullptr;
            for (const auto& q : pts[c])
              if ((q - proj).norm() < best) best = (q - proj).norm(), hit = &q;
            if (hit) cs.push_back(&rig.cameras[c]), ps.push_back(*hit);
          }
          if (static_cast<int>(cs.size()) < need) continue;
          if (!TriangulatePixels(cs, ps, &X)) continue;
          bool dup = false;
          for (Cand& k : cands)
            if ((k.X - X).norm() < 0.005) {
              dup = true;
              if (static_cast<int>(cs.size()) > k.support) k = {X, static_cast<int>(cs.size())};
            }
          if (!dup) cands.push_back({X, static_cast<int>(cs.size())});
        }
  // Most supported first; ties in a fixed order of position, whatever the detections' order.
  std::sort(cands.begin(), cands.end(), [](const Cand& x, const Cand& y) {
    if (x.support != y.support) return x.support > y.support;
    for (int d = 0; d < 3; ++d)
      if (std::abs(x.X[d] - y.X[d]) > 1e-9) return x.X[d] < y.X[d];
    return false;
  });
  std::vector<Eigen::Vector3d> out;
  for (const Cand& k : cands) out.push_back(k.X);
  return out;
}

FloorSummary SetFloorFromLFrame(const Detections& det, const FloorOptions& opt, Rig* rig) {
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("floor: " + err);
  FloorSummary s;
  s.method = "lframe";
  const std::vector<Eigen::Vector3d> pts = TriangulateStaticMarkers(det, *rig, opt, &s.cameras);
  const auto& L = opt.layout.markers;
  const int k = static_cast<int>(L.size());
  if (static_cast<int>(pts.size()) < k)
    throw Error("floor: found " + std::to_string(pts.size()) + " static markers seen by several cameras, the " +
                opt.layout.name + " L-frame has " + std::to_string(k));
  // Every ordered choice of k of the candidates whose distances match the layout (up to
  // a common scale when the rig's scale is unknown), searched depth first: a partial
  // choice is dropped as soon as one of its distances is off (with the scale of its
  // first pair, twice as loosely, when the scale is free). The candidates are taken in a
  // fixed order (support, then position), so the detections' order changes nothing.
  const int n = std::min<int>(static_cast<int>(pts.size()), kMaxFloorCandidates);
  double best = 1e300, second = 1e300;
  std::vector<int> best_sel, second_sel;
  std::vector<int> sel(k);
  const auto mismatch = [&](int depth, double scale) {
    double worst = 0;
    for (int j = 1; j <= depth; ++j)
      for (int i = 0; i < j; ++i)
        worst = std::max(worst, std::abs(scale * (pts[sel[i]] - pts[sel[j]]).norm() - (L[i] - L[j]).norm()));
    return worst;
  };
  std::function<void(int, std::vector<bool>&)> rec = [&](int depth, std::vector<bool>& taken) {
    if (depth == k) {
      double scale = 1;
      if (opt.with_scale) {
        double num = 0, den = 0;
        for (int i = 0; i < k; ++i)
          for (int j = i + 1; j < k; ++j) num += (L[i] - L[j]).norm(), den += (pts[sel[i]] - pts[sel[j]]).norm();
        scale = num / den;
      }
      const double worst = mismatch(k - 1, scale);
      if (worst < best) {
        second = best, second_sel = best_sel;
        best = worst, best_sel = sel;
      } else if (worst < second) {
        second = worst, second_sel = sel;
      }
      return;
    }
    for (int i = 0; i < n; ++i) {
      if (taken[i]) continue;
      sel[depth] = i;
      if (depth >= 1) {
        double scale = 1, slack = opt.match_tol_m;
        if (opt.with_scale) {
          const double d01 = (pts[sel[0]] - pts[sel[1]]).norm();
          if (!(d01 > 0)) continue;
          scale = (L[0] - L[1]).norm() / d01;
          slack = 2 * opt.match_tol_m + 0.05 * (L[0] - L[1]).norm();
        }
        if (!opt.with_scale || depth >= 2)
          if (mismatch(depth, scale) > slack) continue;
      }
      taken[i] = true;
      rec(depth + 1, taken);
      taken[i] = false;
    }
  };
  std::vector<bool> taken(n, false);
  rec(0, taken);
  if (best > opt.match_tol_m)
    throw Error("floor: no " + std::to_string(k) + " of the " + std::to_string(pts.size()) +
                " static markers match the " + opt.layout.name + " L-frame (" +
                (std::isfinite(best) && best < 1e6 ? "best distance mismatch " + std::to_string(1000 * best) + " mm"
                                                  : std::string("no set of them fits")) +
                ", tolerance " + std::to_string(1000 * opt.match_tol_m) + " mm" +
                (static_cast<int>(pts.size()) > n ? "; only the " + std::to_string(n) + " seen by most cameras were tried"
                                                  : std::string()) +
                ")");
  // Another choice of markers that fits as well (stray markers completing a second copy
  // of the layout) would set another world: which one is meant cannot be told.
  if (second <= opt.match_tol_m) {
    const auto where = [&](const std::vector<int>& v) {
      char buf[96];
      std::snprintf(buf, sizeof(buf), "(%.3f, %.3f, %.3f)", pts[v[0]].x(), pts[v[0]].y(), pts[v[0]].z());
      return std::string(buf);
    };
    throw Error("floor: two sets of the static markers match the " + opt.layout.name +
                " L-frame, with its first marker at " + where(best_sel) + " and at " + where(second_sel) +
                " (rig coordinates, m): remove the other static markers from the volume");
  }
  std::vector<Eigen::Vector3d> a, b;
  for (int i = 0; i < k; ++i) a.push_back(pts[best_sel[i]]), b.push_back(L[i]);
  s.new_from_old = AlignPoints(a, b, opt.with_scale);
  s.scale = s.new_from_old.scale;
  double sq = 0;
  for (int i = 0; i < k; ++i) sq += (s.new_from_old(a[i]) - b[i]).squaredNorm();
  s.fit_rms_mm = 1000 * std::sqrt(sq / k);
  // Every camera that sees static markers should see the L-frame's where the rig
  // projects them; one that sees none of them has a pose from another setup (or the
  // frame found is a ghost of a wrong rig).
  for (int c = 0; c < rig->size(); ++c) {
    const std::vector<Eigen::Vector2d> seen = StaticPoints(det, c, opt.cluster_px);
    if (seen.empty()) continue;
    int expected = 0, found = 0;
    for (const Eigen::Vector3d& X : a) {
      Eigen::Vector2d proj;
      if (!rig->cameras[c].Project(X, &proj) || !rig->cameras[c].InImage(proj, 0)) continue;
      ++expected;
      for (const auto& q : seen)
        if ((q - proj).norm() < opt.max_reproj_px) {
          ++found;
          break;
        }
    }
    if (expected > 0 && found == 0)
      s.warnings.push_back("camera '" + rig->cameras[c].name + "' sees static markers, but none where the rig puts the " +
                           opt.layout.name + " L-frame: is its pose from this setup?");
  }
  for (const auto& p : pts) s.points.push_back(s.new_from_old(p));
  TransformRig(s.new_from_old, rig);
  return s;
}

FloorSummary SetFloorFromMarkers(const Detections& det, const FloorOptions& opt, Rig* rig) {
  FloorSummary s;
  s.method = "floor-plane";
  const std::vector<Eigen::Vector3d> pts = TriangulateStaticMarkers(det, *rig, opt, &s.cameras);
  if (pts.size() < 3)
    throw Error("floor: found " + std::to_string(pts.size()) +
                " static markers seen by several cameras; a floor plane needs 3 or more");
  Eigen::Vector3d cams = Eigen::Vector3d::Zero();
  for (const Camera& c : rig->cameras) cams += c.pose.CentreInWorld();
  cams /= rig->size();
  // The floor is the plane through the most markers within kFloorPlaneTolM (every plane
  // through three of them tried), the lowest such plane below the cameras when two hold
  // as many: a static marker off it (on a box, a stand, a stray) is left out and said.
  const int N = std::min<int>(static_cast<int>(pts.size()), kMaxFloorCandidates);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int i = 0; i < N; ++i) centroid += pts[i] / N;
  const Eigen::Vector3d up0 = (cams - centroid).normalized();
  std::vector<int> best_in;
  double best_height = 1e300;
  for (int a = 0; a < N; ++a)
    for (int b = a + 1; b < N; ++b)
      for (int c = b + 1; c < N; ++c) {
        Eigen::Vector3d nrm = (pts[b] - pts[a]).cross(pts[c] - pts[a]);
        if (nrm.norm() < 1e-6) continue;  // (nearly) on a line
        nrm.normalize();
        std::vector<int> in;
        for (int i = 0; i < N; ++i)
          if (std::abs(nrm.dot(pts[i] - pts[a])) < kFloorPlaneTolM) in.push_back(i);
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (int i : in) mean += pts[i] / double(in.size());
        const double height = up0.dot(mean);
        if (in.size() > best_in.size() || (in.size() == best_in.size() && height < best_height - kFloorPlaneTolM))
          best_in = in, best_height = height;
      }
  if (best_in.size() < 3) throw Error("floor: the floor markers lie on a line; spread 3 or more over the floor");
  std::vector<Eigen::Vector3d> on;
  for (int i : best_in) on.push_back(pts[i]);
  for (int i = 0; i < static_cast<int>(pts.size()); ++i)
    if (std::find(best_in.begin(), best_in.end(), i) == best_in.end()) {
      char buf[200];
      std::snprintf(buf, sizeof(buf),
                    "the static marker at (%.3f, %.3f, %.3f) (rig coordinates, m) is not on the floor plane of the "
                    "other %zu and is left out",
                    pts[i].x(), pts[i].y(), pts[i].z(), on.size());
      s.warnings.push_back(buf);
    }
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (const auto& p : on) m += p;
  m /= on.size();
  // The plane's normal is the scatter matrix's least eigenvector; its eigenvalues are the
  // squared singular values of the centred points (ascending).
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (const auto& p : on) S += (p - m) * (p - m).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
  if (std::sqrt(std::max(0.0, eig.eigenvalues()(1))) < 1e-3 * std::sqrt(double(on.size())))
    throw Error("floor: the floor markers lie on a line; spread 3 or more over the floor");
  Eigen::Vector3d z = eig.eigenvectors().col(0);
  if (z.dot(cams - m) < 0) z = -z;  // up is where the cameras are
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z * z.x();
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitY() - z * z.y();
  x.normalize();
  Similarity t;
  t.R.row(0) = x;
  t.R.row(1) = z.cross(x);
  t.R.row(2) = z;
  const Eigen::Vector3d floor_origin = m - opt.marker_radius * z;
  t.t = -t.R * floor_origin;
  s.new_from_old = t;
  double sq = 0;
  for (const auto& p : pts) s.points.push_back(t(p));
  for (const auto& p : on) sq += std::pow(t(p).z() - opt.marker_radius, 2);
  s.fit_rms_mm = 1000 * std::sqrt(sq / on.size());
  TransformRig(t, rig);
  return s;
}

}  // namespace mocap::calib
