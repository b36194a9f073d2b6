// T-pose template fit, labelling from the segment structure, and label propagation.
#include "reconstruct/label.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <unordered_map>

#include "core/rotation.h"

namespace mocap {

bool LabelOptions::IsValid(std::string* e) const {
  if (!(tpose_gate > 0 && gate > 0)) return *e = "label gates must be positive", false;
  if (!(search_seconds > 0)) return *e = "T-pose search must be positive", false;
  if (!(min_fit_fraction >= 0 && min_fit_fraction <= 1)) return *e = "fit fraction must be in [0, 1]", false;
  if (!(max_fit_rms > 0)) return *e = "fit RMS limit must be positive", false;
  if (!(structure_seconds > 0)) return *e = "structure window must be positive", false;
  if (!(rigid_sd > 0 && distance_tolerance >= 0 && distance_tolerance_rel >= 0 && joint_gate > 0 &&
        leftover_gate > 0 && ambiguity_margin >= 0))
    return *e = "structure tolerances must be positive", false;
  if (!(min_scale > 0 && max_scale >= min_scale)) return *e = "structure scale range must be positive and ordered", false;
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

// The frame's points sorted along the axis they spread most on, for nearest-point
// queries bounded by a radius.
class SortedPoints {
 public:
  explicit SortedPoints(const std::vector<Eigen::Vector3d>& pts) : pts_(pts) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (size_t i = 0; i < pts.size(); ++i) {
      if (!pts[i].allFinite()) continue;  // NaN is never nearest
      order_.push_back(static_cast<int>(i));
      lo = lo.cwiseMin(pts[i]);
      hi = hi.cwiseMax(pts[i]);
    }
    if (!order_.empty()) (hi - lo).maxCoeff(&axis_);
    std::sort(order_.begin(), order_.end(), [&](int a, int b) {
      return pts[a][axis_] < pts[b][axis_] || (pts[a][axis_] == pts[b][axis_] && a < b);
    });
    for (int i : order_) key_.push_back(pts[i][axis_]);
  }
  // The nearest point closer than r to q (the lowest index among equally near ones, as a
  // scan in index order finds), or -1; *d its distance, or r when there is none.
  int Nearest(const Eigen::Vector3d& q, double r, double* d) const {
    double bd;
    const int best = Scan(q, r, [](int) { return false; }, &bd);
    *d = best >= 0 ? std::sqrt(bd) : r;
    return best;
  }
  // CappedNearest2 (below) through the sorted points: the squared distance from q to the
  // nearest point not claimed, capped at cap^2; *which that point (the lowest index among
  // equally near ones) or -1. The same value and point as the scan over all.
  double NearestUnclaimed2(const Eigen::Vector3d& q, double cap, const std::vector<char>& claimed,
                           int* which = nullptr) const {
    double bd;
    const int best = Scan(q, cap, [&](int i) { return claimed[i] != 0; }, &bd);
    if (which) *which = best;
    return bd;
  }

 private:
  // The nearest point closer than r to q that skip(i) does not leave out (the lowest
  // index among equally near ones), or -1; *bd its squared distance, or r^2.
  template <typename Skip>
  int Scan(const Eigen::Vector3d& q, double r, Skip skip, double* bd) const {
    const double c = q[axis_], w = r + 1e-9;  // the window a hair wider than r, against rounding
    double d2 = r * r;
    int best = -1;
    for (size_t j = std::lower_bound(key_.begin(), key_.end(), c - w) - key_.begin();
         j < key_.size() && key_[j] <= c + w; ++j) {
      const int i = order_[j];
      if (skip(i)) continue;
      const double x = (pts_[i] - q).squaredNorm();
      if (x < d2 || (x == d2 && best >= 0 && i < best)) {
        d2 = x;
        best = i;
      }
    }
    *bd = d2;
    return best;
  }

  const std::vector<Eigen::Vector3d>& pts_;
  int axis_ = 0;
  std::vector<int> order_;
  std::vector<double> key_;
};

// Heading search then ICP of the template onto the frame's points.
// floor_start: the search starts with the template's lowest marker at the points' lowest
// height rather than centroid on centroid (for a marker set that covers part of the
// markers worn, whose centroid is not theirs).
Fit FitTemplate(const std::vector<Eigen::Vector3d>& tmpl, const std::vector<Eigen::Vector3d>& pts,
                bool floor_start = false) {
  Eigen::Vector3d cp = Eigen::Vector3d::Zero(), ct = Eigen::Vector3d::Zero();
  for (const auto& p : pts) cp += p;
  for (const auto& p : tmpl) ct += p;
  cp /= pts.size();
  ct /= tmpl.size();
  if (floor_start) {
    double lp = cp.z(), lt = ct.z();
    for (const auto& p : pts) lp = std::min(lp, p.z());
    for (const auto& p : tmpl) lt = std::min(lt, p.z());
    ct.z() = lt + (cp.z() - lp);  // f.t = cp - R ct puts the template's lowest at lp
  }
  Fit best;
  // The gate shrinks to its floor (by the eleventh iteration); from there on, an iteration
  // that pairs the same template markers with the same points as the one before has
  // reached a fixed point (the same fit, the same cost in every later iteration), so the
  // remaining iterations are skipped: the result is the one all 20 would give.
  //
  // Headings that fall into the same basin meet: two that pair the same template markers
  // with the same points at the same iteration fit the same pose there, so they go on
  // alike and end with the same fit. Each (iteration, pairs) state is remembered with the
  // heading that passed through it, and a later heading that reaches one takes that
  // heading's fit. (Not at the last iteration: its cost is scored at the pose before.)
  constexpr int kIterations = 20, kHeadings = 72;
  constexpr double kFloor = 0.05, kStart = 0.4, kShrink = 0.8, kCap = 0.1;
  const SortedPoints sorted(pts);
  std::vector<Eigen::Vector3d> a, b;
  std::vector<int> pairs, last_pairs;
  struct State {
    int it, heading;
    std::vector<int> pairs;
  };
  std::vector<State> states;
  std::unordered_map<uint64_t, int> state_of;  // hash of (iteration, pairs) -> states index
  std::vector<Fit> fits(kHeadings);
  for (int k = 0; k < kHeadings; ++k) {
    Fit f;
    f.R = AxisRotation(2, 2 * kPi * k / kHeadings);
    f.t = cp - f.R * ct;
    last_pairs.clear();
    bool last_at_floor = false;
    for (int it = 0; it < kIterations; ++it) {
      const double shrunk = kStart * std::pow(kShrink, it);
      const bool at_floor = shrunk <= kFloor;
      const double gate = std::max(kFloor, shrunk);
      a.clear();
      b.clear();
      pairs.clear();
      double cost = 0;
      for (size_t i = 0; i < tmpl.size(); ++i) {
        const Eigen::Vector3d& q = tmpl[i];
        // Only a point nearer than the gate is paired, and a distance is scored up to
        // kCap: the nearest point within the larger of the two settles both.
        double d;
        const int n = sorted.Nearest(f.R * q + f.t, std::max(gate, kCap), &d);
        cost += std::min(d, kCap) * std::min(d, kCap);
        if (n >= 0 && d < gate) {
          a.push_back(q);
          b.push_back(pts[n]);
          pairs.push_back(static_cast<int>(i));
          pairs.push_back(n);
        }
      }
      f.cost = cost;
      if (a.size() < 4) break;
      if (at_floor && last_at_floor && pairs == last_pairs) break;
      if (it + 1 < kIterations) {
        uint64_t h = 1469598103934665603ull ^ static_cast<uint64_t>(it);
        for (int v : pairs) h = (h ^ static_cast<uint32_t>(v)) * 1099511628211ull;
        const auto [at, inserted] = state_of.try_emplace(h, static_cast<int>(states.size()));
        if (inserted) {
          states.push_back({it, k, pairs});
        } else if (const State& st = states[at->second]; st.it == it && st.pairs == pairs) {
          f = fits[st.heading];
          break;
        }
      }
      FitRigid(a, b, &f.R, &f.t);
      std::swap(pairs, last_pairs);
      last_at_floor = at_floor;
    }
    fits[k] = f;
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
  const SortedPoints sorted(pts);
  auto nearest2 = [&](const Eigen::Vector3d& q, double cap, int* which = nullptr) {
    return sorted.NearestUnclaimed2(q, cap, claimed, which);
  };
  auto claim = [&](int j) {
    for (int l : own[j]) {
      int n;
      nearest2(posed(l), kClaim, &n);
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
        c += weight[i] * nearest2(pivot + Q * rel[i], kSearchCap);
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
        nearest2(posed(l), gate, &n);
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

// Whether two tracks have a sample in the same frame (then they are not one marker).
bool Overlap(const Track& a, const Track& b) {
  for (int f = std::max(a.start, b.start); f < std::min(a.end(), b.end()); ++f)
    if (a.has(f) && b.has(f)) return true;
  return false;
}

// Carries labels forward from frame `from`: a track starting later, while no track
// holds some label, takes the label whose predicted position lies within `gate` of its
// first point: predicted from the rigid fit of the labelled markers on its segment
// (positions `ref` of one frame), or from its nearest labelled neighbour's motion since
// it was last seen (when `follow_neighbour`). Returns the number of tracks labelled.
int Propagate(std::vector<Track>* tracks_in, int num_frames, int from, const std::vector<Eigen::Vector3d>& ref,
              const std::vector<std::vector<int>>& same_segment, int nl, double gate, bool follow_neighbour) {
  std::vector<Track>& tracks = *tracks_in;
  int labelled = 0;
  std::vector<std::vector<int>> of_label(nl);  // tracks holding each label
  for (size_t i = 0; i < tracks.size(); ++i)
    if (tracks[i].label >= 0) of_label[tracks[i].label].push_back(static_cast<int>(i));
  // Where each labelled marker is at each frame (NaN if not seen), built as we go.
  std::vector<Eigen::Vector3d> cur(nl), last_seen(nl, MissingPoint());
  std::vector<int> last_seen_f(nl, -1);
  std::vector<char> held(nl);
  std::vector<std::vector<Eigen::Vector3d>> last_seen_all(nl);  // all labels at that time
  std::vector<std::vector<int>> starting(num_frames);
  for (size_t i = 0; i < tracks.size(); ++i)
    if (tracks[i].label < 0 && tracks[i].start > from && tracks[i].start < num_frames)
      starting[tracks[i].start].push_back(static_cast<int>(i));
  for (int f = std::max(0, from); f < num_frames; ++f) {
    for (int l = 0; l < nl; ++l) {
      cur[l] = MissingPoint();
      held[l] = 0;
      for (int h : of_label[l]) {
        if (f < tracks[h].start || f >= tracks[h].end()) continue;
        held[l] = 1;
        if (tracks[h].has(f)) cur[l] = tracks[h].pos[f - tracks[h].start];
      }
    }
    if (!starting[f].empty()) {
      // Predict every label that no live track holds.
      std::vector<int> missing;
      std::vector<Eigen::Vector3d> pred;
      for (int l = 0; l < nl; ++l) {
        if (held[l]) continue;
        Eigen::Vector3d p = MissingPoint();
        std::vector<Eigen::Vector3d> a, b;
        for (int k : same_segment[l])
          if (!std::isnan(cur[k].x()) && !std::isnan(ref[k].x())) {
            a.push_back(ref[k]);
            b.push_back(cur[k]);
          }
        if (a.size() >= 3 && !std::isnan(ref[l].x())) {
          Eigen::Matrix3d R;
          Eigen::Vector3d t;
          FitRigid(a, b, &R, &t);
          p = R * ref[l] + t;
        } else if (follow_neighbour && last_seen_f[l] >= 0) {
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
      const std::vector<int> m = Assign(pred, starts, gate);
      for (size_t k = 0; k < missing.size(); ++k) {
        if (m[k] < 0) continue;
        const int l = missing[k];
        const int i = starting[f][m[k]];
        tracks[i].label = l;
        of_label[l].push_back(i);
        cur[l] = tracks[i].pos[0];
        ++labelled;
      }
    }
    for (int l = 0; l < nl; ++l)
      if (!std::isnan(cur[l].x())) {
        last_seen[l] = cur[l];
        last_seen_f[l] = f;
        last_seen_all[l] = cur;
      }
  }
  return labelled;
}

// ---- Labelling from the segment structure ----
//
// Over a window of frames, every trajectory present in most of it is a candidate. For
// each pair of candidates the mean and the spread (standard deviation) of their
// distance are measured. A segment of the marker set is matched to candidates whose
// pairwise distances agree with the template's (scaled to the subject) and barely
// vary; the matched segment is then posed frame by frame (Kabsch fit of its template
// markers, and of the joint it shares with the segment it was reached from), and the
// median residual of that fit scores the match: it holds a limb to its own joint (left
// is not right: the other hip is 18 cm away) and, through the fit being a proper
// rotation, rejects mirror images. Among matches of one segment the relative rotation
// to the neighbouring segment breaks the symmetries distances cannot (a pelvis upside
// down, a head turned backwards). A match is kept only when every rival that would
// give some label another trajectory costs clearly more.

struct PairStat {
  double mean = 0, sd = 0;
  int n = 0;
};

struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  bool valid = false;
};

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::infinity();
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
}

// Result of fitting a template point set to measured points: residual RMS, and the
// pose when three or more points span more than a line.
struct PointFit {
  double rms = std::numeric_limits<double>::infinity();
  Pose pose;
};

PointFit FitPoints(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst) {
  PointFit r;
  if (src.size() == 2) {
    // Two points: only their distance can be compared.
    r.rms = std::abs((src[0] - src[1]).norm() - (dst[0] - dst[1]).norm());
    return r;
  }
  if (src.size() < 3) return r;
  FitRigid(src, dst, &r.pose.R, &r.pose.t);
  double sq = 0;
  for (size_t i = 0; i < src.size(); ++i) sq += (r.pose.R * src[i] + r.pose.t - dst[i]).squaredNorm();
  r.rms = std::sqrt(sq / src.size());
  // A pose needs the points to span a plane: the second principal spread over 1 cm.
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : src) c += p;
  c /= src.size();
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& p : src) C += (p - c) * (p - c).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C / src.size());
  constexpr double kMinSpread = 0.01;  // metres
  r.pose.valid = es.eigenvalues()(1) > kMinSpread * kMinSpread;
  return r;
}

class StructureLabeller {
 public:
  StructureLabeller(const std::vector<Track>& tracks, int num_frames, double fps, const MarkerSet& ms,
                    const Skeleton& skel, const LabelOptions& o)
      : tracks_(tracks), ms_(ms), skel_(skel), o_(o) {
    nl_ = static_cast<int>(ms.markers.size());
    const int J = skel.num_joints();
    std::vector<double> zero(skel.num_channels(), 0.0);
    std::vector<Eigen::Isometry3d> T;
    skel.ForwardKinematics(zero.data(), &T);
    origin_.resize(J);
    for (int j = 0; j < J; ++j) origin_[j] = T[j].translation();
    seg_of_.assign(nl_, -1);
    tmpl_.assign(nl_, MissingPoint());
    seg_labels_.resize(J);
    for (int l = 0; l < nl_; ++l) {
      const std::string& s = ms.markers[l].segment;
      const int j = s.empty() ? -1 : skel.Find(s);
      if (j < 0) continue;
      seg_of_[l] = j;
      tmpl_[l] = T[j] * ms.markers[l].offset_in_segment;
      seg_labels_[j].push_back(l);
    }
    ChooseWindow(num_frames, fps);
  }

  // Labels of the candidates (marker-set index per track, -1 for none).
  std::vector<int> Run(LabelSummary* s);
  // Takes the labels the tracks already hold (from the start-up fit and what was carried
  // from it) as the match instead of Run's: a segment with a labelled candidate is
  // matched, posed over the window from its labelled markers and the joint it shares with
  // its parent, at the subject size their same-segment distances give. Reacquire and
  // Resume can then label what returns after an occlusion. Returns the segments matched.
  int Adopt();
  int window_start() const { return w0_; }
  // Each label's position at the reference frame (measured, or from its segment's pose;
  // NaN when neither), and that frame.
  std::vector<Eigen::Vector3d> Reference(int* frame) const;
  // Labels unlabelled tracks anywhere in the take whose points stay within
  // leftover_gate of where a missing marker should be: its position on its segment
  // (learned over the window), the segment posed frame by frame from its labelled
  // markers and the joint it shares with its parent. Returns the tracks labelled.
  int Reacquire(std::vector<Track>* tracks, int num_frames) const;
  // Labels unlabelled tracks at their first sample: where the track starts while no live
  // track holds a label, the label's place on its segment, the segment posed at that
  // frame (below), within `leftover_gate` of the track's first point and clearly nearer
  // than any other missing label's. Frames in order, so a label found early helps pose a
  // segment later; run on tracks reversed in time, it labels them by their last sample.
  // Returns the tracks labelled.
  int Resume(std::vector<Track>* tracks, int num_frames) const;

 private:
  struct Candidate {
    std::vector<int> pick;  // per label of the segment: candidate index, -1 absent
    double cost = 0;
    double scale = 0;       // subject size it implies (the anchor) or was scored at
  };

  void ChooseWindow(int num_frames, double fps);
  const Eigen::Vector3d& P(int c, int fi) const { return pos_[size_t(c) * frames_.size() + fi]; }
  bool Has(int c, int fi) const { return !std::isnan(P(c, fi).x()); }
  // The point a segment shares with its neighbour: the child's joint, in the rest pose.
  Eigen::Vector3d LinkPoint(int j, int nb) const {
    return scale_ * (skel_.joints[j].parent == nb ? origin_[j] : origin_[nb]);
  }
  PointFit FitFrame(int j, int nb, const std::vector<int>& pick, int fi) const;
  bool PairOk(int la, int lb, int ca, int cb, double scale, double* cost) const;
  std::vector<Candidate> Enumerate(int j, int nb, bool free_scale) const;
  bool Score(int j, int nb, Candidate* c) const;
  std::vector<Candidate> Ranked(int j, int nb);
  bool Conflicts(const Candidate& best, const Candidate& rival) const;
  static bool Disagree(const Candidate& a, const Candidate& b);
  static int Present(const Candidate& c) {
    return static_cast<int>(std::count_if(c.pick.begin(), c.pick.end(), [](int p) { return p >= 0; }));
  }
  Candidate Fullest(const std::vector<Candidate>& ok, Candidate best) const;
  void Apply(int j, int nb, const Candidate& c);
  bool MatchSegment(int j, int nb, double* cost);
  void Reset();
  double Grow(const std::vector<int>& order);
  void LabelLeftovers();
  // Each label's place on its segment, in the segment's template frame: measured over
  // the window where possible, else the template's.
  std::vector<Eigen::Vector3d> Places() const;
  // The matched segments' poses at frame f from the labelled tracks seen there
  // (of_label: the tracks holding each label): parents first, each from its markers and
  // the joint it shares with its posed parent; then those left unposed (a limb segment
  // of two markers with one hidden) children first, adding the joints they share with
  // posed children, and parents first once more.
  // With `prev` (the poses of an earlier frame, frames visited in order), a segment
  // still unposed whose points only fix an axis (two points, or three nearly on one
  // line: a heel, a toe and the ankle) keeps prev's turn about that axis, the axis
  // itself turned onto this frame's.
  void PosesAt(int f, const std::vector<Track>& tracks, const std::vector<std::vector<int>>& of_label,
               const std::vector<Eigen::Vector3d>& place, std::vector<Pose>* pose,
               const std::vector<Pose>* prev = nullptr) const;

  const std::vector<Track>& tracks_;
  const MarkerSet& ms_;
  const Skeleton& skel_;
  const LabelOptions& o_;
  int nl_ = 0;
  std::vector<int> seg_of_;
  std::vector<Eigen::Vector3d> tmpl_, origin_;
  std::vector<std::vector<int>> seg_labels_;
  int w0_ = 0;
  std::vector<int> frames_;        // sampled frames of the window
  std::vector<int> cand_;          // candidate tracks
  std::vector<Eigen::Vector3d> pos_;  // candidates x sampled frames
  std::vector<PairStat> pair_;     // candidates x candidates
  double scale_ = 1;
  std::vector<int> label_cand_;    // per label: candidate, -1
  std::vector<char> taken_;        // per candidate
  std::vector<int> state_;         // per joint: 0 untried, 1 matched, 2 failed
  std::vector<std::vector<Pose>> pose_;  // per joint, per sampled frame
};

void StructureLabeller::ChooseWindow(int num_frames, double fps) {
  const int W = std::clamp(static_cast<int>(std::lround(o_.structure_seconds * fps)), 1, std::max(1, num_frames));
  // The window (stepped by a quarter of its length) in which the most trajectories are
  // present for at least 80 % of the frames; the earliest of equals.
  constexpr double kPresent = 0.8;
  const int step = std::max(1, W / 4);
  int best = -1;
  for (int w0 = 0; w0 == 0 || w0 + W <= num_frames; w0 += step) {
    int n = 0;
    for (const Track& t : tracks_) {
      int c = 0;
      for (int f = std::max(w0, t.start); f < std::min(w0 + W, t.end()); ++f) c += t.has(f);
      n += c >= kPresent * std::min(W, num_frames - w0);
    }
    if (n > best) {
      best = n;
      w0_ = w0;
    }
  }
  const int w1 = std::min(num_frames, w0_ + W);
  // Up to 120 frames sampled evenly (distances change slowly next to the tolerances).
  constexpr int kMaxFrames = 120;
  const int stride = std::max(1, (w1 - w0_) / kMaxFrames);
  for (int f = w0_; f < w1; f += stride) frames_.push_back(f);
  const int F = static_cast<int>(frames_.size());
  constexpr double kMinPresent = 0.5;  // candidates are present in half the sampled frames
  for (size_t i = 0; i < tracks_.size(); ++i) {
    const Track& t = tracks_[i];
    int c = 0;
    for (int f : frames_) c += t.has(f);
    if (c >= kMinPresent * F && c >= 3) cand_.push_back(static_cast<int>(i));
  }
  const int N = static_cast<int>(cand_.size());
  pos_.assign(size_t(N) * F, MissingPoint());
  for (int c = 0; c < N; ++c) {
    const Track& t = tracks_[cand_[c]];
    for (int fi = 0; fi < F; ++fi)
      if (t.has(frames_[fi])) pos_[size_t(c) * F + fi] = t.pos[frames_[fi] - t.start];
  }
  pair_.assign(size_t(N) * N, PairStat{});
  for (int a = 0; a < N; ++a)
    for (int b = a + 1; b < N; ++b) {
      double s = 0, s2 = 0;
      int n = 0;
      for (int fi = 0; fi < F; ++fi) {
        if (!Has(a, fi) || !Has(b, fi)) continue;
        const double d = (P(a, fi) - P(b, fi)).norm();
        s += d;
        s2 += d * d;
        ++n;
      }
      PairStat p;
      p.n = n;
      if (n > 0) {
        p.mean = s / n;
        p.sd = std::sqrt(std::max(0.0, s2 / n - p.mean * p.mean));
      }
      pair_[size_t(a) * N + b] = pair_[size_t(b) * N + a] = p;
    }
}

// Whether candidates (ca, cb) can carry labels (la, lb) of one segment: rigid over the
// window and at the template's distance; adds the pair's cost.
bool StructureLabeller::PairOk(int la, int lb, int ca, int cb, double scale, double* cost) const {
  const PairStat& p = pair_[size_t(ca) * cand_.size() + cb];
  if (p.n < 3 || p.sd > o_.rigid_sd) return false;
  const double d = (tmpl_[la] - tmpl_[lb]).norm();
  if (scale <= 0) {
    // Scale not known yet: any within the subject-size range.
    const double lo = o_.min_scale * d * (1 - o_.distance_tolerance_rel) - o_.distance_tolerance;
    const double hi = o_.max_scale * d * (1 + o_.distance_tolerance_rel) + o_.distance_tolerance;
    if (p.mean < lo || p.mean > hi) return false;
    *cost += (p.sd / o_.rigid_sd) * (p.sd / o_.rigid_sd);
    return true;
  }
  const double tol = o_.distance_tolerance + o_.distance_tolerance_rel * scale * d;
  const double e = (p.mean - scale * d) / tol;
  if (std::abs(e) > 1) return false;
  *cost += e * e + (p.sd / o_.rigid_sd) * (p.sd / o_.rigid_sd);
  return true;
}

// Every assignment of segment j's labels to free candidates passing the pair tests
// (labels may be absent, as long as enough points remain to fit the segment).
std::vector<StructureLabeller::Candidate> StructureLabeller::Enumerate(int j, int nb, bool free_scale) const {
  const std::vector<int>& L = seg_labels_[j];
  const int n = static_cast<int>(L.size()), N = static_cast<int>(cand_.size());
  // Enough markers to fit the segment with its joint (three points), and four for the anchor.
  const int need = nb >= 0 ? std::min(n, 2) : std::min<int>(n, 4);
  constexpr size_t kMaxCandidates = 20000;  // more: too ambiguous to decide
  std::vector<Candidate> out;
  Candidate cur;
  cur.pick.assign(n, -1);
  bool overflow = false;
  std::function<void(int, int, double)> dfs = [&](int i, int present, double cost) {
    if (overflow) return;
    if (i == n) {
      if (present < need) return;
      cur.cost = cost;
      out.push_back(cur);
      overflow = out.size() > kMaxCandidates;
      return;
    }
    for (int c = 0; c < N; ++c) {
      if (taken_[c]) continue;
      double add = 0;
      bool ok = true;
      for (int k = 0; k < i && ok; ++k) {
        if (cur.pick[k] < 0) continue;
        ok = cur.pick[k] != c && PairOk(L[k], L[i], cur.pick[k], c, free_scale ? 0 : scale_, &add);
      }
      if (!ok) continue;
      cur.pick[i] = c;
      dfs(i + 1, present + 1, cost + add);
      cur.pick[i] = -1;
    }
    if (present + (n - i - 1) >= need) {
      constexpr double kAbsentCost = 4.0;  // a missing marker costs as a 2-sigma miss
      dfs(i + 1, present, cost + kAbsentCost);
    }
  };
  dfs(0, 0, 0.0);
  if (overflow) out.clear();
  return out;
}

// Fit of segment j's template (markers picked, and the joint shared with nb when that
// is posed) at sampled frame fi.
PointFit StructureLabeller::FitFrame(int j, int nb, const std::vector<int>& pick, int fi) const {
  std::vector<Eigen::Vector3d> src, dst;
  const std::vector<int>& L = seg_labels_[j];
  for (size_t i = 0; i < L.size(); ++i) {
    if (pick[i] < 0 || !Has(pick[i], fi)) continue;
    src.push_back(scale_ * tmpl_[L[i]]);
    dst.push_back(P(pick[i], fi));
  }
  if (nb >= 0) {
    const Pose& q = pose_[nb][fi];
    if (!q.valid) return PointFit{};
    const Eigen::Vector3d lp = LinkPoint(j, nb);
    src.push_back(lp);
    dst.push_back(q.R * lp + q.t);
  }
  return FitPoints(src, dst);
}

// Adds the fit terms to a candidate's cost; false when it fails the joint gate.
bool StructureLabeller::Score(int j, int nb, Candidate* c) const {
  std::vector<double> res, ang;
  int present = 0;
  for (int p : c->pick) present += p >= 0;
  for (size_t fi = 0; fi < frames_.size(); ++fi) {
    const PointFit f = FitFrame(j, nb, c->pick, static_cast<int>(fi));
    if (!std::isfinite(f.rms)) continue;
    res.push_back(f.rms);
    if (nb >= 0 && f.pose.valid) ang.push_back(RotationAngle(pose_[nb][fi].R, f.pose.R));
  }
  if (res.size() < std::max<size_t>(3, frames_.size() / 4)) return false;
  const double r = Median(res);
  if (r > o_.joint_gate) return false;
  // Residual in units of a quarter of the gate, per point fitted.
  const double e = r / (0.25 * o_.joint_gate);
  c->cost += (present + (nb >= 0)) * e * e;
  // The relative rotation to the neighbour: turned half round costs 8 (two rivals an
  // equal distance fit apart are told by it; a real joint bent far still fits).
  constexpr double kTurnCost = 8.0;
  if (!ang.empty()) c->cost += kTurnCost * Median(ang) / kPi;
  return true;
}

// The matches of segment j (reached from nb; the anchor when nb < 0) that pass every
// gate, cheapest first.
std::vector<StructureLabeller::Candidate> StructureLabeller::Ranked(int j, int nb) {
  const bool anchor = nb < 0;
  std::vector<Candidate> cs = Enumerate(j, nb, anchor);
  const std::vector<int>& L = seg_labels_[j];
  const size_t n = L.size();
  constexpr double kAbsentCost = 4.0;  // as in Enumerate
  std::vector<Candidate> ok;
  const double keep_scale = scale_;
  for (Candidate& c : cs) {
    c.scale = scale_;
    if (anchor) {
      // The subject's size from this match's distances, then its distance costs at it.
      double md = 0, dd = 0;
      for (size_t a = 0; a < n; ++a)
        for (size_t b = a + 1; b < n; ++b) {
          if (c.pick[a] < 0 || c.pick[b] < 0) continue;
          const double d = (tmpl_[L[a]] - tmpl_[L[b]]).norm();
          md += pair_[size_t(c.pick[a]) * cand_.size() + c.pick[b]].mean * d;
          dd += d * d;
        }
      c.scale = dd > 0 ? md / dd : 0;
      if (c.scale < o_.min_scale || c.scale > o_.max_scale) continue;
      c.cost = 0;
      bool pass = true;
      for (size_t a = 0; a < n && pass; ++a) {
        if (c.pick[a] < 0) c.cost += kAbsentCost;
        for (size_t b = a + 1; b < n && pass; ++b)
          if (c.pick[a] >= 0 && c.pick[b] >= 0) pass = PairOk(L[a], L[b], c.pick[a], c.pick[b], c.scale, &c.cost);
      }
      if (!pass) continue;
      scale_ = c.scale;  // the fit below uses it
    }
    if (Score(j, nb, &c)) ok.push_back(c);
  }
  scale_ = keep_scale;
  std::sort(ok.begin(), ok.end(), [](const Candidate& a, const Candidate& b) { return a.cost < b.cost; });
  return ok;
}

// Whether r is a rival of `best`: it gives a label of best another candidate, or one of
// best's candidates another label, and it explains as many trajectories. A match that
// leaves out one of best's markers to give another label its candidate is no rival:
// best's extra trajectory is rigid with the rest at its label's distances, which the
// lesser match leaves unexplained (without this, any match costing more than nothing
// would lose to the one that drops a marker, whose absence costs about the margin).
bool StructureLabeller::Conflicts(const Candidate& best, const Candidate& r) const {
  return Present(r) >= Present(best) && Disagree(best, r);
}

// Whether two matches of one segment give a label different trajectories, or a
// trajectory different labels.
bool StructureLabeller::Disagree(const Candidate& best, const Candidate& r) {
  const size_t n = best.pick.size();
  for (size_t a = 0; a < n; ++a) {
    if (best.pick[a] < 0) continue;
    for (size_t b = 0; b < n; ++b)
      if ((b == a && r.pick[b] >= 0 && r.pick[b] != best.pick[a]) || (b != a && r.pick[b] == best.pick[a]))
        return true;
  }
  return false;
}

// `best` extended by labels it leaves absent: a match that keeps every trajectory of
// best and gives an absent label one, passing every gate, is taken unless another such
// extension disagrees with it within the margin. A trajectory rigid with the segment at
// its label's distances and on its joint is that marker; absence is for markers not
// seen. (The cheapest match may leave one out: an absent marker costs a fixed amount,
// a present one its misfit, which a subject's skin motion can make larger; and a
// segment posed without it, from two markers and a joint nearly on one line, leaves
// its place too loose for the leftover step.)
StructureLabeller::Candidate StructureLabeller::Fullest(const std::vector<Candidate>& ok, Candidate best) const {
  const auto extends = [&](const Candidate& c) {
    bool more = false;
    for (size_t i = 0; i < best.pick.size(); ++i) {
      if (best.pick[i] >= 0 && c.pick[i] != best.pick[i]) return false;
      more |= best.pick[i] < 0 && c.pick[i] >= 0;
    }
    return more;
  };
  for (;;) {
    const Candidate* ext = nullptr;
    for (const Candidate& c : ok)
      if (extends(c) && (!ext || c.cost < ext->cost)) ext = &c;
    if (!ext) return best;
    for (const Candidate& c : ok)
      if (&c != ext && extends(c) && Disagree(*ext, c) && c.cost < ext->cost + o_.ambiguity_margin) return best;
    best = *ext;
  }
}

void StructureLabeller::Apply(int j, int nb, const Candidate& c) {
  const std::vector<int>& L = seg_labels_[j];
  if (nb < 0) scale_ = c.scale;
  for (size_t a = 0; a < L.size(); ++a) {
    if (c.pick[a] < 0) continue;
    label_cand_[L[a]] = c.pick[a];
    taken_[c.pick[a]] = 1;
  }
  pose_[j].assign(frames_.size(), Pose{});
  for (size_t fi = 0; fi < frames_.size(); ++fi) pose_[j][fi] = FitFrame(j, nb, c.pick, static_cast<int>(fi)).pose;
  state_[j] = 1;
}

// Matches segment j from its matched neighbour nb: the cheapest match, if the
// cheapest rival costs clearly more. Adds its cost.
bool StructureLabeller::MatchSegment(int j, int nb, double* cost) {
  const std::vector<Candidate> ok = Ranked(j, nb);
  if (ok.empty()) return false;
  for (size_t r = 1; r < ok.size(); ++r) {
    if (!Conflicts(ok[0], ok[r])) continue;
    if (ok[r].cost < ok[0].cost + o_.ambiguity_margin) return false;
    break;
  }
  const Candidate chosen = Fullest(ok, ok[0]);
  Apply(j, nb, chosen);
  *cost += chosen.cost;
  return true;
}

void StructureLabeller::Reset() {
  const int J = skel_.num_joints();
  label_cand_.assign(nl_, -1);
  taken_.assign(cand_.size(), 0);
  state_.assign(J, 0);
  pose_.assign(J, {});
}

// From the matched anchor, repeatedly the largest untried segment next to a matched
// one. Returns the cost of the whole match: the segments' costs, and kUnmatchedCost for
// every segment left unmatched.
double StructureLabeller::Grow(const std::vector<int>& order) {
  constexpr double kUnmatchedCost = 30.0;  // about a match at every gate's edge
  const int J = skel_.num_joints();
  double cost = 0;
  for (bool progress = true; progress;) {
    progress = false;
    for (int j : order) {
      if (state_[j] != 0) continue;
      const int p = skel_.joints[j].parent;
      int nb = p >= 0 && state_[p] == 1 ? p : -1;
      for (int k = 0; k < J && nb < 0; ++k)
        if (skel_.joints[k].parent == j && state_[k] == 1) nb = k;
      if (nb < 0) continue;
      if (!MatchSegment(j, nb, &cost)) state_[j] = 2;
      progress = true;
      break;
    }
  }
  for (int j : order) cost += state_[j] == 1 ? 0 : kUnmatchedCost;
  return cost;
}

// Markers of matched segments left without a trajectory (absent from the match, or not
// rigid enough with the rest: a shoulder marker rides the shoulder blade, not the upper
// arm) take the free candidate nearest their posed template position, if it is near
// and no other is nearly as near.
void StructureLabeller::LabelLeftovers() {
  const int N = static_cast<int>(cand_.size()), F = static_cast<int>(frames_.size());
  constexpr double kRunnerUp = 1.5;  // the second nearest must be this much farther
  for (bool progress = true; progress;) {
    progress = false;
    struct M {
      double d;
      int l, c;
    };
    std::vector<M> ms;
    for (int l = 0; l < nl_; ++l) {
      if (label_cand_[l] >= 0 || seg_of_[l] < 0 || state_[seg_of_[l]] != 1) continue;
      for (int c = 0; c < N; ++c) {
        if (taken_[c]) continue;
        std::vector<double> d;
        for (int fi = 0; fi < F; ++fi) {
          const Pose& q = pose_[seg_of_[l]][fi];
          if (q.valid && Has(c, fi)) d.push_back((q.R * (scale_ * tmpl_[l]) + q.t - P(c, fi)).norm());
        }
        if (d.size() >= std::max<size_t>(3, F / 4)) ms.push_back({Median(d), l, c});
      }
    }
    std::sort(ms.begin(), ms.end(), [](const M& a, const M& b) { return a.d < b.d; });
    for (const M& m : ms) {
      if (m.d > o_.leftover_gate) break;
      bool clear = true;
      for (const M& r : ms)
        if (&r != &m && (r.l == m.l) != (r.c == m.c) && r.d < kRunnerUp * m.d) clear = false;
      if (!clear) continue;
      label_cand_[m.l] = m.c;
      taken_[m.c] = 1;
      progress = true;
      break;
    }
  }
}

std::vector<int> StructureLabeller::Run(LabelSummary* s) {
  const int J = skel_.num_joints();
  Reset();
  std::vector<int> order;  // segments carrying markers, most markers first
  for (int j = 0; j < J; ++j)
    if (!seg_labels_[j].empty()) order.push_back(j);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return seg_labels_[a].size() > seg_labels_[b].size(); });
  // The anchor: the largest segment, of four markers at least (three could be matched
  // by chance, and a limb's three match its mirror twin as well), whose best match is
  // clearly better than any rival.
  constexpr size_t kAnchorMarkers = 4;
  int anchor = -1;
  Candidate chosen;
  for (int j : order) {
    if (seg_labels_[j].size() < kAnchorMarkers) break;
    const std::vector<Candidate> ranked = Ranked(j, -1);
    if (ranked.empty()) continue;
    bool clear = true;
    for (size_t r = 1; r < ranked.size(); ++r)
      if (Conflicts(ranked[0], ranked[r])) {
        clear = ranked[r].cost >= ranked[0].cost + o_.ambiguity_margin;
        break;
      }
    if (!clear) continue;
    anchor = j;
    chosen = Fullest(ranked, ranked[0]);
    break;
  }
  Reset();
  if (anchor < 0) return std::vector<int>(tracks_.size(), -1);
  Apply(anchor, -1, chosen);
  Grow(order);
  LabelLeftovers();
  std::vector<int> out(tracks_.size(), -1);
  for (int l = 0; l < nl_; ++l)
    if (label_cand_[l] >= 0) out[cand_[label_cand_[l]]] = l;
  s->structure_frame = w0_;
  s->structure_scale = scale_;
  s->structure_segments = static_cast<int>(std::count(state_.begin(), state_.end(), 1));
  return out;
}

