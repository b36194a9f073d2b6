// Intrinsic calibration with outlier-view rejection and parameter uncertainties.
#include "calibrate/intrinsics.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <opencv2/calib3d.hpp>

#include "core/error.h"
#include "core/linalg.h"

namespace mocap::calib {

bool IntrinsicsOptions::IsValid(std::string* e) const {
  if (min_points_per_view < 4) return *e = "min_points_per_view must be at least 4", false;
  if (min_views < 2) return *e = "min_views must be at least 2", false;
  if (!(outlier_view_factor > 1)) return *e = "outlier_view_factor must exceed 1", false;
  return true;
}

namespace {

struct Fit {
  cv::Mat K, D;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat std_intr;  // OpenCV's order: fx fy cx cy k1 k2 p1 p2 k3 ...
  double rms = 0;
};

Fit RunOpenCv(const std::vector<const BoardView*>& views, const TargetSpec& t, cv::Size size,
              const IntrinsicsOptions& opt) {
  Fit fit;
  if (opt.model == LensModel::kPinholeRadtan) {
    std::vector<std::vector<cv::Point3f>> obj;
    std::vector<std::vector<cv::Point2f>> img;
    for (const BoardView* v : views) {
      obj.emplace_back();
      img.emplace_back();
      for (size_t i = 0; i < v->ids.size(); ++i) {
        const Eigen::Vector3d p = t.Point(v->ids[i]);
        obj.back().emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), 0.f);
        img.back().emplace_back(static_cast<float>(v->px[i].x()), static_cast<float>(v->px[i].y()));
      }
    }
    cv::Mat std_ext, per_view;
    int flags = opt.fix_k3 ? cv::CALIB_FIX_K3 : 0;
    fit.rms = cv::calibrateCamera(obj, img, size, fit.K, fit.D, fit.rvecs, fit.tvecs, fit.std_intr,
                                  std_ext, per_view, flags);
  } else {
    std::vector<cv::Mat> obj, img;
    for (const BoardView* v : views) {
      cv::Mat o(1, static_cast<int>(v->ids.size()), CV_64FC3), m(1, static_cast<int>(v->ids.size()), CV_64FC2);
      for (size_t i = 0; i < v->ids.size(); ++i) {
        const Eigen::Vector3d p = t.Point(v->ids[i]);
        o.at<cv::Vec3d>(0, static_cast<int>(i)) = cv::Vec3d(p.x(), p.y(), 0);
        m.at<cv::Vec2d>(0, static_cast<int>(i)) = cv::Vec2d(v->px[i].x(), v->px[i].y());
      }
      obj.push_back(o);
      img.push_back(m);
    }
    // Without CALIB_RECOMPUTE_EXTRINSIC fisheye::calibrate keeps its first, poor
    // board poses and converges badly.
    const int flags = cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW;
    fit.rms = cv::fisheye::calibrate(obj, img, size, fit.K, fit.D, fit.rvecs, fit.tvecs, flags,
                                     cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12));
  }
  return fit;
}

Intrinsics ToIntrinsics(const Fit& f, int w, int h, LensModel model) {
  Intrinsics K;
  K.width = w;
  K.height = h;
  K.model = model;
  K.fx = f.K.at<double>(0, 0);
  K.fy = f.K.at<double>(1, 1);
  K.cx = f.K.at<double>(0, 2);
  K.cy = f.K.at<double>(1, 2);
  const cv::Mat D = f.D.reshape(1, 1);
  for (int i = 0; i < std::min(K.NumDist(), static_cast<int>(D.total())); ++i) K.dist[i] = D.at<double>(0, i);
  return K;
}

// Per-point errors of one view with given intrinsics and board pose.
std::vector<Eigen::Vector2d> ViewErrors(const BoardView& v, const TargetSpec& t, const Intrinsics& K,
                                        const CameraPose& pose) {
  std::vector<Eigen::Vector2d> e;
  for (size_t i = 0; i < v.ids.size(); ++i) {
    Eigen::Vector2d px;
    if (!K.ProjectCam(pose.CamFromWorld(t.Point(v.ids[i])), &px)) px = Eigen::Vector2d(1e6, 1e6);
    e.push_back(px - v.px[i]);
  }
  return e;
}

