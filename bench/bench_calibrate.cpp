// Bundle adjustment of a wand wave, studio-8 x 3000 frames at 0.1 px noise, started
// 1 cm / 0.2 deg (cameras) and 2 mm (wands) from the truth: our setup (automatic
// derivatives, each frame's wand one Schur-eliminated block, dense Schur complement)
// against the obvious alternative (the same problem with numeric derivatives and
// Ceres' default linear solver). Prints the ratio at the end.
#include <benchmark/benchmark.h>

#include <cstdio>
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

double g_ours = 0, g_naive = 0;

void Run(benchmark::State& state, bool naive, double* seconds) {
  calib::BundleOptions o;
  o.robust_loss_px = 0;   // one plain least-squares solve: the part both sides share
  o.outlier_sigmas = 0;
  o.naive = naive;
  o.threads = 2;
  for (auto _ : state) {
    calib::WandBundleProblem p = Problem();
    const calib::BundleSummary s = calib::RunWandBundle(o, &p);
    *seconds = s.seconds;
    state.counters["rms_px"] = s.rms_px;
    state.counters["iterations"] = s.iterations;
    state.counters["residuals"] = s.residuals;
    state.SetIterationTime(s.seconds);
  }
}

void BM_WandBundle_Ours(benchmark::State& s) { Run(s, false, &g_ours); }
void BM_WandBundle_NumericDefaultSolver(benchmark::State& s) { Run(s, true, &g_naive); }

BENCHMARK(BM_WandBundle_Ours)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(3);
BENCHMARK(BM_WandBundle_NumericDefaultSolver)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(1);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  if (g_ours > 0 && g_naive > 0)
    std::printf("wand bundle adjustment, 8 cameras x 3000 frames: ours %.3f s, numeric + default solver %.3f s, "
                "ratio %.1fx\n",
                g_ours, g_naive, g_naive / g_ours);
  benchmark::Shutdown();
  return 0;
}