int StructureLabeller::Adopt() {
  const int J = skel_.num_joints();
  Reset();
  std::vector<int> cand_of(tracks_.size(), -1);
  for (size_t c = 0; c < cand_.size(); ++c) cand_of[cand_[c]] = static_cast<int>(c);
  for (size_t i = 0; i < tracks_.size(); ++i) {
    const int l = tracks_[i].label, c = cand_of[i];
    if (l < 0 || c < 0 || label_cand_[l] >= 0) continue;
    label_cand_[l] = c;
    taken_[c] = 1;
  }
  // The subject's size: the median of its same-segment distances over the template's.
  std::vector<double> ratio;
  const int N = static_cast<int>(cand_.size());
  for (int a = 0; a < nl_; ++a)
    for (int b = a + 1; b < nl_; ++b) {
      if (seg_of_[a] < 0 || seg_of_[a] != seg_of_[b] || label_cand_[a] < 0 || label_cand_[b] < 0) continue;
      const PairStat& p = pair_[size_t(label_cand_[a]) * N + label_cand_[b]];
      const double d = (tmpl_[a] - tmpl_[b]).norm();
      if (p.n >= 3 && d > 0) ratio.push_back(p.mean / d);
    }
  scale_ = ratio.empty() ? 1.0 : std::clamp(Median(ratio), o_.min_scale, o_.max_scale);
  const auto pick_of = [&](int j) {
    std::vector<int> pick;
    for (int l : seg_labels_[j]) pick.push_back(label_cand_[l]);
    return pick;
  };
  // Matched as Run's Apply matches, but only where the labels pose it in some frame.
  const auto apply = [&](int j, int nb) {
    Candidate c;
    c.pick = pick_of(j);
    c.scale = scale_;
    Apply(j, nb, c);
    if (std::none_of(pose_[j].begin(), pose_[j].end(), [](const Pose& q) { return q.valid; })) state_[j] = 0;
  };
  // Parents first, each held by the joint with its parent where that is posed; then the
  // segments left unposed (too few markers of their own) from a posed child.
  for (int j = 0; j < J; ++j) {
    const std::vector<int> pick = pick_of(j);
    if (std::none_of(pick.begin(), pick.end(), [](int c) { return c >= 0; })) continue;
    const int p = skel_.joints[j].parent;
    apply(j, p >= 0 && state_[p] == 1 ? p : -1);
  }
  for (int j = J - 1; j >= 0; --j) {
    const std::vector<int> pick = pick_of(j);
    if (state_[j] == 1 || std::none_of(pick.begin(), pick.end(), [](int c) { return c >= 0; })) continue;
    for (int k = 0; k < J && state_[j] != 1; ++k)
      if (skel_.joints[k].parent == j && state_[k] == 1) apply(j, k);
  }
  return static_cast<int>(std::count(state_.begin(), state_.end(), 1));
}