// Pose of the board in a view with known intrinsics (for views that were dropped).
CameraPose SolveBoardPose(const BoardView& v, const TargetSpec& t, const Intrinsics& K) {
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (size_t i = 0; i < v.ids.size(); ++i) {
    const Eigen::Vector3d p = t.Point(v.ids[i]);
    const Eigen::Vector2d xn = K.Undistort(v.px[i]);
    obj.emplace_back(p.x(), p.y(), 0);
    img.emplace_back(xn.x(), xn.y());
  }
  cv::Mat rv, tv;
  cv::solvePnP(obj, img, cv::Mat::eye(3, 3, CV_64F), cv::noArray(), rv, tv);
  CameraPose pose;
  pose.rvec = Eigen::Vector3d(rv.at<double>(0), rv.at<double>(1), rv.at<double>(2));
  pose.tvec = Eigen::Vector3d(tv.at<double>(0), tv.at<double>(1), tv.at<double>(2));
  return pose;
}

// Standard deviations of the intrinsics from the Gauss-Newton normal matrix over all
// parameters (intrinsics and board poses), by central differences.
void Uncertainty(const std::vector<const BoardView*>& views, const TargetSpec& t,
                 const Intrinsics& K, const std::vector<CameraPose>& poses, const IntrinsicsOptions& opt,
                 IntrinsicsSummary* s) {
  const int nd = K.model == LensModel::kPinholeRadtan ? (opt.fix_k3 ? 4 : 5) : 4;
  const int ni = 4 + nd;
  const int nv = static_cast<int>(views.size());
  const int np = ni + 6 * nv;
  Eigen::MatrixXd JtJ = Eigen::MatrixXd::Zero(np, np);
  double sse = 0;
  int nres = 0;
  auto intr_param = [&](Intrinsics& k, int i) -> double& {
    if (i == 0) return k.fx;
    if (i == 1) return k.fy;
    if (i == 2) return k.cx;
    if (i == 3) return k.cy;
    return k.dist[i - 4];
  };
  for (int v = 0; v < nv; ++v) {
    const BoardView& view = *views[v];
    const int m = static_cast<int>(view.ids.size());
    Eigen::MatrixXd J(2 * m, ni + 6);
    const auto e0 = ViewErrors(view, t, K, poses[v]);
    for (const auto& e : e0) sse += e.squaredNorm();
    nres += 2 * m;
    for (int j = 0; j < ni + 6; ++j) {
      Intrinsics kp = K, km = K;
      CameraPose pp = poses[v], pm = poses[v];
      double h;
      if (j < ni) {
        h = j < 4 ? 1e-3 : 1e-6;
        intr_param(kp, j) += h;
        intr_param(km, j) -= h;
      } else {
        h = 1e-7;
        const int q = j - ni;
        (q < 3 ? pp.rvec(q) : pp.tvec(q - 3)) += h;
        (q < 3 ? pm.rvec(q) : pm.tvec(q - 3)) -= h;
      }
      const auto ep = ViewErrors(view, t, kp, pp), em = ViewErrors(view, t, km, pm);
      for (int i = 0; i < m; ++i) {
        const Eigen::Vector2d d = (ep[i] - em[i]) / (2 * h);
        J(2 * i, j) = d.x();
        J(2 * i + 1, j) = d.y();
      }
    }
    const Eigen::MatrixXd JtJv = J.transpose() * J;
    const int off = ni + 6 * v;
    JtJ.topLeftCorner(ni, ni) += JtJv.topLeftCorner(ni, ni);
    JtJ.block(0, off, ni, 6) += JtJv.topRightCorner(ni, 6);
    JtJ.block(off, 0, 6, ni) += JtJv.bottomLeftCorner(6, ni);
    JtJ.block(off, off, 6, 6) += JtJv.bottomRightCorner(6, 6);
  }
  const double sigma2 = nres > np ? sse / (nres - np) : 0;
  const Eigen::MatrixXd cov = JtJ.ldlt().solve(Eigen::MatrixXd::Identity(np, np)) * sigma2;
  for (int i = 0; i < 4; ++i) s->std_fxfycxcy[i] = std::sqrt(std::max(0.0, cov(i, i)));
  for (int i = 0; i < nd; ++i) s->std_dist[i] = std::sqrt(std::max(0.0, cov(4 + i, 4 + i)));
}

