// Motion-graph build time against frames: the all-pairs window distance matrix of a
// 31-joint skeleton (the CMU skeleton's joint count) with 40-frame windows (1/3 s at
// 120 Hz), tiled Gram products on every core, side by side with the obvious per-pair
// closed form (Kovar et al.'s formula evaluated pair by pair over k x joints points).
// The per-pair time is measured on a sample of pairs and scaled to all pairs; the
// ratio is reported as naive / tiled, both in CPU seconds (the naive loop on one
// thread, the tiled one summed over its threads), so it holds on a busy machine too.
//   ninja -C build bench_graph && ./build/bench/bench_graph
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <random>

#include "retarget/graph_distance.h"

namespace {

constexpr int kJoints = 31;
constexpr int kWindow = 40;

// Smooth synthetic point clouds: a body-sized cloud drifting and turning on the floor
// (timing depends only on sizes; the content keeps the numbers realistic).
mocap::graph::PointClouds MakeClouds(int frames) {
  mocap::graph::PointClouds pc;
  pc.frames = frames;
  pc.points = kJoints;
  pc.x.resize(frames, kJoints);
  pc.y.resize(frames, kJoints);
  pc.z.resize(frames, kJoints);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  std::vector<Eigen::Vector3d> body(kJoints);
  for (auto& p : body) p = {u(rng), u(rng), 1.0 + 2 * u(rng)};
  for (int f = 0; f < frames; ++f) {
    const double t = f / 120.0, yaw = 0.3 * t;
    const double c = std::cos(yaw), s = std::sin(yaw);
    for (int j = 0; j < kJoints; ++j) {
      const double sway = 0.1 * std::sin(2 * M_PI * 0.9 * t + j);
      const Eigen::Vector3d p = body[j] + Eigen::Vector3d(sway, 0, 0.05 * sway);
      pc.x(f, j) = c * p.x() - s * p.y() + 1.2 * t * c;
      pc.y(f, j) = s * p.x() + c * p.y() + 1.2 * t * s;
      pc.z(f, j) = p.z();
    }
    pc.clip_of.push_back(0);
  }
  pc.clip_start = {0};
  return pc;
}

void BM_DistanceMatrixTiled(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto pc = MakeClouds(n);
  mocap::graph::DistanceOptions o;
  o.window = kWindow;
  double sink = 0;
  double tiled_seconds = 0, cpu_seconds = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();  // process CPU time, all threads
    std::vector<double> mins(256, 1e300);
    mocap::graph::ForEachDistanceTile(pc, o, 0, [&](const mocap::graph::TileInfo& t, const Eigen::MatrixXd& D) {
      // Touch every value (what building the graph does), one slot per tile row.
      mins[t.tile_r0 % 256] = std::min(mins[t.tile_r0 % 256], D.minCoeff());
    });
    tiled_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    cpu_seconds = double(std::clock() - c0) / CLOCKS_PER_SEC;
    sink += mins[0];
  }
  benchmark::DoNotOptimize(sink);
  // The per-pair closed form on a sample of pairs, scaled to all pairs.
  const int samples = 20000;
  std::mt19937 rng(2);
  std::uniform_int_distribution<int> u(0, n - kWindow);
  const std::clock_t t0 = std::clock();
  double s = 0;
  for (int i = 0; i < samples; ++i) s += mocap::graph::WindowDistanceNaive(pc, kWindow, u(rng), u(rng));
  const double per_pair = double(std::clock() - t0) / CLOCKS_PER_SEC / samples;  // one thread
  benchmark::DoNotOptimize(s);
  const double pairs = double(n) * (n + 1) / 2;
  state.counters["frames"] = n;
  state.counters["pairs"] = pairs;
  state.counters["tiled_s"] = tiled_seconds;
  // On a shared machine the wall time includes waiting for the cores; the CPU time of
  // all threads is what two free cores would need (halved) and what the ratio uses.
  state.counters["tiled_cpu_s"] = cpu_seconds;
  state.counters["naive_s"] = per_pair * pairs;
  state.counters["ratio"] = per_pair * pairs / cpu_seconds;
  state.counters["pairs_per_cpu_s"] = pairs / cpu_seconds;
}
BENCHMARK(BM_DistanceMatrixTiled)
    ->Arg(1250)->Arg(2421)->Arg(5000)->Arg(10000)->Arg(20000)
    ->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
