// T-pose template fit and label propagation.
#include "reconstruct/label.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/rotation.h"

namespace mocap {

bool LabelOptions::IsValid(std::string* e) const {
  if (!(tpose_gate > 0 && gate > 0)) return *e = "label gates must be positive", false;
  if (!(search_seconds > 0)) return *e = "T-pose search must be positive", false;
  return true;
}

void FitRigid(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b,
              Eigen::Matrix3d* R, Eigen::Vector3d* t) {
  Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < a.size(); ++i) {
    ca += a[i];
    cb += b[i];
  }
  ca /= a.size();
  cb /= b.size();
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < a.size(); ++i) H += (a[i] - ca) * (b[i] - cb).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1;
  *R = svd.matrixV() * D * svd.matrixU().transpose();
  *t = cb - *R * ca;
}

namespace {

// Template: marker positions in the rest pose, root at the origin.
std::vector<Eigen::Vector3d> RestTemplate(const Skeleton& s, const MarkerSet& ms) {
  std::vector<double> zero(s.num_channels(), 0.0);
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(zero.data(), &T);
  std::vector<Eigen::Vector3d> out;
  for (const MarkerDef& d : ms.markers) {
    const int j = s.Find(d.segment);
    out.push_back(j >= 0 ? T[j] * d.offset_in_segment : Eigen::Vector3d::Zero());
  }
  return out;
}

struct Fit {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double cost = std::numeric_limits<double>::infinity();
};

int Nearest(const std::vector<Eigen::Vector3d>& pts, const Eigen::Vector3d& q, double* d) {
  int best = -1;
  double bd = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < pts.size(); ++i) {
    const double x = (pts[i] - q).squaredNorm();
    if (x < bd) {
      bd = x;
      best = static_cast<int>(i);
    }
  }
  *d = std::sqrt(bd);
  return best;
}

// Heading search then ICP of the template onto the frame's points.
Fit FitTemplate(const std::vector<Eigen::Vector3d>& tmpl, const std::vector<Eigen::Vector3d>& pts) {
  Eigen::Vector3d cp = Eigen::Vector3d::Zero(), ct = Eigen::Vector3d::Zero();
  for (const auto& p : pts) cp += p;
  for (const auto& p : tmpl) ct += p;
  cp /= pts.size();
  ct /= tmpl.size();
  Fit best;
  for (int k = 0; k < 72; ++k) {
    Fit f;
    f.R = AxisRotation(2, 2 * kPi * k / 72.0);
    f.t = cp - f.R * ct;
    for (int it = 0; it < 20; ++it) {
      const double gate = std::max(0.05, 0.4 * std::pow(0.8, it));
      std::vector<Eigen::Vector3d> a, b;
      double cost = 0;
      for (const auto& q : tmpl) {
        double d;
        const int n = Nearest(pts, f.R * q + f.t, &d);
        cost += std::min(d, 0.1) * std::min(d, 0.1);
        if (n >= 0 && d < gate) {
          a.push_back(q);
          b.push_back(pts[n]);
        }
      }
      f.cost = cost;
      if (a.size() < 4) break;
      FitRigid(a, b, &f.R, &f.t);
    }
    if (f.cost < best.cost) best = f;
  }
  return best;
}

// Greedy one-to-one assignment of the closest (a, b) pairs under a gate.
std::vector<int> Assign(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b,
                        double gate) {
  struct C {
    double d;
    int i, j;
  };
  std::vector<C> c;
  for (size_t i = 0; i < a.size(); ++i)
    for (size_t j = 0; j < b.size(); ++j) {
      const double d = (a[i] - b[j]).norm();
      if (d < gate) c.push_back({d, static_cast<int>(i), static_cast<int>(j)});
    }
  std::sort(c.begin(), c.end(), [](const C& x, const C& y) { return x.d < y.d; });
  std::vector<int> match(a.size(), -1);
  std::vector<char> used(b.size(), 0);
  for (const C& x : c) {
    if (match[x.i] >= 0 || used[x.j]) continue;
    match[x.i] = x.j;
    used[x.j] = 1;
  }
  return match;
}

}  // namespace