std::vector<Eigen::Vector3d> StructureLabeller::Places() const {
  const int F = static_cast<int>(frames_.size());
  std::vector<Eigen::Vector3d> place(nl_);
  for (int l = 0; l < nl_; ++l) {
    place[l] = scale_ * tmpl_[l];
    const int j = seg_of_[l], c = label_cand_[l];
    if (j < 0 || c < 0 || state_[j] != 1) continue;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (int fi = 0; fi < F; ++fi) {
      const Pose& q = pose_[j][fi];
      if (!q.valid || !Has(c, fi)) continue;
      sum += q.R.transpose() * (P(c, fi) - q.t);
      ++n;
    }
    if (n > 0) place[l] = sum / n;
  }
  return place;
}

void StructureLabeller::PosesAt(int f, const std::vector<Track>& tracks, const std::vector<std::vector<int>>& of_label,
                                const std::vector<Eigen::Vector3d>& place, std::vector<Pose>* pose_out,
                                const std::vector<Pose>* prev) const {
  const int J = skel_.num_joints();
  std::vector<Pose>& pose = *pose_out;
  pose.assign(J, Pose{});
  const auto fit = [&](int j, bool children) {
    std::vector<Eigen::Vector3d> src, dst;
    const auto carry = [&]() {
      Pose q;
      const int p = skel_.joints[j].parent;
      if (!prev || src.empty()) return q;
      const bool parent_now = p >= 0 && pose[p].valid, parent_then = p >= 0 && (*prev)[p].valid;
      // The turn the segment had against its parent in the frame before, or, where it had
      // no pose then, the rest pose's (none).
      Eigen::Matrix3d R0;
      if ((*prev)[j].valid) {
        R0 = parent_now && parent_then ? Eigen::Matrix3d(pose[p].R * (*prev)[p].R.transpose() * (*prev)[j].R)
                                       : (*prev)[j].R;
      } else if (parent_now) {
        R0 = pose[p].R;
      } else {
        return q;
      }
      if (src.size() == 1) {
        // Only the joint with the parent (a hand whose one marker is hidden): the segment
        // keeps its turn against the parent. Not from the rest pose: that is a guess.
        if (!(*prev)[j].valid || !parent_now || !parent_then) return q;
        q.R = R0;
        q.t = dst[0] - q.R * src[0];
        q.valid = true;
        return q;
      }
      // The two points farthest apart give the axis.
      size_t a = 0, b = 1;
      for (size_t u = 0; u < src.size(); ++u)
        for (size_t v = u + 1; v < src.size(); ++v)
          if ((src[u] - src[v]).squaredNorm() > (src[a] - src[b]).squaredNorm()) a = u, b = v;
      constexpr double kMinAxis = 0.03;  // metres between the two points
      if ((src[a] - src[b]).norm() < kMinAxis || (dst[a] - dst[b]).norm() < kMinAxis) return q;
      const Eigen::Vector3d from = (R0 * (src[b] - src[a])).normalized(), to = (dst[b] - dst[a]).normalized();
      q.R = Eigen::Quaterniond::FromTwoVectors(from, to).toRotationMatrix() * R0;
      q.t = 0.5 * (dst[a] + dst[b]) - q.R * (0.5 * (src[a] + src[b]));
      q.valid = true;
      return q;
    };
    for (int l : seg_labels_[j])
      for (int i : of_label[l])
        if (tracks[i].has(f)) {
          src.push_back(place[l]);
          dst.push_back(tracks[i].pos[f - tracks[i].start]);
        }
    const int p = skel_.joints[j].parent;
    if (p >= 0 && pose[p].valid) {
      const Eigen::Vector3d lp = LinkPoint(j, p);
      src.push_back(lp);
      dst.push_back(pose[p].R * lp + pose[p].t);
    }
    for (int k = 0; k < J && children; ++k)
      if (skel_.joints[k].parent == j && pose[k].valid) {
        const Eigen::Vector3d lp = LinkPoint(k, j);
        src.push_back(lp);
        dst.push_back(pose[k].R * lp + pose[k].t);
      }
    const Pose q = FitPoints(src, dst).pose;
    return q.valid || !children ? q : carry();
  };
  const auto matched = [&](int j) { return !seg_labels_[j].empty() && state_[j] == 1; };
  for (int j = 0; j < J; ++j)
    if (matched(j)) pose[j] = fit(j, false);
  for (int j = J - 1; j >= 0; --j)
    if (matched(j) && !pose[j].valid) pose[j] = fit(j, true);
  for (int j = 0; j < J; ++j)
    if (matched(j) && !pose[j].valid) pose[j] = fit(j, true);
}