// Standard deviation of a view's board points across their main direction (metres):
// near zero for points on one line, which pin no homography down (and make
// fisheye::calibrate's initialisation fail an assertion).
double SpreadAcross(const BoardView& v, const TargetSpec& t) {
  if (v.ids.size() < 3) return 0;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (int id : v.ids) mean += t.Point(id).head<2>();
  mean /= static_cast<double>(v.ids.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (int id : v.ids) {
    const Eigen::Vector2d d = t.Point(id).head<2>() - mean;
    cov += d * d.transpose();
  }
  cov /= static_cast<double>(v.ids.size());
  return std::sqrt(MinorEigenvalueSym2(cov));
}

}  // namespace

IntrinsicsSummary CalibrateIntrinsics(const std::vector<BoardView>& all, const TargetSpec& target,
                                      int width, int height, const IntrinsicsOptions& opt) {
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("intrinsics: " + err);
  IntrinsicsSummary s;
  std::vector<bool> usable(all.size(), false);
  s.views.resize(all.size());
  std::vector<std::string> missing;
  for (size_t i = 0; i < all.size(); ++i) {
    s.views[i].name = all[i].name;
    s.views[i].points = static_cast<int>(all[i].ids.size());
    if (static_cast<int>(all[i].ids.size()) < opt.min_points_per_view) {
      s.views[i].used = false;
      s.views[i].reason = all[i].ids.empty() ? "target not found" : "too few points";
      missing.push_back(all[i].name);
    } else if (SpreadAcross(all[i], target) < 0.5 * target.square) {
      s.views[i].used = false;
      s.views[i].reason = "points nearly on a line (too little of the board seen)";
    } else if (all[i].width != width || all[i].height != height) {
      s.views[i].used = false;
      s.views[i].reason = "image size differs from the camera's";
    } else {
      usable[i] = true;
    }
  }
  auto count = [&] { return static_cast<int>(std::count(usable.begin(), usable.end(), true)); };
  if (count() < opt.min_views) {
    std::string list;
    for (size_t i = 0; i < missing.size() && i < 5; ++i) list += (i ? ", " : "") + missing[i];
    throw Error("intrinsics: only " + std::to_string(count()) + " of " + std::to_string(all.size()) +
                " views show the target " + target.text + " (need " + std::to_string(opt.min_views) +
                ")" + (list.empty() ? "" : "; not found in " + list));
  }
  Fit fit;
  std::vector<const BoardView*> used;
  std::vector<int> used_idx;
  for (int round = 0; round < 10; ++round) {
    used.clear();
    used_idx.clear();
    for (size_t i = 0; i < all.size(); ++i)
      if (usable[i]) used.push_back(&all[i]), used_idx.push_back(static_cast<int>(i));
    try {
      fit = RunOpenCv(used, target, cv::Size(width, height), opt);
    } catch (const cv::Exception& e) {
      throw Error("intrinsics: OpenCV could not calibrate from the " + std::to_string(used.size()) + " views of " +
                  target.text + " (" + e.err + ")");
    }
    if (!std::isfinite(fit.rms)) throw Error("intrinsics: the calibration diverged (" + target.text + ")");
    // Views that fit much worse than the rest (a misdetected board, motion blur) go.
    const Intrinsics K = ToIntrinsics(fit, width, height, opt.model);
    std::vector<double> rms;
    for (size_t k = 0; k < used.size(); ++k) {
      CameraPose pose;
      pose.rvec = Eigen::Vector3d(fit.rvecs[k].at<double>(0), fit.rvecs[k].at<double>(1), fit.rvecs[k].at<double>(2));
      pose.tvec = Eigen::Vector3d(fit.tvecs[k].at<double>(0), fit.tvecs[k].at<double>(1), fit.tvecs[k].at<double>(2));
      double sq = 0;
      for (const auto& e : ViewErrors(*used[k], target, K, pose)) sq += e.squaredNorm();
      rms.push_back(std::sqrt(sq / used[k]->ids.size()));
    }
    std::vector<double> sorted = rms;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double med = sorted[sorted.size() / 2];
    int worst = -1;
    for (size_t k = 0; k < rms.size(); ++k)
      if (rms[k] > opt.outlier_view_factor * med && rms[k] > opt.outlier_view_min_px &&
          (worst < 0 || rms[k] > rms[worst]))
        worst = static_cast<int>(k);
    if (worst < 0 || count() <= opt.min_views) break;
    usable[used_idx[worst]] = false;
    char buf[120];
    std::snprintf(buf, sizeof(buf), "outlier view: RMS %.2f px against a median of %.2f px", rms[worst], med);
    s.views[used_idx[worst]].used = false;
    s.views[used_idx[worst]].reason = buf;
  }
  s.intrinsics = ToIntrinsics(fit, width, height, opt.model);
  s.rms_px = fit.rms;
  std::vector<CameraPose> poses;
  for (size_t k = 0; k < used.size(); ++k) {
    CameraPose p;
    p.rvec = Eigen::Vector3d(fit.rvecs[k].at<double>(0), fit.rvecs[k].at<double>(1), fit.rvecs[k].at<double>(2));
    p.tvec = Eigen::Vector3d(fit.tvecs[k].at<double>(0), fit.tvecs[k].at<double>(1), fit.tvecs[k].at<double>(2));
    poses.push_back(p);
  }
  // Per-view figures, for dropped views too.
  constexpr int kGrid = 8;
  std::vector<int> cells(kGrid * kGrid, 0);
  for (size_t i = 0; i < all.size(); ++i) {
    ViewQuality& q = s.views[i];
    if (all[i].ids.size() < 4 || all[i].width != width) continue;
    const auto it = std::find(used_idx.begin(), used_idx.end(), static_cast<int>(i));
    const CameraPose pose = it != used_idx.end() ? poses[it - used_idx.begin()]
                                                 : SolveBoardPose(all[i], target, s.intrinsics);
    q.rvec = pose.rvec;
    q.tvec = pose.tvec;
    double sq = 0;
    for (const auto& e : ViewErrors(all[i], target, s.intrinsics, pose)) sq += e.squaredNorm();
    q.rms_px = std::sqrt(sq / all[i].ids.size());
    if (q.used) {
      ++s.views_used;
      s.points_used += q.points;
      for (const auto& p : all[i].px)
        ++cells[std::clamp(static_cast<int>(p.y() / height * kGrid), 0, kGrid - 1) * kGrid +
                std::clamp(static_cast<int>(p.x() / width * kGrid), 0, kGrid - 1)];
    }
  }
  {
    std::vector<double> r;
    for (const ViewQuality& q : s.views)
      if (q.used) r.push_back(q.rms_px);
    std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
    for (const ViewQuality& q : s.views)
      if (q.used && q.rms_px > opt.outlier_view_factor * r[r.size() / 2]) {
        char buf[300];
        std::snprintf(buf, sizeof(buf), "view %s fits worse than the others (RMS %.2f px, median %.2f px): kept",
                      q.name.c_str(), q.rms_px, r[r.size() / 2]);
        s.warnings.push_back(buf);
      }
  }
  s.coverage = std::count_if(cells.begin(), cells.end(), [](int k) { return k > 0; }) / double(kGrid * kGrid);
  if (s.coverage < 0.6)
    s.warnings.push_back("poor coverage: the target covered only " +
                         std::to_string(static_cast<int>(100 * s.coverage)) +
                         "% of the image; distortion near the edges is extrapolated");
  Uncertainty(used, target, s.intrinsics, poses, opt, &s);
  return s;
}

}  // namespace mocap::calib
