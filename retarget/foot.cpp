// Foot plants and foot locking (see foot.h). Each lock holds both contact points at
// their mean position over the plant (raised to the floor if needed); frames around a
// plant blend from the original positions to the locked ones with a smoothstep, and
// each frame's leg is re-solved by the analytic frame solver with only that leg's
// channels free and a prior to its original angles.
#include "retarget/foot.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include "core/error.h"
#include "retarget/frame_solver.h"

namespace mocap {

bool FootOptions::IsValid(std::string* e) const {
  if (!(height_m > 0)) return *e = "foot height threshold must be positive", false;
  if (!(speed_mps > 0)) return *e = "foot speed threshold must be positive", false;
  if (min_frames < 1) return *e = "min plant frames must be >= 1", false;
  if (blend_frames < 0) return *e = "blend frames must be >= 0", false;
  if (!(pose_weight >= 0)) return *e = "pose weight must be >= 0", false;
  if (!(std::abs(floor_z) < 1e3)) return *e = "the floor height must be a finite number of metres (under 1000)", false;
  return true;
}

namespace {
bool EndsWithFoot(const std::string& n) {
  if (n.size() < 4) return false;
  std::string t = n.substr(n.size() - 4);
  for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return t == "foot";
}
double Smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}
}  // namespace

FootContactPoints FindFootContacts(const Skeleton& s, const FootOptions& o) {
  FootContactPoints c;
  if (o.feet.empty()) {
    for (int j = 0; j < s.num_joints(); ++j) {
      if (s.joints[j].end_site || !EndsWithFoot(s.joints[j].name)) continue;
      const auto kids = s.Children(j);
      if (!kids.empty()) c.feet.push_back({j, kids[0]});
    }
  } else {
    for (const auto& [f, t] : o.feet) {
      int fj = s.Find(f), tj = -1;
      for (int j = 0; j < s.num_joints(); ++j)
        if (s.joints[j].name == t) tj = j;
      if (fj < 0 || tj < 0) throw Error("feet: no joint '" + (fj < 0 ? f : t) + "' in the skeleton");
      c.feet.push_back({fj, tj});
    }
  }
  if (c.feet.empty()) throw Error("feet: the skeleton has no joint named *Foot with a child (name the feet)");
  std::vector<double> zero(s.num_channels(), 0.0);
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(zero.data(), &T);
  double lowest = 1e300;
  for (const auto& [f, t] : c.feet) lowest = std::min({lowest, T[f].translation().z(), T[t].translation().z()});
  for (const auto& [f, t] : c.feet)
    c.clearance.push_back({T[f].translation().z() - lowest, T[t].translation().z() - lowest});
  return c;
}

namespace {
// World positions of every foot's two contact points, per frame.
std::vector<std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>> ContactTracks(
    const Skeleton& s, const Motion& m, const FootContactPoints& c) {
  std::vector<std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>> out(
      c.feet.size(), std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>(m.num_frames));
  std::vector<Eigen::Isometry3d> T;
  for (int f = 0; f < m.num_frames; ++f) {
    s.ForwardKinematics(m.frame(f), &T);
    for (size_t k = 0; k < c.feet.size(); ++k)
      out[k][f] = {T[c.feet[k].first].translation(), T[c.feet[k].second].translation()};
  }
  return out;
}
double HSpeed(const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& tr, int f, double fps, bool toe) {
  const int a = std::max(0, f - 1), b = std::min(static_cast<int>(tr.size()) - 1, f + 1);
  if (a == b) return 0;
  const Eigen::Vector3d d = toe ? tr[b].second - tr[a].second : tr[b].first - tr[a].first;
  return d.head<2>().norm() * fps / (b - a);
}
}  // namespace

