// Motion graph construction: transitions at local distance minima, pruning to the largest
// strongly connected component, and the graph file.
#include "retarget/graph_build.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>

#include "formats/json_text.h"
#include "formats/text.h"
#include "core/error.h"
#include "core/fileio.h"
#include "formats/bvh.h"
#include "retarget/graph_distance.h"

namespace mocap::graph {

bool GraphOptions::IsValid(std::string* e) const {
  if (!(window_seconds > 0 && window_seconds < 10)) return *e = "the window must be in (0, 10) s", false;
  if (!(threshold_m > 0 && std::isfinite(threshold_m))) return *e = "the threshold must be > 0 m", false;
  if (!(minimum_radius_seconds >= 0 && minimum_radius_seconds < 10)) return *e = "the minimum radius must be 0..10 s", false;
  if (!(min_gap_seconds >= 0 && min_gap_seconds < 3600)) return *e = "the minimum gap must be >= 0 s", false;
  if (threads < 0 || threads > 256) return *e = "threads must be 0..256", false;
  if (tile < 64 || tile > 8192) return *e = "tile must be 64..8192", false;
  return true;
}

int CompiledGraph::NodeAt(int clip, int frame) const {
  if (clip < 0 || clip >= static_cast<int>(clip_nodes.size())) return -1;
  const auto& v = clip_nodes[clip];
  auto it = std::lower_bound(v.begin(), v.end(), frame, [&](int id, int f) { return nodes[id].frame < f; });
  return it != v.end() && nodes[*it].frame == frame ? *it : -1;
}

namespace {

CompiledGraph Compile(const MotionGraph& g, const std::vector<char>& use) {
  CompiledGraph cg;
  const int nc = static_cast<int>(g.clips.size());
  std::vector<std::vector<int>> cuts(nc);
  for (int c = 0; c < nc; ++c) cuts[c] = {0, g.clips[c].num_frames};
  for (size_t t = 0; t < g.transitions.size(); ++t) {
    if (!use[t]) continue;
    const GraphTransition& tr = g.transitions[t];
    cuts[tr.from_clip].push_back(tr.from_frame);
    cuts[tr.to_clip].push_back(tr.to_frame + g.window);
  }
  cg.clip_nodes.resize(nc);
  for (int c = 0; c < nc; ++c) {
    std::sort(cuts[c].begin(), cuts[c].end());
    cuts[c].erase(std::unique(cuts[c].begin(), cuts[c].end()), cuts[c].end());
    for (int f : cuts[c]) {
      cg.clip_nodes[c].push_back(static_cast<int>(cg.nodes.size()));
      cg.nodes.push_back({c, f, {}});
    }
    for (size_t i = 0; i + 1 < cg.clip_nodes[c].size(); ++i) {
      const int u = cg.clip_nodes[c][i], v = cg.clip_nodes[c][i + 1];
      cg.nodes[u].out.push_back({v, -1, cg.nodes[v].frame - cg.nodes[u].frame});
    }
  }
  for (size_t t = 0; t < g.transitions.size(); ++t) {
    if (!use[t]) continue;
    const GraphTransition& tr = g.transitions[t];
    const int u = cg.NodeAt(tr.from_clip, tr.from_frame), v = cg.NodeAt(tr.to_clip, tr.to_frame + g.window);
    cg.nodes[u].out.push_back({v, static_cast<int>(t), g.window});
  }
  return cg;
}

// Tarjan's strongly connected components, iteratively; returns the component per node.
std::vector<int> Components(const CompiledGraph& cg, int* count) {
  const int n = static_cast<int>(cg.nodes.size());
  std::vector<int> index(n, -1), low(n, 0), comp(n, -1), stack;
  std::vector<char> on(n, 0);
  int next = 0, nc = 0;
  std::vector<std::pair<int, size_t>> call;
  for (int s = 0; s < n; ++s) {
    if (index[s] >= 0) continue;
    call.push_back({s, 0});
    index[s] = low[s] = next++;
    stack.push_back(s);
    on[s] = 1;
    while (!call.empty()) {
      auto& [u, e] = call.back();
      if (e < cg.nodes[u].out.size()) {
        const int v = cg.nodes[u].out[e++].to;
        if (index[v] < 0) {
          index[v] = low[v] = next++;
          stack.push_back(v);
          on[v] = 1;
          call.push_back({v, 0});
        } else if (on[v]) {
          low[u] = std::min(low[u], index[v]);
        }
        continue;
      }
      const int done = u;
      call.pop_back();
      if (!call.empty()) low[call.back().first] = std::min(low[call.back().first], low[done]);
      if (low[done] == index[done]) {
        for (int w = -1; w != done;) {
          w = stack.back();
          stack.pop_back();
          on[w] = 0;
          comp[w] = nc;
        }
        ++nc;
      }
    }
  }
  *count = nc;
  return comp;
}

}  // namespace

CompiledGraph CompileGraph(const MotionGraph& g, bool prune, std::vector<PrunedRange>* pruned, int* components,
                           std::vector<char>* transition_kept) {
  std::vector<char> use(g.transitions.size(), 1);
  CompiledGraph cg = Compile(g, use);
  int nc = 0;
  std::vector<int> comp = Components(cg, &nc);
  if (components) *components = nc;
  if (!prune) {
    if (transition_kept) *transition_kept = use;
    return cg;
  }
  // The largest component by the clip frames its pieces cover.
  std::vector<long> size(nc, 0);
  for (size_t u = 0; u < cg.nodes.size(); ++u)
    for (const GraphEdge& e : cg.nodes[u].out)
      if (e.transition < 0 && comp[u] == comp[e.to]) size[comp[u]] += e.frames;
  const int best = nc ? static_cast<int>(std::max_element(size.begin(), size.end()) - size.begin()) : -1;
  for (size_t u = 0; u < cg.nodes.size(); ++u)
    for (const GraphEdge& e : cg.nodes[u].out)
      if (e.transition >= 0) use[e.transition] = comp[u] == best && comp[e.to] == best && size[best] > 0;
  // Recompile with the kept transitions only (dropped ones leave no branch points), and
  // keep the edges inside the component.
  cg = Compile(g, use);
  comp = Components(cg, &nc);
  std::vector<long> size2(nc, 0);
  for (size_t u = 0; u < cg.nodes.size(); ++u)
    for (const GraphEdge& e : cg.nodes[u].out)
      if (e.transition < 0 && comp[u] == comp[e.to]) size2[comp[u]] += e.frames;
  const int best2 = nc ? static_cast<int>(std::max_element(size2.begin(), size2.end()) - size2.begin()) : -1;
  for (size_t u = 0; u < cg.nodes.size(); ++u) {
    auto& out = cg.nodes[u].out;
    out.erase(std::remove_if(out.begin(), out.end(),
                             [&](const GraphEdge& e) {
                               return comp[u] != best2 || comp[e.to] != best2 || size2[best2] == 0;
                             }),
              out.end());
  }
  for (size_t t = 0; t < use.size(); ++t) use[t] = 0;
  for (const GraphNode& n : cg.nodes)
    for (const GraphEdge& e : n.out)
      if (e.transition >= 0) use[e.transition] = 1;
  if (transition_kept) *transition_kept = use;
  if (pruned) {
    pruned->clear();
    for (size_t c = 0; c < g.clips.size(); ++c) {
      std::vector<char> kept(g.clips[c].num_frames, 0);
      for (int id : cg.clip_nodes[c])
        for (const GraphEdge& e : cg.nodes[id].out)
          if (e.transition < 0)
            std::fill(kept.begin() + cg.nodes[id].frame, kept.begin() + cg.nodes[id].frame + e.frames, 1);
      for (int f = 0; f < g.clips[c].num_frames;) {
        if (kept[f]) {
          ++f;
          continue;
        }
        int e = f;
        while (e < g.clips[c].num_frames && !kept[e]) ++e;
        pruned->push_back({static_cast<int>(c), f, e});
        f = e;
      }
    }
  }
  return cg;
}

MotionGraph BuildMotionGraph(const Skeleton& skel, const std::vector<Motion>& clips,
                             const std::vector<std::string>& names, const GraphOptions& opt,
                             GraphBuildSummary* summary) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string err;
  if (!opt.IsValid(&err)) throw Error("motion graph: " + err);
  if (clips.empty()) throw Error("motion graph: no clips");
  edit::FindRoot(skel);  // a walk moves the root on the floor
  const double ft = clips[0].frame_time;
  for (size_t c = 0; c < clips.size(); ++c) {
    const std::string name = c < names.size() ? names[c] : "clip " + std::to_string(c);
    if (clips[c].num_channels != skel.num_channels())
      throw Error(name + ": its channels differ from the graph's skeleton (" + std::to_string(clips[c].num_channels) +
                  " vs " + std::to_string(skel.num_channels()) + ")");
    if (!SameFrameTime(clips[c].frame_time, ft))
      throw Error(name + ": its frame rate differs from the first clip's (resample it first: mocap edit resample)");
  }
  MotionGraph g;
  g.skeleton = skel;
  g.clips = clips;
  g.clip_names = names;
  g.clip_names.resize(clips.size());
  for (size_t c = 0; c < clips.size(); ++c)
    if (g.clip_names[c].empty()) g.clip_names[c] = "clip" + std::to_string(c);
  g.options = opt;
  const int k = std::max(2, static_cast<int>(std::lround(opt.window_seconds / ft)));
  g.window = k;
  const int radius = std::max(1, static_cast<int>(std::lround(opt.minimum_radius_seconds / ft)));
  const int gap = std::max(k, static_cast<int>(std::lround(opt.min_gap_seconds / ft)));
  const double thr2 = opt.threshold_m * opt.threshold_m;

