// Root alignment on the floor, eased slerp blends, time-aligned windows, window similarity.
#include "retarget/edit_blend.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "retarget/edit_resample.h"

namespace mocap::edit {

RootChannels FindRoot(const Skeleton& skel) {
  RootChannels r;
  if (skel.num_joints() == 0) throw Error("motion editing: the skeleton has no joints");
  const Joint& J = skel.joints[0];
  for (size_t c = 0; c < J.channels.size(); ++c)
    if (!IsRotation(J.channels[c])) r.pos[ChannelAxis(J.channels[c])] = J.first_channel + static_cast<int>(c);
  const ChannelLayout L = LayoutOf(skel);
  if (r.pos[0] < 0 || r.pos[1] < 0 || r.pos[2] < 0 || L.root_rotation < 0 ||
      L.rotations[L.root_rotation].joint != 0)
    throw Error("motion editing: the root joint " + J.name +
                " needs three position channels and three rotation channels");
  r.rot = L.rotations[L.root_rotation];
  r.offset = J.offset;
  return r;
}

Eigen::Vector3d FloorTransform::Apply(const Eigen::Vector3d& p) const {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * p.x() - s * p.y() + shift.x(), s * p.x() + c * p.y() + shift.y(), p.z()};
}

FloorTransform FloorTransform::Then(const FloorTransform& o) const {
  FloorTransform r;
  r.yaw = yaw + o.yaw;
  const Eigen::Vector3d s = o.Apply(Eigen::Vector3d(shift.x(), shift.y(), 0));
  r.shift = s.head<2>();
  return r;
}

FloorTransform FloorTransform::Inverse() const {
  FloorTransform r;
  r.yaw = -yaw;
  const double c = std::cos(yaw), s = std::sin(yaw);
  r.shift = -Eigen::Vector2d(c * shift.x() + s * shift.y(), -s * shift.x() + c * shift.y());
  return r;
}

Eigen::Vector3d RootPosition(const RootChannels& r, const double* f) {
  return r.offset + Eigen::Vector3d(f[r.pos[0]], f[r.pos[1]], f[r.pos[2]]);
}

void TransformRoot(const RootChannels& r, const FloorTransform& T, Motion* m, int first, int last) {
  const Eigen::Quaterniond Rz = YawRotation(T.yaw);
  std::vector<double> prev(m->num_channels);
  for (int f = first; f < last; ++f) {
    double* v = m->frame(f);
    const Eigen::Vector3d p = T.Apply(RootPosition(r, v)) - r.offset;
    const Eigen::Quaterniond q = Rz * JointQuat(r.rot, v);
    // Continuity from the previous moved frame (the first stays nearest its own values).
    const std::vector<double> own(v, v + m->num_channels);
    SetJointQuat(r.rot, q, f == first ? own.data() : prev.data(), v);
    for (int a = 0; a < 3; ++a) v[r.pos[a]] = p[a];
    prev.assign(v, v + m->num_channels);
  }
}

FloorTransform AlignRoots(const RootChannels& r, const double* a, const double* b) {
  FloorTransform T;
  T.yaw = YawOf(JointQuat(r.rot, a) * JointQuat(r.rot, b).conjugate());
  const Eigen::Vector3d pb = FloorTransform{T.yaw, Eigen::Vector2d::Zero()}.Apply(RootPosition(r, b));
  T.shift = (RootPosition(r, a) - pb).head<2>();
  return T;
}

double Ease(const std::string& curve, double u) {
  u = std::clamp(u, 0.0, 1.0);
  return curve == "linear" ? u : u * u * (3 - 2 * u);
}

bool BlendOptions::IsValid(std::string* e) const {
  if (window < 1 || window > 1000000) return *e = "the blend window must be >= 1 frame", false;
  if (ease != "smooth" && ease != "linear") return *e = "ease must be smooth or linear", false;
  return true;
}

namespace {

double QuatAngle(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  const Eigen::Quaterniond d = a.conjugate() * b;
  return 2.0 * std::atan2(d.vec().norm(), std::abs(d.w()));
}

// World joint positions of one frame.
std::vector<Eigen::Vector3d> JointPositions(const Skeleton& skel, const double* v) {
  std::vector<Eigen::Isometry3d> T;
  skel.ForwardKinematics(v, &T);
  std::vector<Eigen::Vector3d> p(T.size());
  for (size_t j = 0; j < T.size(); ++j) p[j] = T[j].translation();
  return p;
}

}  // namespace

