// Frame-to-frame association.
#include "reconstruct/track.h"

#include <algorithm>
#include <cmath>
#include <limits>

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

PointTracker::PointTracker(const TrackOptions& o) : opt_(o) {}

void PointTracker::Add(int f, const std::vector<Point3D>& pts) {
  last_frame_ = f;
  cands_.clear();
  // The points bucketed by x (buckets one gate wide over their x range): a track's
  // candidates lie within its gate of its prediction's x (a point with a non-finite
  // coordinate is never within a gate). Where the range is too sparse for buckets, the
  // points sorted by x instead.
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin;
  int finite = 0;
  for (const Point3D& P : pts)
    if (P.position.allFinite()) {
      xmin = std::min(xmin, P.position.x());
      xmax = std::max(xmax, P.position.x());
      ++finite;
    }
  const double w = opt_.gate;
  const double span = finite ? (xmax - xmin) / w : 0;
  const bool buckets = finite > 0 && span < 4.0 * finite + 16;
  const int nb = buckets ? static_cast<int>(span) + 1 : 0;
  auto bucket = [&](double x) {
    const double q = (x - xmin) / w;
    return !(q >= 0) ? 0 : q >= nb - 1 ? nb - 1 : static_cast<int>(q);
  };
  by_x_.clear();
  if (buckets) {
    bucket_start_.assign(static_cast<size_t>(nb) + 1, 0);
    for (const Point3D& P : pts)
      if (P.position.allFinite()) ++bucket_start_[bucket(P.position.x()) + 1];
    for (int b = 0; b < nb; ++b) bucket_start_[b + 1] += bucket_start_[b];
    cursor_.assign(bucket_start_.begin(), bucket_start_.end() - 1);
    bucket_pts_.resize(static_cast<size_t>(finite));
    for (size_t p = 0; p < pts.size(); ++p)
      if (pts[p].position.allFinite()) bucket_pts_[cursor_[bucket(pts[p].position.x())]++] = static_cast<int>(p);
  } else {
    for (size_t p = 0; p < pts.size(); ++p)
      if (pts[p].position.allFinite()) by_x_.push_back({pts[p].position.x(), static_cast<int>(p)});
    std::sort(by_x_.begin(), by_x_.end());
  }
  for (size_t a = 0; a < active_.size(); ++a) {
    const Active& A = active_[a];
    const Eigen::Vector3d pred = A.has_v ? Eigen::Vector3d(A.p + A.v * (f - A.last)) : A.p;
    const double gate = opt_.gate * (1.0 + 0.5 * (f - A.last - 1));
    auto consider = [&](int p) {
      const double d2 = (pts[p].position - pred).squaredNorm();
      if (d2 > gate * gate * (1 + 1e-12)) return;  // most pairs: no square root
      const double d = std::sqrt(d2);
      if (d < gate) cands_.push_back({d, static_cast<int>(a), p});
    };
    // A margin over the gate (the test above decides): rounding of the x difference.
    const double lo = pred.x() - gate * (1 + 1e-9), hi = pred.x() + gate * (1 + 1e-9);
    if (buckets) {
      if (!(hi >= xmin && lo <= xmax)) continue;  // also a non-finite prediction
      for (int k = bucket_start_[bucket(lo)], e = bucket_start_[bucket(hi) + 1]; k < e; ++k) consider(bucket_pts_[k]);
      continue;
    }
    auto it = std::lower_bound(by_x_.begin(), by_x_.end(), std::make_pair(lo, -1));
    for (; it != by_x_.end() && it->first <= hi; ++it) consider(it->second);
  }
  // Closest pairs first; equal distances in track, then point order. A pair whose track
  // and point have no other candidate competes with nothing: it is taken whatever the
  // order, so only the others are sorted.
  a_count_.assign(active_.size(), 0);
  p_count_.assign(pts.size(), 0);
  for (const Cand& c : cands_) ++a_count_[c.a], ++p_count_[c.p];
  const auto rest = std::partition(cands_.begin(), cands_.end(),
                                   [&](const Cand& c) { return a_count_[c.a] == 1 && p_count_[c.p] == 1; });
  std::sort(rest, cands_.end(), [](const Cand& x, const Cand& y) {
    if (x.d != y.d) return x.d < y.d;
    return x.a != y.a ? x.a < y.a : x.p < y.p;
  });
  a_used_.assign(active_.size(), 0);
  p_used_.assign(pts.size(), 0);
  for (const Cand& c : cands_) {
    if (a_used_[c.a] || p_used_[c.p]) continue;
    a_used_[c.a] = p_used_[c.p] = 1;
    Active& A = active_[c.a];
    Track& T = tracks_[A.track];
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
    if (p_used_[p]) continue;
    Track T;
    T.start = f;
    T.pos.push_back(pts[p].position);
    T.residual.push_back(static_cast<float>(pts[p].residual_m));
    T.cameras.push_back(pts[p].cameras);
    active_.push_back({static_cast<int>(tracks_.size()), f, pts[p].position, Eigen::Vector3d::Zero(), false});
    tracks_.push_back(std::move(T));
  }
  active_.erase(std::remove_if(active_.begin(), active_.end(),
                               [&](const Active& A) { return f - A.last > opt_.max_gap; }),
                active_.end());
}

void PointTracker::Predict(int f, std::vector<Eigen::Vector3d>* out) const {
  out->clear();
  for (const Active& A : active_)
    if (A.last == last_frame_ && f > A.last)
      out->push_back(A.has_v ? Eigen::Vector3d(A.p + A.v * (f - A.last)) : A.p);
}

std::vector<Track> PointTracker::Finish() {
  active_.clear();
  last_frame_ = -1;
  std::vector<Track> out;
  out.swap(tracks_);
  return out;
}

std::vector<Track> TrackPoints(const std::vector<std::vector<Point3D>>& frames,
                               const TrackOptions& o) {
  PointTracker t(o);
  for (int f = 0; f < static_cast<int>(frames.size()); ++f) t.Add(f, frames[f]);
  return t.Finish();
}

}  // namespace mocap