  const PointClouds pc = MakePointClouds(skel, clips);
  DistanceOptions dopt;
  dopt.window = k;
  dopt.tile = opt.tile;
  dopt.threads = opt.threads;
  std::mutex mu;
  std::vector<std::pair<int, int>> minima;
  const int nc = static_cast<int>(clips.size());
  std::vector<double> closest(size_t(nc) * nc, std::numeric_limits<double>::infinity());
  const auto t1 = std::chrono::steady_clock::now();
  ForEachDistanceTile(pc, dopt, radius, [&](const TileInfo& t, const Eigen::MatrixXd& D) {
    std::vector<std::pair<int, int>> found;
    std::vector<double> near(size_t(nc) * nc, std::numeric_limits<double>::infinity());
    for (int b = t.tile_c0; b < t.tile_c1; ++b)
      for (int a = t.tile_r0; a < std::min(t.tile_r1, b); ++a) {
        const int i = a - t.r0, j = b - t.c0;
        const double d = D(i, j);
        const int ca = pc.clip_of[a], cb = pc.clip_of[b];
        if (ca == cb && b - a < gap) continue;
        double& m = near[size_t(ca) * nc + cb];
        m = std::min(m, d);
        if (!(d < thr2)) continue;
        // A local minimum over the (2 radius + 1)^2 neighbourhood; ties go to the first.
        bool is_min = true;
        for (int dj = -radius; dj <= radius && is_min; ++dj) {
          const int jj = j + dj;
          if (jj < 0 || jj >= D.cols()) continue;
          for (int di = -radius; di <= radius; ++di) {
            const int ii = i + di;
            if (ii < 0 || ii >= D.rows() || (di == 0 && dj == 0)) continue;
            const double v = D(ii, jj);
            if (v < d || (v == d && (dj < 0 || (dj == 0 && di < 0)))) {
              is_min = false;
              break;
            }
          }
        }
        if (is_min) found.push_back({a, b});
      }
    std::lock_guard<std::mutex> lock(mu);
    minima.insert(minima.end(), found.begin(), found.end());
    for (int ca = 0; ca < nc; ++ca)
      for (int cb = 0; cb < nc; ++cb) {
        const double m = near[size_t(ca) * nc + cb];
        double& x = closest[size_t(std::min(ca, cb)) * nc + std::max(ca, cb)];
        x = std::min(x, m);
      }
  });
  const auto t2 = std::chrono::steady_clock::now();
  std::sort(minima.begin(), minima.end());
  for (const auto& [a, b] : minima) {
    edit::FloorTransform T;
    const double d = WindowDistanceNaive(pc, k, a, b, &T);
    const int ca = pc.clip_of[a], cb = pc.clip_of[b];
    const int fa = a - pc.clip_start[ca], fb = b - pc.clip_start[cb];
    g.transitions.push_back({ca, fa, cb, fb, std::sqrt(d), T});
    g.transitions.push_back({cb, fb, ca, fa, std::sqrt(d), T.Inverse()});
  }
  GraphBuildSummary s;
  s.clips = nc;
  s.closest_m.resize(closest.size());
  for (int ca = 0; ca < nc; ++ca)
    for (int cb = 0; cb < nc; ++cb)
      s.closest_m[size_t(ca) * nc + cb] = std::sqrt(closest[size_t(std::min(ca, cb)) * nc + std::max(ca, cb)]);
  s.frames = pc.frames;
  s.pairs = (long long)pc.frames * (pc.frames + 1) / 2;
  s.local_minima = static_cast<int>(minima.size());
  s.transitions_found = static_cast<int>(g.transitions.size());
  s.found_with_other_clips.assign(nc, 0);
  for (const GraphTransition& t : g.transitions)
    if (t.from_clip != t.to_clip) ++s.found_with_other_clips[t.from_clip], ++s.found_with_other_clips[t.to_clip];
  std::vector<char> kept;
  const CompiledGraph cg = CompileGraph(g, true, &s.pruned, &s.components, &kept);
  std::vector<GraphTransition> keep;
  for (size_t t = 0; t < g.transitions.size(); ++t)
    if (kept[t]) keep.push_back(g.transitions[t]);
  g.transitions = std::move(keep);
  s.transitions_kept = static_cast<int>(g.transitions.size());
  for (const GraphNode& n : cg.nodes)
    for (const GraphEdge& e : n.out)
      if (e.transition < 0) s.frames_kept += e.frames;
  s.distance_seconds = std::chrono::duration<double>(t2 - t1).count();
  s.total_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = s;
  return g;
}

