// The 3D stage (correspond + triangulate + track + label) on one thread, per frame of a
// synthetic studio-8 take: the default rig, the walk performer wearing the built-in
// 41-marker CMU set, 2D detections from projecting the true markers that a camera sees
// cleanly (plus 0.07 px Gaussian noise) and 10 random ghost points per camera and frame.
// Side by side: the all-pairs reference matcher (CorrespondFrame for every frame, then
// TrackPoints and LabelTracks), the matcher without seeds (every frame all-pairs), and
// the matcher seeded from the tracks' predictions (what Reconstruct runs); labelling is
// also timed alone. Times are CPU times of the one thread (the figures hold on a loaded
// machine). Counters: frames_per_s, and vs_all_pairs (the all-pairs reference's time
// over this one's, measured in the same run).
//   taskset -c 1 ./build/bench/bench_reconstruct
#include <benchmark/benchmark.h>

#include <time.h>

#include <algorithm>
#include <random>

#include "data-synth/session_synth.h"
#include "reconstruct/label.h"
#include "reconstruct/reconstruct.h"

namespace {

using namespace mocap;

constexpr double kSeconds = 4.0;     // the demo's take length
constexpr double kNoisePx = 0.07;    // centroid noise, in the detector's range (0.02-0.1 px)
constexpr int kGhostsPerCamera = 10;

struct Take {
  synth::SynthTruth truth;
  Detections det;
  int frames() const { return det.num_frames(); }
};

const Take& TheTake() {
  static const Take t = [] {
    synth::SynthSessionOptions so;
    so.performance.seconds = kSeconds;
    so.write_frames = false;
    Take k;
    k.truth = synth::MakeSynthTruth(so);
    const Rig& rig = k.truth.rig;
    const int F = static_cast<int>(k.truth.views.size()), C = rig.size();
    k.det.Resize(F, C);
    std::mt19937 rng(7);
    std::normal_distribution<double> noise(0, kNoisePx);
    for (int f = 0; f < F; ++f)
      for (int c = 0; c < C; ++c) {
        const Intrinsics& in = rig.cameras[c].intrinsics;
        std::uniform_real_distribution<double> ux(0, in.width - 1), uy(0, in.height - 1);
        auto& out = k.det.frames[f][c];
        for (const synth::MarkerView& v : k.truth.views[f][c])
          if (v.visible()) out.push_back({v.px.x() + noise(rng), v.px.y() + noise(rng), 30, 3000});
        for (int g = 0; g < kGhostsPerCamera; ++g) out.push_back({ux(rng), uy(rng), 30, 3000});
        std::shuffle(out.begin(), out.end(), rng);
      }
    return k;
  }();
  return t;
}

// Seconds per take of the all-pairs reference, for the ratio counters (it runs first).
double g_all_pairs_seconds = 0;

void Report(benchmark::State& st, double seconds_per_take, int labelled) {
  const Take& t = TheTake();
  if (!(seconds_per_take > 0)) return;
  st.counters["frames_per_s"] = t.frames() / seconds_per_take;
  st.counters["us_per_frame"] = 1e6 * seconds_per_take / t.frames();
  if (g_all_pairs_seconds > 0) st.counters["vs_all_pairs"] = g_all_pairs_seconds / seconds_per_take;
  st.counters["labelled"] = labelled;
}

double ThreadCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double SecondsPerTake(const benchmark::State& st, double seconds) {
  return seconds / static_cast<double>(std::max<benchmark::IterationCount>(1, st.iterations()));
}

// The reference: every frame matched by CorrespondFrame, then tracked and labelled.
void BM_AllPairsReference(benchmark::State& st) {
  const Take& t = TheTake();
  const ReconstructOptions o;
  int labelled = 0;
  const double t0 = ThreadCpuSeconds();
  for (auto _ : st) {
    std::vector<std::vector<Point3D>> pts(t.frames());
    for (int f = 0; f < t.frames(); ++f)
      pts[f] = CorrespondFrame(t.truth.rig, PrepareObservations(t.truth.rig, t.det.frames[f]), o.correspond);
    std::vector<Track> tracks = TrackPoints(pts, o.track);
    LabelSummary ls;
    const MarkerTrajectories m =
        LabelTracks(&tracks, t.frames(), t.truth.fps(), t.truth.markerset, t.truth.skeleton, o.label, &ls);
    labelled = ls.labelled_tracks;
    benchmark::DoNotOptimize(m.points.data());
  }
  g_all_pairs_seconds = SecondsPerTake(st, ThreadCpuSeconds() - t0);
  Report(st, g_all_pairs_seconds, labelled);
}
BENCHMARK(BM_AllPairsReference)->Unit(benchmark::kMillisecond);

// The 3D stage as Reconstruct runs it on one thread; `seed` false: all-pairs every frame.
void Run3dStage(benchmark::State& st, bool seed, bool label) {
  const Take& t = TheTake();
  ReconstructOptions o;
  o.correspond.seed = seed;
  int labelled = 0;
  const double t0 = ThreadCpuSeconds();
  for (auto _ : st) {
    std::vector<Track> tracks = TriangulateAndTrack(t.truth.rig, t.det, o.correspond, o.track, 1);
    if (!label) {
      benchmark::DoNotOptimize(tracks.data());
      continue;
    }
    LabelSummary ls;
    const MarkerTrajectories m =
        LabelTracks(&tracks, t.frames(), t.truth.fps(), t.truth.markerset, t.truth.skeleton, o.label, &ls);
    labelled = ls.labelled_tracks;
    benchmark::DoNotOptimize(m.points.data());
  }
  Report(st, SecondsPerTake(st, ThreadCpuSeconds() - t0), labelled);
}

void BM_Unseeded(benchmark::State& st) { Run3dStage(st, false, true); }
BENCHMARK(BM_Unseeded)->Unit(benchmark::kMillisecond);

void BM_Seeded(benchmark::State& st) { Run3dStage(st, true, true); }
BENCHMARK(BM_Seeded)->Unit(benchmark::kMillisecond);

// Correspond + triangulate + track only (the part in reconstruct/triangulate and track).
void BM_SeededWithoutLabel(benchmark::State& st) { Run3dStage(st, true, false); }
BENCHMARK(BM_SeededWithoutLabel)->Unit(benchmark::kMillisecond);

// LabelTracks alone, on the seeded matcher's tracks (copied outside the timing).
void BM_LabelOnly(benchmark::State& st) {
  const Take& t = TheTake();
  const ReconstructOptions o;
  const std::vector<Track> tracks = TriangulateAndTrack(t.truth.rig, t.det, o.correspond, o.track, 1);
  int labelled = 0;
  double spent = 0;
  for (auto _ : st) {
    st.PauseTiming();
    std::vector<Track> copy = tracks;
    st.ResumeTiming();
    const double a = ThreadCpuSeconds();
    LabelSummary ls;
    const MarkerTrajectories m =
        LabelTracks(&copy, t.frames(), t.truth.fps(), t.truth.markerset, t.truth.skeleton, o.label, &ls);
    labelled = ls.labelled_tracks;
    benchmark::DoNotOptimize(m.points.data());
    spent += ThreadCpuSeconds() - a;
  }
  Report(st, SecondsPerTake(st, spent), labelled);
}
BENCHMARK(BM_LabelOnly)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
