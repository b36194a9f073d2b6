// Gap filling.
#include "reconstruct/fill.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "reconstruct/label.h"

namespace mocap {

bool FillOptions::IsValid(std::string* e) const {
  if (method != "auto" && method != "spline" && method != "rigid" && method != "pca" && method != "none")
    return *e = "fill method must be auto, spline, rigid, pca or none", false;
  if (max_gap < 1) return *e = "max gap must be >= 1", false;
  if (!(donor_max_std > 0)) return *e = "donor std must be positive", false;
  if (!(donor_fallback_std >= donor_max_std)) return *e = "donor fallback std must be >= donor std", false;
  if (!(pca_energy > 0 && pca_energy <= 1)) return *e = "pca energy must be in (0, 1]", false;
  if (pca_iterations < 1) return *e = "pca iterations must be >= 1", false;
  return true;
}

namespace {

struct Gap {
  int marker, first, last;  // missing frames first..last inclusive
};

bool Labelled(const std::string& l) { return l.empty() || l[0] != '*'; }

std::vector<Gap> FindGaps(const MarkerTrajectories& m, const FillOptions& o) {
  std::vector<Gap> gaps;
  for (int k = 0; k < m.num_markers(); ++k) {
    if (!o.fill_unlabelled && !Labelled(m.labels[k])) continue;
    int f = 0;
    while (f < m.num_frames) {
      if (m.valid(f, k)) {
        ++f;
        continue;
      }
      int g = f;
      while (g < m.num_frames && !m.valid(g, k)) ++g;
      gaps.push_back({k, f, g - 1});
      f = g;
    }
  }
  return gaps;
}

// A cubic fitted by least squares to up to four samples on each side of the gap (one
// sample's velocity is at the mercy of noise and of kinks), then shifted linearly so
// that it meets the bounding samples exactly.
void SplineFill(MarkerTrajectories* m, const Gap& g) {
  constexpr int kSide = 4;
  const int a = g.first - 1, b = g.last + 1;
  std::vector<int> fr;
  for (int f = a; f > a - kSide && f >= 0 && m->valid(f, g.marker); --f) fr.push_back(f);
  const int left = static_cast<int>(fr.size());
  for (int f = b; f < b + kSide && f < m->num_frames && m->valid(f, g.marker); ++f) fr.push_back(f);
  const int right = static_cast<int>(fr.size()) - left;
  const double mid = 0.5 * (a + b), half = std::max(1.0, 0.5 * (b - a + 2 * kSide));
  const int degree = (left >= 2 && right >= 2) ? 3 : 1;
  Eigen::MatrixXd A(fr.size(), degree + 1);
  Eigen::MatrixXd Y(fr.size(), 3);
  for (size_t i = 0; i < fr.size(); ++i) {
    const double t = (fr[i] - mid) / half;
    for (int d = 0; d <= degree; ++d) A(i, d) = std::pow(t, d);
    Y.row(i) = m->at(fr[i], g.marker).transpose();
  }
  const Eigen::MatrixXd C = A.colPivHouseholderQr().solve(Y);
  auto curve = [&](double f) -> Eigen::Vector3d {
    const double t = (f - mid) / half;
    Eigen::RowVector3d v = Eigen::RowVector3d::Zero();
    for (int d = 0; d <= degree; ++d) v += std::pow(t, d) * C.row(d);
    return v.transpose();
  };
  const Eigen::Vector3d ea = m->at(a, g.marker) - curve(a), eb = m->at(b, g.marker) - curve(b);
  for (int f = g.first; f <= g.last; ++f) {
    const double s = double(f - a) / (b - a);
    const size_t i = m->index(f, g.marker);
    m->points[i] = curve(f) + (1 - s) * ea + s * eb;
    m->residual[i] = 0.0f;
  }
}

// Standard deviation of the distance between markers a and b where both are present.
double DistanceStd(const MarkerTrajectories& m, int a, int b, int* n) {
  double s = 0, s2 = 0;
  *n = 0;
  for (int f = 0; f < m.num_frames; ++f) {
    if (!m.valid(f, a) || !m.valid(f, b)) continue;
    const double d = (m.at(f, a) - m.at(f, b)).norm();
    s += d;
    s2 += d * d;
    ++*n;
  }
  if (*n < 2) return 1e9;
  const double mean = s / *n;
  return std::sqrt(std::max(0.0, s2 / *n - mean * mean));
}

// Reads donors from `src` (the take before any filling) and writes into `dst`.
bool RigidFill(const MarkerTrajectories& src, MarkerTrajectories* dst, const Gap& g,
               const FillOptions& o, const std::vector<std::vector<double>>& dstd) {
  const MarkerTrajectories* m = &src;
  const int a = g.first - 1, b = g.last + 1;
  // Donors: present over the whole gap and at both ends, most rigid first.
  std::vector<std::pair<double, int>> cand;
  for (int d = 0; d < m->num_markers(); ++d) {
    if (d == g.marker || dstd[g.marker][d] > o.donor_fallback_std) continue;
    bool ok = true;
    for (int f = a; f <= b && ok; ++f) ok = m->valid(f, d);
    if (ok) cand.push_back({dstd[g.marker][d], d});
  }
  // Three donors within donor_max_std; failing that (skin moves on a real body), the
  // three most rigid ones within donor_fallback_std.
  const long strict = std::count_if(cand.begin(), cand.end(),
                                    [&](const auto& c) { return c.first <= o.donor_max_std; });
  std::sort(cand.begin(), cand.end());
  cand.resize(strict >= 3 ? strict : std::min<size_t>(3, cand.size()));
  if (cand.size() < 3) return false;
  std::vector<int> donors;
  for (const auto& c : cand) {
    donors.push_back(c.second);
    if (donors.size() == 4) break;
  }
  auto donor_pts = [&](int f) {
    std::vector<Eigen::Vector3d> p;
    for (int d : donors) p.push_back(m->at(f, d));
    return p;
  };
  // Donor triangle must not be degenerate.
  const auto pa = donor_pts(a);
  const double area = ((pa[1] - pa[0]).cross(pa[2] - pa[0])).norm();
  if (area < 1e-5) return false;
  // The marker in the donors' frame at each end of the gap.
  auto local = [&](int f) {
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    FitRigid(donor_pts(a), donor_pts(f), &R, &t);  // maps frame-a donors to frame f
    return std::make_pair(R, t);
  };
  const Eigen::Vector3d xa = m->at(a, g.marker);
  const auto [Rb, tb] = local(b);
  // Where the rigid motion carries the marker by frame b, against where it is.
  const Eigen::Vector3d drift = m->at(b, g.marker) - (Rb * xa + tb);
  for (int f = g.first; f <= g.last; ++f) {
    const auto [R, t] = local(f);
    const double s = double(f - a) / (b - a);
    const size_t i = dst->index(f, g.marker);
    dst->points[i] = R * xa + t + s * drift;
    dst->residual[i] = 0.0f;
  }
  return true;
}

// Iterated truncated-SVD fill of every gap at once, in a frame that moves with the
// body: each frame's markers are first brought onto a reference shape by a rigid fit
// (so that walking across the room or turning does not use up the low-rank model),
// and mapped back afterwards.
void PcaFill(MarkerTrajectories* m, const std::vector<Gap>& gaps, const FillOptions& o,
             std::vector<char>* done) {
  const int F = m->num_frames, K = m->num_markers();
  std::vector<int> cols;
  for (int k = 0; k < K; ++k) {
    if (!o.fill_unlabelled && !Labelled(m->labels[k])) continue;
    int n = 0;
    for (int f = 0; f < F; ++f) n += m->valid(f, k);
    if (n > F / 2) cols.push_back(k);
  }
  if (cols.size() < 4 || F < 8) return;
  const int C = static_cast<int>(cols.size());
  // Reference shape: the frame with the most markers.
  int ref_f = 0, best = -1;
  for (int f = 0; f < F; ++f) {
    int n = 0;
    for (int k : cols) n += m->valid(f, k);
    if (n > best) best = n, ref_f = f;
  }
  std::vector<Eigen::Matrix3d> R(F, Eigen::Matrix3d::Identity());
  std::vector<Eigen::Vector3d> T(F, Eigen::Vector3d::Zero());
  for (int f = 0; f < F; ++f) {
    std::vector<Eigen::Vector3d> a, b;
    for (int k : cols)
      if (m->valid(f, k) && m->valid(ref_f, k)) {
        a.push_back(m->at(ref_f, k));
        b.push_back(m->at(f, k));
      }
    if (a.size() >= 3) {
      FitRigid(a, b, &R[f], &T[f]);
    } else if (f > 0) {
      R[f] = R[f - 1];
      T[f] = T[f - 1];
    }
  }
  auto to_local = [&](int f, const Eigen::Vector3d& x) -> Eigen::Vector3d {
    return R[f].transpose() * (x - T[f]);
  };
  Eigen::MatrixXd X(F, 3 * C);
  Eigen::MatrixXi missing = Eigen::MatrixXi::Zero(F, C);
  // Start from linear interpolation in the local frame (edges held).
  for (int c = 0; c < C; ++c) {
    const int k = cols[c];
    int last = -1;
    for (int f = 0; f < F; ++f) {
      if (!m->valid(f, k)) {
        missing(f, c) = 1;
        continue;
      }
      const Eigen::Vector3d x = to_local(f, m->at(f, k));
      X.block<1, 3>(f, 3 * c) = x.transpose();
      if (last < 0) {
        for (int g = 0; g < f; ++g) X.block<1, 3>(g, 3 * c) = x.transpose();
      } else if (f - last > 1) {
        const Eigen::RowVector3d xl = X.block<1, 3>(last, 3 * c);
        for (int g = last + 1; g < f; ++g) {
          const double s = double(g - last) / (f - last);
          X.block<1, 3>(g, 3 * c) = (1 - s) * xl + s * x.transpose();
        }
      }
      last = f;
    }
    for (int g = last + 1; g < F && last >= 0; ++g) X.block<1, 3>(g, 3 * c) = X.block<1, 3>(last, 3 * c);
  }
  for (int it = 0; it < o.pca_iterations; ++it) {
    const Eigen::RowVectorXd mean = X.colwise().mean();
    const Eigen::MatrixXd Z = X.rowwise() - mean;
    // The principal directions are the eigenvectors of the 3C x 3C scatter matrix (Z's
    // right singular vectors, its eigenvalues the squared singular values): far fewer
    // columns than frames, so this is cheaper than an SVD of Z and as exact for the
    // truncation. Eigenvalues come ascending; the largest are taken.
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Z.transpose() * Z);
    const Eigen::VectorXd ev = eig.eigenvalues().cwiseMax(0.0);
    const int n = static_cast<int>(ev.size());
    const double total = ev.sum();
    int r = 0;
    double acc = 0;
    while (r < n && acc < o.pca_energy * total) acc += ev[n - 1 - r], ++r;
    r = std::max(1, std::min(r, n - 1));
    const Eigen::MatrixXd V = eig.eigenvectors().rightCols(r);
    const Eigen::MatrixXd L = (Z * V) * V.transpose();
    double change = 0;
    for (int f = 0; f < F; ++f)
      for (int c = 0; c < C; ++c)
        if (missing(f, c)) {
          const Eigen::RowVector3d v = L.block<1, 3>(f, 3 * c) + mean.segment<3>(3 * c);
          change += (v - X.block<1, 3>(f, 3 * c)).squaredNorm();
          X.block<1, 3>(f, 3 * c) = v;
        }
    if (change < 1e-14) break;
  }
  for (size_t gi = 0; gi < gaps.size(); ++gi) {
    if ((*done)[gi]) continue;
    const Gap& g = gaps[gi];
    const auto it = std::find(cols.begin(), cols.end(), g.marker);
    if (it == cols.end()) continue;
    const int c = static_cast<int>(it - cols.begin());
    auto model = [&](int f) -> Eigen::Vector3d {
      return R[f] * X.block<1, 3>(f, 3 * c).transpose() + T[f];
    };
    // The model's own reconstruction at the bounding samples, to remove any jump.
    const int a = g.first - 1, b = g.last + 1;
    const Eigen::Vector3d ea = m->at(a, g.marker) - model(a), eb = m->at(b, g.marker) - model(b);
    for (int f = g.first; f <= g.last; ++f) {
      const double s = double(f - a) / (b - a);
      const size_t i = m->index(f, g.marker);
      m->points[i] = model(f) + (1 - s) * ea + s * eb;
      m->residual[i] = 0.0f;
    }
    (*done)[gi] = 2;
  }
}

}  // namespace