void SaveMotionGraph(const std::string& path, const MotionGraph& g) {
  nlohmann::json j;
  j["format"] = "mocap-graph/1";
  j["window_frames"] = g.window;
  j["frame_time"] = g.frame_time();
  j["options"] = {{"window_seconds", g.options.window_seconds},
                  {"threshold_m", g.options.threshold_m},
                  {"minimum_radius_seconds", g.options.minimum_radius_seconds},
                  {"min_gap_seconds", g.options.min_gap_seconds}};
  BvhWriteOptions w;
  w.file_units_per_metre = 1.0;
  w.up = 'Z';
  w.precision = 15;
  j["clips"] = nlohmann::json::array();
  for (size_t c = 0; c < g.clips.size(); ++c)
    j["clips"].push_back({{"name", g.clip_names[c]}, {"frames", g.clips[c].num_frames},
                          {"bvh", BvhToString(g.skeleton, g.clips[c], w)}});
  j["transitions"] = nlohmann::json::array();
  for (const GraphTransition& t : g.transitions)
    j["transitions"].push_back({{"from", {t.from_clip, t.from_frame}},
                                {"to", {t.to_clip, t.to_frame}},
                                {"rms_m", t.rms_m},
                                {"yaw", t.b_onto_a.yaw},
                                {"shift", {t.b_onto_a.shift.x(), t.b_onto_a.shift.y()}}});
  WriteFileAtomic(path, j.dump(1) + "\n");
}

