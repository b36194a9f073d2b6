// Stage-by-stage evaluation against ground truth.
#include "apps/pipeline/evaluate.h"

#include <cmath>
#include <limits>

#include "core/error.h"
#include "reconstruct/triangulate.h"

namespace mocap {

void EvaluateDetections(const synth::SynthTruth& t, const Detections& det, const EvalOptions& o,
                        Report* rep) {
  const int F = std::min(det.num_frames(), static_cast<int>(t.views.size()));
  double sq = 0, maxe = 0;
  long matched = 0, visible = 0, total_det = 0, false_det = 0;
  for (int f = 0; f < F; ++f)
    for (int c = 0; c < det.num_cameras && c < t.rig.size(); ++c) {
      const auto& views = t.views[f][c];
      const auto& cs = det.frames[f][c];
      total_det += static_cast<long>(cs.size());
      std::vector<char> used(cs.size(), 0);
      for (const auto& v : views) {
        if (!v.visible()) continue;
        ++visible;
        int best = -1;
        double bd = o.match_px;
        for (size_t i = 0; i < cs.size(); ++i) {
          const double d = std::hypot(cs[i].x - v.px.x(), cs[i].y - v.px.y());
          if (d < bd) {
            bd = d;
            best = static_cast<int>(i);
          }
        }
        if (best < 0) continue;
        used[best] = 1;
        ++matched;
        sq += bd * bd;
        maxe = std::max(maxe, bd);
      }
      // A detection is false when it lies near no marker in front of the camera at all
      // (merged or partly hidden markers still produce real blobs).
      for (size_t i = 0; i < cs.size(); ++i) {
        if (used[i]) continue;
        bool near = false;
        for (const auto& v : views)
          if (v.in_front && !v.occluded &&
              std::hypot(cs[i].x - v.px.x(), cs[i].y - v.px.y()) < 2 * v.radius_px + 3)
            near = true;
        false_det += !near;
      }
    }
  rep->Add("detect", "centroid error RMS", matched ? std::sqrt(sq / matched) : NAN, "px", "< 0.1");
  rep->Add("detect", "centroid error max", matched ? maxe : NAN, "px");
  rep->Add("detect", "visible markers detected", visible ? 100.0 * matched / visible : NAN, "%", "> 99");
  rep->Add("detect", "false detections", static_cast<double>(false_det), "count");
  rep->Add("detect", "detections", static_cast<double>(total_det), "count");
}

void EvaluateMarkers(const synth::SynthTruth& t, const MarkerTrajectories& m, const EvalOptions& o,
                     Report* rep) {
  const int F = std::min(m.num_frames, t.markers.num_frames);
  const int K = t.markers.num_markers();
  // Output column of each true label (-1 if the output lacks it).
  std::vector<int> col(K);
  for (int k = 0; k < K; ++k) col[k] = m.Find(t.markers.labels[k]);
  double sq = 0, maxe = 0;
  long n3d = 0, seen2 = 0, recon = 0, labelled2 = 0, labelled = 0, correct = 0, ghosts = 0, out_samples = 0;
  long swapped = 0;
  // Per output column: the current and the longest run of consecutive ghost samples.
  std::vector<int> ghost_run(m.num_markers(), 0);
  int longest_ghost = 0;
  for (int f = 0; f < F; ++f) {
    for (int k = 0; k < K; ++k) {
      int cams = 0;
      for (int c = 0; c < t.rig.size(); ++c) cams += t.views[f][c][k].visible();
      const Eigen::Vector3d& truth = t.markers.at(f, k);
      if (col[k] >= 0 && m.valid(f, col[k])) {
        const double e = (m.at(f, col[k]) - truth).norm();
        ++labelled;
        if (e < o.match_m) {
          ++correct;
          sq += e * e;
          maxe = std::max(maxe, e);
          ++n3d;
        } else {
          // A swap: the label sits on another true marker.
          for (int j = 0; j < K; ++j)
            if (j != k && (m.at(f, col[k]) - t.markers.at(f, j)).norm() < o.match_m) {
              ++swapped;
              break;
            }
        }
      }
      if (cams < 2) continue;
      ++seen2;
      if (col[k] >= 0 && m.valid(f, col[k]) && (m.at(f, col[k]) - truth).norm() < o.match_m) ++labelled2;
      for (int j = 0; j < m.num_markers(); ++j)
        if (m.valid(f, j) && (m.at(f, j) - truth).norm() < o.match_m) {
          ++recon;
          break;
        }
    }
    for (int j = 0; j < m.num_markers(); ++j) {
      bool ghost = false;
      if (m.valid(f, j)) {
        ++out_samples;
        bool near = false;
        for (int k = 0; k < K && !near; ++k) near = (m.at(f, j) - t.markers.at(f, k)).norm() < o.match_m;
        ghost = !near;
      }
      ghosts += ghost;
      ghost_run[j] = ghost ? ghost_run[j] + 1 : 0;
      longest_ghost = std::max(longest_ghost, ghost_run[j]);
    }
  }
  rep->Add("reconstruct", "3D error RMS", n3d ? 1000 * std::sqrt(sq / n3d) : NAN, "mm", "< 1");
  rep->Add("reconstruct", "3D error max", n3d ? 1000 * maxe : NAN, "mm");
  rep->Add("reconstruct", "samples seen by 2+ cameras reconstructed", seen2 ? 100.0 * recon / seen2 : NAN,
           "%", ">= 95");
  rep->Add("label", "labelled samples correct", labelled ? 100.0 * correct / labelled : NAN, "%", "> 99");
  rep->Add("label", "samples seen by 2+ cameras labelled", seen2 ? 100.0 * labelled2 / seen2 : NAN, "%");
  rep->Add("label", "swapped samples", static_cast<double>(swapped), "count");
  rep->Add("reconstruct", "ghost samples", static_cast<double>(ghosts), "count");
  rep->Add("reconstruct", "longest ghost run", longest_ghost, "frames");
  rep->Add("reconstruct", "output samples", static_cast<double>(out_samples), "count");
}

void EvaluateTrueCorrespondences(const synth::SynthTruth& t, const Detections& det, const EvalOptions& o,
                                 Report* rep) {
  const int F = std::min(det.num_frames(), static_cast<int>(t.views.size()));
  const int C = std::min(det.num_cameras, t.rig.size());
  const int K = t.markers.num_markers();
  double sq_all = 0, sq_clean = 0;
  long n_all = 0, n_clean = 0;
  for (int f = 0; f < F; ++f) {
    const auto obs = PrepareObservations(t.rig, det.frames[f]);
    for (int k = 0; k < K; ++k) {
      std::vector<const Observation*> all, clean;
      for (int c = 0; c < C; ++c) {
        const synth::MarkerView& v = t.views[f][c][k];
        if (!v.in_front || v.occluded) continue;
        const Observation* best = nullptr;
        double bd = o.match_px;
        for (const Observation& x : obs[c]) {
          const double d = (x.px - v.px).norm();
          if (d < bd) {
            bd = d;
            best = &x;
          }
        }
        if (!best) continue;
        all.push_back(best);
        if (!v.merged) clean.push_back(best);
      }
      auto solve = [&](const std::vector<const Observation*>& rays, double* sq, long* n) {
        Eigen::Vector3d X;
        if (rays.size() < 2 || !TriangulateRays(rays, &X)) return;
        RefinePoint(t.rig, rays, &X);
        *sq += (X - t.markers.at(f, k)).squaredNorm();
        ++*n;
      };
      solve(all, &sq_all, &n_all);
      solve(clean, &sq_clean, &n_clean);
    }
  }
  rep->Add("reconstruct", "3D error RMS, true correspondences", n_all ? 1000 * std::sqrt(sq_all / n_all) : NAN,
           "mm");
  rep->Add("reconstruct", "3D error RMS, true correspondences, clean views",
           n_clean ? 1000 * std::sqrt(sq_clean / n_clean) : NAN, "mm");
}

void EvaluateMotion(const synth::SynthTruth& t, const Skeleton& skel, const Motion& m, Report* rep) {
  const Skeleton& ts = t.skeleton;
  // Frame by frame only when the frames are the same instants of the same body.
  if (!SameFrameTime(m.frame_time, t.motion.frame_time))
    throw Error("the motion runs at " + std::to_string(1 / m.frame_time) + " Hz, the truth at " +
                std::to_string(1 / t.motion.frame_time) + " Hz (resample it first: mocap edit resample)");
  if (m.num_frames != t.motion.num_frames)
    throw Error("the motion has " + std::to_string(m.num_frames) + " frames, the truth " +
                std::to_string(t.motion.num_frames));
  int joints = 0, shared = 0;
  for (const Joint& j : ts.joints) {
    if (j.end_site) continue;
    ++joints;
    shared += skel.Find(j.name) >= 0;
  }
  if (2 * shared < joints)
    throw Error("the motion's skeleton shares only " + std::to_string(shared) + " of the truth's " +
                std::to_string(joints) + " joint names");
  const int F = m.num_frames;
  double ang_sq = 0, root_sq = 0, rootR_sq = 0, pos_sq = 0;
  long nang = 0, npos = 0;
  std::vector<Eigen::Isometry3d> A, B;
  for (int f = 0; f < F; ++f) {
    ts.ForwardKinematics(t.motion.frame(f), &A);
    skel.ForwardKinematics(m.frame(f), &B);
    for (int j = 0; j < ts.num_joints(); ++j) {
      if (ts.joints[j].end_site) continue;
      const int k = skel.Find(ts.joints[j].name);
      if (k < 0) continue;
      pos_sq += (A[j].translation() - B[k].translation()).squaredNorm();
      ++npos;
      if (ts.joints[j].parent < 0) {
        root_sq += (A[j].translation() - B[k].translation()).squaredNorm();
        const double a = RotationAngle(A[j].linear(), B[k].linear());
        rootR_sq += a * a;
        continue;
      }
      const double a = RotationAngle(ts.LocalRotation(j, t.motion.frame(f)), skel.LocalRotation(k, m.frame(f)));
      ang_sq += a * a;
      ++nang;
    }
  }
  rep->Add("solve", "joint-angle error RMS", nang ? Rad2Deg(std::sqrt(ang_sq / nang)) : NAN, "deg", "< 2");
  rep->Add("solve", "root orientation error RMS", F ? Rad2Deg(std::sqrt(rootR_sq / F)) : NAN, "deg");
  rep->Add("solve", "root position error RMS", F ? 1000 * std::sqrt(root_sq / F) : NAN, "mm");
  rep->Add("solve", "joint position error RMS", npos ? 1000 * std::sqrt(pos_sq / npos) : NAN, "mm");
}

}  // namespace mocap
