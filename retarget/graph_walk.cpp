// Motion graph walks: branch-and-bound path following, blended transitions with foot
// locking, and the walk's quality figures.
#include "retarget/graph_walk.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>
#include <sstream>

#include "core/error.h"
#include "core/fileio.h"
#include "retarget/edit_rotation.h"

namespace mocap::graph {

using edit::FloorTransform;

bool WalkOptions::IsValid(std::string* e) const {
  if (!(seconds > 0 && seconds <= 36000)) return *e = "seconds must be in (0, 36000]", false;
  if (!(horizon_seconds > 0 && horizon_seconds <= 30)) return *e = "the horizon must be in (0, 30] s", false;
  if (!(commit_seconds > 0 && commit_seconds <= horizon_seconds))
    return *e = "the committed part must be in (0, horizon] s", false;
  if (max_expansions < 1) return *e = "the search budget must be >= 1", false;
  if (!path.empty() && path.size() < 2) return *e = "a path needs at least two points", false;
  for (const auto& p : path)
    if (!p.allFinite()) return *e = "path points must be finite", false;
  if (!(contact_height_m >= 0) || !(contact_speed_mps >= 0)) return *e = "contact thresholds must be >= 0", false;
  return true;
}

std::vector<Eigen::Vector2d> ReadPathFile(const std::string& file) {
  std::istringstream in(ReadFile(file));
  std::vector<Eigen::Vector2d> pts;
  std::string line;
  for (long n = 1; std::getline(in, line); ++n) {
    if (const auto h = line.find('#'); h != std::string::npos) line.resize(h);
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ls(line);
    std::string sx, sy, rest;
    if (!(ls >> sx)) continue;  // blank line
    double x = 0, y = 0;
    char* end = nullptr;
    const bool ok_x = (x = std::strtod(sx.c_str(), &end), end && *end == '\0');
    const bool ok_y = (ls >> sy) && (y = std::strtod(sy.c_str(), &end), end && *end == '\0');
    if (!ok_x || !ok_y || (ls >> rest) || !std::isfinite(x) || !std::isfinite(y))
      throw Error(AtLine(file, n) + "expected two finite numbers \"x y\" (metres)");
    pts.push_back({x, y});
  }
  if (pts.size() < 2) throw Error(file + ": a path needs at least two points");
  bool moves = false;
  for (const auto& q : pts) moves = moves || (q - pts.front()).norm() > 1e-12;
  if (!moves) throw Error(file + ": the path has no length (every point is the same)");
  return pts;
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A polyline parameterised by arc length.
struct Path {
  std::vector<Eigen::Vector2d> p;
  std::vector<double> cum;
  double length = 0;
  bool closed = false;
  void Init(std::vector<Eigen::Vector2d> pts, bool close) {
    closed = close || (pts.front() - pts.back()).norm() < 1e-9;
    if (closed && (pts.front() - pts.back()).norm() >= 1e-9) pts.push_back(pts.front());
    p.clear();
    for (const auto& q : pts)
      if (p.empty() || (q - p.back()).norm() > 1e-12) p.push_back(q);
    if (p.size() < 2) throw Error("walk: the path has no length");
    cum.assign(1, 0.0);
    for (size_t i = 1; i < p.size(); ++i) cum.push_back(cum.back() + (p[i] - p[i - 1]).norm());
    length = cum.back();
  }
  Eigen::Vector2d At(double s) const {
    if (closed) s -= length * std::floor(s / length);
    if (s <= 0) return p[0] + s * (p[1] - p[0]).normalized();
    if (s >= length) return p.back() + (s - length) * (p.back() - p[p.size() - 2]).normalized();
    const size_t i = std::upper_bound(cum.begin(), cum.end(), s) - cum.begin() - 1;
    const double t = (s - cum[i]) / (cum[i + 1] - cum[i]);
    return (1 - t) * p[i] + t * p[i + 1];
  }
  Eigen::Vector2d Tangent0() const { return (p[1] - p[0]).normalized(); }
};

// Where an output frame comes from: clip A's frame, or a blend of A's frame and B's at
// weight w (clip_b >= 0).
struct FrameSource {
  int clip_a = 0, frame_a = 0;
  int clip_b = -1, frame_b = 0;
  double w = 0;
};

// A clip frame moved by T on the floor, its root rotation written as the Euler angles
// closest to `near` (a neighbouring output frame; null: its own).
std::vector<double> MovedFrame(const edit::RootChannels& root, const Motion& m, int f, const FloorTransform& T,
                               const double* near) {
  std::vector<double> v(m.frame(f), m.frame(f) + m.num_channels);
  const Eigen::Vector3d p = T.Apply(edit::RootPosition(root, v.data())) - root.offset;
  const Eigen::Quaterniond q = edit::YawRotation(T.yaw) * edit::JointQuat(root.rot, v.data());
  edit::SetJointQuat(root.rot, q, near ? near : v.data(), v.data());
  for (int a = 0; a < 3; ++a) v[root.pos[a]] = p[a];
  return v;
}

// The blend of two frames at weight w: scalars linearly (angles unwrapped), 3-axis
// rotations by slerp, written closest to `near` (null: fa).
std::vector<double> BlendFrames(const edit::ChannelLayout& L, const std::vector<double>& fa,
                                const std::vector<double>& fb, double w, const double* near) {
  std::vector<double> v = fa;
  for (size_t c = 0; c < L.scalars.size(); ++c) {
    const int ch = L.scalars[c];
    const double vb = L.scalar_is_angle[c] ? edit::UnwrapNear(fb[ch], fa[ch]) : fb[ch];
    v[ch] = (1 - w) * fa[ch] + w * vb;
  }
  if (!near) near = fa.data();
  for (const edit::RotationJoint& r : L.rotations)
    edit::SetJointQuat(r, edit::Slerp(edit::JointQuat(r, fa.data()), edit::JointQuat(r, fb.data()), w), near,
                       v.data());
  return v;
}

// The joint-jump figures of graph_walk.h for a pair of consecutive output frames.
class JumpMeter {
 public:
  explicit JumpMeter(const MotionGraph& g) : g_(g), L_(edit::LayoutOf(g.skeleton)) {}

  // The largest joint rotation from p to v (radians).
  double Raw(const double* p, const double* v) const {
    double jump = 0;
    for (const edit::RotationJoint& r : L_.rotations)
      jump = std::max(jump, Angle(edit::JointQuat(r, p).conjugate() * edit::JointQuat(r, v)));
    for (size_t c = 0; c < L_.scalars.size(); ++c)
      if (L_.scalar_is_angle[c]) jump = std::max(jump, std::abs(Step(p, v, L_.scalars[c])));
    return jump;
  }

  // The largest rotation between the change p -> v and the change of v's source frames
  // (radians).
  double Discontinuity(const double* p, const double* v, const FrameSource& s) const {
    const auto [a0, a1] = ClipStep(s.clip_a, s.frame_a);
    const bool blend = s.clip_b >= 0;
    const auto [b0, b1] = blend ? ClipStep(s.clip_b, s.frame_b) : std::pair{a0, a1};
    double worst = 0;
    for (const edit::RotationJoint& r : L_.rotations) {
      const Eigen::Quaterniond out = edit::JointQuat(r, p).conjugate() * edit::JointQuat(r, v);
      const Eigen::Quaterniond da = edit::JointQuat(r, a0).conjugate() * edit::JointQuat(r, a1);
      const Eigen::Quaterniond src =
          blend ? edit::Slerp(da, edit::JointQuat(r, b0).conjugate() * edit::JointQuat(r, b1), s.w) : da;
      worst = std::max(worst, Angle(src.conjugate() * out));
    }
    for (size_t c = 0; c < L_.scalars.size(); ++c) {
      if (!L_.scalar_is_angle[c]) continue;
      const int ch = L_.scalars[c];
      const double src = blend ? (1 - s.w) * Step(a0, a1, ch) + s.w * Step(b0, b1, ch) : Step(a0, a1, ch);
      worst = std::max(worst, std::abs(Step(p, v, ch) - src));
    }
    return worst;
  }

 private:
  static double Angle(const Eigen::Quaterniond& d) { return 2.0 * std::atan2(d.vec().norm(), std::abs(d.w())); }
  static double Step(const double* p, const double* v, int ch) { return edit::UnwrapNear(v[ch], p[ch]) - p[ch]; }
  // A clip's own step into frame f: frames f-1 -> f, or 0 -> 1 at its start.
  std::pair<const double*, const double*> ClipStep(int clip, int f) const {
    const Motion& m = g_.clips[clip];
    if (f > 0) return {m.frame(f - 1), m.frame(f)};
    return {m.frame(0), m.frame(std::min(1, m.num_frames - 1))};
  }
  const MotionGraph& g_;
  const edit::ChannelLayout L_;
};

struct State {
  int node = 0;
  FloorTransform Tw;       // clip coordinates -> world
  double s = 0;            // arc length travelled
  Eigen::Vector2d last{0, 0};
  bool has_last = false;
  int frames = 0;          // played in this search
  int since = 1 << 20;     // frames since the last transition ended
  double err = 0;
};

class Walker {
 public:
  Walker(const MotionGraph& g, const WalkOptions& opt)
      : g_(g), opt_(opt), k_(g.window), root_(edit::FindRoot(g.skeleton)), L_(edit::LayoutOf(g.skeleton)) {
    cg_ = CompileGraph(g, true);
    follow_ = !opt.path.empty();
    if (follow_) path_.Init(opt.path, opt.closed_path);
    const double ft = g.frame_time();
    H_ = std::max(k_ + 1, static_cast<int>(std::lround(opt.horizon_seconds / ft)));
    C_ = std::max(1, static_cast<int>(std::lround(opt.commit_seconds / ft)));
    FindFeet();
    Precompute();
  }

  Motion Run(WalkSummary* sum, const std::function<void(long, long)>& progress) {
    const auto t0 = std::chrono::steady_clock::now();
    const double ft = g_.frame_time();
    const int target = std::max(1, static_cast<int>(std::lround(opt_.seconds / ft)));
    out_.frame_time = ft;
    out_.num_channels = g_.skeleton.num_channels();
    Start();
    std::mt19937_64 rng(opt_.seed);
    while (out_.num_frames < target) {
      std::vector<std::pair<int, int>> plan;  // (node, edge index)
      if (follow_) {
        plan = Search(Current());
      } else {
        const GraphNode& n = cg_.nodes[node_];
        std::vector<int> ok;
        for (size_t e = 0; e < n.out.size(); ++e)
          if (n.out[e].transition < 0 || since_ >= k_) ok.push_back(static_cast<int>(e));
        if (ok.empty())
          for (size_t e = 0; e < n.out.size(); ++e) ok.push_back(static_cast<int>(e));
        if (ok.empty()) throw Error("walk: reached a node without successors");
        plan = {{node_, ok[std::uniform_int_distribution<size_t>(0, ok.size() - 1)(rng)]}};
      }
      int committed = 0;
      for (const auto& [u, e] : plan) {
        if (committed >= C_ || out_.num_frames >= target) break;
        const GraphEdge& edge = cg_.nodes[u].out[e];
        if (edge.transition < 0) PlaySegment(cg_.nodes[u].clip, cg_.nodes[u].frame, cg_.nodes[u].frame + edge.frames);
        else PlayTransition(g_.transitions[edge.transition]);
        node_ = edge.to;
        committed += edge.frames;
      }
      if (progress) progress(std::min(out_.num_frames, target), target);
    }
    // Trim to the requested length.
    out_.num_frames = target;
    out_.values.resize(size_t(target) * out_.num_channels);
    edit::UnrollEuler(g_.skeleton, &out_);
    const auto t1 = std::chrono::steady_clock::now();
    if (sum) Measure(sum, std::chrono::duration<double>(t1 - t0).count());
    return out_;
  }

 private:
  void FindFeet() {
    const Skeleton& s = g_.skeleton;
    for (const std::string& n : opt_.feet) {
      const int j = s.Find(n);
      if (j < 0) throw Error("walk: no foot joint named " + n);
      feet_.push_back(j);
    }
    if (!opt_.feet.empty()) return;
    for (int j = 0; j < s.num_joints(); ++j) {
      std::string n = s.joints[j].name;
      for (char& c : n) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      if (n.find("toe") != std::string::npos || n.find("foot") != std::string::npos) feet_.push_back(j);
    }
  }

  std::vector<Eigen::Vector3d> FootPositions(const double* v) const {
    std::vector<Eigen::Isometry3d> T;
    g_.skeleton.ForwardKinematics(v, &T);
    std::vector<Eigen::Vector3d> p;
    for (int j : feet_) p.push_back(T[j].translation());
    return p;
  }

  void Precompute() {
    const double ft = g_.frame_time();
    root_xy_.resize(g_.clips.size());
    contact_.resize(g_.clips.size());
    for (size_t c = 0; c < g_.clips.size(); ++c) {
      const Motion& m = g_.clips[c];
      root_xy_[c].resize(m.num_frames);
      std::vector<std::vector<Eigen::Vector3d>> fp(m.num_frames);
      for (int f = 0; f < m.num_frames; ++f) {
        root_xy_[c][f] = edit::RootPosition(root_, m.frame(f));
        if (!feet_.empty()) fp[f] = FootPositions(m.frame(f));
      }
      contact_[c].assign(feet_.size(), std::vector<char>(m.num_frames, 0));
      for (size_t j = 0; j < feet_.size(); ++j) {
        double low = kInf;
        for (int f = 0; f < m.num_frames; ++f) low = std::min(low, fp[f][j].z());
        for (int f = 0; f < m.num_frames; ++f) {
          const int f0 = std::max(0, f - 1), f1 = std::min(m.num_frames - 1, f + 1);
          const double speed = f1 > f0 ? (fp[f1][j] - fp[f0][j]).head<2>().norm() / ((f1 - f0) * ft) : 0.0;
          contact_[c][j][f] = fp[f][j].z() < low + opt_.contact_height_m && speed < opt_.contact_speed_mps;
        }
      }
    }
  }

  Eigen::Vector2d RootWorld(const FloorTransform& T, int clip, int f) const {
    return T.Apply(root_xy_[clip][f]).head<2>();
  }

  void Step(State* st, const Eigen::Vector2d& r) const {
    if (st->has_last) st->s += (r - st->last).norm();
    st->last = r;
    st->has_last = true;
    if (follow_) st->err += (r - path_.At(st->s)).squaredNorm();
    ++st->frames;
    ++st->since;
  }

  // Simulates an edge's root motion for at most `limit` frames.
  void Simulate(State* st, int u, const GraphEdge& e, int limit) const {
    const GraphNode& n = cg_.nodes[u];
    if (e.transition < 0) {
      const int f1 = n.frame + std::min(e.frames, limit);
      for (int f = n.frame; f < f1; ++f) Step(st, RootWorld(st->Tw, n.clip, f));
    } else {
      const GraphTransition& t = g_.transitions[e.transition];
      const FloorTransform TB = t.b_onto_a.Then(st->Tw);
      for (int d = 0; d < std::min(k_, limit); ++d) {
        const double w = edit::Ease("smooth", (d + 1.0) / (k_ + 1.0));
        Step(st, (1 - w) * RootWorld(st->Tw, t.from_clip, t.from_frame + d) + w * RootWorld(TB, t.to_clip, t.to_frame + d));
      }
      st->Tw = TB;
      st->since = 0;
    }
    st->node = e.to;
  }

  void Dfs(const State& st, std::vector<std::pair<int, int>>* plan) {
    if (++expansions_ > budget_end_) return;
    if (st.err >= best_err_) return;  // the error only grows along a walk: bound
    if (st.frames >= H_) {
      best_err_ = st.err;
      best_plan_ = *plan;
      return;
    }
    const GraphNode& n = cg_.nodes[st.node];
    bool any_segment = false;
    for (const GraphEdge& e : n.out) any_segment |= e.transition < 0;
    // The clip's own continuation first (a good first bound), then transitions by distance.
    std::vector<int> order(n.out.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::sort(order.begin(), order.end(), [&](int a, int b) {
      const auto& ea = n.out[a];
      const auto& eb = n.out[b];
      if ((ea.transition < 0) != (eb.transition < 0)) return ea.transition < 0;
      if (ea.transition < 0) return false;
      return g_.transitions[ea.transition].rms_m < g_.transitions[eb.transition].rms_m;
    });
    for (int i : order) {
      const GraphEdge& e = n.out[i];
      // No transition while the last one's blend is still fresh (unless nothing else).
      if (e.transition >= 0 && st.since < k_ && any_segment) continue;
      State nx = st;
      Simulate(&nx, st.node, e, H_ - st.frames);
      plan->push_back({st.node, i});
      Dfs(nx, plan);
      plan->pop_back();
      if (expansions_ > budget_end_) return;
    }
  }

  std::vector<std::pair<int, int>> Search(const State& s0) {
    best_err_ = kInf;
    best_plan_.clear();
    budget_end_ = expansions_ + opt_.max_expansions;
    std::vector<std::pair<int, int>> plan;
    State st = s0;
    st.frames = 0;
    st.err = 0;
    Dfs(st, &plan);
    ++searches_;
    if (best_plan_.empty()) {
      // Budget spent before any full-horizon walk: take the clip's own continuation.
      const GraphNode& n = cg_.nodes[s0.node];
      for (size_t e = 0; e < n.out.size(); ++e)
        if (n.out[e].transition < 0) return {{s0.node, static_cast<int>(e)}};
      return {{s0.node, 0}};
    }
    return best_plan_;
  }

  State Current() const {
    State s;
    s.node = node_;
    s.Tw = Tw_;
    s.s = s_;
    s.last = last_;
    s.has_last = has_last_;
    s.since = since_;
    return s;
  }

  // The start: for a path, the node (first of each clip) whose first search fits best,
  // its direction of travel turned onto the path's; for a random walk, the start of the
  // largest clip, where it is.
  void Start() {
    std::vector<int> candidates;
    for (const auto& nodes : cg_.clip_nodes)
      for (int id : nodes)
        if (!cg_.nodes[id].out.empty()) {
          candidates.push_back(id);
          break;
        }
    if (candidates.empty()) throw Error("walk: the motion graph has no component to walk (no transitions kept)");
    if (!follow_) {
      int best = candidates[0];
      for (int id : candidates)
        if (g_.clips[cg_.nodes[id].clip].num_frames > g_.clips[cg_.nodes[best].clip].num_frames) best = id;
      node_ = best;
      return;
    }
    double best_err = kInf;
    for (int id : candidates) {
      const GraphNode& n = cg_.nodes[id];
      // The direction of travel at the start (a short chord: on a curve a long one turns).
      const int f2 = std::min(g_.clips[n.clip].num_frames - 1, n.frame + 6);
      Eigen::Vector2d dir = (root_xy_[n.clip][f2] - root_xy_[n.clip][n.frame]).head<2>();
      if (dir.norm() < 1e-6) dir = {1, 0};
      FloorTransform T;
      const Eigen::Vector2d tan = path_.Tangent0();
      T.yaw = std::atan2(tan.y(), tan.x()) - std::atan2(dir.y(), dir.x());
      T.shift = path_.p[0] - FloorTransform{T.yaw, Eigen::Vector2d::Zero()}.Apply(root_xy_[n.clip][n.frame]).head<2>();
      State s;
      s.node = id;
      s.Tw = T;
      const auto plan = Search(s);
      if (best_err_ < best_err) {
        best_err = best_err_;
        node_ = id;
        Tw_ = T;
      }
    }
  }

  // Appends an output frame and its bookkeeping.
  void Push(const std::vector<double>& v, const std::vector<char>& contact, bool transition,
            const FrameSource& source) {
    out_.values.insert(out_.values.end(), v.begin(), v.end());
    sources_.push_back(source);
    ++out_.num_frames;
    const Eigen::Vector2d r = edit::RootPosition(root_, v.data()).head<2>();
    if (has_last_) s_ += (r - last_).norm();
    last_ = r;
    has_last_ = true;
    ++since_;
    in_transition_.push_back(transition);
    out_contact_.push_back(contact);
  }

  // A clip frame moved by T, its root written continuous with the last output frame.
  std::vector<double> Moved(int clip, int f, const FloorTransform& T) const {
    return MovedFrame(root_, g_.clips[clip], f, T, out_.num_frames > 0 ? out_.frame(out_.num_frames - 1) : nullptr);
  }

  std::vector<char> ContactAt(int clip, int f) const {
    std::vector<char> c(feet_.size());
    for (size_t j = 0; j < feet_.size(); ++j) c[j] = contact_[clip][j][f];
    return c;
  }

  void PlaySegment(int clip, int f0, int f1) {
    for (int f = f0; f < f1; ++f) Push(Moved(clip, f, Tw_), ContactAt(clip, f), false, FrameSource{clip, f});
  }

  void PlayTransition(const GraphTransition& t) {
    const FloorTransform TA = Tw_, TB = t.b_onto_a.Then(TA);
    Eigen::Vector2d delta(0, 0);  // root shift holding planted feet
    std::vector<Eigen::Vector3d> prev_feet;
    if (out_.num_frames > 0 && !feet_.empty()) prev_feet = FootPositions(out_.frame(out_.num_frames - 1));
    for (int d = 0; d < k_; ++d) {
      const std::vector<double> fa = Moved(t.from_clip, t.from_frame + d, TA);
      const std::vector<double> fb = Moved(t.to_clip, t.to_frame + d, TB);
      const double w = edit::Ease("smooth", (d + 1.0) / (k_ + 1.0));
      std::vector<double> v =
          BlendFrames(L_, fa, fb, w, out_.num_frames > 0 ? out_.frame(out_.num_frames - 1) : nullptr);
      const std::vector<char> contact = w < 0.5 ? ContactAt(t.from_clip, t.from_frame + d)
                                                : ContactAt(t.to_clip, t.to_frame + d);
      v[root_.pos[0]] += delta.x();
      v[root_.pos[1]] += delta.y();
      if (opt_.lock_feet && !prev_feet.empty()) {
        std::vector<Eigen::Vector3d> feet = FootPositions(v.data());
        Eigen::Vector2d fix(0, 0);
        int n = 0;
        const std::vector<char>& was = out_contact_.back();
        for (size_t j = 0; j < feet_.size(); ++j)
          if (contact[j] && was[j]) {
            fix += (prev_feet[j] - feet[j]).head<2>();
            ++n;
          }
        if (n > 0) {
          fix /= n;
          delta += fix;
          v[root_.pos[0]] += fix.x();
          v[root_.pos[1]] += fix.y();
          for (auto& p : feet) p.head<2>() += fix;
        }
        prev_feet = feet;
      }
      Push(v, contact, true, FrameSource{t.from_clip, t.from_frame + d, t.to_clip, t.to_frame + d, w});
    }
    Tw_ = TB.Then(FloorTransform{0.0, delta});
    since_ = 0;
    ++transitions_;
  }

  void Measure(WalkSummary* s, double seconds) const {
    const double ft = g_.frame_time();
    s->frames = out_.num_frames;
    s->transitions = transitions_;
    s->searches = searches_;
    s->expansions = expansions_;
    s->search_seconds = seconds;
    double acc = 0, mx = 0, len = 0;
    Eigen::Vector2d last(0, 0);
    std::vector<Eigen::Vector3d> prev_feet;
    double skate_t = 0, skate_c = 0;
    long nt = 0, nc = 0;
    const JumpMeter meter(g_);
    for (int f = 0; f < out_.num_frames; ++f) {
      const double* v = out_.frame(f);
      const Eigen::Vector2d r = edit::RootPosition(root_, v).head<2>();
      if (f > 0) len += (r - last).norm();
      last = r;
      if (follow_) {
        const double e = (r - path_.At(len)).norm();
        acc += e;
        mx = std::max(mx, e);
      }
      const std::vector<Eigen::Vector3d> feet = feet_.empty() ? std::vector<Eigen::Vector3d>{} : FootPositions(v);
      if (f > 0) {
        const bool tr = in_transition_[f] || in_transition_[f - 1];
        const double* p = out_.frame(f - 1);
        double& slot = tr ? s->max_jump_transition_deg : s->max_jump_clips_deg;
        slot = std::max(slot, Rad2Deg(meter.Raw(p, v)));
        if (tr)
          s->max_discontinuity_deg =
              std::max(s->max_discontinuity_deg, Rad2Deg(meter.Discontinuity(p, v, sources_[f])));
        for (size_t j = 0; j < feet_.size(); ++j)
          if (out_contact_[f][j] && out_contact_[f - 1][j]) {
            const double sp = (feet[j] - prev_feet[j]).head<2>().norm() / ft;
            if (tr) skate_t += sp, ++nt;
            else skate_c += sp, ++nc;
          }
      }
      prev_feet = feet;
    }
    s->path_length_m = len;
    s->mean_path_error_m = follow_ && out_.num_frames ? acc / out_.num_frames : 0.0;
    s->max_path_error_m = mx;
    s->skate_transition_mps = nt ? skate_t / nt : 0.0;
    s->skate_clips_mps = nc ? skate_c / nc : 0.0;
  }

  const MotionGraph& g_;
  const WalkOptions& opt_;
  const int k_;
  const edit::RootChannels root_;
  const edit::ChannelLayout L_;
  CompiledGraph cg_;
  bool follow_ = false;
  Path path_;
  int H_ = 0, C_ = 0;
  std::vector<int> feet_;
  std::vector<std::vector<Eigen::Vector3d>> root_xy_;        // per clip, per frame (clip coords)
  std::vector<std::vector<std::vector<char>>> contact_;      // per clip, per foot, per frame
  // Search.
  double best_err_ = kInf;
  std::vector<std::pair<int, int>> best_plan_;
  long expansions_ = 0, budget_end_ = 0;
  int searches_ = 0;
  // Output.
  Motion out_;
  std::vector<char> in_transition_;
  std::vector<FrameSource> sources_;
  std::vector<std::vector<char>> out_contact_;
  int node_ = 0;
  FloorTransform Tw_;
  double s_ = 0;
  Eigen::Vector2d last_{0, 0};
  bool has_last_ = false;
  int since_ = 1 << 20;
  int transitions_ = 0;
};

}  // namespace

TransitionJumpSummary MeasureTransitionJumps(const MotionGraph& g) {
  TransitionJumpSummary s;
  if (g.clips.empty()) return s;
  const edit::RootChannels root = edit::FindRoot(g.skeleton);
  const edit::ChannelLayout L = edit::LayoutOf(g.skeleton);
  const JumpMeter meter(g);
  const int k = g.window;
  for (size_t t = 0; t < g.transitions.size(); ++t) {
    const GraphTransition& tr = g.transitions[t];
    const Motion &A = g.clips[tr.from_clip], &B = g.clips[tr.to_clip];
    const int a = tr.from_frame, b = tr.to_frame;
    const FloorTransform TA, TB = tr.b_onto_a;
    // What a walk plays: A up to a-1, the blend, B from b+k.
    std::vector<std::vector<double>> frames;
    std::vector<FrameSource> src;
    auto near = [&]() -> const double* { return frames.empty() ? nullptr : frames.back().data(); };
    if (a > 0) {
      frames.push_back(MovedFrame(root, A, a - 1, TA, nullptr));
      src.push_back({tr.from_clip, a - 1});
    }
    for (int d = 0; d < k; ++d) {
      const std::vector<double> fa = MovedFrame(root, A, a + d, TA, near());
      const std::vector<double> fb = MovedFrame(root, B, b + d, TB, near());
      const double w = edit::Ease("smooth", (d + 1.0) / (k + 1.0));
      std::vector<double> v = BlendFrames(L, fa, fb, w, near());
      frames.push_back(std::move(v));
      src.push_back({tr.from_clip, a + d, tr.to_clip, b + d, w});
    }
    if (b + k < B.num_frames) {
      std::vector<double> v = MovedFrame(root, B, b + k, TB, near());
      frames.push_back(std::move(v));
      src.push_back({tr.to_clip, b + k});
    }
    TransitionJump j;
    j.transition = static_cast<int>(t);
    for (size_t i = 1; i < frames.size(); ++i) {
      j.raw_deg = std::max(j.raw_deg, Rad2Deg(meter.Raw(frames[i - 1].data(), frames[i].data())));
      j.discontinuity_deg =
          std::max(j.discontinuity_deg, Rad2Deg(meter.Discontinuity(frames[i - 1].data(), frames[i].data(), src[i])));
    }
    // The source frames the transition joins: A's steps into a .. a+k-1, B's into b .. b+k.
    for (int f = std::max(1, a); f < a + k; ++f)
      j.source_raw_deg = std::max(j.source_raw_deg, Rad2Deg(meter.Raw(A.frame(f - 1), A.frame(f))));
    for (int f = std::max(1, b); f <= std::min(b + k, B.num_frames - 1); ++f)
      j.source_raw_deg = std::max(j.source_raw_deg, Rad2Deg(meter.Raw(B.frame(f - 1), B.frame(f))));
    if (j.discontinuity_deg > s.max_discontinuity_deg || s.worst < 0) {
      s.max_discontinuity_deg = j.discontinuity_deg;
      s.worst = j.transition;
    }
    s.max_raw_deg = std::max(s.max_raw_deg, j.raw_deg);
    s.max_source_raw_deg = std::max(s.max_source_raw_deg, j.source_raw_deg);
    s.transitions.push_back(j);
  }
  return s;
}

Motion WalkMotionGraph(const MotionGraph& g, const WalkOptions& opt, WalkSummary* summary,
                       const std::function<void(long, long)>& progress) {
  std::string err;
  if (!opt.IsValid(&err)) throw Error("walk: " + err);
  if (g.clips.empty()) throw Error("walk: the graph has no clips");
  Walker w(g, opt);
  return w.Run(summary, progress);
}

}  // namespace mocap::graph
