// Output trajectories against the truth, sample by sample.
#include "reconstruct/label_eval.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/error.h"
#include "reconstruct/triangulate.h"

namespace mocap {

bool TruthScoreOptions::IsValid(std::string* e) const {
  if (!(match_m > 0 && match_px > 0)) return *e = "match distances must be positive", false;
  return true;
}

namespace {

// The true marker within `gate` of p (the nearest), or -1.
int Identify(const MarkerTrajectories& t, int f, const Eigen::Vector3d& p, double gate) {
  int best = -1;
  double bd = gate * gate;
  for (int k = 0; k < t.num_markers(); ++k) {
    if (!t.valid(f, k)) continue;
    const double d = (t.at(f, k) - p).squaredNorm();
    if (d < bd) {
      bd = d;
      best = k;
    }
  }
  return best;
}

// Triangulation of true marker k at frame f from the detections nearest its true pixel
// in every camera that sees it cleanly; false with fewer than two.
bool OracleSample(const synth::SynthTruth& t, const Detections& det,
                  const std::vector<std::vector<Observation>>& obs, int f, int k, double match_px,
                  Eigen::Vector3d* p) {
  std::vector<const Observation*> rays;
  for (int c = 0; c < t.rig.size() && c < static_cast<int>(obs.size()); ++c) {
    const synth::MarkerView& v = t.views[f][c][k];
    if (!v.visible()) continue;
    const Observation* best = nullptr;
    double bd = match_px;
    for (const Observation& o : obs[c]) {
      const double d = (o.px - v.px).norm();
      if (d < bd) {
        bd = d;
        best = &o;
      }
    }
    if (best) rays.push_back(best);
  }
  if (rays.size() < 2 || !TriangulateRays(rays, p)) return false;
  RefinePoint(t.rig, rays, p);
  return p->allFinite();
}

}  // namespace

TruthScore ScoreAgainstTruth(const synth::SynthTruth& t, const Detections* det,
                             const MarkerTrajectories& out, const TruthScoreOptions& o) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError(err);
  const MarkerTrajectories& truth = t.markers;
  const int F = truth.num_frames, K = truth.num_markers(), J = out.num_markers();
  if (out.num_frames != F)
    throw Error("scoring: the output has " + std::to_string(out.num_frames) + " frames, the truth " +
                std::to_string(F));
  if (det && det->num_frames() != F)
    throw Error("scoring: the detections have " + std::to_string(det->num_frames()) +
                " frames, the truth " + std::to_string(F));
  TruthScore s;
  // Which true marker each labelled output column stands for (-1: unlabelled or unknown).
  std::vector<int> col_truth(J, -1);
  for (int j = 0; j < J; ++j) {
    const bool unlabelled = !out.labels[j].empty() && out.labels[j][0] == '*';
    if (!unlabelled) col_truth[j] = truth.Find(out.labels[j]);
    (col_truth[j] >= 0 ? s.labelled_trajectories : s.unlabelled_trajectories) += 1;
  }
  std::vector<int> ghost_run(J, 0), last_id(J, -1);
  // Per true marker: its seen-by-2 samples, and per output column how many of them it holds.
  std::vector<long> seen_of(K, 0);
  std::vector<std::map<int, long>> held(K);
  double sq = 0, oracle_sq = 0;
  std::vector<int> id(J);
  for (int f = 0; f < F; ++f) {
    std::vector<std::vector<Observation>> obs;
    if (det) obs = PrepareObservations(t.rig, det->frames[f]);
    for (int j = 0; j < J; ++j) {
      id[j] = -1;
      if (!out.valid(f, j)) continue;
      const bool filled = out.residual[out.index(f, j)] == 0.0f;
      id[j] = Identify(truth, f, out.at(f, j), o.match_m);
      if (id[j] < 0) {
        ++s.ghost_samples;
        s.longest_ghost_frames = std::max(s.longest_ghost_frames, ++ghost_run[j]);
      } else {
        ghost_run[j] = 0;
        if (!filled) {
          const double e = (out.at(f, j) - truth.at(f, id[j])).norm();
          sq += e * e;
          s.max_mm = std::max(s.max_mm, 1000 * e);
          ++s.measured_samples;
          Eigen::Vector3d p;
          if (det && OracleSample(t, *det, obs, f, id[j], o.match_px, &p)) {
            oracle_sq += (p - truth.at(f, id[j])).squaredNorm();
            ++s.oracle_samples;
          }
        }
      }
      if (col_truth[j] >= 0) {
        ++s.labelled_samples;
        s.labelled_correct += id[j] == col_truth[j];
        if (id[j] >= 0) {
          if (last_id[j] >= 0 && last_id[j] != id[j]) ++s.swaps;
          last_id[j] = id[j];
        }
      }
    }
    for (int k = 0; k < K; ++k) {
      if (!truth.valid(f, k)) continue;
      int cams = 0;
      for (int c = 0; c < t.rig.size(); ++c) cams += t.views[f][c][k].visible();
      if (cams < 2) continue;
      ++s.seen2;
      ++seen_of[k];
      bool got = false;
      for (int j = 0; j < J; ++j)
        if (id[j] == k) {
          got = true;
          ++held[k][j];
        }
      s.seen2_reconstructed += got;
    }
    for (int j = 0; j < J; ++j)
      if (!out.valid(f, j)) ghost_run[j] = 0;
  }
  for (int k = 0; k < K; ++k) {
    long most = 0;
    for (const auto& [j, n] : held[k]) most = std::max(most, n);
    // Followed: one trajectory holds at least 95% of the marker's seen samples.
    if (seen_of[k] > 0 && most >= 0.95 * seen_of[k]) ++s.true_markers_followed;
  }
  if (s.measured_samples) s.rms_mm = 1000 * std::sqrt(sq / s.measured_samples);
  if (s.oracle_samples) s.oracle_rms_mm = 1000 * std::sqrt(oracle_sq / s.oracle_samples);
  if (s.oracle_rms_mm > 0) s.rms_vs_oracle = s.rms_mm / s.oracle_rms_mm;
  if (s.seen2) s.coverage_pct = 100.0 * s.seen2_reconstructed / s.seen2;
  if (s.labelled_samples) s.label_correct_pct = 100.0 * s.labelled_correct / s.labelled_samples;
  return s;
}

}  // namespace mocap