BlendSimilarity WindowSimilarity(const Skeleton& skel, const Motion& a, int a0, const Motion& b,
                                 int b0, int len, bool align_root) {
  if (a0 < 0 || b0 < 0 || len < 1 || a0 + len > a.num_frames || b0 + len > b.num_frames ||
      a.num_channels != b.num_channels)
    throw Error("blend: the similarity window lies outside a clip, or the clips differ in channels");
  const ChannelLayout L = LayoutOf(skel);
  const RootChannels root = FindRoot(skel);
  Motion bw;
  bw.frame_time = b.frame_time;
  bw.Resize(len, b.num_channels);
  std::copy(b.frame(b0), b.frame(b0) + size_t(len) * b.num_channels, bw.values.begin());
  if (align_root) TransformRoot(root, AlignRoots(root, a.frame(a0), bw.frame(0)), &bw, 0, len);
  BlendSimilarity s;
  for (int d = 0; d < len; ++d) {
    const double* fa = a.frame(a0 + d);
    const double* fb = bw.frame(d);
    for (size_t c = 0; c < L.scalars.size(); ++c) {
      const int k = L.scalars[c];
      if (L.scalar_is_angle[c]) s.rotation_sum += std::abs(UnwrapNear(fb[k], fa[k]) - fa[k]);
      else s.position_sum += std::abs(fb[k] - fa[k]);
    }
    for (const RotationJoint& r : L.rotations) s.rotation_sum += QuatAngle(JointQuat(r, fa), JointQuat(r, fb));
  }
  s.sum = s.rotation_sum + s.position_sum;
  const size_t joints = L.rotations.size() + std::count(L.scalar_is_angle.begin(), L.scalar_is_angle.end(), 1);
  s.mean_rotation_deg = joints ? Rad2Deg(s.rotation_sum / (double(joints) * len)) : 0.0;
  return s;
}