int StructureLabeller::Resume(std::vector<Track>* tracks_in, int num_frames) const {
  std::vector<Track>& tracks = *tracks_in;
  const std::vector<Eigen::Vector3d> place = Places();
  std::vector<std::vector<int>> of_label(nl_);
  std::vector<std::vector<int>> starting(num_frames);
  for (size_t i = 0; i < tracks.size(); ++i) {
    if (tracks[i].label >= 0) of_label[tracks[i].label].push_back(static_cast<int>(i));
    else if (tracks[i].start >= 0 && tracks[i].start < num_frames && tracks[i].samples() > 0)
      starting[tracks[i].start].push_back(static_cast<int>(i));
  }
  constexpr double kRunnerUp = 1.5;  // another missing label must be this much farther
  std::vector<Pose> pose, prev;
  int labelled = 0;
  for (int f = 0; f < num_frames; ++f) {
    // Every frame is posed, each from the one before where its points fix only an axis.
    std::swap(pose, prev);
    PosesAt(f, tracks, of_label, place, &pose, prev.empty() ? nullptr : &prev);
    if (starting[f].empty()) continue;
    std::vector<int> missing;
    std::vector<Eigen::Vector3d> pred;
    for (int l = 0; l < nl_; ++l) {
      const int j = seg_of_[l];
      if (j < 0 || state_[j] != 1) continue;
      bool held = false;
      for (int h : of_label[l]) held |= f >= tracks[h].start && f < tracks[h].end();
      if (held) continue;
      if (!pose[j].valid) continue;
      missing.push_back(l);
      pred.push_back(pose[j].R * place[l] + pose[j].t);
    }
    if (missing.empty()) continue;
    for (int i : starting[f]) {
      const Track& T = tracks[i];
      if (!T.has(f)) continue;
      const Eigen::Vector3d& p = T.pos[0];
      int best = -1;
      double d1 = std::numeric_limits<double>::infinity(), d2 = d1;
      for (size_t k = 0; k < missing.size(); ++k) {
        const double d = (pred[k] - p).norm();
        if (d < d1) {
          d2 = d1;
          d1 = d;
          best = static_cast<int>(k);
        } else if (d < d2) {
          d2 = d;
        }
      }
      if (best < 0 || d1 > o_.leftover_gate || d2 < kRunnerUp * d1) continue;
      // The label must be free over the whole track, and no other track starting here
      // nearly as near it.
      const int l = missing[best];
      bool clear = true;
      for (int h : of_label[l]) clear = clear && !Overlap(T, tracks[h]);
      for (int o : starting[f])
        if (o != i && tracks[o].has(f) && (pred[best] - tracks[o].pos[0]).norm() < kRunnerUp * d1) clear = false;
      if (!clear) continue;
      tracks[i].label = l;
      of_label[l].push_back(i);
      ++labelled;
    }
  }
  return labelled;
}

