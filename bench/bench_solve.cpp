// Per-frame IK speed: the analytic-Jacobian Levenberg-Marquardt (IKSolver::kAnalytic)
// beside the generic per-frame Ceres problem with automatic differentiation
// (IKSolver::kCeres), on the same synthetic walk with 41 markers and 0.5 mm noise,
// one core. Counters: fps (frames solved per second) and, on the analytic run,
// x_ceres (how many times faster than Ceres on the same frames).
//   ninja -C build bench_solve && ./build/bench/bench_solve
#include <benchmark/benchmark.h>

#include <time.h>

#include <random>

#include "core/body_model.h"
#include "data-synth/performer.h"
#include "retarget/ik.h"

namespace {

using namespace mocap;

constexpr double kNoiseM = 0.0005;

// CPU seconds of this thread: the machine may be shared, and each solve is one thread.
double ThreadSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

struct Take {
  Skeleton skel = BuiltinSkeleton();
  MarkerSet ms = BuiltinMarkerSet();
  MarkerTrajectories markers;
};

const Take& WalkTake() {
  static const Take t = [] {
    Take k;
    synth::PerformanceOptions po;
    po.seconds = 4.0;
    const Motion truth = synth::MakePerformance(k.skel, po);
    k.markers = synth::MarkerTrajectoriesOf(k.skel, k.ms, truth);
    std::mt19937 rng(3);
    std::normal_distribution<double> g(0, kNoiseM);
    for (auto& p : k.markers.points) p += Eigen::Vector3d(g(rng), g(rng), g(rng));
    return k;
  }();
  return t;
}

// The first `frames` frames of the take.
MarkerTrajectories Head(const MarkerTrajectories& m, int frames) {
  MarkerTrajectories h = m;
  h.num_frames = std::min(frames, m.num_frames);
  h.points.resize(size_t(h.num_frames) * m.num_markers());
  h.residual.resize(h.points.size());
  h.cameras.resize(h.points.size());
  return h;
}

double SecondsPerFrame(IKSolver solver, int frames) {
  const Take& t = WalkTake();
  const MarkerTrajectories m = Head(t.markers, frames);
  IKOptions o;
  o.solver = solver;
  double best = 1e30;
  for (int rep = 0; rep < 3; ++rep) {
    const double t0 = ThreadSeconds();
    SolveIK(t.skel, t.ms, m, o, nullptr);
    best = std::min(best, (ThreadSeconds() - t0) / m.num_frames);
  }
  return best;
}

void BM_SolveCeresAutoDiff(benchmark::State& st) {
  const Take& t = WalkTake();
  const MarkerTrajectories m = Head(t.markers, 120);
  IKOptions o;
  o.solver = IKSolver::kCeres;
  for (auto _ : st) benchmark::DoNotOptimize(SolveIK(t.skel, t.ms, m, o, nullptr));
  st.counters["fps"] = benchmark::Counter(double(m.num_frames) * st.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SolveCeresAutoDiff)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_SolveAnalytic(benchmark::State& st) {
  const Take& t = WalkTake();
  const MarkerTrajectories& m = t.markers;
  IKOptions o;
  const double t0 = ThreadSeconds();
  for (auto _ : st) benchmark::DoNotOptimize(SolveIK(t.skel, t.ms, m, o, nullptr));
  const double ours = (ThreadSeconds() - t0) / (double(st.iterations()) * m.num_frames);
  static const double ceres = SecondsPerFrame(IKSolver::kCeres, 120);
  st.counters["fps"] = benchmark::Counter(double(m.num_frames) * st.iterations(), benchmark::Counter::kIsRate);
  st.counters["x_ceres"] = ceres / ours;
}
BENCHMARK(BM_SolveAnalytic)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
