// Rig calibration from board views seen by several cameras at once, held to the rig that
// rendered them. The calibration leaves the rig in its own upright frame (Z from the
// cameras' mean up, X from the first camera posed, origin under the boards), so it is
// compared with the truth after the rigid alignment of the camera centres that maps it
// best onto the truth (no scale: the board's printed size fixes it).
//
// The tolerances come from the noise: for the cameras and board views of each test, the
// first-order covariance of the least-squares solution (sigma^2 (J^T J)^-1, J the
// Jacobian of the reprojection errors at the truth, sigma the corners' error per axis)
// is carried through that same alignment, giving each camera's expected centre and
// orientation error. A calibration that loses accuracy anywhere (initialisation, loss,
// parametrisation, frame) shows as errors beyond those.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <set>
#include <tuple>

#include <Eigen/Dense>

#include "board_util.h"
#include "calibrate/geometry.h"
#include "calibrate/rig_boards.h"
#include "core/error.h"
#include "core/rotation.h"
#include "data-synth/rig.h"

namespace mocap::calib::rig_boards_test {
namespace {

using testing::PatternFor;
using testing::RenderAndDetect;
using Views = std::vector<std::vector<BoardView>>;  // [camera][view]

// Exact (noise-free) points: the solution is the truth up to the solver's tolerances
// (1e-12 relative) and the double arithmetic over a rig some 10 m across.
constexpr double kExactCentreM = 1e-6;
constexpr double kExactAngleRad = 1e-7;
constexpr double kExactRmsPx = 1e-5;
// An error beyond this many of the expected standard deviations is not noise: for the
// 1..3 degrees of freedom of a camera's centre or orientation error the chance of it is
// below 1e-4 per camera.
constexpr double kSigmas = 4.0;
// The RMS over all cameras of the centre errors against its expectation: with 4 cameras
// (12 coordinates less the 6 the alignment takes) a draw's mean square exceeds four
// times its expectation with a chance of about 5e-4 (chi-square, 6 degrees of freedom).
constexpr double kRmsFactor = 2.0;
// Least squares fits the detections at least as well as the truth does (the truth is one
// of the candidates); a fit much better than that would be fitting the noise away: with
// ~100 parameters over ~1000 coordinates the expected residual is sqrt(0.9) of the noise,
// so below this fraction something else is wrong.
constexpr double kMinRmsOfNoise = 0.8;
// Gaussian noise per axis for the tests on the true points: about the corner errors
// on rendered boards (0.03..0.2 px, BoardDetect.* and the rendered tests below).
constexpr double kNoisePx = 0.1;
// A detected point farther than this from its true position is on the wrong square (the
// squares are 20 px and more across here); it is left out of the noise figure.
constexpr double kWrongPx = 3.0;

struct Scene {
  Rig truth;
  TargetSpec spec;
  synth::BoardPattern board;
  std::vector<CameraPose> poses;  // world_from_board per view
};

// `radius_m` > 0: the ring's radius instead of the studio's 4.5 m.
Scene MakeScene(const std::string& rig_spec, const std::string& target, int views, uint64_t seed,
                double radius_m = 0) {
  Scene s;
  synth::StudioOptions so = synth::ParseRigSpec(rig_spec);
  if (radius_m > 0) so.radius = radius_m;
  s.truth = synth::MakeStudioRig(so);
  s.spec = TargetSpec::Parse(target);
  s.board = PatternFor(s.spec);
  synth::BoardViewsOptions vo;
  vo.views = views;
  vo.seed = seed;
  s.poses = synth::MakeBoardPoses(s.truth, s.board, vo);
  return s;
}

// The true pixels of every point a camera sees, with Gaussian noise per axis.
Views TrueViews(const Scene& s, double sigma_px, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  Views views(s.truth.size(), std::vector<BoardView>(s.poses.size()));
  for (int c = 0; c < s.truth.size(); ++c)
    for (size_t v = 0; v < s.poses.size(); ++v) {
      const Camera& cam = s.truth.cameras[c];
      BoardView& bv = views[c][v];
      bv.name = cam.name + "/view" + std::to_string(v);
      bv.width = cam.intrinsics.width;
      bv.height = cam.intrinsics.height;
      for (const auto& t : synth::TrueBoardPoints(cam, s.board, s.poses[v], 2.0)) {
        bv.ids.push_back(t.id);
        bv.px.push_back(t.px + sigma_px * Eigen::Vector2d(n(rng), n(rng)));
      }
    }
  return views;
}

// Every camera's rendered views, detected.
Views RenderedViews(const Scene& s, const synth::BoardRenderOptions& opt) {
  Views views;
  for (int c = 0; c < s.truth.size(); ++c)
    views.push_back(RenderAndDetect(s.truth.cameras[c], s.spec, s.board, s.poses, opt, c));
  return views;
}

// The detections' error per axis against the true pixels (points on a wrong square left
// out and counted).
struct DetectionNoise {
  double sigma_px = 0;
  int points = 0, wrong = 0;
};
DetectionNoise MeasureNoise(const Scene& s, const Views& views) {
  DetectionNoise d;
  double sq = 0;
  for (int c = 0; c < s.truth.size(); ++c)
    for (size_t v = 0; v < s.poses.size(); ++v) {
      std::map<int, Eigen::Vector2d> truth;
      for (const auto& t : synth::TrueBoardPoints(s.truth.cameras[c], s.board, s.poses[v])) truth[t.id] = t.px;
      const BoardView& bv = views[c][v];
      for (size_t i = 0; i < bv.ids.size(); ++i) {
        auto it = truth.find(bv.ids[i]);
        const double e = it == truth.end() ? 1e9 : (bv.px[i] - it->second).norm();
        if (e > kWrongPx) {
          ++d.wrong;
          continue;
        }
        sq += e * e;
        ++d.points;
      }
    }
  d.sigma_px = d.points ? std::sqrt(sq / (2.0 * d.points)) : 0;
  return d;
}

// The RMS reprojection error of the true rig and board poses over the detections used
// (points on a wrong square left out).
double TruthRmsPx(const Scene& s, const Views& views, int min_points) {
  double sq = 0;
  long n = 0;
  for (int c = 0; c < s.truth.size(); ++c)
    for (size_t v = 0; v < s.poses.size(); ++v) {
      const BoardView& bv = views[c][v];
      if (static_cast<int>(bv.ids.size()) < min_points) continue;
      const Camera& cam = s.truth.cameras[c];
      for (size_t i = 0; i < bv.ids.size(); ++i) {
        Eigen::Vector2d p;
        if (!cam.intrinsics.ProjectCam(cam.pose.CamFromWorld(s.poses[v].CamFromWorld(s.spec.Point(bv.ids[i]))), &p))
          continue;
        const double e2 = (p - bv.px[i]).squaredNorm();
        if (e2 > kWrongPx * kWrongPx) continue;
        sq += e2;
        ++n;
      }
    }
  return n ? std::sqrt(sq / n) : 0;
}

// Each camera's centre error (aligned minus true) and orientation error (rotation vector
// of aligned-estimate times truth^-1), after the rigid alignment of the centres.
Eigen::VectorXd AlignedErrors(const std::vector<CameraPose>& est, const Rig& truth) {
  const int C = truth.size();
  std::vector<Eigen::Vector3d> a, b;
  for (int c = 0; c < C; ++c) {
    a.push_back(est[c].CentreInWorld());
    b.push_back(truth.cameras[c].pose.CentreInWorld());
  }
  const Similarity sim = AlignPoints(a, b, false);
  Eigen::VectorXd e(6 * C);
  for (int c = 0; c < C; ++c) {
    e.segment<3>(6 * c) = sim(a[c]) - b[c];
    const Eigen::AngleAxisd d(est[c].R() * sim.R.transpose() * truth.cameras[c].pose.R().transpose());
    e.segment<3>(6 * c + 3) = d.angle() * d.axis();
  }
  return e;
}

// The expected error of each camera's centre and orientation after the alignment, for
// corner noise `sigma_px` per axis on the points of `views` (first-order covariance of
// the adjustment over camera and board poses, at the truth).
struct Expected {
  std::vector<double> centre_sd_m, angle_sd_rad;  // sqrt(E|error|^2) per camera
  double centre_rms_m = 0, angle_rms_rad = 0;     // over all cameras
};
Expected ExpectedErrors(const Scene& s, const Views& views, double sigma_px, int min_points) {
  const int C = s.truth.size(), V = static_cast<int>(s.poses.size());
  // Parameters: the rvec and tvec of cameras 1.. (camera 0 fixes the frame; any choice
  // gives the same aligned errors) and of every view's board.
  std::vector<int> view_index(V, -1);
  int P = 6 * (C - 1);
  for (int v = 0; v < V; ++v)
    for (int c = 0; c < C; ++c)
      if (static_cast<int>(views[c][v].ids.size()) >= min_points && view_index[v] < 0) view_index[v] = P, P += 6;
  auto perturbed = [](CameraPose p, int k, double h) {
    (k < 3 ? p.rvec[k] : p.tvec[k - 3]) += h;
    return p;
  };
  constexpr double kStep = 1e-6;
  Eigen::MatrixXd JtJ = Eigen::MatrixXd::Zero(P, P);
  for (int c = 0; c < C; ++c)
    for (int v = 0; v < V; ++v) {
      const BoardView& bv = views[c][v];
      if (static_cast<int>(bv.ids.size()) < min_points) continue;
      const Camera& cam = s.truth.cameras[c];
      for (int id : bv.ids) {
        const Eigen::Vector3d q = s.spec.Point(id);
        auto project = [&](const CameraPose& cp, const CameraPose& bp) {
          Eigen::Vector2d px(0, 0);
          cam.intrinsics.ProjectCam(cp.CamFromWorld(bp.CamFromWorld(q)), &px);
          return px;
        };
        Eigen::Matrix<double, 2, 12> J;
        for (int k = 0; k < 6; ++k) {
          J.col(k) = (project(perturbed(cam.pose, k, kStep), s.poses[v]) -
                      project(perturbed(cam.pose, k, -kStep), s.poses[v])) / (2 * kStep);
          J.col(6 + k) = (project(cam.pose, perturbed(s.poses[v], k, kStep)) -
                          project(cam.pose, perturbed(s.poses[v], k, -kStep))) / (2 * kStep);
        }
        const int oc = 6 * (c - 1), ob = view_index[v];
        const Eigen::Matrix<double, 12, 12> H = J.transpose() * J;
        JtJ.block<6, 6>(ob, ob) += H.block<6, 6>(6, 6);
        if (c > 0) {
          JtJ.block<6, 6>(oc, oc) += H.block<6, 6>(0, 0);
          JtJ.block<6, 6>(oc, ob) += H.block<6, 6>(0, 6);
          JtJ.block<6, 6>(ob, oc) += H.block<6, 6>(6, 0);
        }
      }
    }
  const Eigen::MatrixXd cov = sigma_px * sigma_px * JtJ.ldlt().solve(Eigen::MatrixXd::Identity(P, P));
  // The aligned errors' derivatives with respect to the camera parameters.
  std::vector<CameraPose> poses;
  for (const Camera& cam : s.truth.cameras) poses.push_back(cam.pose);
  const int Pc = 6 * (C - 1);
  Eigen::MatrixXd G(6 * C, Pc);
  for (int j = 0; j < Pc; ++j) {
    std::vector<CameraPose> plus = poses, minus = poses;
    plus[1 + j / 6] = perturbed(poses[1 + j / 6], j % 6, kStep);
    minus[1 + j / 6] = perturbed(poses[1 + j / 6], j % 6, -kStep);
    G.col(j) = (AlignedErrors(plus, s.truth) - AlignedErrors(minus, s.truth)) / (2 * kStep);
  }
  const Eigen::MatrixXd E = G * cov.topLeftCorner(Pc, Pc) * G.transpose();
  Expected x;
  for (int c = 0; c < C; ++c) {
    x.centre_sd_m.push_back(std::sqrt(E.block<3, 3>(6 * c, 6 * c).trace()));
    x.angle_sd_rad.push_back(std::sqrt(E.block<3, 3>(6 * c + 3, 6 * c + 3).trace()));
    x.centre_rms_m += E.block<3, 3>(6 * c, 6 * c).trace() / C;
    x.angle_rms_rad += E.block<3, 3>(6 * c + 3, 6 * c + 3).trace() / C;
  }
  x.centre_rms_m = std::sqrt(x.centre_rms_m);
  x.angle_rms_rad = std::sqrt(x.angle_rms_rad);
  return x;
}

struct RigRun {
  BoardRigSummary s;
  Rig rig;
  RigComparison cmp;
};

RigRun Calibrate(const Scene& scene, const Views& views, const BoardRigOptions& opt = {}) {
  RigRun r;
  r.rig = scene.truth;
  for (Camera& c : r.rig.cameras) c.has_pose = false, c.pose = CameraPose();
  r.s = CalibrateRigFromBoards(views, scene.spec, opt, &r.rig);
  r.cmp = CompareRigs(r.rig, scene.truth, false);
  return r;
}

// Holds a run to the expected errors for `sigma_px` per axis, and prints the figures.
// `truth_rms_px`: the truth's own fit of the points the adjustment kept.
void ExpectWithinNoise(const char* what, const Scene& scene, const Views& views, const RigRun& r, double sigma_px,
                       double truth_rms_px) {
  const Expected x = ExpectedErrors(scene, views, sigma_px, BoardRigOptions().min_points_per_view);
  std::printf("%s: %d views, %d observations, rms %.4f px (truth %.4f px, initial %.3f px); centres rms %.3f mm "
              "max %.3f mm (expected rms %.3f mm); orientations max %.4f deg (expected rms %.4f deg)\n",
              what, r.s.views_used, r.s.observations, r.s.rms_px, truth_rms_px, r.s.initial_rms_px,
              1e3 * r.cmp.rms_centre_error_m, 1e3 * r.cmp.max_centre_error_m, 1e3 * x.centre_rms_m,
              Rad2Deg(r.cmp.max_angle_error_rad), Rad2Deg(x.angle_rms_rad));
  for (int c = 0; c < scene.truth.size(); ++c) {
    std::printf("  %s: centre %.3f mm (sd %.3f), orientation %.4f deg (sd %.4f)\n",
                scene.truth.cameras[c].name.c_str(), 1e3 * r.cmp.centre_error_m[c], 1e3 * x.centre_sd_m[c],
                Rad2Deg(r.cmp.angle_error_rad[c]), Rad2Deg(x.angle_sd_rad[c]));
    EXPECT_LT(r.cmp.centre_error_m[c], kSigmas * x.centre_sd_m[c]) << scene.truth.cameras[c].name;
    EXPECT_LT(r.cmp.angle_error_rad[c], kSigmas * x.angle_sd_rad[c]) << scene.truth.cameras[c].name;
  }
  EXPECT_LT(r.cmp.rms_centre_error_m, kRmsFactor * x.centre_rms_m);
  EXPECT_LE(r.s.rms_px, truth_rms_px * (1 + 1e-6));
  EXPECT_GT(r.s.rms_px, kMinRmsOfNoise * truth_rms_px);
  EXPECT_TRUE(r.s.converged) << r.s.message;
}

TEST(RigBoards, ExactPointsGiveTheTruthInTheDocumentedFrame) {
  const Scene scene = MakeScene("ring:4", "charuco:7x5:0.15:0.11", 12, 1);
  const Views views = TrueViews(scene, 0, 1);
  const RigRun r = Calibrate(scene, views);
  EXPECT_LT(r.cmp.max_centre_error_m, kExactCentreM);
  EXPECT_LT(r.cmp.max_angle_error_rad, kExactAngleRad);
  EXPECT_LT(r.s.rms_px, kExactRmsPx);
  EXPECT_TRUE(r.s.dropped.empty());
  std::printf("exact points: rms %.2g px, centres max %.2g m, orientations max %.2g rad\n", r.s.rms_px,
              r.cmp.max_centre_error_m, r.cmp.max_angle_error_rad);
  // The frame: X along the first posed camera's view direction, levelled; the lowest
  // board point at height 0.
  const Eigen::Vector3d ahead = r.rig.cameras[r.s.order[0]].pose.R().row(2).transpose();
  EXPECT_NEAR(ahead.y(), 0, 1e-9);
  EXPECT_GT(ahead.x(), 0);
  double lowest = 1e300;
  for (size_t v = 0; v < scene.poses.size(); ++v)
    if (r.s.view_used[v])
      for (int id = 0; id < scene.spec.NumPoints(); ++id)
        lowest = std::min(lowest, r.s.world_from_board[v].CamFromWorld(scene.spec.Point(id)).z());
  EXPECT_NEAR(lowest, 0, 1e-9);
}

TEST(RigBoards, GaussianCornerNoiseWithinWhatItAllows) {
  const Scene scene = MakeScene("ring:4", "charuco:7x5:0.15:0.11", 12, 1);
  const Views views = TrueViews(scene, kNoisePx, 7);
  const RigRun r = Calibrate(scene, views);
  ExpectWithinNoise("charuco ring:4, Gaussian 0.1 px", scene, views, r, kNoisePx,
                    TruthRmsPx(scene, views, BoardRigOptions().min_points_per_view));
}

// Rendered views through the rig, the board found in each: the detections' own error
// against the truth is the noise the calibration is held to. That error has a heavy
// tail (some 5% of the corners beyond the adjustment's 5 robust sigmas, a few on a wrong
// square), which the adjustment drops as outliers; the noise is that of the points it
// keeps. The ring is 3 m across
// (800 x 600 pixels) rather than the studio's 4.5 m (1280 x 1024): the boards are as
// large in the images, and there are fewer pixels to render and search.
constexpr double kRenderedRingRadiusM = 3.0;

void RenderedRun(const char* what, const std::string& rig_spec, const std::string& target, int views_n,
                 uint64_t seed) {
  const Scene scene = MakeScene(rig_spec, target, views_n, seed, kRenderedRingRadiusM);
  const Views views = RenderedViews(scene, synth::BoardRenderOptions());
  const DetectionNoise noise = MeasureNoise(scene, views);
  std::printf("%s: %d points detected, %.4f px per axis, %d on a wrong square\n", what, noise.points,
              noise.sigma_px, noise.wrong);
  const RigRun r = Calibrate(scene, views);
  for (const auto& d : r.s.dropped) std::printf("  dropped %s\n", d.c_str());
  // The truth's fit of the points the adjustment kept (its outliers left out).
  std::map<std::tuple<int, double, double>, Eigen::Vector2d> truth_px;
  for (int c = 0; c < scene.truth.size(); ++c)
    for (size_t v = 0; v < scene.poses.size(); ++v)
      for (size_t i = 0; i < views[c][v].ids.size(); ++i) {
        const Camera& cam = scene.truth.cameras[c];
        Eigen::Vector2d p(1e9, 1e9);
        cam.intrinsics.ProjectCam(cam.pose.CamFromWorld(scene.poses[v].CamFromWorld(scene.spec.Point(views[c][v].ids[i]))), &p);
        truth_px[{c, views[c][v].px[i].x(), views[c][v].px[i].y()}] = p;
      }
  double sq = 0;
  for (const Residual& e : r.s.residuals) sq += (truth_px.at({e.camera, e.px.x(), e.px.y()}) - e.px).squaredNorm();
  int outliers = 0;
  for (const auto& q : r.s.cameras) outliers += q.outliers;
  const double kept_rms_px = std::sqrt(sq / std::max<size_t>(1, r.s.residuals.size()));
  std::printf("  %d outliers of the adjustment; the truth fits the %zu points kept with %.4f px RMS\n", outliers,
              r.s.residuals.size(), kept_rms_px);
  // The expectation over the points kept.
  std::set<std::tuple<int, double, double>> kept_px;
  for (const Residual& e : r.s.residuals) kept_px.insert({e.camera, e.px.x(), e.px.y()});
  Views kept = views;
  for (int c = 0; c < scene.truth.size(); ++c)
    for (BoardView& bv : kept[c]) {
      BoardView k;
      k.name = bv.name;
      for (size_t i = 0; i < bv.ids.size(); ++i)
        if (kept_px.count({c, bv.px[i].x(), bv.px[i].y()})) k.ids.push_back(bv.ids[i]), k.px.push_back(bv.px[i]);
      bv = k;
    }
  ExpectWithinNoise(what, scene, kept, r, kept_rms_px / std::sqrt(2.0), kept_rms_px);
}

TEST(RigBoards, RenderedCharucoRing) {
  RenderedRun("charuco ring:4:800x600 rendered", "ring:4:800x600", "charuco:7x5:0.15:0.11", 12, 1);
}

TEST(RigBoards, RenderedAprilGridRing) {
  RenderedRun("aprilgrid ring:4:800x600 rendered", "ring:4:800x600", "aprilgrid:6x4:0.12:0.3", 12, 2);
}

TEST(RigBoards, RenderedFisheyeCharucoRing) {
  RenderedRun("charuco ring:4:800x600:fisheye rendered", "ring:4:800x600:fisheye", "charuco:7x5:0.15:0.11", 12, 3);
}

TEST(RigBoards, CameraThatNeverSharesAViewIsNamed) {
  const Scene scene = MakeScene("ring:4", "charuco:7x5:0.15:0.11", 16, 1);
  Views views = TrueViews(scene, kNoisePx, 3);
  // cam3 keeps only the views in which no other camera sees the board, and the others
  // lose those views.
  const int lone = 3;
  int lone_views = 0;
  for (size_t v = 0; v < scene.poses.size(); ++v) {
    if (views[lone][v].ids.empty()) continue;
    if (v % 4 == lone) {
      for (int c = 0; c < scene.truth.size(); ++c)
        if (c != lone) views[c][v] = BoardView();
      ++lone_views;
    } else {
      views[lone][v] = BoardView();
    }
  }
  ASSERT_GE(lone_views, BoardRigOptions().min_views_per_camera);
  try {
    Calibrate(scene, views);
    FAIL() << "a camera that shares no view was posed";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'cam3'"), std::string::npos) << m;
    EXPECT_NE(m.find("never sees the board"), std::string::npos) << m;
    for (const char* other : {"'cam0'", "'cam1'", "'cam2'"}) EXPECT_EQ(m.find(other), std::string::npos) << m;
  }
}

TEST(RigBoards, MisdetectedViewIsDroppedAndNamed) {
  const Scene scene = MakeScene("ring:4", "charuco:7x5:0.15:0.11", 12, 1);
  Views views = TrueViews(scene, kNoisePx, 5);
  // One camera's view misdetected as a detector can misdetect a board: its lower rows'
  // points on the row above (ids shifted by a row, as a marker read wrongly would place
  // them).
  const int cols = scene.spec.cols - 1;  // inner corners per row
  int bad_c = -1, bad_v = -1;
  for (int c = 0; c < scene.truth.size() && bad_c < 0; ++c)
    for (size_t v = 0; v < scene.poses.size() && bad_c < 0; ++v)
      if (static_cast<int>(views[c][v].ids.size()) == scene.spec.NumPoints()) bad_c = c, bad_v = static_cast<int>(v);
  ASSERT_GE(bad_c, 0);
  Views clean = views;
  clean[bad_c][bad_v] = BoardView();
  for (int& id : views[bad_c][bad_v].ids)
    if (id < 2 * cols) id += cols;
  views[bad_c][bad_v].name += " (misdetected)";
  const RigRun r = Calibrate(scene, views);
  ASSERT_EQ(r.s.dropped.size(), 1u);
  EXPECT_NE(r.s.dropped[0].find("misdetected"), std::string::npos) << r.s.dropped[0];
  EXPECT_EQ(r.s.dropped[0].rfind(scene.truth.cameras[bad_c].name + " ", 0), 0u) << r.s.dropped[0];
  // Without it the rig is as good as the noise allows.
  ExpectWithinNoise("charuco ring:4, Gaussian 0.1 px, one view misdetected", scene, clean, r, kNoisePx,
                    TruthRmsPx(scene, clean, BoardRigOptions().min_points_per_view));
}

}  // namespace
}  // namespace mocap::calib::rig_boards_test
