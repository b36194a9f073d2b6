// IK over a take with the analytic frame solver: each frame starts from a
// constant-velocity prediction of the two before it, is pulled gently towards the
// previous pose (the smoothness term), and fits every labelled marker with Cauchy's
// loss so that one wrong marker cannot drag a limb. Where markers are missing, the
// channels that move them are held by a gap prior, then solved again towards their
// interpolation across the gap (IKOptions::gap_prior).
#include "retarget/ik.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "reconstruct/label.h"
#include "retarget/frame_solver.h"

namespace mocap {

bool IKOptions::IsValid(std::string* e) const {
  if (!(robust_scale > 0)) return *e = "robust scale must be positive", false;
  if (!(smoothness >= 0)) return *e = "smoothness must be >= 0", false;
  if (max_iterations < 1) return *e = "max iterations must be >= 1", false;
  if (min_markers < 3) return *e = "min markers must be >= 3", false;
  if (!(outlier_distance > 0)) return *e = "outlier distance must be positive", false;
  if (!(place_markers_outlier_share >= 0 && place_markers_outlier_share <= 1))
    return *e = "marker placement outlier share must be in [0, 1]", false;
  if (place_markers_rounds < 0) return *e = "marker placement rounds must be >= 0", false;
  if (place_markers_frames < 1) return *e = "marker placement frames must be >= 1", false;
  if (!(place_markers_prior_m > 0)) return *e = "marker placement prior must be positive", false;
  if (!(gap_prior >= 0)) return *e = "gap prior must be >= 0", false;
  return true;
}

std::vector<MarkerBinding> BindMarkers(const Skeleton& skel, const MarkerSet& ms,
                                       const MarkerTrajectories& mk) {
  std::vector<MarkerBinding> out;
  for (size_t i = 0; i < ms.markers.size(); ++i) {
    const MarkerDef& d = ms.markers[i];
    const int c = mk.Find(d.name), j = skel.Find(d.segment);
    if (c < 0 || j < 0) continue;
    out.push_back({c, static_cast<int>(i), j, d.offset_in_segment});
  }
  return out;
}

void InitialiseRootFromMarkers(const Skeleton& s, const std::vector<int>& joint,
                               const std::vector<Eigen::Vector3d>& offset,
                               const std::vector<Eigen::Vector3d>& obs, double* v) {
  std::vector<double> zero(s.num_channels(), 0.0);
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(zero.data(), &T);
  std::vector<Eigen::Vector3d> rest;
  for (size_t k = 0; k < joint.size(); ++k) rest.push_back(T[joint[k]] * offset[k]);
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  FitRigid(rest, obs, &R, &t);
  const Joint& root = s.joints[0];
  std::vector<int> rot_axes;
  for (Channel c : root.channels)
    if (IsRotation(c)) rot_axes.push_back(ChannelAxis(c));
  // Root transform: world = Translate(offset + pos) * R_root; rest has R_root = I and
  // pos = 0, so the fitted (R, t) maps rest-world to world: R_root = R, and
  // offset + pos = R * offset + t  =>  pos = R * offset + t - offset.
  const Eigen::Vector3d pos = R * root.offset + t - root.offset;
  EulerOrder order;
  Eigen::Vector3d e = Eigen::Vector3d::Zero();
  if (rot_axes.size() == 3 && EulerOrderFromAxes(rot_axes[0], rot_axes[1], rot_axes[2], &order))
    e = MatrixToEuler(R, order);
  int k = 0;
  for (size_t c = 0; c < root.channels.size(); ++c) {
    if (IsRotation(root.channels[c])) {
      if (k < 3) v[root.first_channel + c] = e[k];
      ++k;
    } else {
      v[root.first_channel + c] = pos[ChannelAxis(root.channels[c])];
    }
  }
}

namespace {

// The branch guard (IKOptions::branch_guard): a joint stepping more than
// kBranchLeapRatio times the largest marker step plus kBranchLeapSlackM between two
// frames has leapt; the frame is solved again with kBranchPriorFactors times the
// smoothness weight, in turn until one does not leap, and the solution that steps least
// is kept among those whose marker RMS is within kBranchFitSlack (and kBranchFitSlackM)
// of the leap's.
constexpr double kBranchLeapRatio = 1.5;
constexpr double kBranchLeapSlackM = 0.02;
constexpr double kBranchPriorFactors[] = {10.0, 100.0};
constexpr double kBranchFitSlack = 0.1;
constexpr double kBranchFitSlackM = 0.001;

// The largest distance a joint moves between two poses (world, metres).
double LargestJointStep(const Skeleton& skel, const double* a, const double* b) {
  std::vector<Eigen::Isometry3d> A, B;
  skel.ForwardKinematics(a, &A);
  skel.ForwardKinematics(b, &B);
  double m = 0;
  for (size_t j = 0; j < A.size() && j < B.size(); ++j) m = std::max(m, (A[j].translation() - B[j].translation()).norm());
  return m;
}

// The largest distance a marker seen in frames f - 1 and f moves between them.
double LargestMarkerStep(const MarkerTrajectories& mk, int f) {
  double m = 0;
  for (int k = 0; k < mk.num_markers(); ++k)
    if (mk.valid(f, k) && mk.valid(f - 1, k)) m = std::max(m, (mk.at(f, k) - mk.at(f - 1, k)).norm());
  return m;
}

// Over a gap this long the interpolation meets the sides' velocities; longer gaps draw
// them towards the straight line's (measured on a synthetic walk with the leg's markers
// lost: 0.25 s is within 10 % of the cubic's error on gaps of 0.15-0.4 s and of the
// straight line's on 1.5 s).
constexpr double kGapTangentSeconds = 0.25;
// Beside a gap's sides the interpolation is held firmly (IKOptions::gap_edge_prior),
// fading to gap_prior over this long: where the model fits the body imperfectly the
// remaining markers alone are fitted a little differently from the whole set (the
// thigh on its one marker), and the difference is taken in over this time instead of
// in the frame where the markers return.
constexpr double kGapBlendSeconds = 0.1;

// Which channels each frame's missing markers leave without data: for every frame with
// a marker missing (one seen elsewhere in the take), each channel's share of the markers
// it moves that are missing there (empty for a frame with every marker).
std::vector<std::vector<float>> GapShares(const KinematicModel& model, const std::vector<MarkerBinding>& bind,
                                          const MarkerTrajectories& mk) {
  const int n = model.num_channels();
  std::vector<char> seen(bind.size(), 0);
  for (size_t k = 0; k < bind.size(); ++k)
    for (int f = 0; f < mk.num_frames && !seen[k]; ++f) seen[k] = mk.valid(f, bind[k].column);
  std::vector<int> moved(n, 0);  // markers each channel moves
  for (size_t k = 0; k < bind.size(); ++k)
    if (seen[k])
      for (int c : model.ChainChannels(bind[k].joint)) ++moved[c];
  std::vector<std::vector<float>> share(mk.num_frames);
  std::vector<int> missing(n);
  for (int f = 0; f < mk.num_frames; ++f) {
    bool any = false;
    for (size_t k = 0; k < bind.size() && !any; ++k) any = seen[k] && !mk.valid(f, bind[k].column);
    if (!any) continue;
    std::fill(missing.begin(), missing.end(), 0);
    for (size_t k = 0; k < bind.size(); ++k)
      if (seen[k] && !mk.valid(f, bind[k].column))
        for (int c : model.ChainChannels(bind[k].joint)) ++missing[c];
    share[f].resize(n);
    for (int c = 0; c < n; ++c) share[f][c] = moved[c] ? static_cast<float>(missing[c]) / moved[c] : 0.0f;
  }
  return share;
}

// What each channel of the frames with missing markers is pulled towards in the second
// pass: where some of the channel's markers are missing, its value interpolated across
// the gap from the frames on both sides where they are all seen (`m`, the first pass),
// by a cubic that meets their values and velocities (the velocity from up to
// kVelocityFrames frames beyond each side; over a gap longer than `tangent_frames` the
// velocities are drawn towards the straight line's in proportion, so a long gap is
// bridged nearly straight), or held at the one side's value at the start or end of the
// take. NaN: no side (the channel's markers are never all seen).
struct GapReference {
  std::vector<std::vector<double>> value;  // per frame with missing markers, per channel
  std::vector<std::vector<float>> edge;    // ... how near a side: 1 beside it, 0 from blend_frames on
};
GapReference GapReferences(const std::vector<std::vector<float>>& share, const std::vector<char>& solved,
                           const Motion& m, int n, double tangent_frames, double blend_frames) {
  constexpr int kVelocityFrames = 4;
  const int F = static_cast<int>(share.size());
  GapReference out;
  std::vector<std::vector<double>>& ref = out.value;
  ref.resize(F);
  out.edge.resize(F);
  for (int f = 0; f < F; ++f)
    if (!share[f].empty() && solved[f]) {
      ref[f].assign(n, std::numeric_limits<double>::quiet_NaN());
      out.edge[f].assign(n, 0.0f);
    }
  for (int c = 0; c < n; ++c) {
    auto observed = [&](int f) { return solved[f] && (share[f].empty() || share[f][c] == 0.0f); };
    auto value = [&](int f) { return m.frame(f)[c]; };
    // Velocity per frame beyond a side, over the frames seen without a break.
    auto velocity = [&](int side, int dir) {
      int k = 0;
      while (k < kVelocityFrames && side + dir * (k + 1) >= 0 && side + dir * (k + 1) < F &&
             observed(side + dir * (k + 1)))
        ++k;
      return k ? dir * (value(side + dir * k) - value(side)) / k : 0.0;
    };
    int f = 0;
    while (f < F) {
      if (observed(f)) {
        ++f;
        continue;
      }
      const int a = f;
      while (f < F && !observed(f)) ++f;
      const int L = a - 1, R = f;  // the sides, where they exist (-1, F: none)
      const bool has_l = L >= 0, has_r = R < F;
      if (!has_l && !has_r) continue;
      const double p0 = has_l ? value(L) : 0, p1 = has_r ? value(R) : 0;
      const double T = R - L;
      // The sides' velocities, drawn towards the straight line's the longer the gap: a
      // cubic meeting them over a long gap would swing far beyond both sides.
      const double line = has_l && has_r ? (p1 - p0) / T : 0, keep = std::min(1.0, tangent_frames / T);
      const double v0 = has_l && has_r ? line + keep * (velocity(L, -1) - line) : 0;
      const double v1 = has_l && has_r ? line + keep * (velocity(R, 1) - line) : 0;
      for (int g = a; g < R; ++g) {
        if (ref[g].empty()) continue;
        double x;
        if (!has_l) {
          x = p1;
        } else if (!has_r) {
          x = p0;
        } else {
          const double u = (g - L) / T, u2 = u * u, u3 = u2 * u;
          x = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * T * v0 + (-2 * u3 + 3 * u2) * p1 +
              (u3 - u2) * T * v1;
        }
        ref[g][c] = x;
        // Frames from the nearest side: 1 beside it, fading (smoothstep) to 0.
        const int d = std::min(has_l ? g - L : F, has_r ? R - g : F);
        const double t = std::clamp(1.0 - (d - 1) / blend_frames, 0.0, 1.0);
        out.edge[g][c] = static_cast<float>(t * t * (3 - 2 * t));
      }
    }
  }
  return out;
}

Motion SolveIKAnalytic(const Skeleton& skel, const std::vector<MarkerBinding>& bind,
                       const MarkerTrajectories& mk, const IKOptions& o, IKSummary* summary,
                       const std::function<void(long, long)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const KinematicModel model(skel);
  FrameSolver solver(model);
  const int n = skel.num_channels();
  std::vector<char> all(n, 1), root_only(n, 0);
  for (size_t c = 0; c < skel.joints[0].channels.size(); ++c) root_only[skel.joints[0].first_channel + c] = 1;

  Motion m;
  m.frame_time = 1.0 / mk.fps;
  m.Resize(mk.num_frames, n);
  std::vector<double> x(n, 0.0), prev(n, 0.0), prev2(n, 0.0), weight(n, 0.0), ref(n, 0.0);
  int solved_run = 0;  // consecutive solved frames just before this one
  IKSummary s;
  s.frames = mk.num_frames;
  FrameSolveOptions fo;
  fo.robust_scale = o.robust_scale;
  fo.max_iterations = o.max_iterations;
  fo.use_limits = o.use_limits;
  std::vector<PointTarget> targets;
  targets.reserve(bind.size());
  double iters = 0;
  // Per frame: the marker residuals of its solution (a second pass may replace it).
  struct FrameFit {
    double sq = 0, inl_sq = 0;
    int res = 0, inl = 0, outliers = 0;
  };
  std::vector<FrameFit> fit(mk.num_frames);
  std::vector<char> solved(mk.num_frames, 0);
  const std::vector<std::vector<float>> share =
      o.gap_prior > 0 ? GapShares(model, bind, mk) : std::vector<std::vector<float>>(mk.num_frames);
  auto gather = [&](int f) {
    targets.clear();
    for (const MarkerBinding& b : bind)
      if (mk.valid(f, b.column)) targets.push_back({{b.joint, b.offset}, mk.at(f, b.column), 1.0});
  };
  // Each channel's prior weight in a frame with missing markers: the smoothness weight,
  // or the gap prior times the share of the channel's markers missing, the larger.
  auto gap_weights = [&](int f) {
    for (int c = 0; c < n; ++c) weight[c] = std::max(o.smoothness, o.gap_prior * share[f][c] * share[f][c]);
  };
  // Solves frame f from x in place (prior and weights may be null), drops markers left
  // far off while the rest fit well and solves again, and records the residuals.
  auto solve_frame = [&](int f, const double* prior, const double* weights) {
    FrameSolveSummary fs = solver.Solve(targets, prior, weights, fo, x.data());
    iters += fs.iterations;
    // A marker left far off while the rest fit well is wrong (mislabelled, a ghost):
    // drop it and solve again, since Cauchy's loss still lets it pull a little.
    {
      std::vector<double> d = solver.distances();
      std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
      const double median = d[d.size() / 2];
      if (median < o.outlier_distance / 3) {
        std::vector<PointTarget> kept;
        for (size_t k = 0; k < targets.size(); ++k)
          if (solver.distances()[k] <= o.outlier_distance) kept.push_back(targets[k]);
        if (kept.size() < targets.size() && static_cast<int>(kept.size()) >= o.min_markers) {
          fs = solver.Solve(kept, prior, weights, fo, x.data());
          iters += fs.iterations;
          solver.Evaluate(targets, x.data());  // distances of every marker, the dropped included
        }
      }
    }
    std::copy(x.begin(), x.end(), m.frame(f));
    FrameFit r;
    for (double d : solver.distances()) {
      r.sq += d * d;
      ++r.res;
      if (d > o.outlier_distance) {
        ++r.outliers;
      } else {
        r.inl_sq += d * d;
        ++r.inl;
      }
    }
    fit[f] = r;
  };
  bool initialised = false;
  for (int f = 0; f < mk.num_frames; ++f) {
    gather(f);
    const int nm = static_cast<int>(targets.size());
    if (nm < o.min_markers) {
      ++s.skipped_frames;
      std::copy(x.begin(), x.end(), m.frame(f));
      solved_run = 0;
      continue;
    }
    if (!initialised) {
      // First solved frame: place the root by a rigid fit, solve the root alone, then all.
      std::vector<int> joint;
      std::vector<Eigen::Vector3d> offset, obs;
      for (const PointTarget& t : targets) {
        joint.push_back(t.point.joint);
        offset.push_back(t.point.offset);
        obs.push_back(t.target);
      }
      InitialiseRootFromMarkers(skel, joint, offset, obs, x.data());
      solver.SetFreeChannels(root_only);
      fo.prior_weight = 0;
      solver.Solve(targets, nullptr, fo, x.data());
      solver.SetFreeChannels(all);
      initialised = true;
    } else if (o.predict && solved_run >= 2) {
      for (int i = 0; i < n; ++i) x[i] = 2 * prev[i] - prev2[i];
    }
    solved[f] = 1;
    if (!share[f].empty() && solved_run >= 1) {
      // Markers missing: the channels they leave without data are held at their
      // previous values.
      gap_weights(f);
      solve_frame(f, prev.data(), weight.data());
    } else {
      const bool use_prior = o.smoothness > 0 && solved_run >= 1;
      fo.prior_weight = use_prior ? o.smoothness : 0.0;
      const std::vector<double> start = x;
      solve_frame(f, use_prior ? prev.data() : nullptr, nullptr);
      // A joint that leaps while no marker does: the solve took another branch (an arm
      // turned about its own axis the other way), which the markers tell apart poorly.
      // The frame is solved again from the same start held closer to the previous pose,
      // and such a solution is kept when it fits the markers nearly as well (see
      // kBranchPriorFactors).
      if (use_prior && o.branch_guard && f > 0 && solved[f - 1]) {
        const double leap = LargestJointStep(skel, prev.data(), x.data());
        const double marker_step = LargestMarkerStep(mk, f);
        const double limit = kBranchLeapRatio * marker_step + kBranchLeapSlackM;
        if (leap > limit) {
          std::vector<double> best = x;
          FrameFit best_fit = fit[f];
          double best_step = leap;
          const double rms_leapt = std::sqrt(best_fit.sq / std::max(1, best_fit.res));
          for (double factor : kBranchPriorFactors) {
            x = start;
            fo.prior_weight = factor * o.smoothness;
            solve_frame(f, prev.data(), nullptr);
            const double held = LargestJointStep(skel, prev.data(), x.data());
            const double rms_held = std::sqrt(fit[f].sq / std::max(1, fit[f].res));
            if (held < best_step && rms_held <= rms_leapt * (1 + kBranchFitSlack) + kBranchFitSlackM) {
              best = x;
              best_fit = fit[f];
              best_step = held;
            }
            if (best_step <= limit) break;
          }
          fo.prior_weight = o.smoothness;
          if (best_step < leap) ++s.branch_frames;
          x = best;
          fit[f] = best_fit;
          std::copy(x.begin(), x.end(), m.frame(f));
        }
      }
    }
    prev2.swap(prev);
    prev = x;
    ++solved_run;
    if (progress && (f % 256 == 0 || f + 1 == mk.num_frames)) progress(f + 1, mk.num_frames);
  }
  // Second pass over the frames with missing markers: each channel they leave without
  // data pulled towards its interpolation across the gap, so that it moves on through
  // the gap and meets the pose after it.
  if (o.gap_interpolation && o.gap_prior > 0) {
    const GapReference gap = GapReferences(share, solved, m, n, kGapTangentSeconds * mk.fps,
                                           std::max(1.0, kGapBlendSeconds * mk.fps));
    const std::vector<std::vector<double>>& gap_ref = gap.value;
    for (int f = 0; f < mk.num_frames; ++f) {
      if (!solved[f]) {
        if (f > 0) std::copy(m.frame(f - 1), m.frame(f - 1) + n, m.frame(f));  // the previous pose
        continue;
      }
      if (gap_ref[f].empty()) continue;
      gather(f);
      const bool has_prev = f > 0 && solved[f - 1];
      std::copy(m.frame(f), m.frame(f) + n, x.begin());
      gap_weights(f);
      for (int c = 0; c < n; ++c) {
        if (!std::isnan(gap_ref[f][c])) {
          ref[c] = x[c] = gap_ref[f][c];
          weight[c] = std::max(weight[c], o.gap_edge_prior * share[f][c] * share[f][c] * gap.edge[f][c]);
        } else {
          ref[c] = has_prev ? m.frame(f - 1)[c] : 0.0;
          weight[c] = has_prev ? o.smoothness : 0.0;
        }
      }
      solve_frame(f, ref.data(), weight.data());
    }
  }
  double sq = 0, inl_sq = 0;
  long nres = 0, ninl = 0;
  for (int f = 0; f < mk.num_frames; ++f) {
    sq += fit[f].sq;
    inl_sq += fit[f].inl_sq;
    nres += fit[f].res;
    ninl += fit[f].inl;
    s.outlier_samples += fit[f].outliers;
    if (solved[f] && !share[f].empty()) ++s.gap_frames;
  }
  const int solved_frames = s.frames - s.skipped_frames;
  s.rms_residual_m = nres ? std::sqrt(sq / nres) : 0;
  s.inlier_rms_residual_m = ninl ? std::sqrt(inl_sq / ninl) : 0;
  s.mean_markers = solved_frames ? static_cast<double>(nres) / solved_frames : 0;
  s.mean_iterations = solved_frames ? iters / solved_frames : 0;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = s;
  return m;
}

// Per-take marker placement. Poses and the body's offsets are estimated in turn over
// frames spread across the take. With the poses fixed, every marker's world position is
// linear in its offset in its segment and in the lengths of the bones on its chain
// (p = root + sum_a L_a R_parent(a) u_a + R_segment m, u_a the bone's direction in the
// skeleton), so one small weighted linear least-squares problem gives them all: Cauchy
// weights from the current residuals (a mislabelled stretch cannot drag a marker), and
// weak priors to the marker set's offsets and the skeleton's lengths, which decide what
// the poses leave unseen. Bone directions stay the skeleton's, so its rest pose keeps
// its shape. With the offsets fixed, each frame is solved again from its pose.
void PlaceMarkers(const MarkerTrajectories& mk, const IKOptions& o, const Motion& first, bool fit_bones,
                  Skeleton* skel, std::vector<MarkerBinding>* bind, IKSummary* s) {
  const int n = skel->num_channels(), J = skel->num_joints();
  std::vector<int> usable;
  for (int f = 0; f < mk.num_frames; ++f) {
    int v = 0;
    for (const MarkerBinding& b : *bind) v += mk.valid(f, b.column);
    if (v >= o.min_markers) usable.push_back(f);
  }
  if (usable.empty()) return;
  std::vector<int> frames;
  const int want = std::min<int>(o.place_markers_frames, static_cast<int>(usable.size()));
  for (int k = 0; k < want; ++k) frames.push_back(usable[static_cast<size_t>(k) * usable.size() / want]);
  std::vector<std::vector<double>> pose(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) pose[i].assign(first.frame(frames[i]), first.frame(frames[i]) + n);
  const size_t M = bind->size();
  std::vector<Eigen::Vector3d> given(M);
  for (size_t k = 0; k < M; ++k) given[k] = (*bind)[k].offset;
  // Unknowns: the bones a marker's chain passes through (one length each), then three
  // per marker.
  const Skeleton original = *skel;
  std::vector<int> bone_index(J, -1);
  int nb = 0;
  if (fit_bones) {
    const KinematicModel m0(original);
    std::vector<char> used(J, 0);
    for (const MarkerBinding& b : *bind)
      for (int a : m0.ChainJoints(b.joint))
        if (original.joints[a].parent >= 0 && original.joints[a].offset.norm() > 1e-6) used[a] = 1;
    for (int a = 0; a < J; ++a)
      if (used[a]) bone_index[a] = nb++;
  }
  const int nz = nb + 3 * static_cast<int>(M);
  const double s2 = o.robust_scale * o.robust_scale;
  // A prior's deviation of place_markers_prior_m costs as much as one sample at the
  // robust scale.
  const double prior_w = s2 / (o.place_markers_prior_m * o.place_markers_prior_m);
  FrameSolveOptions fo;
  fo.robust_scale = o.robust_scale;
  fo.max_iterations = o.max_iterations;
  fo.use_limits = o.use_limits;
  std::vector<PointTarget> targets;
  PoseState st;
  Eigen::MatrixXd H(nz, nz);
  Eigen::VectorXd g(nz), z(nz);
  double last_rms = std::numeric_limits<double>::infinity();
  for (int round = 0; round < o.place_markers_rounds; ++round) {
    const KinematicModel model(*skel);
    H.setZero();
    g.setZero();
    for (size_t i = 0; i < frames.size(); ++i) {
      model.Evaluate(pose[i].data(), &st);
      for (size_t k = 0; k < M; ++k) {
        const MarkerBinding& b = (*bind)[k];
        if (!mk.valid(frames[i], b.column)) continue;
        const Eigen::Vector3d y = mk.at(frames[i], b.column);
        const Eigen::Vector3d r = model.Position(st, {b.joint, b.offset}) - y;
        const double w = 1.0 / (1.0 + r.squaredNorm() / s2);
        // Columns: bone lengths (world direction of each bone), then the marker's offset.
        std::vector<std::pair<int, Eigen::Vector3d>> cols;
        Eigen::Vector3d fixed = st.t[0];
        for (int a : model.ChainJoints(b.joint)) {
          if (original.joints[a].parent < 0) continue;
          const Eigen::Vector3d u = st.R_parent[a] * original.joints[a].offset;  // per unit length scale
          if (bone_index[a] >= 0) cols.push_back({bone_index[a], u});
          else fixed += st.R_parent[a] * skel->joints[a].offset;
        }
        const Eigen::Vector3d rhs = y - fixed;
        const int mc = nb + 3 * static_cast<int>(k);
        const Eigen::Matrix3d& R = st.R[b.joint];
        for (size_t c = 0; c < cols.size(); ++c) {
          const int ic = cols[c].first;
          g[ic] += w * cols[c].second.dot(rhs);
          for (size_t d = 0; d < cols.size(); ++d) H(ic, cols[d].first) += w * cols[c].second.dot(cols[d].second);
          const Eigen::RowVector3d ur = w * cols[c].second.transpose() * R;
          H.block<1, 3>(ic, mc) += ur;
          H.block<3, 1>(mc, ic) += ur.transpose();
        }
        H.block<3, 3>(mc, mc) += w * Eigen::Matrix3d::Identity();  // R^T R
        g.segment<3>(mc) += w * R.transpose() * rhs;
      }
    }
    for (int a = 0; a < J; ++a)
      if (bone_index[a] >= 0) {
        const double l2 = original.joints[a].offset.squaredNorm();
        H(bone_index[a], bone_index[a]) += prior_w * l2;
        g[bone_index[a]] += prior_w * l2;  // towards a scale of 1
      }
    for (size_t k = 0; k < M; ++k) {
      const int mc = nb + 3 * static_cast<int>(k);
      H.block<3, 3>(mc, mc) += prior_w * Eigen::Matrix3d::Identity();
      g.segment<3>(mc) += prior_w * given[k];
    }
    z = H.ldlt().solve(g);
    if (!z.allFinite()) break;
    for (int a = 0; a < J; ++a)
      if (bone_index[a] >= 0) skel->joints[a].offset = std::max(z[bone_index[a]], 0.5) * original.joints[a].offset;
    for (size_t k = 0; k < M; ++k) (*bind)[k].offset = z.segment<3>(nb + 3 * static_cast<int>(k));
    // What the poses cannot see: a segment turned one way and its markers the other
    // (about its bone where the bone's direction is held, wholly at the end of a chain).
    // Each such segment's markers are turned back to lie as close to the marker set's as
    // they can, and the re-solve below turns the segment to match, so the placement
    // settles where the prior has it instead of where the first pass left it.
    for (int j = 0; j < J; ++j) {
      if (original.joints[j].parent < 0) continue;
      int rotations = 0;
      for (Channel c : original.joints[j].channels) rotations += IsRotation(c);
      if (rotations < 3) continue;
      std::vector<int> held;  // child bones whose direction is held
      for (int c : original.Children(j))
        if (fit_bones ? bone_index[c] >= 0 : !original.joints[c].end_site) held.push_back(c);
      if (held.size() > 1) continue;
      std::vector<size_t> mine;
      for (size_t k = 0; k < M; ++k)
        if ((*bind)[k].joint == j) mine.push_back(k);
      if (mine.empty()) continue;
      Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
      if (held.size() == 1) {
        const Eigen::Vector3d a = original.joints[held[0]].offset.normalized();
        double sn = 0, cs = 0;
        for (size_t k : mine) {
          const Eigen::Vector3d p = (*bind)[k].offset - a * a.dot((*bind)[k].offset);
          const Eigen::Vector3d q = given[k] - a * a.dot(given[k]);
          sn += a.dot(p.cross(q));
          cs += p.dot(q);
        }
        R = Eigen::AngleAxisd(std::atan2(sn, cs), a).toRotationMatrix();
      } else if (mine.size() >= 2) {
        Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
        for (size_t k : mine) C += given[k] * (*bind)[k].offset.transpose();
        Eigen::JacobiSVD<Eigen::Matrix3d> svd(C, Eigen::ComputeFullU | Eigen::ComputeFullV);
        Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
        D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
        R = svd.matrixU() * D * svd.matrixV().transpose();
      }
      for (size_t k : mine) (*bind)[k].offset = R * (*bind)[k].offset;
    }
    const KinematicModel next(*skel);
    FrameSolver solver(next);
    double sq_round = 0;
    long count_round = 0;
    for (size_t i = 0; i < frames.size(); ++i) {
      targets.clear();
      for (const MarkerBinding& b : *bind)
        if (mk.valid(frames[i], b.column)) targets.push_back({{b.joint, b.offset}, mk.at(frames[i], b.column), 1.0});
      solver.Solve(targets, nullptr, fo, pose[i].data());
      for (double d : solver.distances()) sq_round += d * d;
      count_round += static_cast<long>(targets.size());
    }
    // Converged: a round that lowers the residual by less than a percent.
    const double rms = count_round ? std::sqrt(sq_round / count_round) : 0;
    s->place_markers_rounds = round + 1;
    if (rms > 0.99 * last_rms) break;
    last_rms = rms;
  }
  double sq = 0, largest = 0;
  for (size_t k = 0; k < M; ++k) {
    const double d = ((*bind)[k].offset - given[k]).norm();
    sq += d * d;
    largest = std::max(largest, d);
  }
  s->marker_shift_rms_m = M ? std::sqrt(sq / M) : 0;
  s->marker_shift_max_m = largest;
}

}  // namespace

Motion SolveIK(const Skeleton& skel, const MarkerSet& ms, const MarkerTrajectories& mk,
               const IKOptions& o, IKSummary* summary,
               const std::function<void(long, long)>& progress, Skeleton* fitted) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("ik: " + err);
  const std::vector<MarkerBinding> bind = BindMarkers(skel, ms, mk);
  if (bind.size() < static_cast<size_t>(o.min_markers))
    throw Error("ik: only " + std::to_string(bind.size()) +
                " of the marker set's markers are in the trajectories (labels do not match?)");
  auto pass = [&](const Skeleton& sk, const std::vector<MarkerBinding>& b, IKSummary* s,
                  const std::function<void(long, long)>& p) {
    return o.solver == IKSolver::kCeres ? internal::SolveIKCeres(sk, b, mk, o, s, p)
                                        : SolveIKAnalytic(sk, b, mk, o, s, p);
  };
  if (fitted) *fitted = skel;
  IKSummary s;
  Motion m = pass(skel, bind, &s, progress);
  s.first_pass_rms_residual_m = s.rms_residual_m;
  s.first_pass_outlier_samples = s.outlier_samples;
  const double samples = s.mean_markers * (s.frames - s.skipped_frames);
  if (o.place_markers_rounds > 0 && samples > 0 && s.outlier_samples > o.place_markers_outlier_share * samples) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<MarkerBinding> placed = bind;
    Skeleton body = skel;
    IKSummary shift;
    PlaceMarkers(mk, o, m, fitted != nullptr, &body, &placed, &shift);
    IKSummary s2;
    Motion m2 = pass(body, placed, &s2, {});
    const double extra = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (s2.rms_residual_m < s.rms_residual_m) {
      s2.markers_placed = true;
      s2.bones_fitted = fitted != nullptr;
      s2.first_pass_rms_residual_m = s.rms_residual_m;
      s2.first_pass_outlier_samples = s.outlier_samples;
      s2.marker_shift_rms_m = shift.marker_shift_rms_m;
      s2.marker_shift_max_m = shift.marker_shift_max_m;
      s2.place_markers_rounds = shift.place_markers_rounds;
      s2.seconds = s.seconds + extra;
      s = s2;
      m = std::move(m2);
      if (fitted) *fitted = body;
    } else {
      s.seconds += extra;
    }
  }
  if (summary) *summary = s;
  return m;
}

}  // namespace mocap
