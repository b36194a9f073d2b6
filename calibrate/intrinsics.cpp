// Intrinsic calibration with outlier-view and outlier-point rejection and parameter
// uncertainties; fisheye-kb fitted with Ceres from a focal-length search.
#include "calibrate/intrinsics.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <Eigen/Cholesky>
#include <opencv2/calib3d.hpp>

#include "core/error.h"
#include "core/linalg.h"

namespace mocap::calib {

bool IntrinsicsOptions::IsValid(std::string* e) const {
  if (min_points_per_view < 4) return *e = "min_points_per_view must be at least 4", false;
  if (min_views < 2) return *e = "min_views must be at least 2", false;
  if (!(outlier_view_factor > 1)) return *e = "outlier_view_factor must exceed 1", false;
  if (!(outlier_point_sigmas > 1)) return *e = "outlier_point_sigmas must exceed 1", false;
  if (!(outlier_point_min_px > 0)) return *e = "outlier_point_min_px must be positive", false;
  if (!(outlier_view_min_px > 0)) return *e = "the view drop threshold (--drop-view-px) must be a positive number of pixels", false;
  return true;
}

namespace {

struct Fit {
  cv::Mat K, D;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat std_intr;  // OpenCV's order: fx fy cx cy k1 k2 p1 p2 k3 ...
  double rms = 0;
  std::vector<int> unposed;  // fisheye: views no board pose was found for (nothing fitted)
};

Fit FitFisheye(const std::vector<const BoardView*>& views, const TargetSpec& t, cv::Size size);

// Calibration of the used views: OpenCV's calibrateCamera for radtan, FitFisheye for KB.
Fit RunFit(const std::vector<const BoardView*>& views, const TargetSpec& t, cv::Size size,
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
    fit = FitFisheye(views, t, size);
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

// Pose of the board in a view with known intrinsics (for views that were dropped); the
// camera's own pose (board behind it, every error large) when it cannot be solved.
CameraPose SolveBoardPose(const BoardView& v, const TargetSpec& t, const Intrinsics& K) {
  std::vector<Eigen::Vector2d> obj, img;
  for (size_t i = 0; i < v.ids.size(); ++i) {
    obj.push_back(t.Point(v.ids[i]).head<2>());
    img.push_back(K.Undistort(v.px[i]));
  }
  CameraPose pose;
  if (!PlanarBoardPose(obj, img, &pose)) pose = CameraPose();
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
// near zero for points on one line, which pin no homography (nor board pose) down.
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

// Board poses of a fit, in the order of its views.
std::vector<CameraPose> PosesOf(const Fit& f) {
  std::vector<CameraPose> poses(f.rvecs.size());
  for (size_t k = 0; k < poses.size(); ++k) {
    poses[k].rvec = Eigen::Vector3d(f.rvecs[k].at<double>(0), f.rvecs[k].at<double>(1), f.rvecs[k].at<double>(2));
    poses[k].tvec = Eigen::Vector3d(f.tvecs[k].at<double>(0), f.tvecs[k].at<double>(1), f.tvecs[k].at<double>(2));
  }
  return poses;
}

// Single misplaced corners (a detector's occasional miss by pixels) are taken out of the
// used views: those further than outlier_point_sigmas robust standard deviations (from
// the median error, of all views or of their own if that is larger) and
// outlier_point_min_px from where the fit puts them. A view left with too few points is
// dropped, saying so. Returns the number of points taken out.
int RejectOutlierPoints(const std::vector<const BoardView*>& used, const std::vector<int>& used_idx,
                        const TargetSpec& target, const Intrinsics& K, const std::vector<CameraPose>& poses,
                        const IntrinsicsOptions& opt, std::vector<BoardView>* all, std::vector<bool>* usable,
                        IntrinsicsSummary* s) {
  std::vector<std::vector<double>> norms(used.size());
  std::vector<double> pooled;
  for (size_t k = 0; k < used.size(); ++k)
    for (const auto& e : ViewErrors(*used[k], target, K, poses[k]))
      norms[k].push_back(e.norm()), pooled.push_back(e.norm());
  if (pooled.empty()) return 0;
  std::nth_element(pooled.begin(), pooled.begin() + pooled.size() / 2, pooled.end());
  // The median length of a 2-D Gaussian error of sd sigma per axis is 1.1774 sigma.
  constexpr double kMedianToSigma = 1 / 1.1774;
  const double sigma_all = kMedianToSigma * pooled[pooled.size() / 2];
  int rejected = 0;
  for (size_t k = 0; k < used.size(); ++k) {
    // A view that fits worse as a whole (blur, a lens the model does not quite fit) is
    // judged by its own spread: only a corner apart from its own view's is misplaced.
    std::vector<double> own = norms[k];
    std::nth_element(own.begin(), own.begin() + own.size() / 2, own.end());
    const double sigma = std::max(sigma_all, kMedianToSigma * own[own.size() / 2]);
    const double limit = std::max(opt.outlier_point_min_px, opt.outlier_point_sigmas * sigma);
    const int i_view = used_idx[k];
    BoardView& v = (*all)[i_view];
    size_t kept = 0;
    for (size_t i = 0; i < v.ids.size(); ++i) {
      if (norms[k][i] > limit) {
        ++rejected;
        ++s->views[i_view].points_rejected;
        continue;
      }
      v.ids[kept] = v.ids[i];
      v.px[kept] = v.px[i];
      ++kept;
    }
    v.ids.resize(kept);
    v.px.resize(kept);
    if (static_cast<int>(kept) < opt.min_points_per_view || SpreadAcross(v, target) < 0.5 * target.square) {
      (*usable)[i_view] = false;
      s->views[i_view].used = false;
      s->views[i_view].reason = "too few points left once misplaced corners were taken out";
    }
  }
  return rejected;
}

// ---- fisheye-kb: an initial guess of our own, then a Ceres refinement ----
// OpenCV's fisheye::calibrate starts from f = max(width, height) / pi and no distortion;
// at that focal length the points near an 800 x 600 image's corners are more than 90
// degrees off axis, their undistortion fails and its homography initialisation asserts
// (fabs(norm_u1) > 0). Here the focal length is found first by a search over the
// equidistant lens (KB with no distortion terms, principal point at the image centre,
// every board posed by PnP), then all parameters and board poses are refined together.

// Points further off axis than this are not used to pose a board during the search (the
// plane's image is not defined at 90 degrees).
constexpr double kMaxSearchThetaRad = 1.4;

// Board pose in a view through an equidistant lens of focal length f centred at c, and
// the view's RMS (px) with it; +inf when the board cannot be posed.
double EquidistantViewRms(const BoardView& v, const TargetSpec& t, const Intrinsics& K, CameraPose* pose) {
  std::vector<Eigen::Vector2d> obj, img;
  for (size_t i = 0; i < v.ids.size(); ++i) {
    const Eigen::Vector2d d((v.px[i].x() - K.cx) / K.fx, (v.px[i].y() - K.cy) / K.fy);
    const double th = d.norm();  // equidistant: the angle off axis is r / f
    if (th >= kMaxSearchThetaRad) continue;
    const Eigen::Vector2d xn = th < 1e-12 ? d : Eigen::Vector2d(d * (std::tan(th) / th));
    const Eigen::Vector3d p = t.Point(v.ids[i]);
    obj.emplace_back(p.x(), p.y());
    img.push_back(xn);
  }
  if (2 * obj.size() < v.ids.size() || !PlanarBoardPose(obj, img, pose)) return std::numeric_limits<double>::infinity();
  double sq = 0;
  for (const auto& e : ViewErrors(v, t, K, *pose)) sq += e.squaredNorm();
  return std::sqrt(sq / static_cast<double>(v.ids.size()));
}

// The focal length (px) of the equidistant lens that fits the views best: the median of
// the views' RMS, minimised over a logarithmic scan and then a finer one around the best.
double SearchFocal(const std::vector<const BoardView*>& views, const TargetSpec& t, cv::Size size) {
  Intrinsics K;
  K.width = size.width;
  K.height = size.height;
  K.model = LensModel::kFisheyeKB;
  K.cx = 0.5 * (size.width - 1);
  K.cy = 0.5 * (size.height - 1);
  auto score = [&](double f) {
    K.fx = K.fy = f;
    std::vector<double> rms;
    CameraPose pose;
    for (const BoardView* v : views) rms.push_back(EquidistantViewRms(*v, t, K, &pose));
    std::nth_element(rms.begin(), rms.begin() + rms.size() / 2, rms.end());
    return rms[rms.size() / 2];
  };
  // From a 150-degree to a 20-degree field across the diagonal, in steps of 4%, then 0.5%.
  const double half_diag = 0.5 * std::hypot(size.width, size.height);
  double best_f = 0, best = std::numeric_limits<double>::infinity();
  for (double f = half_diag / 2.6; f < half_diag / 0.17; f *= 1.04) {
    const double r = score(f);
    if (r < best) best = r, best_f = f;
  }
  if (!std::isfinite(best)) return 0;
  const double centre = best_f;
  for (int i = -8; i <= 8; ++i) {
    const double f = centre * std::pow(1.005, i);
    const double r = score(f);
    if (r < best) best = r, best_f = f;
  }
  return best_f;
}

// Reprojection of one board point through KB intrinsics {fx fy cx cy k1 k2 k3 k4} at a
// board pose {rvec tvec} (cam_from_board).
struct KbReprojection {
  KbReprojection(const Eigen::Vector3d& p, const Eigen::Vector2d& obs) : P(p), px(obs) {}
  template <typename T>
  bool operator()(const T* intr, const T* pose, T* r) const {
    const T p[3] = {T(P.x()), T(P.y()), T(P.z())};
    T pc[3];
    ceres::AngleAxisRotatePoint(pose, p, pc);
    for (int k = 0; k < 3; ++k) pc[k] += pose[3 + k];
    if (!(pc[2] > T(1e-9))) return false;
    const T x = pc[0] / pc[2], y = pc[1] / pc[2];
    T xd, yd;
    Intrinsics::DistortWith(LensModel::kFisheyeKB, intr + 4, x, y, &xd, &yd);
    r[0] = intr[0] * xd + intr[2] - T(px.x());
    r[1] = intr[1] * yd + intr[3] - T(px.y());
    return true;
  }
  Eigen::Vector3d P;
  Eigen::Vector2d px;
};

Fit FitFisheye(const std::vector<const BoardView*>& views, const TargetSpec& t, cv::Size size) {
  Fit fit;
  const double f0 = SearchFocal(views, t, size);
  if (!(f0 > 0)) throw Error("intrinsics: no focal length poses the boards of " + t.text + " (fisheye-kb)");
  Intrinsics K0;
  K0.width = size.width;
  K0.height = size.height;
  K0.model = LensModel::kFisheyeKB;
  K0.fx = K0.fy = f0;
  K0.cx = 0.5 * (size.width - 1);
  K0.cy = 0.5 * (size.height - 1);
  std::array<double, 8> intr{K0.fx, K0.fy, K0.cx, K0.cy, 0, 0, 0, 0};
  std::vector<std::array<double, 6>> poses(views.size());
  for (size_t k = 0; k < views.size(); ++k) {
    CameraPose pose;
    if (!std::isfinite(EquidistantViewRms(*views[k], t, K0, &pose))) {
      fit.unposed.push_back(static_cast<int>(k));
      continue;
    }
    poses[k] = {pose.rvec.x(), pose.rvec.y(), pose.rvec.z(), pose.tvec.x(), pose.tvec.y(), pose.tvec.z()};
  }
  if (!fit.unposed.empty()) return fit;

  ceres::Problem problem;
  for (size_t k = 0; k < views.size(); ++k)
    for (size_t i = 0; i < views[k]->ids.size(); ++i)
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<KbReprojection, 2, 8, 6>(
                                   new KbReprojection(t.Point(views[k]->ids[i]), views[k]->px[i])),
                               nullptr, intr.data(), poses[k].data());
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;  // board poses eliminated
  so.max_num_iterations = 200;
  so.function_tolerance = 1e-14;
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  bool finite = summary.termination_type != ceres::FAILURE && intr[0] > 0 && intr[1] > 0;
  for (double v : intr) finite = finite && std::isfinite(v);
  if (!finite)
    throw Error("intrinsics: the fisheye-kb calibration from the " + std::to_string(views.size()) + " views of " +
                t.text + " diverged (" + summary.message + ")");
  fit.K = (cv::Mat_<double>(3, 3) << intr[0], 0, intr[2], 0, intr[1], intr[3], 0, 0, 1);
  fit.D = (cv::Mat_<double>(1, 4) << intr[4], intr[5], intr[6], intr[7]);
  double sq = 0;
  long n = 0;
  const Intrinsics K = ToIntrinsics(fit, size.width, size.height, LensModel::kFisheyeKB);
  for (size_t k = 0; k < views.size(); ++k) {
    fit.rvecs.push_back((cv::Mat_<double>(3, 1) << poses[k][0], poses[k][1], poses[k][2]));
    fit.tvecs.push_back((cv::Mat_<double>(3, 1) << poses[k][3], poses[k][4], poses[k][5]));
    CameraPose pose;
    pose.rvec = Eigen::Vector3d(poses[k][0], poses[k][1], poses[k][2]);
    pose.tvec = Eigen::Vector3d(poses[k][3], poses[k][4], poses[k][5]);
    for (const auto& e : ViewErrors(*views[k], t, K, pose)) sq += e.squaredNorm(), ++n;
  }
  fit.rms = std::sqrt(sq / static_cast<double>(std::max(1L, n)));  // as OpenCV's figure
  return fit;
}

}  // namespace

// Limits beyond which a calibration is refused: board corners fit within a pixel or
// two, a focal length known to 5%, no focal length of 50 image widths or more.
constexpr double kMaxIntrinsicsRmsPx = 5.0;
constexpr double kMaxFocalRelativeSd = 0.05;
constexpr double kMaxFocalImageWidths = 50.0;
constexpr double kNoiseFloorPx = 0.1;
// Two views whose every corner is within this of the other's are one view.
constexpr double kSameViewPx = 0.5;

IntrinsicsSummary CalibrateIntrinsics(const std::vector<BoardView>& input, const TargetSpec& target,
                                      int width, int height, const IntrinsicsOptions& opt) {
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("intrinsics: " + err);
  IntrinsicsSummary s;
  std::vector<BoardView> all = input;  // points found to be outliers are taken out of these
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
    // A view the same as an earlier one (the same image given twice, or a board and
    // camera that did not move) adds no information, but would count as independent
    // evidence in the fit and in its standard deviations.
    for (size_t j = 0; usable[i] && j < i; ++j) {
      if (!usable[j] || all[j].ids != all[i].ids) continue;
      double far = 0;
      for (size_t k = 0; k < all[i].px.size(); ++k) far = std::max(far, (all[i].px[k] - all[j].px[k]).norm());
      if (far < kSameViewPx) {
        usable[i] = false;
        s.views[i].used = false;
        s.views[i].reason = "the same view as " + all[j].name;
      }
    }
  }
  auto count = [&] { return static_cast<int>(std::count(usable.begin(), usable.end(), true)); };
  if (count() < opt.min_views) {
    std::string list;
    for (size_t i = 0; i < missing.size() && i < 5; ++i) list += (i ? ", " : "") + missing[i];
    int same = 0;
    for (const ViewQuality& q : s.views) same += q.reason.rfind("the same view as ", 0) == 0;
    throw Error("intrinsics: only " + std::to_string(count()) + " of " + std::to_string(all.size()) +
                " views show the target " + target.text + (same ? " as views of their own" : "") + " (need " +
                std::to_string(opt.min_views) + ")" + (list.empty() ? "" : "; not found in " + list) +
                (missing.size() > 5 ? " and " + std::to_string(missing.size() - 5) + " more" : "") +
                (same ? "; " + std::to_string(same) + " are the same view as another" : ""));
  }
  Fit fit;
  std::vector<const BoardView*> used;
  std::vector<int> used_idx;
  const bool reject_points =
      opt.reject_points == IntrinsicsOptions::PointRejection::kOn ||
      (opt.reject_points == IntrinsicsOptions::PointRejection::kAuto && opt.model == LensModel::kFisheyeKB);
  for (int pass = 0;; ++pass) {
    for (int round = 0; round < 10; ++round) {
      for (;;) {
        used.clear();
        used_idx.clear();
        for (size_t i = 0; i < all.size(); ++i)
          if (usable[i]) used.push_back(&all[i]), used_idx.push_back(static_cast<int>(i));
        if (count() < opt.min_views)
          throw Error("intrinsics: only " + std::to_string(count()) + " of " + std::to_string(all.size()) +
                      " views of " + target.text + " could be posed (need " + std::to_string(opt.min_views) + ")");
        try {
          fit = RunFit(used, target, cv::Size(width, height), opt);
        } catch (const cv::Exception& e) {
          throw Error("intrinsics: OpenCV could not calibrate from the " + std::to_string(used.size()) +
                      " views of " + target.text + " (" + e.err + ")");
        }
        if (fit.unposed.empty()) break;
        // Views no board pose fits at the initial focal length are left out, named.
        for (int k : fit.unposed) {
          usable[used_idx[k]] = false;
          s.views[used_idx[k]].used = false;
          s.views[used_idx[k]].reason = "no board pose fits the initial focal length";
        }
      }
      if (!std::isfinite(fit.rms)) throw Error("intrinsics: the calibration diverged (" + target.text + ")");
      // Views that fit much worse than the rest (a misdetected board, motion blur) go.
      const Intrinsics K = ToIntrinsics(fit, width, height, opt.model);
      const std::vector<CameraPose> fit_poses = PosesOf(fit);
      std::vector<double> rms;
      for (size_t k = 0; k < used.size(); ++k) {
        double sq = 0;
        for (const auto& e : ViewErrors(*used[k], target, K, fit_poses[k])) sq += e.squaredNorm();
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
    // Then single misplaced corners go, and the views are fitted again.
    if (pass == 2 || !reject_points || RejectOutlierPoints(used, used_idx, target, ToIntrinsics(fit, width, height, opt.model),
                                         PosesOf(fit), opt, &all, &usable, &s) == 0)
      break;
  }
  s.intrinsics = ToIntrinsics(fit, width, height, opt.model);
  s.rms_px = fit.rms;
  const std::vector<CameraPose> poses = PosesOf(fit);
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
      s.points_used += static_cast<int>(all[i].ids.size());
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
  // Views that do not determine the camera (all facing it, the same view repeated) give
  // a focal length far off or barely constrained: refuse rather than write it.
  // The standard deviations scale with the RMS; a fit with almost no residual (perfect
  // images) is judged as if its corners were kNoiseFloorPx off.
  const Intrinsics& K = s.intrinsics;
  const double to_floor = s.rms_px > 0 ? std::max(1.0, kNoiseFloorPx / s.rms_px) : 1e12;
  const double rel_sd = to_floor * std::max(s.std_fxfycxcy[0] / K.fx, s.std_fxfycxcy[1] / K.fy);
  if (!(s.rms_px <= kMaxIntrinsicsRmsPx) || !(rel_sd <= kMaxFocalRelativeSd) ||
      !(K.fx < kMaxFocalImageWidths * width && K.fy < kMaxFocalImageWidths * width)) {
    char buf[400];
    std::snprintf(buf, sizeof(buf),
                  "intrinsics: the %d views do not determine the camera (RMS %.3g px, fx %.6g px with sd %.3g%%): "
                  "show the board tilted by 30-50 degrees, in different directions, in more views",
                  s.views_used, s.rms_px, K.fx, 100 * rel_sd);
    throw Error(buf);
  }
  return s;
}

}  // namespace mocap::calib
