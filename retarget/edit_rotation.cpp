// Quaternion utilities, channel layout, unrolled rotation signals and Euler unrolling.
#include "retarget/edit_rotation.h"

#include <cmath>

namespace mocap::edit {

Eigen::Vector3d QuatLog(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0) q.coeffs() = -q.coeffs();  // q and -q: take the short way
  const double n = q.vec().norm();
  if (n < 1e-12) return 2.0 / q.w() * q.vec();  // first order; exact at the identity
  return (2.0 * std::atan2(n, q.w()) / n) * q.vec();
}

Eigen::Quaterniond QuatExp(const Eigen::Vector3d& v) {
  const double th = v.norm();
  // sin(th/2)/th by its series near 0, where the quotient loses precision.
  const double s = th < 1e-6 ? 0.5 - th * th / 48.0 : std::sin(0.5 * th) / th;
  return Eigen::Quaterniond(std::cos(0.5 * th), s * v.x(), s * v.y(), s * v.z());
}

Eigen::Quaterniond Slerp(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b, double t) {
  Eigen::Quaterniond d = a.conjugate() * b;
  return a * QuatExp(t * QuatLog(d));
}

double YawOf(const Eigen::Quaterniond& q) {
  const double w = q.w(), z = q.z();
  if (std::abs(w) < 1e-15 && std::abs(z) < 1e-15) return 0.0;  // a pure half-turn swing
  double yaw = 2.0 * std::atan2(z, w);
  if (yaw > kPi) yaw -= 2 * kPi;
  if (yaw < -kPi) yaw += 2 * kPi;
  return yaw;
}

Eigen::Quaterniond YawRotation(double yaw) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
}

double UnwrapNear(double x, double ref) {
  return x - 2 * kPi * std::round((x - ref) / (2 * kPi));
}

ChannelLayout LayoutOf(const Skeleton& skel) {
  ChannelLayout L;
  for (int j = 0; j < skel.num_joints(); ++j) {
    const Joint& J = skel.joints[j];
    std::vector<int> rot;
    for (size_t c = 0; c < J.channels.size(); ++c) {
      const int k = J.first_channel + static_cast<int>(c);
      if (IsRotation(J.channels[c])) {
        rot.push_back(static_cast<int>(c));
      } else {
        L.scalars.push_back(k);
        L.scalar_is_angle.push_back(0);
      }
    }
    EulerOrder order;
    if (rot.size() == 3 &&
        EulerOrderFromAxes(ChannelAxis(J.channels[rot[0]]), ChannelAxis(J.channels[rot[1]]),
                           ChannelAxis(J.channels[rot[2]]), &order)) {
      RotationJoint r;
      r.joint = j;
      r.order = order;
      for (int t = 0; t < 3; ++t) r.channel[t] = J.first_channel + rot[t];
      if (J.parent < 0 && L.root_rotation < 0) L.root_rotation = static_cast<int>(L.rotations.size());
      L.rotations.push_back(r);
    } else {
      for (int c : rot) {
        L.scalars.push_back(J.first_channel + c);
        L.scalar_is_angle.push_back(1);
      }
    }
  }
  return L;
}

Eigen::Quaterniond JointQuat(const RotationJoint& r, const double* frame) {
  const double e[3] = {frame[r.channel[0]], frame[r.channel[1]], frame[r.channel[2]]};
  return Eigen::Quaterniond(EulerToMatrix(e, r.order));
}

void SetJointQuat(const RotationJoint& r, const Eigen::Quaterniond& q, const double* near,
                  double* frame) {
  const Eigen::Vector3d n(near[r.channel[0]], near[r.channel[1]], near[r.channel[2]]);
  const Eigen::Vector3d e = MatrixToEulerNear(q.normalized().toRotationMatrix(), r.order, n);
  for (int t = 0; t < 3; ++t) frame[r.channel[t]] = e[t];
}

