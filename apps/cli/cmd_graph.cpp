// `mocap graph build CLIP... --out GRAPH`, `mocap graph walk GRAPH --seconds S [--path FILE]
// --out OUT.bvh` and `mocap graph info GRAPH`: motion graphs built once from clips and
// walked many times (retarget/graph_*.h). Clips on another skeleton than the first
// clip's are retargeted onto it (retarget/graph_clips.h).
#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "formats/convert.h"
#include "retarget/edit_io.h"
#include "retarget/graph_build.h"
#include "retarget/graph_clips.h"
#include "retarget/graph_walk.h"

namespace mocap::cli {
namespace {

char ParseUp(const std::string& s) {
  if (s == "Y" || s == "y") return 'Y';
  if (s == "Z" || s == "z") return 'Z';
  throw UsageError("--up must be Y or Z");
}

Runner SetupBuild(CLI::App* app) {
  struct Args {
    std::vector<std::string> clips;
    std::string out, units = "cm", up = "Y", skeleton, map, report;
    double amc_fps = 120;
    graph::GraphOptions g;
  };
  auto a = std::make_shared<Args>();
  app->add_option("CLIP", a->clips,
                  "motions (.bvh, .amc) of one frame rate; clips on another skeleton than the first's are retargeted onto it")
      ->required();
  app->add_option("--out", a->out, "the graph file to write (.json, format mocap-graph/1)")->required();
  app->add_option("--window", a->g.window_seconds, "seconds compared and blended at a transition")->capture_default_str();
  app->add_option("--threshold", a->g.threshold_m, "RMS point distance (m) below which a minimum is a transition")
      ->capture_default_str();
  app->add_option("--minimum-radius", a->g.minimum_radius_seconds, "a transition is the smallest distance this far around (s)")
      ->capture_default_str();
  app->add_option("--min-gap", a->g.min_gap_seconds, "within one clip, transitions jump at least this far (s; at least the window)")
      ->capture_default_str();
  app->add_option("--threads", a->g.threads, "worker threads (0: one per core)")->capture_default_str();
  app->add_option("--units", a->units, "BVH length unit: mm, cm, m, in or units per metre")->capture_default_str();
  app->add_option("--up", a->up, "up axis of the files: Y or Z")->capture_default_str();
  app->add_option("--skeleton", a->skeleton, "the ASF skeleton of AMC inputs");
  app->add_option("--amc-fps", a->amc_fps, "frame rate of AMC inputs")->capture_default_str();
  app->add_option("--map", a->map,
                  "joint map for clips on another skeleton: 'clip_joint graph_joint' per line (default: same names)");
  app->add_option("--report", a->report, "write the figures as JSON here");
  return [a] {
    for (const auto& c : a->clips) RequireFile(c, "clip");
    RequireOutput(a->out);
    std::vector<std::string> inputs = a->clips;
    inputs.push_back(a->skeleton);
    inputs.push_back(a->map);
    RequireNotAnInput(a->out, inputs);
    RequireNotAnInput(a->report, inputs);
    Validate(a->g, "graph build");
    edit::MotionFileOptions fo;
    fo.units_per_metre = ParseUnitsPerMetre(a->units);
    fo.up = ParseUp(a->up);
    fo.skeleton = a->skeleton;
    fo.amc_fps = a->amc_fps;
    JointMap map;
    if (!a->map.empty()) {
      RequireFile(a->map, "joint map");
      map = ReadJointMap(a->map);
    }
    Skeleton skel;
    std::vector<Motion> clips;
    int retargeted = 0;
    for (size_t i = 0; i < a->clips.size(); ++i) {
      edit::MotionFile f = edit::ReadMotionFile(a->clips[i], fo);
      if (i == 0) {
        skel = f.skeleton;
        clips.push_back(std::move(f.motion));
        continue;
      }
      graph::OntoSkeletonSummary os;
      clips.push_back(graph::OntoGraphSkeleton(skel, f.skeleton, f.motion, map, a->clips[i], &os));
      if (os.retargeted) {
        ++retargeted;
        std::cout << "retargeted " << a->clips[i] << " onto " << a->clips[0] << "'s skeleton (" << os.mapped_joints
                  << " joints mapped, root path x " << os.root_scale << ")\n";
      }
    }
    graph::GraphBuildSummary s;
    const graph::MotionGraph g = graph::BuildMotionGraph(skel, clips, a->clips, a->g, &s);
    // A graph with nothing to walk is no result: said before anything is written.
    if (s.frames_kept == 0)
      throw Error(a->out + ": no frames are left to walk (no transitions join the clips into a loop at --threshold " +
                  FormatNumber(a->g.threshold_m) + " m; give longer clips or a larger threshold)");
    graph::SaveMotionGraph(a->out, g);
    const graph::TransitionJumpSummary jumps = graph::MeasureTransitionJumps(g);
    int between = 0;
    for (const graph::GraphTransition& t : g.transitions) between += t.from_clip != t.to_clip;
    Report rep;
    rep.Add("graph", "frames", s.frames, "count");
    rep.Add("graph", "window", g.window, "frames");
    rep.Add("graph", "local minima below threshold", s.local_minima, "count");
    rep.Add("graph", "transitions found", s.transitions_found, "count");
    rep.Add("graph", "transitions kept", s.transitions_kept, "count");
    rep.Add("graph", "transitions kept between clips", between, "count");
    rep.Add("graph", "clips retargeted", retargeted, "count");
    rep.Add("graph", "largest discontinuity at a transition", jumps.max_discontinuity_deg, "deg/frame", "< 5");
    rep.Add("graph", "largest joint change at a transition", jumps.max_raw_deg, "deg/frame");
    rep.Add("graph", "largest joint change in the frames transitions join", jumps.max_source_raw_deg, "deg/frame");
    rep.Add("graph", "frames kept", s.frames_kept, "count");
    rep.Add("graph", "frames cut", s.frames - s.frames_kept, "count");
    rep.Add("graph", "distance computation", s.distance_seconds, "s");
    rep.Add("graph", "build time", s.total_seconds, "s");
    nlohmann::json cut = nlohmann::json::array();
    for (const graph::PrunedRange& p : s.pruned) cut.push_back({{"clip", a->clips[p.clip]}, {"first", p.first}, {"last", p.last}});
    rep.extra()["pruned"] = cut;
    // Per clip: transitions kept to and from other clips, and how close the nearest
    // window of another clip came (why a clip has none).
    nlohmann::json per_clip = nlohmann::json::array();
    for (int c = 0; c < static_cast<int>(clips.size()); ++c) {
      int other = 0;
      for (const graph::GraphTransition& t : g.transitions) other += (t.from_clip == c) != (t.to_clip == c);
      double closest = std::numeric_limits<double>::infinity();
      for (int d = 0; d < static_cast<int>(clips.size()); ++d)
        if (d != c) closest = std::min(closest, s.Closest(c, d));
      nlohmann::json e = {{"clip", a->clips[c]},
                          {"transitions_with_other_clips_found", s.found_with_other_clips[c]},
                          {"transitions_with_other_clips_kept", other}};
      if (std::isfinite(closest)) e["closest_other_clip_window_m"] = closest;
      per_clip.push_back(e);
      if (clips.size() > 1) {
        std::cout << a->clips[c] << ": " << s.found_with_other_clips[c] << " transitions with other clips found, "
                  << other << " kept";
        if (std::isfinite(closest)) std::cout << "; closest window of another clip " << closest << " m";
        std::cout << "\n";
      }
    }
    rep.extra()["clips"] = per_clip;
    EmitReport(rep, a->report);
    for (const graph::PrunedRange& p : s.pruned) {
      if (p.first == 0 && p.last == clips[p.clip].num_frames)
        std::cout << "cut all of " << a->clips[p.clip]
                  << " (no transitions join it to the largest strongly connected component)\n";
      else
        std::cout << "cut " << a->clips[p.clip] << " frames " << p.first << ".." << p.last - 1
                  << " (not in the largest strongly connected component)\n";
    }
    std::cout << "wrote " << a->out << "\n";
    return 0;
  };
}

Runner SetupWalk(CLI::App* app) {
  struct Args {
    std::string graph, out, path, units = "cm", up = "Y", feet, report;
    graph::WalkOptions w;
    bool no_lock = false;
  };
  auto a = std::make_shared<Args>();
  app->add_option("GRAPH", a->graph, "a graph file from `mocap graph build`")->required();
  app->add_option("--out", a->out, "the motion to write (.bvh)")->required();
  app->add_option("--seconds", a->w.seconds, "length of the motion")->required();
  app->add_option("--path", a->path, "follow this floor path: a text file of \"x y\" lines in metres (Z-up world)");
  app->add_flag("--closed", a->w.closed_path, "the path is a loop");
  app->add_option("--horizon", a->w.horizon_seconds, "search look-ahead, seconds")->capture_default_str();
  app->add_option("--commit", a->w.commit_seconds, "motion kept from each search, seconds")->capture_default_str();
  app->add_option("--budget", a->w.max_expansions, "search nodes per step")->capture_default_str();
  app->add_option("--seed", a->w.seed, "random walks: the seed")->capture_default_str();
  app->add_option("--feet", a->feet, "contact joints, comma separated (default: names with toe or foot)");
  app->add_flag("--no-foot-lock", a->no_lock, "do not hold planted feet during transitions");
  app->add_option("--units", a->units, "BVH length unit of the output")->capture_default_str();
  app->add_option("--up", a->up, "up axis of the output: Y or Z")->capture_default_str();
  app->add_option("--report", a->report, "write the figures as JSON here");
  return [a] {
    RequireFile(a->graph, "graph");
    RequireOutput(a->out);
    graph::WalkOptions w = a->w;
    w.lock_feet = !a->no_lock;
    if (!a->path.empty()) {
      RequireFile(a->path, "path");
      w.path = graph::ReadPathFile(a->path);
    }
    std::stringstream fs(a->feet);
    for (std::string f; std::getline(fs, f, ',');)
      if (!f.empty()) w.feet.push_back(f);
    Validate(w, "graph walk");
    const graph::MotionGraph g = graph::LoadMotionGraph(a->graph);
    graph::WalkSummary s;
    std::unique_ptr<Progress> bar;
    Motion m;
    NamingFile(a->graph, [&] {
      m = graph::WalkMotionGraph(g, w, &s, [&](long done, long total) {
        if (!bar) bar = std::make_unique<Progress>("walking", total);
        bar->Update(done);
      });
    });
    if (bar) bar->Done();
    edit::MotionFileOptions fo;
    fo.units_per_metre = ParseUnitsPerMetre(a->units);
    fo.up = ParseUp(a->up);
    edit::WriteMotionFile(a->out, g.skeleton, m, fo);
    Report rep;
    rep.Add("walk", "frames", s.frames, "count");
    rep.Add("walk", "transitions", s.transitions, "count");
    if (!w.path.empty()) {
      rep.Add("walk", "path error mean", s.mean_path_error_m, "m", "< 0.10");
      rep.Add("walk", "path error max", s.max_path_error_m, "m");
    }
    rep.Add("walk", "distance travelled", s.path_length_m, "m");
    rep.Add("walk", "largest discontinuity at transitions", s.max_discontinuity_deg, "deg/frame", "< 5");
    rep.Add("walk", "largest joint jump at transitions", s.max_jump_transition_deg, "deg/frame");
    rep.Add("walk", "largest joint jump in clips", s.max_jump_clips_deg, "deg/frame");
    rep.Add("walk", "planted-foot speed at transitions", s.skate_transition_mps, "m/s");
    rep.Add("walk", "planted-foot speed in clips", s.skate_clips_mps, "m/s");
    rep.Add("walk", "search time", s.search_seconds, "s");
    EmitReport(rep, a->report);
    std::cout << "wrote " << a->out << "\n";
    return 0;
  };
}

Runner SetupGraphInfo(CLI::App* app) {
  auto path = std::make_shared<std::string>();
  app->add_option("GRAPH", *path, "a graph file")->required();
  return [path] {
    RequireFile(*path, "graph");
    const graph::MotionGraph g = graph::LoadMotionGraph(*path);
    const graph::CompiledGraph cg = graph::CompileGraph(g, true);
    int nodes = 0;
    for (const auto& n : cg.nodes) nodes += !n.out.empty();
    std::cout << *path << ": motion graph, " << g.clips.size() << " clips, " << g.skeleton.num_joints()
              << " joints, " << 1.0 / g.frame_time() << " fps, window " << g.window << " frames, "
              << g.transitions.size() << " transitions, " << nodes << " nodes\n";
    for (size_t c = 0; c < g.clips.size(); ++c) {
      int out = 0, in = 0;
      for (const auto& t : g.transitions) out += t.from_clip == int(c), in += t.to_clip == int(c);
      std::cout << "  " << g.clip_names[c] << ": " << g.clips[c].num_frames << " frames, " << out
                << " transitions out, " << in << " in\n";
    }
    return 0;
  };
}

const Registrar kBuild("graph", "build", "build a motion graph from clips (transitions, pruning) and save it", SetupBuild);
const Registrar kWalk("graph", "walk", "synthesise a motion from a graph: random, or following a floor path", SetupWalk);
const Registrar kGraphInfo("graph", "info", "describe a motion graph file", SetupGraphInfo);

}  // namespace
}  // namespace mocap::cli
