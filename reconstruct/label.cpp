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
  if (!(min_fit_fraction >= 0 && min_fit_fraction <= 1)) return *e = "fit fraction must be in [0, 1]", false;
  if (!(max_fit_rms > 0)) return *e = "fit RMS limit must be positive", false;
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

// Template: marker positions in the rest pose, root at the origin; NaN for a marker
// whose segment the skeleton lacks (it cannot be fitted).
std::vector<Eigen::Vector3d> RestTemplate(const Skeleton& s, const MarkerSet& ms) {
  std::vector<double> zero(s.num_channels(), 0.0);
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(zero.data(), &T);
  std::vector<Eigen::Vector3d> out;
  for (const MarkerDef& d : ms.markers) {
    const int j = d.segment.empty() ? -1 : s.Find(d.segment);
    out.push_back(j >= 0 ? T[j] * d.offset_in_segment : MissingPoint());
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

// Rotations tried about a joint: bone directions spread evenly over the sphere
// (a Fibonacci lattice), each with twists about it, so that the set covers every
// orientation to within about 25 degrees; the identity first.
const std::vector<Eigen::Matrix3d>& SearchRotations() {
  static const std::vector<Eigen::Matrix3d> rots = [] {
    constexpr int kDirections = 120, kTwists = 8;
    std::vector<Eigen::Matrix3d> r{Eigen::Matrix3d::Identity()};
    const double golden = kPi * (3 - std::sqrt(5.0));
    for (int i = 0; i < kDirections; ++i) {
      const double z = 1 - 2 * (i + 0.5) / kDirections, rr = std::sqrt(1 - z * z);
      const Eigen::Vector3d d(rr * std::cos(golden * i), rr * std::sin(golden * i), z);
      const Eigen::Matrix3d align =
          Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), d).toRotationMatrix();
      for (int k = 0; k < kTwists; ++k) r.push_back(align * AxisRotation(2, 2 * kPi * k / kTwists));
    }
    return r;
  }();
  return rots;
}

// Squared distance from q to the nearest point not yet claimed, capped.
double CappedNearest2(const std::vector<Eigen::Vector3d>& pts, const std::vector<char>& claimed,
                      const Eigen::Vector3d& q, double cap, int* which = nullptr) {
  double best = cap * cap;
  if (which) *which = -1;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (claimed[i]) continue;
    const double d = (pts[i] - q).squaredNorm();
    if (d < best) {
      best = d;
      if (which) *which = static_cast<int>(i);
    }
  }
  return best;
}

// Articulated fit of the marker set to a frame in any pose. Starting from the rigid
// fit of the whole template (which places the trunk of a standing performer), each
// segment in turn, parents first, is turned about its joint to the best of a set of
// orientations (scored with the markers of the segment and everything below it, the
// limb held straight), then refined by ICP on its own markers with its joint as one
// more correspondence (so that a subject's longer or shorter bones do not pile up
// error down the limb). Points that fitted segments match are claimed, so a hand
// hanging beside the thigh does not take the thigh's markers. Returns the posed
// template (NaN for markers without a segment).
std::vector<Eigen::Vector3d> FitArticulated(const Skeleton& skel, const MarkerSet& ms, const Fit& rigid,
                                            const std::vector<Eigen::Vector3d>& pts) {
  constexpr double kSearchCap = 0.08;  // metres: a marker farther than this scores as missed
  constexpr double kClaim = 0.03;      // metres: a fitted marker claims a point this close
  const int J = skel.num_joints(), L = static_cast<int>(ms.markers.size());
  std::vector<double> zero(skel.num_channels(), 0.0);
  std::vector<Eigen::Isometry3d> W;
  skel.ForwardKinematics(zero.data(), &W);
  Eigen::Isometry3d G = Eigen::Isometry3d::Identity();
  G.linear() = rigid.R;
  G.translation() = rigid.t;
  for (auto& w : W) w = G * w;
  std::vector<int> joint_of(L, -1);
  std::vector<std::vector<int>> own(J), below(J);
  for (int l = 0; l < L; ++l) {
    const std::string& seg = ms.markers[l].segment;
    joint_of[l] = seg.empty() ? -1 : skel.Find(seg);
    if (joint_of[l] < 0) continue;
    own[joint_of[l]].push_back(l);
    for (int a = joint_of[l]; a >= 0; a = skel.joints[a].parent) below[a].push_back(l);
  }
  auto posed = [&](int l) -> Eigen::Vector3d { return W[joint_of[l]] * ms.markers[l].offset_in_segment; };
  std::vector<char> claimed(pts.size(), 0);
  auto claim = [&](int j) {
    for (int l : own[j]) {
      int n;
      CappedNearest2(pts, claimed, posed(l), kClaim, &n);
      if (n >= 0) claimed[n] = 1;
    }
  };
  for (int j = 0; j < J; ++j) {
    if (below[j].empty()) continue;
    const bool root = skel.joints[j].parent < 0;
    // The joint and everything below it turn together about the joint.
    std::vector<char> in_sub(J, 0);
    std::vector<int> sub;
    for (int k = j; k < J; ++k)
      if (k == j || (skel.joints[k].parent >= 0 && in_sub[skel.joints[k].parent])) {
        in_sub[k] = 1;
        sub.push_back(k);
      }
    const Eigen::Vector3d pivot = W[j].translation();
    auto move = [&](const Eigen::Isometry3d& A) {
      for (int k : sub) W[k] = A * W[k];
    };
    // The segment's own markers score fully; those further down the limb (held
    // straight, so often misplaced) only guide the choice.
    constexpr double kBelowWeight = 0.3;
    std::vector<Eigen::Vector3d> rel;
    std::vector<double> weight;
    for (int l : below[j]) {
      rel.push_back(posed(l) - pivot);
      weight.push_back(joint_of[l] == j ? 1.0 : kBelowWeight);
    }
    double best = std::numeric_limits<double>::infinity();
    Eigen::Matrix3d bestQ = Eigen::Matrix3d::Identity();
    // The root keeps the rigid fit's orientation (refined below on its own markers).
    for (const Eigen::Matrix3d& Q : root ? std::vector<Eigen::Matrix3d>{} : SearchRotations()) {
      double c = 0;
      for (size_t i = 0; i < rel.size() && c < best; ++i)
        c += weight[i] * CappedNearest2(pts, claimed, pivot + Q * rel[i], kSearchCap);
      if (c < best) {
        best = c;
        bestQ = Q;
      }
    }
    Eigen::Isometry3d A = Eigen::Isometry3d::Identity();
    A.linear() = bestQ;
    A.translation() = pivot - bestQ * pivot;
    move(A);
    // ICP on the segment's own markers, the joint kept as a correspondence (the root
    // has no joint above it: its own markers alone, at least three).
    for (int it = 0; it < 10 && !own[j].empty(); ++it) {
      const double gate = std::max(kClaim, kSearchCap * std::pow(0.8, it));
      std::vector<Eigen::Vector3d> a{W[j].translation()}, b{pivot};
      if (root) a.clear(), b.clear();
      for (int l : own[j]) {
        int n;
        CappedNearest2(pts, claimed, posed(l), gate, &n);
        if (n < 0) continue;
        a.push_back(posed(l));
        b.push_back(pts[n]);
      }
      if (a.size() < (root ? 3u : 2u)) break;
      Eigen::Matrix3d R;
      Eigen::Vector3d t;
      FitRigid(a, b, &R, &t);
      Eigen::Isometry3d B = Eigen::Isometry3d::Identity();
      B.linear() = R;
      B.translation() = t;
      move(B);
    }
    claim(j);
  }
  std::vector<Eigen::Vector3d> out(L, MissingPoint());
  for (int l = 0; l < L; ++l)
    if (joint_of[l] >= 0) out[l] = posed(l);
  return out;
}