MarkerTrajectories LabelTracks(std::vector<Track>* tracks_in, int num_frames, double fps,
                               const MarkerSet& ms, const Skeleton& skel, const LabelOptions& o,
                               LabelSummary* summary) {
  std::vector<Track>& tracks = *tracks_in;
  LabelSummary s;
  const int nl = static_cast<int>(ms.markers.size());
  // Per frame, which tracks have a point.
  auto points_at = [&](int f, std::vector<int>* ids) {
    std::vector<Eigen::Vector3d> p;
    ids->clear();
    for (size_t i = 0; i < tracks.size(); ++i)
      if (tracks[i].has(f)) {
        p.push_back(tracks[i].pos[f - tracks[i].start]);
        ids->push_back(static_cast<int>(i));
      }
    return p;
  };
  // The T-pose frame: the one with the most points early in the take.
  const int search = std::min(num_frames, std::max(1, static_cast<int>(o.search_seconds * fps)));
  int best_f = -1;
  size_t best_n = 0;
  std::vector<int> ids;
  for (int f = 0; f < search; ++f) {
    const size_t n = points_at(f, &ids).size();
    if (n > best_n) {
      best_n = n;
      best_f = f;
    }
  }
  const std::vector<Eigen::Vector3d> tmpl = RestTemplate(skel, ms);
  std::vector<Eigen::Vector3d> ref(nl);  // each label's position at the T-pose frame
  std::vector<int> label_busy_until(nl, -1);  // frame up to which a track holds the label
  if (best_f >= 0 && best_n >= 4) {
    const auto pts = points_at(best_f, &ids);
    const Fit fit = FitTemplate(tmpl, pts);
    std::vector<Eigen::Vector3d> posed(nl);
    for (int l = 0; l < nl; ++l) posed[l] = fit.R * tmpl[l] + fit.t;
    const std::vector<int> m = Assign(posed, pts, o.tpose_gate);
    double sq = 0;
    int n = 0;
    for (int l = 0; l < nl; ++l) {
      ref[l] = posed[l];
      if (m[l] < 0) continue;
      Track& T = tracks[ids[m[l]]];
      T.label = l;
      label_busy_until[l] = T.end();
      ref[l] = pts[m[l]];
      sq += (pts[m[l]] - posed[l]).squaredNorm();
      ++n;
      ++s.labelled_tracks;
    }
    s.tpose_frame = best_f;
    s.tpose_fit_rms = n ? std::sqrt(sq / n) : 0;
  }
  // Markers on the same segment move rigidly with each other.
  std::vector<std::vector<int>> same_segment(nl);
  for (int a = 0; a < nl; ++a)
    for (int b = 0; b < nl; ++b)
      if (a != b && ms.markers[a].segment == ms.markers[b].segment) same_segment[a].push_back(b);

  if (s.tpose_frame >= 0) {
    // Where each labelled marker is at each frame (NaN if not seen), built as we go.
    std::vector<Eigen::Vector3d> cur(nl), last_seen(nl, MissingPoint());
    std::vector<int> last_seen_f(nl, -1);
    std::vector<std::vector<Eigen::Vector3d>> last_seen_all(nl);  // all labels at that time
    std::vector<std::vector<int>> starting(num_frames);
    for (size_t i = 0; i < tracks.size(); ++i)
      if (tracks[i].label < 0 && tracks[i].start > s.tpose_frame && tracks[i].start < num_frames)
        starting[tracks[i].start].push_back(static_cast<int>(i));
    std::vector<int> holder(nl, -1);
    for (size_t i = 0; i < tracks.size(); ++i)
      if (tracks[i].label >= 0) holder[tracks[i].label] = static_cast<int>(i);
    for (int f = s.tpose_frame; f < num_frames; ++f) {
      for (int l = 0; l < nl; ++l) {
        cur[l] = MissingPoint();
        const int h = holder[l];
        if (h >= 0 && tracks[h].has(f)) cur[l] = tracks[h].pos[f - tracks[h].start];
      }
      if (!starting[f].empty()) {
        // Predict every label that no live track holds.
        std::vector<int> missing;
        std::vector<Eigen::Vector3d> pred;
        for (int l = 0; l < nl; ++l) {
          if (label_busy_until[l] > f) continue;
          Eigen::Vector3d p = MissingPoint();
          std::vector<Eigen::Vector3d> a, b;
          for (int k : same_segment[l])
            if (!std::isnan(cur[k].x())) {
              a.push_back(ref[k]);
              b.push_back(cur[k]);
            }
          if (a.size() >= 3) {
            Eigen::Matrix3d R;
            Eigen::Vector3d t;
            FitRigid(a, b, &R, &t);
            p = R * ref[l] + t;
          } else if (last_seen_f[l] >= 0) {
            // Follow the labelled marker that was nearest when this one was last seen.
            double bd = std::numeric_limits<double>::infinity();
            for (int k = 0; k < nl; ++k) {
              if (k == l || std::isnan(cur[k].x()) || std::isnan(last_seen_all[l][k].x())) continue;
              const double d = (last_seen_all[l][k] - last_seen[l]).norm();
              if (d < bd) {
                bd = d;
                p = last_seen[l] + (cur[k] - last_seen_all[l][k]);
              }
            }
          }
          if (std::isnan(p.x())) continue;
          missing.push_back(l);
          pred.push_back(p);
        }
        std::vector<Eigen::Vector3d> starts;
        for (int i : starting[f]) starts.push_back(tracks[i].pos[0]);
        const std::vector<int> m = Assign(pred, starts, o.gate);
        for (size_t k = 0; k < missing.size(); ++k) {
          if (m[k] < 0) continue;
          const int l = missing[k];
          Track& T = tracks[starting[f][m[k]]];
          T.label = l;
          holder[l] = starting[f][m[k]];
          label_busy_until[l] = T.end();
          cur[l] = T.pos[0];
          ++s.relabelled_tracks;
        }
      }
      for (int l = 0; l < nl; ++l)
        if (!std::isnan(cur[l].x())) {
          last_seen[l] = cur[l];
          last_seen_f[l] = f;
          last_seen_all[l] = cur;
        }
    }
  }
  // Assemble: labelled first, then unlabelled tracks long enough to keep.
  std::vector<std::string> names = ms.Labels();
  std::vector<int> extra;
  for (size_t i = 0; i < tracks.size(); ++i) {
    if (tracks[i].label >= 0) continue;
    if (tracks[i].samples() < o.min_unlabelled_samples) {
      ++s.dropped_tracks;
      continue;
    }
    extra.push_back(static_cast<int>(i));
    names.push_back("*" + std::to_string(extra.size() - 1));
  }
  s.unlabelled_tracks = static_cast<int>(extra.size());
  MarkerTrajectories out;
  out.fps = fps;
  out.Resize(num_frames, names);
  auto put = [&](const Track& T, int col) {
    for (int f = T.start; f < T.end() && f < num_frames; ++f) {
      if (!T.has(f)) continue;
      const size_t k = out.index(f, col);
      out.points[k] = T.pos[f - T.start];
      out.residual[k] = T.residual[f - T.start];
      out.cameras[k] = T.cameras[f - T.start];
    }
  };
  for (const Track& T : tracks)
    if (T.label >= 0) put(T, T.label);
  for (size_t k = 0; k < extra.size(); ++k) put(tracks[extra[k]], nl + static_cast<int>(k));
  if (summary) *summary = s;
  return out;
}

}  // namespace mocap
