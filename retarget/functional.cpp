// Functional joint centres and axes (see functional.h). All are linear least squares
// over every usable frame; the sphere fit adds a few Gauss-Newton steps on the
// geometric distance because the algebraic fit is biased on short arcs.
#include "retarget/functional.h"

#include <Eigen/Dense>
#include <cmath>

#include "reconstruct/label.h"

namespace mocap {

void ClusterFrames(const MarkerTrajectories& m, const std::vector<int>& cols,
                   std::vector<Eigen::Isometry3d>* frames, std::vector<char>* valid) {
  frames->assign(m.num_frames, Eigen::Isometry3d::Identity());
  valid->assign(m.num_frames, 0);
  std::vector<Eigen::Vector3d> ref;
  for (int f = 0; f < m.num_frames; ++f) {
    bool all = cols.size() >= 3;
    for (int c : cols) all = all && m.valid(f, c);
    if (!all) continue;
    std::vector<Eigen::Vector3d> cur;
    for (int c : cols) cur.push_back(m.at(f, c));
    if (ref.empty()) ref = cur;
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    FitRigid(ref, cur, &R, &t);
    (*frames)[f].linear() = R;
    (*frames)[f].translation() = t;
    (*valid)[f] = 1;
  }
}

namespace {
// Normal equations of the stacked system [R_p, -R_c] x = t_c - t_p.
void ScoreSystem(const std::vector<Eigen::Isometry3d>& P, const std::vector<Eigen::Isometry3d>& C,
                 const std::vector<char>& valid, Eigen::Matrix<double, 6, 6>* AtA,
                 Eigen::Matrix<double, 6, 1>* Atb, int* n) {
  AtA->setZero();
  Atb->setZero();
  *n = 0;
  for (size_t f = 0; f < P.size(); ++f) {
    if (!valid[f]) continue;
    Eigen::Matrix<double, 3, 6> A;
    A << P[f].linear(), -C[f].linear();
    const Eigen::Vector3d b = C[f].translation() - P[f].translation();
    *AtA += A.transpose() * A;
    *Atb += A.transpose() * b;
    ++*n;
  }
}
}  // namespace

CentreEstimate ScoreCentre(const std::vector<Eigen::Isometry3d>& P, const std::vector<Eigen::Isometry3d>& C,
                           const std::vector<char>& valid) {
  Eigen::Matrix<double, 6, 6> AtA;
  Eigen::Matrix<double, 6, 1> Atb;
  CentreEstimate e;
  ScoreSystem(P, C, valid, &AtA, &Atb, &e.frames);
  if (e.frames < 3) return e;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(AtA);
  const Eigen::Matrix<double, 6, 1> x = AtA.ldlt().solve(Atb);
  e.in_parent = x.head<3>();
  e.in_child = x.tail<3>();
  e.conditioning = std::sqrt(std::max(0.0, es.eigenvalues()[0]) / std::max(1e-300, es.eigenvalues()[5]));
  double sq = 0;
  for (size_t f = 0; f < P.size(); ++f)
    if (valid[f]) sq += (P[f] * e.in_parent - C[f] * e.in_child).squaredNorm();
  e.rms = std::sqrt(sq / e.frames);
  return e;
}

CentreEstimate SphereCentre(const std::vector<std::vector<Eigen::Vector3d>>& pts) {
  const int K = static_cast<int>(pts.size());
  CentreEstimate e;
  if (K == 0) return e;
  // Algebraic: 2 p.c + e_k = |p|^2 with e_k = r_k^2 - |c|^2.
  const int n = 3 + K;
  Eigen::MatrixXd AtA = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd Atb = Eigen::VectorXd::Zero(n);
  int rows = 0;
  for (int k = 0; k < K; ++k)
    for (const Eigen::Vector3d& p : pts[k]) {
      if (std::isnan(p.x())) continue;
      Eigen::VectorXd a = Eigen::VectorXd::Zero(n);
      a.head<3>() = 2 * p;
      a[3 + k] = 1;
      AtA += a * a.transpose();
      Atb += a * p.squaredNorm();
      ++rows;
    }
  if (rows < n + 3) return e;
  Eigen::VectorXd x = AtA.ldlt().solve(Atb);
  Eigen::Vector3d c = x.head<3>();
  std::vector<double> r(K);
  for (int k = 0; k < K; ++k) r[k] = std::sqrt(std::max(0.0, x[3 + k] + c.squaredNorm()));
  // Geometric refinement: residual |p - c| - r_k.
  for (int it = 0; it < 10; ++it) {
    AtA.setZero();
    Atb.setZero();
    for (int k = 0; k < K; ++k)
      for (const Eigen::Vector3d& p : pts[k]) {
        if (std::isnan(p.x())) continue;
        const Eigen::Vector3d d = p - c;
        const double len = d.norm();
        if (len < 1e-12) continue;
        Eigen::VectorXd j = Eigen::VectorXd::Zero(n);
        j.head<3>() = -d / len;
        j[3 + k] = -1;
        const double res = len - r[k];
        AtA += j * j.transpose();
        Atb -= j * res;
      }
    const Eigen::VectorXd step = AtA.ldlt().solve(Atb);
    c += step.head<3>();
    for (int k = 0; k < K; ++k) r[k] += step[3 + k];
    if (step.norm() < 1e-12) break;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(AtA);
  e.conditioning = std::sqrt(std::max(0.0, es.eigenvalues()[0]) / std::max(1e-300, es.eigenvalues()[n - 1]));
  double sq = 0;
  for (int k = 0; k < K; ++k)
    for (const Eigen::Vector3d& p : pts[k])
      if (!std::isnan(p.x())) {
        const double res = (p - c).norm() - r[k];
        sq += res * res;
      }
  e.in_parent = c;
  e.frames = rows;
  e.rms = std::sqrt(sq / rows);
  // Standard error of the centre: rms^2 (J^T J)^-1, its centre block's largest axis.
  const Eigen::MatrixXd cov = AtA.ldlt().solve(Eigen::MatrixXd::Identity(n, n));
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> ce(cov.topLeftCorner<3, 3>());
  e.standard_error = e.rms * std::sqrt(std::max(0.0, ce.eigenvalues()[2]));
  return e;
}

AxisEstimate SaraAxis(const std::vector<Eigen::Isometry3d>& P, const std::vector<Eigen::Isometry3d>& C,
                      const std::vector<char>& valid) {
  Eigen::Matrix<double, 6, 6> AtA;
  Eigen::Matrix<double, 6, 1> Atb;
  int n = 0;
  ScoreSystem(P, C, valid, &AtA, &Atb, &n);
  AxisEstimate a;
  if (n < 3) return a;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(AtA);
  const Eigen::Matrix<double, 6, 1> v = es.eigenvectors().col(0);
  // v = (a_p, a_c) with R_p a_p = R_c a_c: the axis in each frame.
  a.axis_in_parent = v.head<3>().normalized();
  a.axis_in_child = (-v.tail<3>()).normalized();
  a.hinge_ratio = std::sqrt(std::max(0.0, es.eigenvalues()[0]) / std::max(1e-300, es.eigenvalues()[1]));
  // Least squares with the axis direction removed: the point of the axis nearest the
  // parent frame's origin direction of the other eigenvectors.
  Eigen::Matrix<double, 6, 1> x = Eigen::Matrix<double, 6, 1>::Zero();
  for (int i = 1; i < 6; ++i)
    x += es.eigenvectors().col(i) * (es.eigenvectors().col(i).dot(Atb) / es.eigenvalues()[i]);
  a.point_in_parent = x.head<3>();
  return a;
}

std::vector<Eigen::Vector3d> PlaneNormalJoint(const std::vector<Eigen::Vector3d>& a,
                                              const std::vector<Eigen::Vector3d>& b,
                                              const std::vector<Eigen::Vector3d>& c,
                                              const std::vector<Eigen::Vector3d>& marker, double distance,
                                              double min_sine) {
  const int F = static_cast<int>(marker.size());
  std::vector<Eigen::Vector3d> n(F, MissingPoint());
  std::vector<char> good(F, 0);
  for (int f = 0; f < F; ++f) {
    if (std::isnan(a[f].x()) || std::isnan(b[f].x()) || std::isnan(c[f].x())) continue;
    const Eigen::Vector3d u = b[f] - a[f], v = c[f] - a[f];
    const Eigen::Vector3d cr = u.cross(v);
    // sin of the angle at b between (a - b) and (c - b): small when the limb is straight.
    const Eigen::Vector3d ba = a[f] - b[f], bc = c[f] - b[f];
    const double s = ba.cross(bc).norm() / std::max(1e-12, ba.norm() * bc.norm());
    if (s < min_sine || cr.norm() < 1e-12) continue;
    n[f] = cr.normalized();
    good[f] = 1;
  }
  // Interpolate the normal across straight-limb stretches from the good frames around.
  int last = -1;
  for (int f = 0; f < F; ++f) {
    if (good[f]) {
      last = f;
      continue;
    }
    int next = f + 1;
    while (next < F && !good[next]) ++next;
    if (last < 0 && next >= F) break;
    for (int g = f; g < next && g < F; ++g) {
      if (last < 0) n[g] = n[next];
      else if (next >= F) n[g] = n[last];
      else {
        const double w = double(g - last) / double(next - last);
        n[g] = ((1 - w) * n[last] + w * n[next]).normalized();
      }
    }
    f = next - 1;
  }
  std::vector<Eigen::Vector3d> out(F, MissingPoint());
  for (int f = 0; f < F; ++f)
    if (!std::isnan(n[f].x()) && !std::isnan(marker[f].x())) out[f] = marker[f] + distance * n[f];
  return out;
}

}  // namespace mocap
