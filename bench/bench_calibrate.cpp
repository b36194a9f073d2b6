// Bundle adjustment of a wand wave, studio-8 x 3000 frames at 0.1 px noise, started
// 1 cm / 0.2 deg (cameras) and 2 mm (wands) from the truth: our setup (analytic
// Jacobians, each frame's wand one Schur-eliminated block, SPARSE_SCHUR) against the
// previous one (automatic derivatives, DENSE_SCHUR, a tighter function tolerance), each
// change on its own, ITERATIVE_SCHUR, and the obvious alternative (numeric derivatives
// and Ceres' default linear solver). Wall time is the figure (manual time); the cpu_s
// counter is the CPU time of all threads. Prints the ratios at the end.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <random>

#include "calibrate/wand_bundle.h"
#include "data-synth/rig.h"
#include "data-synth/wand.h"

namespace {

using namespace mocap;

calib::WandBundleProblem MakeProblem() {
  const Rig truth = synth::MakeStudioRig();
  synth::WandWaveOptions wo;
  wo.frames = 3000;
  wo.spacings = {0.2, 0.3};
  const synth::WandWave w = synth::SynthesizeWandWave(truth, wo);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0, 1);
  calib::WandBundleProblem p;
  p.offsets = {0, 0.2, 0.5};
  p.cameras = truth.cameras;
  for (int c = 1; c < truth.size(); ++c) {
    p.cameras[c].pose.rvec += 0.002 * Eigen::Vector3d(g(rng), g(rng), g(rng));
    p.cameras[c].pose.tvec += 0.01 * Eigen::Vector3d(g(rng), g(rng), g(rng));
  }
  p.fixed_camera = 0;
  for (int f = 0; f < wo.frames; ++f) {
    const auto& m = w.markers[f];
    const Eigen::Vector3d d = ((m[2] - m[0]).normalized() + 0.004 * Eigen::Vector3d(g(rng), g(rng), g(rng))).normalized();
    const Eigen::Vector3d p0 = m[0] + 0.002 * Eigen::Vector3d(g(rng), g(rng), g(rng));
    p.wands.push_back({p0.x(), p0.y(), p0.z(), d.x(), d.y(), d.z()});
    for (int c = 0; c < truth.size(); ++c) {
      calib::WandObservation o;
      o.frame = f;
      o.camera = c;
      o.n = 3;
      bool ok = true;
      for (int i = 0; i < 3 && ok; ++i) {
        Eigen::Vector2d px;
        ok = truth.cameras[c].Project(m[i], &px) && truth.cameras[c].InImage(px);
        o.px[i] = px + 0.1 * Eigen::Vector2d(g(rng), g(rng));
      }
      if (ok) p.obs.push_back(o);
    }
  }
  p.frame_used.assign(p.wands.size(), true);
  return p;
}

const calib::WandBundleProblem& Problem() {
  static const calib::WandBundleProblem p = MakeProblem();
  return p;
}

// CPU time of all the process's threads: less sensitive than wall time to the other
// jobs on a shared machine.
double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

void Run(benchmark::State& state, calib::WandDerivatives derivatives,
         calib::BundleLinearSolver solver, double* seconds, double function_tolerance = 1e-10) {
  calib::BundleOptions o;
  o.robust_loss_px = 0;   // one plain least-squares solve: the part all variants share
  o.outlier_sigmas = 0;
  o.derivatives = derivatives;
  o.solver = solver;
  o.function_tolerance = function_tolerance;
  o.threads = 2;
  double best = 1e9;
  for (auto _ : state) {
    calib::WandBundleProblem p = Problem();
    const double cpu0 = ProcessCpuSeconds();
    const calib::BundleSummary s = calib::RunWandBundle(o, &p);
    state.counters["cpu_s"] = ProcessCpuSeconds() - cpu0;
    best = std::min(best, s.seconds);
    state.counters["rms_px"] = s.rms_px;
    state.counters["iterations"] = s.iterations;
    state.counters["residuals"] = s.residuals;
    state.SetIterationTime(s.seconds);
  }
  *seconds = best;
}

using D = calib::WandDerivatives;
using L = calib::BundleLinearSolver;
double g_ours = 0, g_previous = 0, g_numeric = 0;

// Ours: analytic Jacobians, SPARSE_SCHUR, function tolerance 1e-10.
void BM_WandBundle_AnalyticSparseSchur(benchmark::State& s) { Run(s, D::kAnalytic, L::kSparseSchur, &g_ours); }
// The previous setup: automatic derivatives, DENSE_SCHUR, function tolerance 1e-12.
void BM_WandBundle_Previous_AutodiffDenseSchur(benchmark::State& s) {
  Run(s, D::kAutomatic, L::kDenseSchur, &g_previous, 1e-12);
}
// One change at a time.
void BM_WandBundle_AutodiffSparseSchur(benchmark::State& s) { double t; Run(s, D::kAutomatic, L::kSparseSchur, &t); }
void BM_WandBundle_AnalyticDenseSchur(benchmark::State& s) { double t; Run(s, D::kAnalytic, L::kDenseSchur, &t); }
void BM_WandBundle_AnalyticIterativeSchur(benchmark::State& s) { double t; Run(s, D::kAnalytic, L::kIterativeSchur, &t); }
void BM_WandBundle_NumericSparseNormalCholesky(benchmark::State& s) {
  Run(s, D::kNumeric, L::kSparseNormalCholesky, &g_numeric);
}

constexpr int kRepeats = 5;  // the machine is shared: the best of five
BENCHMARK(BM_WandBundle_AnalyticSparseSchur)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(kRepeats);
BENCHMARK(BM_WandBundle_Previous_AutodiffDenseSchur)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(kRepeats);
BENCHMARK(BM_WandBundle_AutodiffSparseSchur)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(kRepeats);
BENCHMARK(BM_WandBundle_AnalyticDenseSchur)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(kRepeats);
BENCHMARK(BM_WandBundle_AnalyticIterativeSchur)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(kRepeats);
BENCHMARK(BM_WandBundle_NumericSparseNormalCholesky)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(1);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  if (g_ours > 0 && g_previous > 0)
    std::printf("wand bundle adjustment, 8 cameras x 3000 frames, best of %d: ours %.3f s, "
                "previous setup %.3f s, ratio %.2fx\n",
                kRepeats, g_ours, g_previous, g_previous / g_ours);
  if (g_ours > 0 && g_numeric > 0)
    std::printf("numeric derivatives + SPARSE_NORMAL_CHOLESKY %.3f s, ratio %.2fx\n", g_numeric,
                g_numeric / g_ours);
  benchmark::Shutdown();
  return 0;
}