std::vector<FootPlant> DetectFootPlants(const Skeleton& s, const Motion& m, const FootOptions& o) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("feet: " + err);
  const FootContactPoints c = FindFootContacts(s, o);
  const auto tracks = ContactTracks(s, m, c);
  const double fps = 1.0 / m.frame_time;
  std::vector<FootPlant> plants;
  for (size_t k = 0; k < c.feet.size(); ++k) {
    std::vector<char> down(m.num_frames, 0);
    for (int f = 0; f < m.num_frames; ++f) {
      const auto& [heel, toe] = tracks[k][f];
      // The foot is down when either point is low and that point is slow.
      const bool heel_down = heel.z() - o.floor_z - c.clearance[k].first < o.height_m &&
                             HSpeed(tracks[k], f, fps, false) < o.speed_mps;
      const bool toe_down = toe.z() - o.floor_z - c.clearance[k].second < o.height_m &&
                            HSpeed(tracks[k], f, fps, true) < o.speed_mps;
      down[f] = heel_down || toe_down;
    }
    // Close gaps of a frame or two, then keep runs of at least min_frames.
    for (int f = 1; f + 2 < m.num_frames; ++f)
      if (!down[f] && down[f - 1] && (down[f + 1] || down[f + 2])) down[f] = 1;
    for (int f = 0; f < m.num_frames;) {
      if (!down[f]) {
        ++f;
        continue;
      }
      int e = f;
      while (e < m.num_frames && down[e]) ++e;
      if (e - f >= o.min_frames) plants.push_back({static_cast<int>(k), f, e});
      f = e;
    }
  }
  std::sort(plants.begin(), plants.end(), [](const FootPlant& a, const FootPlant& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.foot < b.foot;
  });
  return plants;
}

FootSkate MeasureFootSkate(const Skeleton& s, const Motion& m, const std::vector<FootPlant>& plants,
                           const FootOptions& o) {
  const FootContactPoints c = FindFootContacts(s, o);
  const auto tracks = ContactTracks(s, m, c);
  const double fps = 1.0 / m.frame_time;
  FootSkate r;
  double speed = 0, slide = 0;
  long n = 0;
  for (const FootPlant& p : plants) {
    double travel = 0;
    for (int pt = 0; pt < 2; ++pt) {
      Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
      for (int f = p.begin; f < p.end; ++f) {
        const Eigen::Vector3d q = pt ? tracks[p.foot][f].second : tracks[p.foot][f].first;
        lo = lo.cwiseMin(q.head<2>());
        hi = hi.cwiseMax(q.head<2>());
        if (f + 1 < p.end) {
          const Eigen::Vector3d q1 = pt ? tracks[p.foot][f + 1].second : tracks[p.foot][f + 1].first;
          speed += (q1 - q).head<2>().norm() * fps;
          ++n;
        }
      }
      travel = std::max(travel, (hi - lo).norm());
    }
    r.max_slide_m = std::max(r.max_slide_m, travel);
    slide += travel;
  }
  r.mean_speed_mps = n ? speed / n : 0;
  r.mean_slide_m = plants.empty() ? 0 : slide / plants.size();
  r.lowest_m = 1e300;
  for (int f = 0; f < m.num_frames; ++f) {
    bool below = false;
    for (size_t k = 0; k < c.feet.size(); ++k) {
      const double a = tracks[k][f].first.z() - o.floor_z - c.clearance[k].first;
      const double b = tracks[k][f].second.z() - o.floor_z - c.clearance[k].second;
      r.lowest_m = std::min({r.lowest_m, a, b});
      below = below || a < -1e-6 || b < -1e-6;
    }
    r.frames_below_floor += below;
  }
  if (m.num_frames == 0) r.lowest_m = 0;
  return r;
}

