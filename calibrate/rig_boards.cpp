// Rig calibration from board views: per-view PnP, camera-by-camera initialisation over
// the camera graph, Ceres bundle adjustment of camera and board poses.
#include "calibrate/rig_boards.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>

#include <opencv2/calib3d.hpp>

#include "calibrate/geometry.h"
#include "core/error.h"

namespace mocap::calib {

bool BoardRigOptions::IsValid(std::string* e) const {
  if (min_points_per_view < 4) return *e = "min_points_per_view must be at least 4", false;
  if (min_views_per_camera < 1) return *e = "min_views_per_camera must be at least 1", false;
  if (!(max_view_rms_px > 0)) return *e = "max_view_rms_px must be positive", false;
  if (!(robust_loss_px > 0)) return *e = "robust_loss_px must be positive", false;
  if (!(outlier_sigmas > 1)) return *e = "outlier_sigmas must exceed 1", false;
  if (max_iterations < 1) return *e = "max_iterations must be at least 1", false;
  if (threads < 1 || threads > 256) return *e = "threads must be 1..256", false;
  return true;
}

namespace {

using Pose = CameraPose;

Pose Compose(const Pose& a, const Pose& b) {  // a * b
  return Pose::FromRt(a.R() * b.R(), a.R() * b.tvec + a.tvec);
}
Pose Inverse(const Pose& a) {
  const Eigen::Matrix3d Rt = a.R().transpose();
  return Pose::FromRt(Rt, -(Rt * a.tvec));
}

struct Obs {
  int cam = 0, view = 0;
  Eigen::Vector3d board_point;
  Eigen::Vector2d px;
  bool inlier = true;
};

// Pixel error of a board point seen through camera intrinsics K at cam_from_board.
Eigen::Vector2d PixelError(const Intrinsics& K, const Pose& cam_from_board, const Obs& o) {
  Eigen::Vector2d p;
  if (!K.ProjectCam(cam_from_board.CamFromWorld(o.board_point), &p)) return Eigen::Vector2d(1e6, 1e6);
  return p - o.px;
}

// The board's pose in one camera's view: PnP (IPPE, for planar targets) on the
// undistorted points; false when it cannot be solved.
bool BoardPose(const BoardView& v, const TargetSpec& t, const Intrinsics& K, Pose* pose) {
  std::vector<Eigen::Vector2d> obj, img;
  for (size_t i = 0; i < v.ids.size(); ++i) {
    obj.push_back(t.Point(v.ids[i]).head<2>());
    img.push_back(K.Undistort(v.px[i]));
  }
  return PlanarBoardPose(obj, img, pose);
}

struct BoardReprojection {
  BoardReprojection(const Eigen::Vector3d& p, const Eigen::Vector2d& obs, LensModel m) : P(p), px(obs), model(m) {}
  template <typename T>
  bool operator()(const T* cam, const T* board, const T* intr, T* r) const {
    const T p[3] = {T(P.x()), T(P.y()), T(P.z())};
    T pw[3], pc[3];
    ceres::AngleAxisRotatePoint(board, p, pw);
    for (int k = 0; k < 3; ++k) pw[k] += board[3 + k];
    ceres::AngleAxisRotatePoint(cam, pw, pc);
    for (int k = 0; k < 3; ++k) pc[k] += cam[3 + k];
    if (!(pc[2] > T(1e-9))) return false;
    const T x = pc[0] / pc[2], y = pc[1] / pc[2];
    T xd, yd;
    Intrinsics::DistortWith(model, intr + 4, x, y, &xd, &yd);
    r[0] = intr[0] * xd + intr[2] - T(px.x());
    r[1] = intr[1] * yd + intr[3] - T(px.y());
    return true;
  }
  Eigen::Vector3d P;
  Eigen::Vector2d px;
  LensModel model;
};

using Block = std::array<double, 6>;
Block ToBlock(const Pose& p) { return {p.rvec.x(), p.rvec.y(), p.rvec.z(), p.tvec.x(), p.tvec.y(), p.tvec.z()}; }
Pose FromBlock(const Block& b) {
  Pose p;
  p.rvec = Eigen::Vector3d(b[0], b[1], b[2]);
  p.tvec = Eigen::Vector3d(b[3], b[4], b[5]);
  return p;
}

struct Problem {
  std::vector<Obs> obs;
  std::vector<Pose> cam_from_world;     // per camera
  std::vector<Pose> world_from_board;   // per view
  std::vector<bool> view_used;
  std::vector<Intrinsics> K;
  int fixed_camera = 0;
};

double Rms(const Problem& p, bool inliers_only) {
  double s = 0;
  long n = 0;
  for (const Obs& o : p.obs) {
    if (inliers_only && !o.inlier) continue;
    s += PixelError(p.K[o.cam], Compose(p.cam_from_world[o.cam], p.world_from_board[o.view]), o).squaredNorm();
    ++n;
  }
  return n ? std::sqrt(s / n) : 0.0;
}

ceres::Solver::Summary Adjust(const BoardRigOptions& opt, bool robust, Problem* p) {
  const int C = static_cast<int>(p->cam_from_world.size()), V = static_cast<int>(p->world_from_board.size());
  std::vector<Block> cams(C), boards(V);
  std::vector<std::array<double, 9>> intr(C);
  for (int c = 0; c < C; ++c) {
    cams[c] = ToBlock(p->cam_from_world[c]);
    const Intrinsics& K = p->K[c];
    intr[c] = {K.fx, K.fy, K.cx, K.cy, K.dist[0], K.dist[1], K.dist[2], K.dist[3], K.dist[4]};
  }
  for (int v = 0; v < V; ++v) boards[v] = ToBlock(p->world_from_board[v]);
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  ceres::CauchyLoss cauchy(opt.robust_loss_px);
  for (const Obs& o : p->obs) {
    if (!o.inlier) continue;
    auto* cost = new ceres::AutoDiffCostFunction<BoardReprojection, 2, 6, 6, 9>(
        new BoardReprojection(o.board_point, o.px, p->K[o.cam].model));
    problem.AddResidualBlock(cost, robust ? &cauchy : nullptr, cams[o.cam].data(), boards[o.view].data(),
                             intr[o.cam].data());
  }
  for (int c = 0; c < C; ++c) {
    if (!problem.HasParameterBlock(intr[c].data())) continue;
    if (!opt.refine_intrinsics) {
      problem.SetParameterBlockConstant(intr[c].data());
    } else if (p->K[c].model == LensModel::kFisheyeKB) {
      problem.SetManifold(intr[c].data(), new ceres::SubsetManifold(9, {8}));  // KB has four terms
    }
  }
  if (problem.HasParameterBlock(cams[p->fixed_camera].data())) problem.SetParameterBlockConstant(cams[p->fixed_camera].data());
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;  // board poses eliminated
  so.max_num_iterations = opt.max_iterations;
  so.num_threads = opt.threads;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  for (int c = 0; c < C; ++c) {
    p->cam_from_world[c] = FromBlock(cams[c]);
    Intrinsics& K = p->K[c];
    K.fx = intr[c][0], K.fy = intr[c][1], K.cx = intr[c][2], K.cy = intr[c][3];
    for (int k = 0; k < 5; ++k) K.dist[k] = intr[c][4 + k];
  }
  for (int v = 0; v < V; ++v) p->world_from_board[v] = FromBlock(boards[v]);
  return summary;
}

// Z up from the cameras' mean "up" (image -y), X the fixed camera's view direction
// levelled, origin under the boards' centroid at the lowest board point.
Similarity UprightFrame(const Problem& p, const TargetSpec& t) {
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  for (const Pose& c : p.cam_from_world) up -= c.R().row(1).transpose();
  Similarity s;
  if (up.norm() < 1e-9) return s;
  const Eigen::Vector3d z = up.normalized();
  Eigen::Vector3d x = p.cam_from_world[p.fixed_camera].R().row(2).transpose();
  x -= x.dot(z) * z;
  if (x.norm() < 1e-6) return s;
  x.normalize();
  Eigen::Matrix3d R;
  R.row(0) = x.transpose();
  R.row(1) = z.cross(x).transpose();
  R.row(2) = z.transpose();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double lowest = 1e300;
  int n = 0;
  for (size_t v = 0; v < p.world_from_board.size(); ++v) {
    if (!p.view_used[v]) continue;
    for (int id = 0; id < t.NumPoints(); ++id) {
      const Eigen::Vector3d q = R * p.world_from_board[v].CamFromWorld(t.Point(id));
      centroid += q;
      lowest = std::min(lowest, q.z());
      ++n;
    }
  }
  if (n == 0) return s;
  centroid /= n;
  s.R = R;
  s.t = -Eigen::Vector3d(centroid.x(), centroid.y(), lowest);
  return s;
}

}  // namespace

BoardRigSummary CalibrateRigFromBoards(const std::vector<std::vector<BoardView>>& views, const TargetSpec& target,
                                       const BoardRigOptions& opt, Rig* rig) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("calibrate rig: " + err);
  if (target.type == TargetType::kChessboard)
    throw UsageError("calibrate rig --target " + target.text +
                     ": a chessboard's corners are numbered from whichever end the detector starts, so "
                     "cameras cannot agree on them; use a ChArUco board or an AprilGrid");
  const int C = rig->size();
  if (C < 2) throw Error("calibrate rig: a rig from board views needs at least two cameras");
  if (static_cast<int>(views.size()) != C) throw Error("calibrate rig: board views given for a different camera count");
  const int V = views.empty() ? 0 : static_cast<int>(views[0].size());
  BoardRigSummary s;
  Problem p;
  p.K.resize(C);
  for (int c = 0; c < C; ++c) {
    p.K[c] = rig->cameras[c].intrinsics;
    if (static_cast<int>(views[c].size()) != V)
      throw Error("calibrate rig: camera '" + rig->cameras[c].name + "' has a different number of views");
  }
  // 1. The board's pose in every camera's view.
  std::vector<std::vector<Pose>> cam_from_board(C, std::vector<Pose>(V));
  std::vector<std::vector<bool>> seen(C, std::vector<bool>(V, false));
  std::vector<std::vector<int>> first_obs(C, std::vector<int>(V, -1));
  std::vector<Obs> all;
  for (int c = 0; c < C; ++c)
    for (int v = 0; v < V; ++v) {
      const BoardView& bv = views[c][v];
      if (bv.ids.empty()) continue;
      const std::string where = rig->cameras[c].name + " " + (bv.name.empty() ? "view " + std::to_string(v) : bv.name);
      if (static_cast<int>(bv.ids.size()) < opt.min_points_per_view) {
        s.dropped.push_back(where + ": too few points (" + std::to_string(bv.ids.size()) + ")");
        continue;
      }
      Pose pose;
      if (!BoardPose(bv, target, p.K[c], &pose)) {
        s.dropped.push_back(where + ": no board pose fits the points");
        continue;
      }
      std::vector<Obs> vo;
      double sq = 0;
      for (size_t i = 0; i < bv.ids.size(); ++i) {
        Obs o{c, v, target.Point(bv.ids[i]), bv.px[i], true};
        sq += PixelError(p.K[c], pose, o).squaredNorm();
        vo.push_back(o);
      }
      const double rms = std::sqrt(sq / vo.size());
      if (!(rms <= opt.max_view_rms_px)) {
        char buf[120];
        std::snprintf(buf, sizeof(buf), ": the board's pose fits with %.2f px RMS (misdetected?)", rms);
        s.dropped.push_back(where + buf);
        continue;
      }
      cam_from_board[c][v] = pose;
      seen[c][v] = true;
      first_obs[c][v] = static_cast<int>(all.size());
      all.insert(all.end(), vo.begin(), vo.end());
    }
  for (int c = 0; c < C; ++c) {
    const int n = static_cast<int>(std::count(seen[c].begin(), seen[c].end(), true));
    if (n < opt.min_views_per_camera)
      throw Error("calibrate rig: camera '" + rig->cameras[c].name + "' saw the board " + target.text + " in " +
                  std::to_string(n) + " usable views (need " + std::to_string(opt.min_views_per_camera) + ")");
  }
  // 2. Cameras one by one over the camera graph.
  auto shared = [&](int a, int b) {
    int n = 0;
    for (int v = 0; v < V; ++v) n += seen[a][v] && seen[b][v];
    return n;
  };
  int ref = 0, best = -1;
  for (int c = 0; c < C; ++c) {
    int n = 0;
    for (int d = 0; d < C; ++d)
      if (d != c) n += shared(c, d);
    if (n > best) best = n, ref = c;
  }
  p.fixed_camera = ref;
  p.cam_from_world.assign(C, Pose());
  p.world_from_board.assign(V, Pose());
  p.view_used.assign(V, false);
  std::vector<bool> posed(C, false);
  auto place_views = [&](int c) {
    for (int v = 0; v < V; ++v)
      if (seen[c][v] && !p.view_used[v]) {
        p.world_from_board[v] = Compose(Inverse(p.cam_from_world[c]), cam_from_board[c][v]);
        p.view_used[v] = true;
      }
  };
  posed[ref] = true;
  s.order.push_back(ref);
  place_views(ref);
  for (int step = 1; step < C; ++step) {
    int next = -1, next_n = 0;
    for (int c = 0; c < C; ++c) {
      if (posed[c]) continue;
      int n = 0;
      for (int v = 0; v < V; ++v) n += seen[c][v] && p.view_used[v];
      if (n > next_n) next_n = n, next = c;
    }
    if (next < 0) {
      std::string names;
      for (int c = 0; c < C; ++c)
        if (!posed[c]) names += (names.empty() ? "'" : ", '") + rig->cameras[c].name + "'";
      throw Error("calibrate rig: camera " + names + " never sees the board " + target.text +
                  " in a view together with the cameras posed so far; add views that link them");
    }
    // Each shared view proposes a pose; the one whose fit of all shared views has the
    // lowest median error wins.
    Pose chosen;
    double chosen_med = 1e300;
    for (int v = 0; v < V; ++v) {
      if (!(seen[next][v] && p.view_used[v])) continue;
      const Pose cand = Compose(cam_from_board[next][v], Inverse(p.world_from_board[v]));
      std::vector<double> e;
      for (int w = 0; w < V; ++w) {
        if (!(seen[next][w] && p.view_used[w])) continue;
        const Pose cb = Compose(cand, p.world_from_board[w]);
        for (int k = first_obs[next][w]; k < static_cast<int>(all.size()) && all[k].cam == next && all[k].view == w; ++k)
          e.push_back(PixelError(p.K[next], cb, all[k]).norm());
      }
      std::nth_element(e.begin(), e.begin() + e.size() / 2, e.end());
      if (e[e.size() / 2] < chosen_med) chosen_med = e[e.size() / 2], chosen = cand;
    }
    p.cam_from_world[next] = chosen;
    posed[next] = true;
    s.order.push_back(next);
    place_views(next);
  }
  p.obs = all;
  s.initial_rms_px = Rms(p, false);
  // 3. Adjustment: robust, then least squares on the inliers until none is dropped.
  ceres::Solver::Summary sum = Adjust(opt, true, &p);
  for (int round = 0; round < 3; ++round) {
    std::vector<double> comp;
    for (const Obs& o : p.obs) {
      const Eigen::Vector2d e = PixelError(p.K[o.cam], Compose(p.cam_from_world[o.cam], p.world_from_board[o.view]), o);
      comp.push_back(std::abs(e.x()));
      comp.push_back(std::abs(e.y()));
    }
    std::nth_element(comp.begin(), comp.begin() + comp.size() / 2, comp.end());
    const double sigma = 1.4826 * comp[comp.size() / 2];
    int dropped = 0;
    for (Obs& o : p.obs) {
      const double e = PixelError(p.K[o.cam], Compose(p.cam_from_world[o.cam], p.world_from_board[o.view]), o).norm();
      const bool in = e <= opt.outlier_sigmas * sigma;
      dropped += o.inlier && !in;
      o.inlier = in;
    }
    sum = Adjust(opt, false, &p);
    if (dropped == 0) break;
  }
  s.converged = sum.termination_type == ceres::CONVERGENCE;
  s.message = sum.message;
  for (int c = 0; c < C; ++c) {
    for (double d : {p.K[c].fx, p.K[c].fy, p.K[c].cx, p.K[c].cy})
      if (!std::isfinite(d)) throw Error("calibrate rig: the adjustment diverged for camera '" + rig->cameras[c].name + "'");
    if (!p.cam_from_world[c].rvec.allFinite() || !p.cam_from_world[c].tvec.allFinite())
      throw Error("calibrate rig: the adjustment diverged for camera '" + rig->cameras[c].name + "'");
  }
  // 4. World frame.
  if (opt.upright) {
    const Similarity up = UprightFrame(p, target);
    Rig tmp;
    for (int c = 0; c < C; ++c) {
      Camera cam;
      cam.pose = p.cam_from_world[c];
      tmp.cameras.push_back(cam);
    }
    TransformRig(up, &tmp);
    for (int c = 0; c < C; ++c) p.cam_from_world[c] = tmp.cameras[c].pose;
    for (int v = 0; v < V; ++v)
      if (p.view_used[v]) p.world_from_board[v] = Compose(Pose::FromRt(up.R, up.t), p.world_from_board[v]);
  }
  // Figures.
  s.cameras.resize(C);
  double total = 0;
  long n_total = 0;
  constexpr int kGrid = 8;
  for (int c = 0; c < C; ++c) {
    CameraQuality& q = s.cameras[c];
    q.name = rig->cameras[c].name;
    std::vector<int> cells(kGrid * kGrid, 0);
    std::vector<bool> counted(V, false);
    double sq = 0;
    for (const Obs& o : p.obs) {
      if (o.cam != c) continue;
      if (!o.inlier) {
        ++q.outliers;
        continue;
      }
      const Eigen::Vector2d e = PixelError(p.K[c], Compose(p.cam_from_world[c], p.world_from_board[o.view]), o);
      sq += e.squaredNorm();
      ++q.points;
      if (!counted[o.view]) counted[o.view] = true, ++q.views;
      s.residuals.push_back({c, o.px, e});
      const Intrinsics& K = p.K[c];
      ++cells[std::clamp(static_cast<int>(o.px.y() / K.height * kGrid), 0, kGrid - 1) * kGrid +
              std::clamp(static_cast<int>(o.px.x() / K.width * kGrid), 0, kGrid - 1)];
    }
    total += sq;
    n_total += q.points;
    q.rms_px = q.points ? std::sqrt(sq / q.points) : 0;
    q.coverage = std::count_if(cells.begin(), cells.end(), [](int k) { return k > 0; }) / double(kGrid * kGrid);
    q.poor_coverage = q.coverage < 0.5;
    if (q.poor_coverage) {
      q.warning = "the board covered only " + std::to_string(static_cast<int>(100 * q.coverage)) + "% of the image";
      s.warnings.push_back(q.name + ": " + q.warning);
    }
    rig->cameras[c].pose = p.cam_from_world[c];
    rig->cameras[c].has_pose = true;
    if (opt.refine_intrinsics) rig->cameras[c].intrinsics = p.K[c];
  }
  s.observations = static_cast<int>(n_total);
  s.rms_px = n_total ? std::sqrt(total / n_total) : 0;
  s.views_used = static_cast<int>(std::count(p.view_used.begin(), p.view_used.end(), true));
  s.world_from_board = p.world_from_board;
  s.view_used = p.view_used;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

}  // namespace mocap::calib