MotionSignals ToSignals(const Skeleton& skel, const Motion& m) {
  MotionSignals s;
  s.layout = LayoutOf(skel);
  s.frames = m.num_frames;
  const int ns = static_cast<int>(s.layout.scalars.size());
  const int nr = static_cast<int>(s.layout.rotations.size());
  s.x.resize(m.num_frames, s.layout.num_signals());
  s.q.resize(size_t(m.num_frames) * nr);
  for (int f = 0; f < m.num_frames; ++f) {
    const double* v = m.frame(f);
    for (int c = 0; c < ns; ++c) {
      const double x = v[s.layout.scalars[c]];
      s.x(f, c) = (f > 0 && s.layout.scalar_is_angle[c]) ? UnwrapNear(x, s.x(f - 1, c)) : x;
    }
    for (int r = 0; r < nr; ++r) {
      s.q[size_t(f) * nr + r] = JointQuat(s.layout.rotations[r], v);
      const int col = ns + 3 * r;
      if (f == 0) {
        s.x.block<1, 3>(0, col).setZero();
      } else {
        const Eigen::Vector3d w =
            QuatLog(s.q[size_t(f - 1) * nr + r].conjugate() * s.q[size_t(f) * nr + r]);
        s.x.block<1, 3>(f, col) = s.x.block<1, 3>(f - 1, col) + w.transpose();
      }
    }
  }
  return s;
}

Motion FromSignals(const MotionSignals& s, const Eigen::MatrixXd& x, const Motion& like) {
  Motion out = like;
  const int ns = static_cast<int>(s.layout.scalars.size());
  const int nr = static_cast<int>(s.layout.rotations.size());
  for (int f = 0; f < s.frames; ++f) {
    double* v = out.frame(f);
    // The input frame's own Euler solution (an edit keeps the clip's representation);
    // wraps are removed afterwards.
    const double* near = like.frame(f);
    for (int c = 0; c < ns; ++c) v[s.layout.scalars[c]] = x(f, c);
    for (int r = 0; r < nr; ++r) {
      const int col = ns + 3 * r;
      const Eigen::Vector3d d = (x.block<1, 3>(f, col) - s.x.block<1, 3>(f, col)).transpose();
      const Eigen::Quaterniond q = s.quat(f, r) * QuatExp(d);
      SetJointQuat(s.layout.rotations[r], q, near, v);
    }
  }
  UnrollEulerLayout(s.layout, &out);
  return out;
}

UnrollSummary UnrollEuler(const Skeleton& skel, Motion* m) { return UnrollEulerLayout(LayoutOf(skel), m); }

UnrollSummary UnrollEulerLayout(const ChannelLayout& L, Motion* m) {
  UnrollSummary sum;
  for (int f = 1; f < m->num_frames; ++f) {
    const double* p = m->frame(f - 1);
    double* v = m->frame(f);
    for (size_t c = 0; c < L.scalars.size(); ++c) {
      if (!L.scalar_is_angle[c]) continue;
      const int k = L.scalars[c];
      const double u = UnwrapNear(v[k], p[k]);
      if (std::abs(u - v[k]) > 1e-9) {
        sum.largest_jump_removed = std::max(sum.largest_jump_removed, std::abs(v[k] - p[k]));
        ++sum.values_changed;
        v[k] = u;
      }
    }
    for (const RotationJoint& r : L.rotations) {
      double e[3];
      for (int t = 0; t < 3; ++t) e[t] = v[r.channel[t]];
      const Eigen::Vector3d n(p[r.channel[0]], p[r.channel[1]], p[r.channel[2]]);
      // Each angle shifted by 2 pi to the previous frame's; the other Euler solution
      // (a + pi, pi - b, c + pi) only when the decomposition itself flipped (a jump over
      // 90 deg that the other solution halves), so a clip keeps its own representation.
      Eigen::Vector3d u(UnwrapNear(e[0], n[0]), UnwrapNear(e[1], n[1]), UnwrapNear(e[2], n[2]));
      const Eigen::Vector3d alt(UnwrapNear(e[0] + kPi, n[0]), UnwrapNear(kPi - e[1], n[1]),
                                UnwrapNear(e[2] + kPi, n[2]));
      const double ju = (u - n).cwiseAbs().maxCoeff(), ja = (alt - n).cwiseAbs().maxCoeff();
      if (ju > 0.5 * kPi && ja < 0.5 * ju) u = alt;
      // Only rewrite when the choice differs: values already continuous stay bit-exact.
      if ((u - Eigen::Vector3d(e[0], e[1], e[2])).cwiseAbs().maxCoeff() > 1e-9) {
        for (int t = 0; t < 3; ++t) {
          sum.largest_jump_removed = std::max(sum.largest_jump_removed, std::abs(e[t] - n[t]));
          v[r.channel[t]] = u[t];
        }
        ++sum.values_changed;
      }
    }
  }
  return sum;
}

}  // namespace mocap::edit