int StructureLabeller::Reacquire(std::vector<Track>* tracks_in, int num_frames) const {
  std::vector<Track>& tracks = *tracks_in;
  const int J = skel_.num_joints();
  const std::vector<Eigen::Vector3d> place = Places();
  std::vector<std::vector<int>> of_label(nl_);
  for (size_t i = 0; i < tracks.size(); ++i)
    if (tracks[i].label >= 0) of_label[tracks[i].label].push_back(static_cast<int>(i));
  // Segment poses over the whole take.
  std::vector<std::vector<Pose>> pose(J, std::vector<Pose>(num_frames));
  std::vector<Pose> at;
  for (int f = 0; f < num_frames; ++f) {
    PosesAt(f, tracks, of_label, place, &at);
    for (int j = 0; j < J; ++j) pose[j][f] = at[j];
  }
  struct M {
    double d;
    int track, l;
  };
  std::vector<M> ms;
  for (size_t i = 0; i < tracks.size(); ++i) {
    const Track& T = tracks[i];
    if (T.label >= 0) continue;
    for (int l = 0; l < nl_; ++l) {
      const int j = seg_of_[l];
      if (j < 0 || state_[j] != 1) continue;
      std::vector<double> d;
      for (int f = T.start; f < T.end(); ++f)
        if (T.has(f) && pose[j][f].valid) d.push_back((pose[j][f].R * place[l] + pose[j][f].t - T.pos[f - T.start]).norm());
      if (d.size() * 2 >= size_t(T.samples()) && d.size() >= 3) ms.push_back({Median(d), static_cast<int>(i), l});
    }
  }
  std::sort(ms.begin(), ms.end(), [](const M& a, const M& b) { return a.d < b.d; });
  constexpr double kRunnerUp = 1.5;  // the next label of the same track must be this much farther
  int labelled = 0;
  for (const M& m : ms) {
    if (m.d > o_.leftover_gate) break;
    Track& T = tracks[m.track];
    if (T.label >= 0) continue;
    bool clear = true;
    for (const M& r : ms)
      if (r.track == m.track && r.l != m.l && r.d < kRunnerUp * m.d) clear = false;
    // The label must be free over the whole track.
    for (int h : of_label[m.l]) clear = clear && !Overlap(T, tracks[h]);
    if (!clear) continue;
    T.label = m.l;
    of_label[m.l].push_back(m.track);
    ++labelled;
  }
  return labelled;
}

