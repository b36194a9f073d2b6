// Point-cloud window distances: the per-pair closed form and the tiled all-pairs version.
#include "retarget/graph_distance.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <thread>

#include "core/error.h"
#include "core/parallel.h"

namespace mocap::graph {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

bool DistanceOptions::IsValid(std::string* e) const {
  if (window < 1) return *e = "the window must be >= 1 frame", false;
  if (tile < 16 || tile > 8192) return *e = "tile must be 16..8192", false;
  if (threads < 0 || threads > 256) return *e = "threads must be 0..256", false;
  return true;
}

PointClouds MakePointClouds(const Skeleton& skel, const std::vector<Motion>& clips) {
  PointClouds pc;
  pc.points = skel.num_joints();
  for (const Motion& m : clips) pc.frames += m.num_frames;
  pc.x.resize(pc.frames, pc.points);
  pc.y.resize(pc.frames, pc.points);
  pc.z.resize(pc.frames, pc.points);
  std::vector<Eigen::Isometry3d> T;
  int f = 0;
  for (size_t c = 0; c < clips.size(); ++c) {
    pc.clip_start.push_back(f);
    for (int i = 0; i < clips[c].num_frames; ++i, ++f) {
      skel.ForwardKinematics(clips[c].frame(i), &T);
      for (int j = 0; j < pc.points; ++j) {
        const Eigen::Vector3d p = T[j].translation();
        pc.x(f, j) = p.x();
        pc.y(f, j) = p.y();
        pc.z(f, j) = p.z();
      }
      pc.clip_of.push_back(static_cast<int>(c));
    }
  }
  return pc;
}

bool WindowValid(const PointClouds& pc, int k, int f) {
  if (f < 0 || f + k > pc.frames) return false;
  return pc.clip_of[f] == pc.clip_of[f + k - 1];
}

double WindowDistanceNaive(const PointClouds& pc, int k, int a, int b, edit::FloorTransform* T) {
  if (!WindowValid(pc, k, a) || !WindowValid(pc, k, b)) return kInf;
  double sxa = 0, sya = 0, sxb = 0, syb = 0, xy = 0, cr = 0;
  for (int d = 0; d < k; ++d)
    for (int m = 0; m < pc.points; ++m) {
      const double xa = pc.x(a + d, m), ya = pc.y(a + d, m), xb = pc.x(b + d, m), yb = pc.y(b + d, m);
      sxa += xa;
      sya += ya;
      sxb += xb;
      syb += yb;
      xy += xa * xb + ya * yb;
      cr += ya * xb - xa * yb;
    }
  const double n = double(k) * pc.points;
  const double A = xy - (sxa * sxb + sya * syb) / n, B = cr - (sya * sxb - sxa * syb) / n;
  edit::FloorTransform t;
  t.yaw = std::atan2(B, A);
  const double c = std::cos(t.yaw), s = std::sin(t.yaw);
  t.shift = Eigen::Vector2d(sxa - (c * sxb - s * syb), sya - (s * sxb + c * syb)) / n;
  // The residual with the transform applied, point by point.
  double cost = 0;
  for (int d = 0; d < k; ++d)
    for (int m = 0; m < pc.points; ++m) {
      const Eigen::Vector3d pb = t.Apply({pc.x(b + d, m), pc.y(b + d, m), pc.z(b + d, m)});
      cost += (Eigen::Vector3d(pc.x(a + d, m), pc.y(a + d, m), pc.z(a + d, m)) - pb).squaredNorm();
    }
  if (T) *T = t;
  return cost / n;
}

edit::FloorTransform WindowAlignment(const PointClouds& pc, int k, int a, int b) {
  edit::FloorTransform t;
  WindowDistanceNaive(pc, k, a, b, &t);
  return t;
}

namespace {

// Per-window sums over frames [f, f + k): from prefix sums of per-frame sums.
struct WindowSums {
  std::vector<double> sx, sy, s2;
};
WindowSums MakeWindowSums(const PointClouds& pc, int k) {
  const int n = pc.frames;
  std::vector<double> px(n + 1, 0), py(n + 1, 0), p2(n + 1, 0);
  for (int f = 0; f < n; ++f) {
    px[f + 1] = px[f] + pc.x.row(f).sum();
    py[f + 1] = py[f] + pc.y.row(f).sum();
    p2[f + 1] = p2[f] + pc.x.row(f).squaredNorm() + pc.y.row(f).squaredNorm() + pc.z.row(f).squaredNorm();
  }
  WindowSums w;
  w.sx.assign(n, 0);
  w.sy.assign(n, 0);
  w.s2.assign(n, 0);
  for (int f = 0; f + k <= n; ++f) {
    w.sx[f] = px[f + k] - px[f];
    w.sy[f] = py[f + k] - py[f];
    w.s2[f] = p2[f + k] - p2[f];
  }
  return w;
}

// S(i, j) = sum over d < k of G(i + d, j + d) (the window's sum along a diagonal),
// accumulated in double from the single-precision products.
void WindowDiagonalSums(const Eigen::Ref<const Eigen::MatrixXf>& G, int k, Eigen::MatrixXd* S) {
  const int R = static_cast<int>(G.rows()), C = static_cast<int>(G.cols());
  S->resize(R, C);
  // Suffix sums along diagonals, then differences k apart.
  for (int j = C - 1; j >= 0; --j) {
    double* col = S->col(j).data();
    const float* g = G.col(j).data();
    if (j == C - 1) {
      for (int i = 0; i < R; ++i) col[i] = g[i];
      continue;
    }
    const double* next = S->col(j + 1).data();
    for (int i = 0; i + 1 < R; ++i) col[i] = g[i] + next[i + 1];
    col[R - 1] = g[R - 1];
  }
  for (int j = 0; j + k < C; ++j) {
    double* col = S->col(j).data();
    const double* far = S->col(j + k).data();
    for (int i = 0; i + k < R; ++i) col[i] -= far[i + k];
  }
}

Eigen::MatrixXd Block(const PointClouds& pc, const WindowSums& ws, int k, int r0, int r1, int c0, int c1) {
  const int N = pc.frames, J = pc.points;
  const int R = r1 - r0, C = c1 - c0;
  Eigen::MatrixXd D(R, C);
  if (R <= 0 || C <= 0) return D;
  const int fr1 = std::min(N, r1 + k - 1), fc1 = std::min(N, c1 + k - 1);
  const int FR = fr1 - r0, FC = fc1 - c0;
  // Each side moved to its own centroid on the floor: distances do not change under a
  // floor motion of either cloud, and small coordinates make single-precision products
  // (twice the speed) accurate.
  const Eigen::Vector2d cr(pc.x.middleRows(r0, FR).mean(), pc.y.middleRows(r0, FR).mean());
  const Eigen::Vector2d cc(pc.x.middleRows(c0, FC).mean(), pc.y.middleRows(c0, FC).mean());
  Eigen::MatrixXf Pr(FR, 2 * J), Pc(2 * FC, 2 * J);
  Pr << (pc.x.middleRows(r0, FR).array() - cr.x()).cast<float>(),
      (pc.y.middleRows(r0, FR).array() - cr.y()).cast<float>();
  Pc.topRows(FC) << (pc.x.middleRows(c0, FC).array() - cc.x()).cast<float>(),
      (pc.y.middleRows(c0, FC).array() - cc.y()).cast<float>();
  Pc.bottomRows(FC) << -Pc.topRows(FC).rightCols(J), Pc.topRows(FC).leftCols(J);
  // [sum x x' + y y' | sum y x' - x y'] for every frame pair, then sum z z'.
  Eigen::MatrixXf G(FR, 2 * FC);
  G.noalias() = Pr * Pc.transpose();
  const Eigen::MatrixXf Zr = pc.z.middleRows(r0, FR).cast<float>(), Zc = pc.z.middleRows(c0, FC).cast<float>();
  Eigen::MatrixXf Gz(FR, FC);
  Gz.noalias() = Zr * Zc.transpose();
  Eigen::MatrixXd Sxy, Scr, Sz;
  WindowDiagonalSums(G.leftCols(FC), k, &Sxy);
  WindowDiagonalSums(G.rightCols(FC), k, &Scr);
  WindowDiagonalSums(Gz, k, &Sz);
  const double n = double(k) * J;
  // Window sums in the centred coordinates.
  auto shifted = [&](int f, const Eigen::Vector2d& c, double* sx, double* sy, double* s2) {
    *sx = ws.sx[f] - n * c.x();
    *sy = ws.sy[f] - n * c.y();
    *s2 = ws.s2[f] - 2 * (c.x() * ws.sx[f] + c.y() * ws.sy[f]) + n * c.squaredNorm();
  };
  // Per window: its centred sums; per pair what is left is a dozen flops and a sqrt
  // (the closed form of the header, expanded so that the loop vectorises).
  const double inv_n = 1.0 / n;
  std::vector<char> va(R);
  std::vector<double> ax(R), ay(R), ra(R);
  for (int i = 0; i < R; ++i) {
    va[i] = WindowValid(pc, k, r0 + i);
    double sx, sy, s2;
    shifted(r0 + i, cr, &sx, &sy, &s2);
    ax[i] = sx * inv_n;
    ay[i] = sy * inv_n;
    ra[i] = s2 - (sx * sx + sy * sy) * inv_n;
  }
  for (int j = 0; j < C; ++j) {
    const int b = c0 + j;
    double bx, by, b2;
    shifted(b, cc, &bx, &by, &b2);
    const double rb = b2 - (bx * bx + by * by) * inv_n;
    const double* sxy = Sxy.col(j).data();
    const double* scr = Scr.col(j).data();
    const double* sz = Sz.col(j).data();
    double* d = D.col(j).data();
    for (int i = 0; i < R; ++i) {
      const double A = sxy[i] - (ax[i] * bx + ay[i] * by);
      const double B = scr[i] - (ay[i] * bx - ax[i] * by);
      d[i] = std::max(0.0, (ra[i] + rb - 2 * sz[i] - 2 * std::sqrt(A * A + B * B)) * inv_n);
    }
    if (!WindowValid(pc, k, b)) {
      D.col(j).setConstant(kInf);
      continue;
    }
    for (int i = 0; i < R; ++i)
      if (!va[i]) d[i] = kInf;
  }
  return D;
}

}  // namespace

Eigen::MatrixXd DistanceBlock(const PointClouds& pc, int k, int r0, int r1, int c0, int c1) {
  return Block(pc, MakeWindowSums(pc, k), k, r0, r1, c0, c1);
}

void ForEachDistanceTile(const PointClouds& pc, const DistanceOptions& opt, int halo, const TileVisitor& visit) {
  std::string err;
  if (!opt.IsValid(&err)) throw Error("motion graph distances: " + err);
  const int N = pc.frames, T = opt.tile, k = opt.window;
  if (N == 0) return;
  const WindowSums ws = MakeWindowSums(pc, k);
  std::vector<std::pair<int, int>> tiles;
  for (int r = 0; r < N; r += T)
    for (int c = r; c < N; c += T) tiles.push_back({r, c});
  const int threads = opt.threads > 0 ? opt.threads : std::max(1u, std::thread::hardware_concurrency());
  ParallelFor(static_cast<int>(tiles.size()), threads, [&](int t) {
    const auto [r, c] = tiles[t];
    const int r0 = std::max(0, r - halo), r1 = std::min(N, r + T + halo);
    const int c0 = std::max(0, c - halo), c1 = std::min(N, c + T + halo);
    TileInfo info{r0, c0, r, std::min(N, r + T), c, std::min(N, c + T)};
    visit(info, Block(pc, ws, k, r0, r1, c0, c1));
  });
}

Eigen::MatrixXd DistanceMatrix(const PointClouds& pc, const DistanceOptions& opt) {
  Eigen::MatrixXd D(pc.frames, pc.frames);
  ForEachDistanceTile(pc, opt, 0, [&](const TileInfo& t, const Eigen::MatrixXd& B) {
    // Tiles do not overlap without a halo: writes are disjoint.
    D.block(t.r0, t.c0, B.rows(), B.cols()) = B;
    D.block(t.c0, t.r0, B.cols(), B.rows()) = B.transpose();
  });
  return D;
}

}  // namespace mocap::graph