// Cost of a posed template on a frame: squared distance of each marker to its nearest
// point, capped at 0.1 m (as FitTemplate scores).
double PosedCost(const std::vector<Eigen::Vector3d>& posed, const std::vector<Eigen::Vector3d>& pts) {
  const std::vector<char> none(pts.size(), 0);
  double c = 0;
  for (const auto& q : posed)
    if (!std::isnan(q.x())) c += CappedNearest2(pts, none, q, 0.1);
  return c;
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
  std::vector<Eigen::Vector3d> fit_tmpl;  // the markers the skeleton carries
  for (const auto& q : tmpl)
    if (!std::isnan(q.x())) fit_tmpl.push_back(q);
  std::vector<Eigen::Vector3d> ref(nl);  // each label's position at the T-pose frame
  std::vector<int> label_busy_until(nl, -1);  // frame up to which a track holds the label
  if (best_f >= 0 && best_n >= 4 && fit_tmpl.size() >= 4) {
    const auto pts = points_at(best_f, &ids);
    const Fit fit = FitTemplate(fit_tmpl, pts);
    std::vector<Eigen::Vector3d> posed(nl);
    for (int l = 0; l < nl; ++l) posed[l] = fit.R * tmpl[l] + fit.t;  // NaN stays NaN
    // A take need not start in a T-pose: the articulated fit poses the limbs; it is
    // kept when it fits better than the rigid template. It starts from the rigid fit of
    // the markers within kCoreRadius of the root's vertical axis in the rest pose
    // (trunk, head and legs of a standing performer, not the outstretched arms).
    constexpr double kCoreRadius = 0.3;  // metres
    std::vector<Eigen::Vector3d> core;
    for (const auto& q : fit_tmpl)
      if (q.head<2>().norm() < kCoreRadius) core.push_back(q);
    const Fit core_fit = core.size() >= 4 ? FitTemplate(core, pts) : fit;
    const std::vector<Eigen::Vector3d> art = FitArticulated(skel, ms, core_fit, pts);
    s.articulated = PosedCost(art, pts) < PosedCost(posed, pts);
    if (s.articulated) posed = art;
    const std::vector<int> m = Assign(posed, pts, o.tpose_gate);
    double sq = 0;
    int n = 0;
    for (int l = 0; l < nl; ++l) {
      if (m[l] < 0) continue;
      sq += (pts[m[l]] - posed[l]).squaredNorm();
      ++n;
    }
    s.tpose_frame = best_f;
    s.tpose_fit_rms = n ? std::sqrt(sq / n) : 0;
    s.fit_fraction = double(n) / fit_tmpl.size();
    // Too few markers found, or found too loosely: not this marker set (or no body in
    // view). Nothing is labelled rather than labels forced onto the points.
    s.fit_accepted = s.fit_fraction >= o.min_fit_fraction && s.tpose_fit_rms <= o.max_fit_rms;
    for (int l = 0; l < nl && s.fit_accepted; ++l) {
      ref[l] = posed[l];
      if (m[l] < 0) continue;
      Track& T = tracks[ids[m[l]]];
      T.label = l;
      label_busy_until[l] = T.end();
      ref[l] = pts[m[l]];
      ++s.labelled_tracks;
    }
    if (!s.fit_accepted) s.tpose_frame = -1;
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
