// Online labelling: the offline labeller on the first frames, then label-by-label
// tracking with segment-rigid and nearest-neighbour re-acquisition.
#include "apps/pipeline/live_label.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/markers.h"

namespace mocap {

namespace {

bool Valid(const Eigen::Vector3d& p) { return !std::isnan(p.x()); }

// Marker positions in the skeleton's rest pose (the T-pose the take starts in).
std::vector<Eigen::Vector3d> RestPositions(const Skeleton& s, const MarkerSet& ms) {
  std::vector<double> zero(size_t(s.num_channels()), 0.0);
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(zero.data(), &T);
  std::vector<Eigen::Vector3d> out;
  for (const MarkerDef& d : ms.markers) {
    const int j = s.Find(d.segment);
    out.push_back(j >= 0 ? Eigen::Vector3d(T[size_t(j)] * d.offset_in_segment)
                         : Eigen::Vector3d::Zero());
  }
  return out;
}

struct Pair {
  double d;
  int a, b;
};

// Greedy one-to-one matching of the closest pairs (pairs already gated).
void MatchClosest(std::vector<Pair>* pairs, std::vector<int>* a_to_b, std::vector<char>* b_used) {
  std::sort(pairs->begin(), pairs->end(), [](const Pair& x, const Pair& y) { return x.d < y.d; });
  for (const Pair& p : *pairs) {
    if ((*a_to_b)[size_t(p.a)] >= 0 || (*b_used)[size_t(p.b)]) continue;
    (*a_to_b)[size_t(p.a)] = p.b;
    (*b_used)[size_t(p.b)] = 1;
  }
}

}  // namespace

int LabelledFrame::num_labelled() const {
  int n = 0;
  for (const auto& p : labelled) n += Valid(p);
  return n;
}

LiveLabeller::LiveLabeller(const MarkerSet& ms, const Skeleton& skel, double fps,
                           const TrackOptions& track, const LabelOptions& label)
    : ms_(ms), skel_(skel), fps_(fps), track_(track), label_(label) {
  nl_ = int(ms_.markers.size());
  buffer_frames_ = std::max(1, int(std::lround(label_.search_seconds * fps_)));
  same_segment_.resize(size_t(nl_));
  for (int a = 0; a < nl_; ++a)
    for (int b = 0; b < nl_; ++b)
      if (a != b && ms_.markers[size_t(a)].segment == ms_.markers[size_t(b)].segment)
        same_segment_[size_t(a)].push_back(b);
  st_.resize(size_t(nl_));
}

void LiveLabeller::Add(int frame, const std::vector<Point3D>& points,
                       std::vector<LabelledFrame>* out) {
  if (started_) {
    out->push_back(Label(frame, points));
    return;
  }
  if (first_frame_ < 0) first_frame_ = frame;
  // Skipped frames are empty frames of the buffer.
  while (first_frame_ + int(buffer_.size()) < frame) buffer_.emplace_back();
  buffer_.push_back(points);
  if (int(buffer_.size()) >= buffer_frames_) Start(out);
}

void LiveLabeller::Finish(std::vector<LabelledFrame>* out) {
  if (!started_ && !buffer_.empty()) Start(out);
}

void LiveLabeller::Start(std::vector<LabelledFrame>* out) {
  const int n = int(buffer_.size());
  std::vector<Track> tracks = TrackPoints(buffer_, track_);
  LabelSummary sum;
  const MarkerTrajectories m = LabelTracks(&tracks, n, fps_, ms_, skel_, label_, &sum);
  const bool found = sum.tpose_frame >= 0 && sum.labelled_tracks >= 3;
  for (int i = 0; i < n; ++i) {
    LabelledFrame lf;
    lf.frame = first_frame_ + i;
    lf.labelled.assign(size_t(nl_), MissingPoint());
    lf.residual.assign(size_t(nl_), -1.0f);
    lf.cameras.assign(size_t(nl_), 0);
    for (int c = 0; c < m.num_markers(); ++c) {
      if (!m.valid(i, c)) continue;
      if (found && c < nl_) {
        lf.labelled[size_t(c)] = m.at(i, c);
        lf.residual[size_t(c)] = m.residual[m.index(i, c)];
        lf.cameras[size_t(c)] = m.cameras[m.index(i, c)];
      } else if (c >= nl_) {
        lf.unlabelled.push_back(m.at(i, c));
      }
    }
    if (!found) {
      // No T-pose yet: everything is unlabelled (short tracks included).
      lf.unlabelled.clear();
      for (const Point3D& p : buffer_[size_t(i)]) lf.unlabelled.push_back(p.position);
    }
    out->push_back(std::move(lf));
  }
  if (!found) {
    // Keep looking in the next frames (the performer may not be in place yet).
    first_frame_ += n;
    buffer_.clear();
    return;
  }
  start_ = sum;
  // Every label's T-pose position: measured where seen, else the rest template fitted
  // onto the measured ones.
  const std::vector<Eigen::Vector3d> rest = RestPositions(skel_, ms_);
  const int tf = sum.tpose_frame;
  std::vector<Eigen::Vector3d> a, b;
  for (int l = 0; l < nl_; ++l)
    if (m.valid(tf, l)) {
      a.push_back(rest[size_t(l)]);
      b.push_back(m.at(tf, l));
    }
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  FitRigid(a, b, &R, &t);
  ref_.resize(size_t(nl_));
  for (int l = 0; l < nl_; ++l) ref_[size_t(l)] = m.valid(tf, l) ? m.at(tf, l) : Eigen::Vector3d(R * rest[size_t(l)] + t);
  // Each label's state at the end of the buffer.
  for (int l = 0; l < nl_; ++l) {
    State& s = st_[size_t(l)];
    int last = -1, prev = -1;
    for (int i = n - 1; i >= 0 && prev < 0; --i) {
      if (!m.valid(i, l)) continue;
      if (last < 0) last = i;
      else prev = i;
    }
    if (last < 0) continue;
    s.p = m.at(last, l);
    s.last = first_frame_ + last;
    s.has_v = prev >= 0 && last - prev <= track_.max_gap + 1;
    if (s.has_v) s.v = (m.at(last, l) - m.at(prev, l)) / double(last - prev);
    s.others.resize(size_t(nl_));
    for (int k = 0; k < nl_; ++k) s.others[size_t(k)] = m.valid(last, k) ? m.at(last, k) : MissingPoint();
  }
  buffer_.clear();
  started_ = true;
}

LabelledFrame LiveLabeller::Label(int f, const std::vector<Point3D>& pts) {
  LabelledFrame lf;
  lf.frame = f;
  lf.labelled.assign(size_t(nl_), MissingPoint());
  lf.residual.assign(size_t(nl_), -1.0f);
  lf.cameras.assign(size_t(nl_), 0);
  std::vector<int> match(size_t(nl_), -1);
  std::vector<char> used(pts.size(), 0);
  // 1. Labels seen lately follow their own motion.
  std::vector<Pair> pairs;
  for (int l = 0; l < nl_; ++l) {
    const State& s = st_[size_t(l)];
    const int gap = f - s.last;
    if (s.last < 0 || gap > track_.max_gap + 1) continue;
    const Eigen::Vector3d pred = s.has_v ? Eigen::Vector3d(s.p + s.v * gap) : s.p;
    const double gate = track_.gate * (1.0 + 0.5 * (gap - 1));
    for (size_t p = 0; p < pts.size(); ++p) {
      const double d = (pts[p].position - pred).norm();
      if (d < gate) pairs.push_back({d, l, int(p)});
    }
  }
  MatchClosest(&pairs, &match, &used);
  std::vector<Eigen::Vector3d> cur(size_t(nl_), MissingPoint());
  for (int l = 0; l < nl_; ++l)
    if (match[size_t(l)] >= 0) cur[size_t(l)] = pts[size_t(match[size_t(l)])].position;
  // 2. The others are predicted from the labels found so far.
  pairs.clear();
  for (int l = 0; l < nl_; ++l) {
    if (match[size_t(l)] >= 0) continue;
    Eigen::Vector3d pred = MissingPoint();
    std::vector<Eigen::Vector3d> a, b;
    for (int k : same_segment_[size_t(l)])
      if (Valid(cur[size_t(k)])) {
        a.push_back(ref_[size_t(k)]);
        b.push_back(cur[size_t(k)]);
      }
    if (a.size() >= 3) {
      Eigen::Matrix3d R;
      Eigen::Vector3d t;
      FitRigid(a, b, &R, &t);
      pred = R * ref_[size_t(l)] + t;
    } else if (st_[size_t(l)].last >= 0) {
      // Follow the labelled marker that was nearest when this one was last seen.
      const State& s = st_[size_t(l)];
      double best = std::numeric_limits<double>::infinity();
      for (int k = 0; k < nl_; ++k) {
        if (k == l || !Valid(cur[size_t(k)]) || !Valid(s.others[size_t(k)])) continue;
        const double d = (s.others[size_t(k)] - s.p).norm();
        if (d < best) {
          best = d;
          pred = s.p + (cur[size_t(k)] - s.others[size_t(k)]);
        }
      }
    }
    if (!Valid(pred)) continue;
    for (size_t p = 0; p < pts.size(); ++p) {
      if (used[p]) continue;
      const double d = (pts[p].position - pred).norm();
      if (d < label_.gate) pairs.push_back({d, l, int(p)});
    }
  }
  std::vector<int> match2(size_t(nl_), -1);
  MatchClosest(&pairs, &match2, &used);
  for (int l = 0; l < nl_; ++l)
    if (match2[size_t(l)] >= 0) {
      match[size_t(l)] = match2[size_t(l)];
      cur[size_t(l)] = pts[size_t(match2[size_t(l)])].position;
      ++relabelled_;
    }
  // 3. Outputs and the labels' new states.
  for (int l = 0; l < nl_; ++l) {
    if (match[size_t(l)] < 0) continue;
    const Point3D& P = pts[size_t(match[size_t(l)])];
    lf.labelled[size_t(l)] = P.position;
    lf.residual[size_t(l)] = float(P.residual_m);
    lf.cameras[size_t(l)] = P.cameras;
    State& s = st_[size_t(l)];
    const int gap = f - s.last;
    s.has_v = s.last >= 0 && gap <= track_.max_gap + 1;
    if (s.has_v) s.v = (P.position - s.p) / double(gap);
    s.p = P.position;
    s.last = f;
    s.others = cur;
  }
  for (size_t p = 0; p < pts.size(); ++p)
    if (!used[p]) lf.unlabelled.push_back(pts[p].position);
  return lf;
}

}  // namespace mocap
