// Procedural performances. The walk is a sinusoidal gait with the pelvis height set so
// that the soles stay on (never below) the floor, smoothly; the range of motion
// holds a T-pose and then moves each joint through its range, one axis at a time.
#include "data-synth/performer.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "core/error.h"

namespace mocap::synth {

namespace {

struct Pose {
  const Skeleton& s;
  double* v;
  void Set(const std::string& joint, Channel c, double value) {
    const int j = s.Find(joint);
    const Joint& J = s.joints[j];
    for (size_t k = 0; k < J.channels.size(); ++k)
      if (J.channels[k] == c) {
        v[J.first_channel + k] = value;
        return;
      }
  }
  double Get(const std::string& joint, Channel c) const {
    const Joint& J = s.joints[s.Find(joint)];
    for (size_t k = 0; k < J.channels.size(); ++k)
      if (J.channels[k] == c) return v[J.first_channel + k];
    return 0;
  }
};

double Smooth(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

// Lowest sole point of either foot, world z.
double LowestSole(const Skeleton& s, const double* v) {
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(v, &T);
  double lo = 1e9;
  for (const char* f : {"LeftFoot", "RightFoot"}) {
    const Eigen::Isometry3d& F = T[s.Find(f)];
    for (const Eigen::Vector3d& p : {Eigen::Vector3d(-0.05, 0, -0.08), Eigen::Vector3d(0.17, 0, -0.08),
                                     Eigen::Vector3d(0.12, 0.04, -0.08), Eigen::Vector3d(0.12, -0.04, -0.08)})
      lo = std::min(lo, (F * p).z());
  }
  return lo;
}

void WalkPose(Pose& P, double phase, double w, double amp_scale) {
  const double a = w * amp_scale;
  for (int side = 0; side < 2; ++side) {
    const std::string p = side == 0 ? "Left" : "Right";
    const double ph = phase + (side == 0 ? 0.0 : kPi);
    const double sy = side == 0 ? 1.0 : -1.0;
    // Hip flexion brings the thigh forward: a negative rotation about +Y.
    P.Set(p + "UpLeg", Channel::kYrot, a * (-0.42 * std::sin(ph) - 0.05));
    P.Set(p + "UpLeg", Channel::kXrot, a * sy * 0.04 * std::sin(ph));
    const double knee = std::pow(std::max(0.0, std::sin(ph + 1.1)), 1.6);
    P.Set(p + "Leg", Channel::kYrot, a * (0.08 + 0.95 * knee));
    P.Set(p + "Foot", Channel::kYrot, a * (0.18 * std::sin(ph - 0.6) - 0.05));
    // Arms hang from the T-pose and swing against the legs.
    P.Set(p + "Arm", Channel::kXrot, w * (-sy) * 1.25);
    P.Set(p + "Arm", Channel::kZrot, a * 0.32 * std::sin(ph));
    P.Set(p + "ForeArm", Channel::kZrot, w * (-sy) * (0.35 + 0.15 * a * std::sin(ph + 0.5)));
    P.Set(p + "Hand", Channel::kZrot, w * (-sy) * 0.1);
  }
  P.Set("Spine", Channel::kZrot, a * 0.06 * std::sin(phase));
  P.Set("Spine", Channel::kYrot, w * 0.05);
  P.Set("Neck", Channel::kYrot, w * -0.05);
  P.Set("Neck", Channel::kZrot, a * -0.04 * std::sin(phase));
}

struct RomStep {
  const char* joint;
  Channel ch;
  double amp;  // radians, the far end of the motion (it swings 0 -> amp -> 0)
};

const std::vector<RomStep>& RomSteps() {
  static const std::vector<RomStep> steps = {
      {"Hips", Channel::kZrot, 0.8},       {"Hips", Channel::kYrot, 0.3},
      {"Hips", Channel::kXrot, 0.2},       {"Spine", Channel::kYrot, 0.5},
      {"Spine", Channel::kXrot, 0.3},      {"Spine", Channel::kZrot, 0.5},
      {"Neck", Channel::kYrot, 0.5},       {"Neck", Channel::kXrot, 0.4},
      {"Neck", Channel::kZrot, 0.8},       {"LeftUpLeg", Channel::kYrot, -1.0},
      {"LeftUpLeg", Channel::kXrot, 0.5},  {"LeftUpLeg", Channel::kZrot, 0.5},
      {"LeftLeg", Channel::kYrot, 1.4},    {"LeftFoot", Channel::kYrot, -0.4},
      {"LeftFoot", Channel::kXrot, 0.3},   {"RightUpLeg", Channel::kYrot, -1.0},
      {"RightUpLeg", Channel::kXrot, -0.5}, {"RightUpLeg", Channel::kZrot, -0.5},
      {"RightLeg", Channel::kYrot, 1.4},   {"RightFoot", Channel::kYrot, -0.4},
      {"RightFoot", Channel::kXrot, -0.3}, {"LeftArm", Channel::kXrot, -1.2},
      {"LeftArm", Channel::kZrot, -0.9},   {"LeftArm", Channel::kYrot, 0.9},
      {"LeftForeArm", Channel::kZrot, -1.8}, {"LeftForeArm", Channel::kYrot, 1.0},
      {"LeftHand", Channel::kZrot, 0.8},   {"LeftHand", Channel::kZrot, -0.8},
      {"LeftHand", Channel::kXrot, 0.6},   {"LeftHand", Channel::kXrot, -0.6},
      {"RightArm", Channel::kXrot, 1.2},   {"RightArm", Channel::kZrot, 0.9},
      {"RightArm", Channel::kYrot, -0.9},  {"RightForeArm", Channel::kZrot, 1.8},
      {"RightForeArm", Channel::kYrot, -1.0}, {"RightHand", Channel::kZrot, -0.8},
      {"RightHand", Channel::kZrot, 0.8},  {"RightHand", Channel::kXrot, -0.6},
      {"RightHand", Channel::kXrot, 0.6},
  };
  return steps;
}
constexpr double kRomStepSeconds = 1.2;

}  // namespace

bool PerformanceOptions::IsValid(std::string* e) const {
  if (kind != "walk" && kind != "rom") return *e = "performance must be walk or rom", false;
  if (!(fps > 0 && fps <= 10000)) return *e = "fps must be in (0, 10000]", false;
  if (!(seconds >= 0 && seconds <= 3600)) return *e = "seconds must be 0..3600", false;
  if (kind == "walk" && !(seconds > 0)) return *e = "a walk needs seconds > 0", false;
  if (!(tpose_seconds >= 0 && tpose_seconds <= 60)) return *e = "T-pose seconds must be 0..60", false;
  if (!(speed >= 0 && speed < 5)) return *e = "speed must be 0..5 m/s", false;
  if (!(path_radius > 0.2 && path_radius < 50)) return *e = "path radius must be 0.2..50 m", false;
  return true;
}

Motion MakePerformance(const Skeleton& s, const PerformanceOptions& o) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("performance: " + err);
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> u(-1, 1);
  const double amp_scale = 1.0 + 0.05 * u(rng);
  const double cadence = 0.9 * (1.0 + 0.03 * u(rng));  // strides per second
  const double start_angle = kPi * u(rng);
  double seconds = o.seconds;
  const auto& steps = RomSteps();
  if (o.kind == "rom" && seconds <= 0) seconds = o.tpose_seconds + steps.size() * kRomStepSeconds;
  const int frames = std::max(1, static_cast<int>(std::lround(seconds * o.fps)));
  Motion m;
  m.frame_time = 1.0 / o.fps;
  m.Resize(frames, s.num_channels());
  const double ground = BuiltinStandingRootHeight();
  double path = start_angle;  // angle along the circle
  std::vector<double> lift(frames);
  double phase = 0;
  for (int f = 0; f < frames; ++f) {
    const double t = f / o.fps;
    double* v = m.frame(f);
    Pose P{s, v};
    if (o.kind == "walk") {
      const double w = Smooth((t - o.tpose_seconds) / 0.6);
      WalkPose(P, phase, w, amp_scale);
      const Eigen::Vector2d xy = o.path_radius * Eigen::Vector2d(std::cos(path), std::sin(path));
      P.Set("Hips", Channel::kXpos, xy.x());
      P.Set("Hips", Channel::kYpos, xy.y());
      P.Set("Hips", Channel::kZrot, path + kPi / 2);
      P.Set("Hips", Channel::kXrot, w * 0.04 * std::sin(2 * phase));
      phase += 2 * kPi * cadence * w / o.fps;
      path += w * o.speed / o.path_radius / o.fps;
    } else {
      // A ROM stays near the T-pose so that every joint's motion is seen on its own.
      P.Set("Hips", Channel::kZrot, start_angle * 0.25);
      const double tr = t - o.tpose_seconds;
      if (tr > 0) {
        const int k = static_cast<int>(tr / kRomStepSeconds);
        if (k < static_cast<int>(steps.size())) {
          const double x = (tr - k * kRomStepSeconds) / kRomStepSeconds;
          const double base = P.Get(steps[k].joint, steps[k].ch);
          P.Set(steps[k].joint, steps[k].ch, base + steps[k].amp * std::sin(kPi * x) * std::sin(kPi * x));
        }
      }
    }
    P.Set("Hips", Channel::kZpos, ground);
    lift[f] = -LowestSole(s, v);
  }
  // Setting the pelvis so that the lowest sole point touches the floor makes its height
  // kink wherever the lowest point changes (heel to toe, foot to foot). Real motion is
  // smooth: smooth the height (Gaussian, sigma 3 frames at 120 fps) and raise the whole
  // take by the largest remaining penetration, so no foot goes below the floor.
  const double sigma = 3.0 * o.fps / 120.0;
  const int half = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> smooth(frames);
  for (int f = 0; f < frames; ++f) {
    double acc = 0, wsum = 0;
    for (int d = -half; d <= half; ++d) {
      const int g = std::clamp(f + d, 0, frames - 1);
      const double w = std::exp(-0.5 * d * d / (sigma * sigma));
      acc += w * lift[g];
      wsum += w;
    }
    smooth[f] = acc / wsum;
  }
  double deficit = 0;
  for (int f = 0; f < frames; ++f) deficit = std::max(deficit, lift[f] - smooth[f]);
  const int zc = s.joints[0].first_channel + 2;  // Hips Zposition
  for (int f = 0; f < frames; ++f) m.frame(f)[zc] = ground + smooth[f] + deficit;
  return m;
}

std::vector<Eigen::Vector3d> MarkerPositions(const Skeleton& s, const MarkerSet& ms,
                                             const double* v) {
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(v, &T);
  std::vector<Eigen::Vector3d> out;
  out.reserve(ms.markers.size());
  for (const MarkerDef& d : ms.markers) {
    const int j = s.Find(d.segment);
    out.push_back(j < 0 ? MissingPoint() : T[j] * d.offset_in_segment);
  }
  return out;
}

MarkerTrajectories MarkerTrajectoriesOf(const Skeleton& s, const MarkerSet& ms, const Motion& m) {
  MarkerTrajectories t;
  t.fps = 1.0 / m.frame_time;
  t.Resize(m.num_frames, ms.Labels());
  for (int f = 0; f < m.num_frames; ++f) {
    const auto p = MarkerPositions(s, ms, m.frame(f));
    for (size_t k = 0; k < p.size(); ++k) {
      t.at(f, static_cast<int>(k)) = p[k];
      t.residual[t.index(f, static_cast<int>(k))] = 0.0f;
    }
  }
  return t;
}

std::vector<WorldCapsule> CapsulesInWorld(const Skeleton& s, const std::vector<BodyCapsule>& caps,
                                          const double* v) {
  std::vector<Eigen::Isometry3d> T;
  s.ForwardKinematics(v, &T);
  std::vector<WorldCapsule> out;
  for (const BodyCapsule& c : caps) {
    const int j = s.Find(c.segment);
    if (j < 0) continue;
    out.push_back({T[j] * c.a_in_segment, T[j] * c.b_in_segment, c.radius});
  }
  return out;
}

}  // namespace mocap::synth