std::vector<Eigen::Vector3d> StructureLabeller::Reference(int* frame) const {
  std::vector<Eigen::Vector3d> ref(nl_, MissingPoint());
  int best = 0, best_n = -1;
  for (size_t fi = 0; fi < frames_.size(); ++fi) {
    int n = 0;
    for (int l = 0; l < nl_; ++l) n += label_cand_[l] >= 0 && Has(label_cand_[l], static_cast<int>(fi));
    if (n > best_n) {
      best_n = n;
      best = static_cast<int>(fi);
    }
  }
  *frame = frames_.empty() ? -1 : frames_[best];
  if (frames_.empty()) return ref;
  for (int l = 0; l < nl_; ++l) {
    if (label_cand_[l] >= 0 && Has(label_cand_[l], best)) {
      ref[l] = P(label_cand_[l], best);
    } else if (seg_of_[l] >= 0 && state_[seg_of_[l]] == 1 && pose_[seg_of_[l]][best].valid) {
      const Pose& q = pose_[seg_of_[l]][best];
      ref[l] = q.R * (scale_ * tmpl_[l]) + q.t;
    }
  }
  return ref;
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
  if (best_f >= 0 && best_n >= 4 && fit_tmpl.size() >= 4) {
    const auto pts = points_at(best_f, &ids);
    std::vector<Eigen::Vector3d> posed(nl);
    std::vector<int> m;
    // The search starts centroid on centroid; when that fit is not accepted, once more
    // from the floor (lowest marker on the lowest point): a marker set that covers only
    // part of the markers worn (the legs of a full suit) has another centroid than they.
    for (const bool floor_start : {false, true}) {
      const Fit fit = FitTemplate(fit_tmpl, pts, floor_start);
      for (int l = 0; l < nl; ++l) posed[l] = fit.R * tmpl[l] + fit.t;  // NaN stays NaN
      // A take need not start in a T-pose: the articulated fit poses the limbs; it is
      // kept when it fits better than the rigid template. It starts from the rigid fit of
      // the markers within kCoreRadius of the root's vertical axis in the rest pose
      // (trunk, head and legs of a standing performer, not the outstretched arms).
      constexpr double kCoreRadius = 0.3;  // metres
      std::vector<Eigen::Vector3d> core;
      for (const auto& q : fit_tmpl)
        if (q.head<2>().norm() < kCoreRadius) core.push_back(q);
      const Fit core_fit = core.size() >= 4 ? FitTemplate(core, pts, floor_start) : fit;
      const std::vector<Eigen::Vector3d> art = FitArticulated(skel, ms, core_fit, pts);
      s.articulated = PosedCost(art, pts) < PosedCost(posed, pts);
      if (s.articulated) posed = art;
      m = Assign(posed, pts, o.tpose_gate);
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
      if (s.fit_accepted) break;
    }
    for (int l = 0; l < nl && s.fit_accepted; ++l) {
      ref[l] = posed[l];
      if (m[l] < 0) continue;
      Track& T = tracks[ids[m[l]]];
      T.label = l;
      ref[l] = pts[m[l]];
      ++s.labelled_tracks;
    }
    if (!s.fit_accepted) s.tpose_frame = -1;
  }
  // Labels are carried forward from here: the T-pose frame, or the structure window.
  int prop_from = s.tpose_frame;
  std::unique_ptr<StructureLabeller> sl;
  if (!s.fit_accepted && o.structure) {
    sl = std::make_unique<StructureLabeller>(tracks, num_frames, fps, ms, skel, o);
    const std::vector<int> lab = sl->Run(&s);
    for (size_t i = 0; i < tracks.size(); ++i) {
      if (lab[i] < 0) continue;
      tracks[i].label = lab[i];
      ++s.labelled_tracks;
    }
    if (s.labelled_tracks > 0) {
      s.structure = true;
      int ref_frame;
      ref = sl->Reference(&ref_frame);
      prop_from = sl->window_start();
    }
  }
  // Markers on the same segment move rigidly with each other.
  std::vector<std::vector<int>> same_segment(nl);
  for (int a = 0; a < nl; ++a)
    for (int b = 0; b < nl; ++b)
      if (a != b && ms.markers[a].segment == ms.markers[b].segment) same_segment[a].push_back(b);

  if (prop_from >= 0) {
    // From the structure, tracks are first labelled by their whole course (below), then
    // by their start.
    // Each pass poses the segments over more of the take.
    for (int n = 1, pass = 0; s.structure && n > 0 && pass < 20; ++pass) s.relabelled_tracks += n = sl->Reacquire(&tracks, num_frames);
    // From the structure, a neighbour's motion is not trusted (the markers the window
    // did not see are the ones hardest to follow).
    s.relabelled_tracks += Propagate(&tracks, num_frames, prop_from, ref, same_segment, nl, o.gate, !s.structure);
    // After an accepted start-up fit, its labels are the structure's match: segments posed
    // from them label what returns after an occlusion where a segment keeps fewer than
    // three markers in view (which the rigid prediction above needs).
    if (!s.structure) {
      sl = std::make_unique<StructureLabeller>(tracks, num_frames, fps, ms, skel, o);
      if (sl->Adopt() == 0) sl.reset();
      for (int n = 1, pass = 0; sl && n > 0 && pass < 20; ++pass) s.relabelled_tracks += n = sl->Reacquire(&tracks, num_frames);
    }
    if (sl) {
      s.relabelled_tracks += sl->Resume(&tracks, num_frames);
      // The structure window need not open the take: labels are carried backwards too,
      // over the tracks reversed in time.
      std::vector<Track> rev(tracks.size());
      for (size_t i = 0; i < tracks.size(); ++i) {
        const Track& T = tracks[i];
        Track& R = rev[i];
        R.start = num_frames - T.end();
        R.pos.assign(T.pos.rbegin(), T.pos.rend());
        R.label = T.label;
      }
      s.relabelled_tracks += Propagate(&rev, num_frames, 0, ref, same_segment, nl, o.gate, false);
      s.relabelled_tracks += sl->Resume(&rev, num_frames);
      for (size_t i = 0; i < tracks.size(); ++i) tracks[i].label = rev[i].label;
      // What the start of a track cannot tell, its whole course can.
      s.relabelled_tracks += sl->Reacquire(&tracks, num_frames);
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
