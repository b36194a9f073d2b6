// Motion graphs (Kovar, Gleicher and Pighin 2002): transitions between clips (and within
// one) where the window distance (graph_distance.h) has a local minimum below a
// threshold; the graph pruned to its largest strongly connected component, so that a
// walk never reaches a dead end; saved to a file so that walks do not rebuild it.
//
// A transition (A, a) -> (B, b) blends A's frames a .. a+k-1 into B's b .. b+k-1 (B moved
// onto A by the window's aligning floor transform) and continues with B's frame b+k.
// The graph's nodes are the frames where a walk can branch: every transition's a and
// b + k, and each clip's first and last frame; its edges are the clip pieces between
// consecutive nodes and the transitions.
#pragma once
#include <string>
#include <vector>

#include "core/skeleton.h"
#include "retarget/edit_blend.h"

namespace mocap::graph {

struct GraphOptions {
  double window_seconds = 1.0 / 3.0;  // k: frames compared, and blended at a transition
  double threshold_m = 0.05;          // RMS point distance below which a minimum is a transition
  double minimum_radius_seconds = 0.05;  // a transition is the smallest distance this far around
  double min_gap_seconds = 0.0;       // within one clip, |a - b| at least this (and at least k)
  int threads = 0;                    // worker threads (0: one per core)
  int tile = 512;                     // distance tile size (pairs)
  bool IsValid(std::string* error) const;
};

struct GraphTransition {
  int from_clip = 0, from_frame = 0;  // A and a: the blend starts at A's frame a
  int to_clip = 0, to_frame = 0;      // B and b: the blend ends with B's frame b+k-1
  double rms_m = 0;                   // the window distance, RMS metres
  edit::FloorTransform b_onto_a;      // moves B's frames onto A's
};

struct MotionGraph {
  Skeleton skeleton;
  std::vector<Motion> clips;
  std::vector<std::string> clip_names;
  int window = 0;                            // k, frames
  GraphOptions options;                      // what it was built with
  std::vector<GraphTransition> transitions;  // kept: inside the largest component
  double frame_time() const { return clips.empty() ? 1.0 / 120 : clips[0].frame_time; }
};

// What pruning removed from the graph.
struct PrunedRange {
  int clip = 0, first = 0, last = 0;  // frames [first, last) no longer reachable in a loop
};

struct GraphBuildSummary {
  int frames = 0;                     // over all clips
  long long pairs = 0;                // window pairs compared
  int local_minima = 0;               // below the threshold
  int transitions_found = 0;          // before pruning
  int transitions_kept = 0;           // in the largest strongly connected component
  int components = 0;                 // strongly connected components of the unpruned graph
  int frames_kept = 0;                // clip frames inside the component
  std::vector<PrunedRange> pruned;    // clip frames cut away
  double distance_seconds = 0;        // time of the distance computation
  double total_seconds = 0;
  // Per pair of clips, the RMS distance of their closest windows (within one clip, of
  // windows at least the minimum gap apart; +infinity if none): why two clips have no
  // transition between them. clips x clips, symmetric, row-major.
  std::vector<double> closest_m;
  int clips = 0;
  std::vector<int> found_with_other_clips;  // per clip: transitions found to or from another clip
  double Closest(int a, int b) const { return closest_m[size_t(a) * clips + b]; }
};

// Throws Error if the clips differ in channels or frame time, or a root lacks
// position and rotation channels.
MotionGraph BuildMotionGraph(const Skeleton& skel, const std::vector<Motion>& clips,
                             const std::vector<std::string>& names, const GraphOptions& opt,
                             GraphBuildSummary* summary = nullptr);

// The graph's nodes and edges.
struct GraphEdge {
  int to = 0;               // node
  int transition = -1;      // index into transitions, or -1 for a clip piece
  int frames = 0;           // frames it plays
};
struct GraphNode {
  int clip = 0, frame = 0;
  std::vector<GraphEdge> out;
};
struct CompiledGraph {
  std::vector<GraphNode> nodes;
  int NodeAt(int clip, int frame) const;  // -1 if no node there
  std::vector<std::vector<int>> clip_nodes;  // per clip, node ids in frame order
};
// Nodes and edges of `g`, keeping only the largest strongly connected component when
// `prune` (its transitions then all lie in it), and what was cut.
CompiledGraph CompileGraph(const MotionGraph& g, bool prune, std::vector<PrunedRange>* pruned = nullptr,
                           int* components = nullptr, std::vector<char>* transition_kept = nullptr);

// The graph file (format "mocap-graph/1", docs/editing.md): JSON with the options, the
// transitions and every clip embedded as BVH text (Z up, metres).
void SaveMotionGraph(const std::string& path, const MotionGraph& g);
MotionGraph LoadMotionGraph(const std::string& path);

}  // namespace mocap::graph
