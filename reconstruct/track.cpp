// Frame-to-frame association.
#include "reconstruct/track.h"

#include <algorithm>
#include <cmath>

#include "core/markers.h"

namespace mocap {

bool TrackOptions::IsValid(std::string* e) const {
  if (!(gate > 0)) return *e = "track gate must be positive", false;
  if (max_gap < 0 || max_gap > 1000) return *e = "max gap must be 0..1000 frames", false;
  return true;
}

bool Track::has(int f) const {
  return f >= start && f < end() && !std::isnan(pos[f - start].x());
}

int Track::samples() const {
  int n = 0;
  for (const auto& p : pos) n += !std::isnan(p.x());
  return n;
}

namespace {
struct Active {
  int track;
  int last;  // last frame seen
  Eigen::Vector3d p, v;
  bool has_v = false;
};
}  // namespace

std::vector<Track> TrackPoints(const std::vector<std::vector<Point3D>>& frames,
                               const TrackOptions& o) {
  std::vector<Track> tracks;
  std::vector<Active> active;
  struct Cand {
    double d;
    int a, p;
  };
  std::vector<Cand> cands;
  for (int f = 0; f < static_cast<int>(frames.size()); ++f) {
    const auto& pts = frames[f];
    cands.clear();
    for (size_t a = 0; a < active.size(); ++a) {
      const Active& A = active[a];
      const Eigen::Vector3d pred = A.has_v ? Eigen::Vector3d(A.p + A.v * (f - A.last)) : A.p;
      const double gate = o.gate * (1.0 + 0.5 * (f - A.last - 1));
      for (size_t p = 0; p < pts.size(); ++p) {
        const double d = (pts[p].position - pred).norm();
        if (d < gate) cands.push_back({d, static_cast<int>(a), static_cast<int>(p)});
      }
    }
    std::sort(cands.begin(), cands.end(), [](const Cand& x, const Cand& y) { return x.d < y.d; });
    std::vector<char> a_used(active.size(), 0), p_used(pts.size(), 0);
    for (const Cand& c : cands) {
      if (a_used[c.a] || p_used[c.p]) continue;
      a_used[c.a] = p_used[c.p] = 1;
      Active& A = active[c.a];
      Track& T = tracks[A.track];
      while (T.end() < f) {
        T.pos.push_back(MissingPoint());
        T.residual.push_back(-1);
        T.cameras.push_back(0);
      }
      const Point3D& P = pts[c.p];
      T.pos.push_back(P.position);
      T.residual.push_back(static_cast<float>(P.residual_m));
      T.cameras.push_back(P.cameras);
      A.v = (P.position - A.p) / (f - A.last);
      A.has_v = true;
      A.p = P.position;
      A.last = f;
    }
    for (size_t p = 0; p < pts.size(); ++p) {
      if (p_used[p]) continue;
      Track T;
      T.start = f;
      T.pos.push_back(pts[p].position);
      T.residual.push_back(static_cast<float>(pts[p].residual_m));
      T.cameras.push_back(pts[p].cameras);
      active.push_back({static_cast<int>(tracks.size()), f, pts[p].position, Eigen::Vector3d::Zero(), false});
      tracks.push_back(std::move(T));
    }
    active.erase(std::remove_if(active.begin(), active.end(),
                                [&](const Active& A) { return f - A.last > o.max_gap; }),
                 active.end());
  }
  return tracks;
}

}  // namespace mocap