MotionGraph LoadMotionGraph(const std::string& path) {
  const std::string text = ReadFile(path);
  const nlohmann::json j = ParseJsonText(text, path, "not JSON");
  MotionGraph g;
  try {
    if (j.value("format", "") != "mocap-graph/1") throw Error(path + ": not a motion graph (format mocap-graph/1)");
    g.window = j.at("window_frames").get<int>();
    const auto& o = j.at("options");
    g.options.window_seconds = o.value("window_seconds", g.options.window_seconds);
    g.options.threshold_m = o.value("threshold_m", g.options.threshold_m);
    g.options.minimum_radius_seconds = o.value("minimum_radius_seconds", g.options.minimum_radius_seconds);
    g.options.min_gap_seconds = o.value("min_gap_seconds", g.options.min_gap_seconds);
    BvhOptions b;
    b.file_units_per_metre = 1.0;
    b.up = 'Z';
    const auto& clips = j.at("clips");
    for (size_t c = 0; c < clips.size(); ++c) {
      BvhFile f = ParseBvh(clips[c].at("bvh").get<std::string>(), path + ": clip " + std::to_string(c), b);
      if (c == 0) g.skeleton = f.skeleton;
      else if (f.skeleton.num_channels() != g.skeleton.num_channels())
        throw Error(path + ": clip " + std::to_string(c) + " has another skeleton");
      g.clips.push_back(std::move(f.motion));
      g.clip_names.push_back(clips[c].value("name", "clip" + std::to_string(c)));
    }
    if (g.clips.empty() || g.window < 1) throw Error(path + ": a graph needs clips and a window");
    for (const auto& t : j.at("transitions")) {
      GraphTransition tr;
      tr.from_clip = t.at("from")[0].get<int>();
      tr.from_frame = t.at("from")[1].get<int>();
      tr.to_clip = t.at("to")[0].get<int>();
      tr.to_frame = t.at("to")[1].get<int>();
      tr.rms_m = t.value("rms_m", 0.0);
      tr.b_onto_a.yaw = t.at("yaw").get<double>();
      tr.b_onto_a.shift = {t.at("shift")[0].get<double>(), t.at("shift")[1].get<double>()};
      const int nc = static_cast<int>(g.clips.size());
      if (tr.from_clip < 0 || tr.from_clip >= nc || tr.to_clip < 0 || tr.to_clip >= nc ||
          tr.from_frame < 0 || tr.from_frame + g.window > g.clips[tr.from_clip].num_frames || tr.to_frame < 0 ||
          tr.to_frame + g.window > g.clips[tr.to_clip].num_frames)
        throw Error(path + ": transition " + t.dump() + " lies outside its clips");
      g.transitions.push_back(tr);
    }
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": bad motion graph: " + e.what());
  }
  return g;
}

}  // namespace mocap::graph