Motion LockFeet(const Skeleton& s, const Motion& in, const FootOptions& o, FootLockSummary* summary,
                std::vector<FootPlant> plants) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("feet: " + err);
  if (in.num_channels != s.num_channels()) throw Error("feet: the motion's channels do not match the skeleton");
  if (plants.empty()) plants = DetectFootPlants(s, in, o);
  const FootContactPoints c = FindFootContacts(s, o);
  const auto tracks = ContactTracks(s, in, c);
  const int F = in.num_frames, K = static_cast<int>(c.feet.size());
  FootLockSummary sum;
  sum.plants = static_cast<int>(plants.size());
  sum.before = MeasureFootSkate(s, in, plants, o);

  // Per foot and frame: the lock weight and the locked positions.
  std::vector<std::vector<double>> w(K, std::vector<double>(F, 0.0));
  std::vector<std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>> lock(
      K, std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>(F));
  for (const FootPlant& p : plants) {
    Eigen::Vector3d heel = Eigen::Vector3d::Zero(), toe = Eigen::Vector3d::Zero();
    for (int f = p.begin; f < p.end; ++f) heel += tracks[p.foot][f].first, toe += tracks[p.foot][f].second;
    heel /= (p.end - p.begin);
    toe /= (p.end - p.begin);
    heel.z() = std::max(heel.z(), o.floor_z + c.clearance[p.foot].first);
    toe.z() = std::max(toe.z(), o.floor_z + c.clearance[p.foot].second);
    const int b0 = std::max(0, p.begin - o.blend_frames), e1 = std::min(F, p.end + o.blend_frames);
    for (int f = b0; f < e1; ++f) {
      double wf = 1.0;
      if (f < p.begin) wf = Smoothstep(double(f - b0 + 1) / (p.begin - b0 + 1));
      if (f >= p.end) wf = Smoothstep(double(e1 - f) / (e1 - p.end + 1));
      if (wf > w[p.foot][f]) {
        w[p.foot][f] = wf;
        lock[p.foot][f] = {heel, toe};
      }
    }
  }

  const KinematicModel model(s);
  FrameSolver solver(model);
  FrameSolveOptions fo;
  fo.robust_scale = 0;
  fo.prior_weight = o.pose_weight;
  // Each foot's leg: the channels of the joints from the foot up to the root's child.
  std::vector<std::vector<char>> leg(K, std::vector<char>(s.num_channels(), 0));
  for (int k = 0; k < K; ++k)
    for (int j : model.ChainJoints(c.feet[k].first))
      if (s.joints[j].parent >= 0)
        for (size_t ch = 0; ch < s.joints[j].channels.size(); ++ch)
          if (IsRotation(s.joints[j].channels[ch])) leg[k][s.joints[j].first_channel + ch] = 1;
  int root_z = -1;
  for (size_t ch = 0; ch < s.joints[0].channels.size(); ++ch)
    if (s.joints[0].channels[ch] == Channel::kZpos) root_z = s.joints[0].first_channel + static_cast<int>(ch);

  Motion out = in;
  std::vector<PointTarget> t;
  for (int f = 0; f < F; ++f) {
    double* x = out.frame(f);
    bool changed = false;
    for (int k = 0; k < K; ++k) {
      const auto& [heel0, toe0] = tracks[k][f];
      Eigen::Vector3d heel = heel0, toe = toe0;
      if (w[k][f] > 0) {
        heel = (1 - w[k][f]) * heel0 + w[k][f] * lock[k][f].first;
        toe = (1 - w[k][f]) * toe0 + w[k][f] * lock[k][f].second;
      }
      heel.z() = std::max(heel.z(), o.floor_z + c.clearance[k].first);
      toe.z() = std::max(toe.z(), o.floor_z + c.clearance[k].second);
      if ((heel - heel0).norm() < 1e-7 && (toe - toe0).norm() < 1e-7) continue;
      t = {{{c.feet[k].first, Eigen::Vector3d::Zero()}, heel, 1.0},
           {{c.feet[k].second, Eigen::Vector3d::Zero()}, toe, 1.0}};
      solver.SetFreeChannels(leg[k]);
      std::vector<double> prior(in.frame(f), in.frame(f) + s.num_channels());
      solver.Solve(t, prior.data(), fo, x);
      changed = true;
    }
    sum.frames_adjusted += changed;
    // A leg that cannot reach down far enough: lift the whole body by what is missing.
    if (root_z >= 0) {
      std::vector<Eigen::Isometry3d> T;
      s.ForwardKinematics(x, &T);
      double deficit = 0;
      for (int k = 0; k < K; ++k) {
        deficit = std::max(deficit, o.floor_z + c.clearance[k].first - T[c.feet[k].first].translation().z());
        deficit = std::max(deficit, o.floor_z + c.clearance[k].second - T[c.feet[k].second].translation().z());
      }
      if (deficit > 0) {
        x[root_z] += deficit;
        ++sum.root_raised;
      }
    }
  }
  sum.after = MeasureFootSkate(s, out, plants, o);
  if (summary) *summary = sum;
  return out;
}

}  // namespace mocap