void FillGaps(MarkerTrajectories* m, const FillOptions& o, FillSummary* summary) {
  FillSummary s;
  const std::vector<Gap> all = FindGaps(*m, o);
  s.gaps_found = static_cast<int>(all.size());
  std::vector<Gap> gaps;
  for (const Gap& g : all) {
    const int len = g.last - g.first + 1;
    if (g.first == 0 || g.last == m->num_frames - 1 || len > o.max_gap || o.method == "none") {
      ++s.left_open;
      continue;
    }
    gaps.push_back(g);
  }
  std::vector<char> done(gaps.size(), 0);
  const bool want_rigid = o.method == "auto" || o.method == "rigid";
  std::vector<std::vector<double>> dstd;
  if (want_rigid && !gaps.empty()) {
    const int K = m->num_markers();
    dstd.assign(K, std::vector<double>(K, 1e9));
    std::vector<char> needed(K, 0);
    for (const Gap& g : gaps) needed[g.marker] = 1;
    for (int a = 0; a < K; ++a) {
      if (!needed[a]) continue;
      for (int b = 0; b < K; ++b) {
        if (a == b) continue;
        int n;
        dstd[a][b] = DistanceStd(*m, a, b, &n);
      }
    }
  }
  // Work on a copy for the donors so that one fill does not feed another.
  const MarkerTrajectories original = *m;
  for (size_t i = 0; i < gaps.size(); ++i) {
    const Gap& g = gaps[i];
    const int len = g.last - g.first + 1;
    if (o.method == "spline" || (o.method == "auto" && len <= o.spline_max_gap)) {
      SplineFill(m, g);
      done[i] = 1;
      ++s.by_spline;
    } else if (want_rigid) {
      if (RigidFill(original, m, g, o, dstd)) {
        done[i] = 1;
        ++s.by_rigid;
      }
    }
  }
  if (o.method == "auto" || o.method == "pca") {
    const int before = static_cast<int>(std::count(done.begin(), done.end(), 2));
    PcaFill(m, gaps, o, &done);
    s.by_pca = static_cast<int>(std::count(done.begin(), done.end(), 2)) - before;
  }
  for (size_t i = 0; i < gaps.size(); ++i) {
    if (!done[i]) {
      ++s.left_open;
      continue;
    }
    ++s.gaps_filled;
    s.samples_filled += gaps[i].last - gaps[i].first + 1;
  }
  if (summary) *summary = s;
}

}  // namespace mocap
