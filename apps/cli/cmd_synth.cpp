// `mocap synth walk` and `mocap synth rom`: synthetic marker performances;
// `mocap synth c3d`: a recorded take rendered through a synthetic rig.
#include <iostream>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "apps/pipeline/demo.h"
#include "data-synth/recorded.h"
#include "data-synth/session_synth.h"

namespace mocap::cli {
namespace {

// The rendering options that the performance and recorded-take commands share.
void AddRenderOptions(CLI::App* app, synth::RenderOptions* render, std::string* frame_ext,
                      bool* no_frames, int* threads) {
  app->add_option("--marker-diameter", render->marker_diameter, "metres")->capture_default_str();
  app->add_option("--noise", render->noise_sigma, "sensor noise, grey levels")->capture_default_str();
  app->add_option("--reflections", render->reflections, "static reflections per camera")
      ->capture_default_str();
  app->add_option("--flicker", render->flicker, "relative marker flicker")->capture_default_str();
  app->add_option("--format", *frame_ext, "frame files: png or pgm")->capture_default_str();
  app->add_flag("--no-frames", *no_frames, "write the truth and rig only, no frames");
  app->add_option("--threads", *threads, "worker threads (0: one per core)")->capture_default_str();
}

struct SynthArgs {
  synth::SynthSessionOptions o;
  std::string out, rig = "studio-8";
  bool no_frames = false;
  uint64_t seed = 1;
};

Runner SetupPerformance(CLI::App* app, const std::string& kind) {
  auto a = std::make_shared<SynthArgs>();
  a->o.performance.kind = kind;
  if (kind == "rom") a->o.performance.seconds = 0;
  app->add_option("--out", a->out, "session folder to write")->required();
  app->add_option("--seconds", a->o.performance.seconds,
                  kind == "rom" ? "length (0: the whole range-of-motion trial)" : "length of the take")
      ->capture_default_str();
  app->add_option("--fps", a->o.performance.fps, "frames per second")->capture_default_str();
  app->add_option("--rig", a->rig, "studio-8, studio-N or ring:N[:WxH][:fisheye]")->capture_default_str();
  app->add_option("--seed", a->seed, "random seed")->capture_default_str();
  AddRenderOptions(app, &a->o.render, &a->o.frame_ext, &a->no_frames, &a->o.threads);
  return [a] {
    RequireNewSessionFolder(a->out);
    synth::SynthSessionOptions o = a->o;
    o.rig = synth::ParseRigSpec(a->rig);
    o.performance.seed = a->seed;
    o.render.seed = a->seed;
    o.write_frames = !a->no_frames;
    Validate(o, "synth");
    const synth::SynthTruth t = synth::MakeSynthTruth(o);
    Progress p("rendering " + std::to_string(t.motion.num_frames) + " frames x " +
                   std::to_string(t.rig.size()) + " cameras",
               long(t.motion.num_frames) * t.rig.size());
    synth::WriteSynthSession(a->out, o, t, [&](long d, long) { p.Update(d); });
    p.Done();
    std::cout << "wrote " << a->out << ": " << t.motion.num_frames << " frames, " << t.rig.size()
              << " cameras, " << t.markers.num_markers() << " markers\n";
    return 0;
  };
}

Registrar walk("synth", "walk", "a walk along a circle, starting from a T-pose",
               [](CLI::App* app) { return SetupPerformance(app, "walk"); });
Registrar rom("synth", "rom", "a range-of-motion trial: T-pose, then each joint through its range",
              [](CLI::App* app) { return SetupPerformance(app, "rom"); });

struct RecordedArgs {
  synth::RecordedSessionOptions o;
  std::string in, out, rig = "studio-8";
  bool no_frames = false, no_centre = false;
  uint64_t seed = 1;
};

Runner SetupRecorded(CLI::App* app) {
  auto a = std::make_shared<RecordedArgs>();
  app->add_option("markers", a->in, "recorded marker trajectories (.c3d, .trc or .csv)")->required();
  app->add_option("--out", a->out, "session folder to write")->required();
  app->add_option("--rig", a->rig, "studio-8, studio-N or ring:N[:WxH][:fisheye]")->capture_default_str();
  app->add_option("--start", a->o.placement.start_seconds, "excerpt start, seconds")->capture_default_str();
  app->add_option("--seconds", a->o.placement.seconds, "excerpt length (0: to the end)")->capture_default_str();
  app->add_option("--up", a->o.placement.up, "the recording's up axis: z or y")->capture_default_str();
  app->add_flag("--no-centre", a->no_centre, "keep the recording's floor position (default: centred)");
  app->add_option("--seed", a->seed, "random seed of the sensor noise")->capture_default_str();
  AddRenderOptions(app, &a->o.render, &a->o.frame_ext, &a->no_frames, &a->o.threads);
  return [a] {
    RequireNewSessionFolder(a->out);
    synth::RecordedSessionOptions o = a->o;
    o.rig = synth::ParseRigSpec(a->rig);
    o.render.seed = a->seed;
    o.placement.centre = !a->no_centre;
    o.write_frames = !a->no_frames;
    Validate(o, "synth c3d");
    RequireFile(a->in, "marker file");
    const MarkerTrajectories placed = synth::PlaceInStudio(ReadMarkers(a->in), o.placement, a->in);
    const synth::SynthTruth t = synth::MakeRecordedTruth(placed, o);
    Progress p("rendering " + std::to_string(placed.num_frames) + " frames x " +
                   std::to_string(t.rig.size()) + " cameras",
               long(placed.num_frames) * t.rig.size());
    synth::WriteRecordedSession(a->out, o, t, a->in, [&](long d, long) { p.Update(d); });
    p.Done();
    std::cout << "wrote " << a->out << ": " << placed.num_frames << " frames, " << t.rig.size()
              << " cameras, " << placed.num_markers() << " markers (marker set " << t.markerset.name
              << ", no body occlusion)\n";
    return 0;
  };
}

Registrar c3d("synth", "c3d", "a recorded take (C3D or TRC) rendered through a synthetic rig",
              SetupRecorded);

}  // namespace
}  // namespace mocap::cli