Motion BlendMotions(const Skeleton& skel, const Motion& a, const Motion& b, const BlendOptions& opt,
                    BlendSummary* summary) {
  std::string err;
  if (!opt.IsValid(&err)) throw Error("blend: " + err);
  if (a.num_channels != b.num_channels || a.num_channels != skel.num_channels())
    throw Error("blend: the two clips must share one skeleton");
  const int W = opt.window;
  if (W > a.num_frames || W > b.num_frames)
    throw Error("blend: a window of " + std::to_string(W) + " frames is longer than a clip (" +
                std::to_string(a.num_frames) + " and " + std::to_string(b.num_frames) + " frames)");
  const RootChannels root = FindRoot(skel);
  const ChannelLayout L = LayoutOf(skel);
  const int a0 = a.num_frames - W;
  Motion bm = b;
  FloorTransform T;
  if (opt.align_root) {
    T = AlignRoots(root, a.frame(a0), b.frame(0));
    TransformRoot(root, T, &bm, 0, bm.num_frames);
  }

  // Correspondence of the window's frames: the diagonal, or a time-warping path.
  std::vector<std::pair<double, double>> match(W);
  int path_len = 0;
  if (opt.time_align && W > 1) {
    std::vector<std::vector<Eigen::Vector3d>> pa(W), pb(W);
    for (int i = 0; i < W; ++i) {
      pa[i] = JointPositions(skel, a.frame(a0 + i));
      pb[i] = JointPositions(skel, bm.frame(i));
    }
    const double inf = std::numeric_limits<double>::infinity();
    Eigen::MatrixXd C(W, W), D = Eigen::MatrixXd::Constant(W, W, inf);
    for (int i = 0; i < W; ++i)
      for (int j = 0; j < W; ++j) {
        double s = 0;
        for (size_t k = 0; k < pa[i].size(); ++k) s += (pa[i][k] - pb[j][k]).squaredNorm();
        C(i, j) = s;
      }
    for (int i = 0; i < W; ++i)
      for (int j = 0; j < W; ++j) {
        double best = (i == 0 && j == 0) ? 0.0 : inf;
        if (i > 0) best = std::min(best, D(i - 1, j));
        if (j > 0) best = std::min(best, D(i, j - 1));
        if (i > 0 && j > 0) best = std::min(best, D(i - 1, j - 1));
        D(i, j) = best + C(i, j);
      }
    std::vector<std::pair<int, int>> path{{W - 1, W - 1}};
    int i = W - 1, j = W - 1;
    while (i > 0 || j > 0) {
      double best = inf;
      int bi = i, bj = j;
      if (i > 0 && j > 0 && D(i - 1, j - 1) <= best) best = D(i - 1, j - 1), bi = i - 1, bj = j - 1;
      if (i > 0 && D(i - 1, j) < best) best = D(i - 1, j), bi = i - 1, bj = j;
      if (j > 0 && D(i, j - 1) < best) best = D(i, j - 1), bi = i, bj = j - 1;
      i = bi;
      j = bj;
      path.push_back({i, j});
    }
    std::reverse(path.begin(), path.end());
    path_len = static_cast<int>(path.size());
    // W frames spread evenly along the path.
    for (int d = 0; d < W; ++d) {
      const double s = double(d) * (path_len - 1) / (W - 1);
      const int k = std::min(static_cast<int>(s), path_len - 2);
      const double t = s - k;
      match[d] = {(1 - t) * path[k].first + t * path[k + 1].first,
                  (1 - t) * path[k].second + t * path[k + 1].second};
    }
  } else {
    for (int d = 0; d < W; ++d) match[d] = {double(d), double(d)};
  }

  Motion out;
  out.frame_time = a.frame_time;
  out.Resize(a.num_frames + b.num_frames - W, a.num_channels);
  std::copy(a.values.begin(), a.values.begin() + size_t(a0) * a.num_channels, out.values.begin());
  const MotionSampler sa(skel, a, false), sb(skel, bm, false);
  std::vector<double> fa(a.num_channels), fb(a.num_channels);
  // The root's heading is blended as an angle followed through the window in each clip
  // (unwrapped frame to frame), its tilt by slerp: two clips turning at different rates
  // can drift apart by more than half a turn over the window, where a slerp of the whole
  // rotation would jump to the other way round in one frame.
  double yaw_a = 0, yaw_b = 0;
  for (int d = 0; d < W; ++d) {
    sa.Sample(a0 + match[d].first, nullptr, fa.data());
    sb.Sample(match[d].second, nullptr, fb.data());
    const Eigen::Quaterniond ra = JointQuat(root.rot, fa.data()), rb = JointQuat(root.rot, fb.data());
    yaw_a = d == 0 ? YawOf(ra) : UnwrapNear(YawOf(ra), yaw_a);
    yaw_b = UnwrapNear(YawOf(rb), d == 0 ? yaw_a : yaw_b);
    const double w = Ease(opt.ease, (d + 1.0) / (W + 1.0));
    double* v = out.frame(a0 + d);
    std::copy(fa.begin(), fa.end(), v);
    for (size_t c = 0; c < L.scalars.size(); ++c) {
      const int k = L.scalars[c];
      const double vb = L.scalar_is_angle[c] ? UnwrapNear(fb[k], fa[k]) : fb[k];
      v[k] = (1 - w) * fa[k] + w * vb;
    }
    const double* near = a0 + d > 0 ? out.frame(a0 + d - 1) : fa.data();
    for (const RotationJoint& r : L.rotations) {
      if (r.joint == root.rot.joint) {
        const double yaw = (1 - w) * yaw_a + w * yaw_b;
        const Eigen::Quaterniond tilt = Slerp(YawRotation(-yaw_a) * ra, YawRotation(-yaw_b) * rb, w);
        SetJointQuat(r, (YawRotation(yaw) * tilt).normalized(), near, v);
        continue;
      }
      SetJointQuat(r, Slerp(JointQuat(r, fa.data()), JointQuat(r, fb.data()), w), near, v);
    }
  }
  std::copy(bm.values.begin() + size_t(W) * bm.num_channels, bm.values.end(),
            out.values.begin() + size_t(a.num_frames) * a.num_channels);
  UnrollEuler(skel, &out);  // the second clip's angles continue the blended window's
  if (summary) {
    summary->window = W;
    summary->frames_out = out.num_frames;
    summary->moved = T;
    summary->similarity = WindowSimilarity(skel, a, a0, b, 0, W, opt.align_root);
    summary->warp_path_length = path_len;
  }
  return out;
}

}  // namespace mocap::edit
