// Wand-wave rig calibration: wand extraction from unlabelled centroids, pose
// initialisation over the camera graph, bundle adjustment and quality figures.
#include "calibrate/wand.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <numeric>
#include <sstream>

#include <Eigen/Cholesky>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "calibrate/geometry.h"
#include "calibrate/wand_bundle.h"
#include "core/error.h"
#include "core/linalg.h"
#include "core/rotation.h"

namespace mocap::calib {

// ---------------------------------------------------------------- WandSpec, options

int WandSpec::NumMarkers() const {
  if (spacings.size() == 1 && spacings[0] == 0) return 1;
  return static_cast<int>(spacings.size()) + 1;
}

double WandSpec::Length() const {
  return NumMarkers() == 1 ? 0.0 : std::accumulate(spacings.begin(), spacings.end(), 0.0);
}

std::vector<double> WandSpec::Offsets() const {
  std::vector<double> o{0.0};
  if (NumMarkers() == 1) return o;
  for (double s : spacings) o.push_back(o.back() + s);
  return o;
}

WandSpec WandSpec::Parse(const std::string& text) {
  WandSpec w;
  w.spacings.clear();
  // getline drops a trailing empty field ("0.5,"); hex floats are not spacings anyone writes.
  if (!text.empty() && text.back() == ',')
    throw UsageError("--wand '" + text + "': expected spacings in metres like 0.5 or 0.2,0.3");
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t pos = 0;
    double v = 0;
    try {
      v = std::stod(item, &pos);
    } catch (...) {
      pos = 0;
    }
    if (pos == 0 || pos != item.size() || item.find_first_of("xXpP") != std::string::npos)
      throw UsageError("--wand '" + text + "': expected spacings in metres like 0.5 or 0.2,0.3");
    w.spacings.push_back(v);
  }
  std::string err;
  if (!w.IsValid(&err)) throw UsageError("--wand '" + text + "': " + err);
  return w;
}

bool WandSpec::IsValid(std::string* e) const {
  if (spacings.empty() || spacings.size() > 2)
    return *e = "a wand has 1, 2 or 3 markers (0, one or two spacings)", false;
  if (spacings.size() == 1 && spacings[0] == 0) return true;
  for (double s : spacings)
    if (!(s > 0.005 && s < 10)) return *e = "spacings must be over 0.005 and under 10 m (or a single 0)", false;
  return true;
}

bool WandOptions::IsValid(std::string* e) const {
  if (!wand.IsValid(e)) return false;
  if (!(collinear_tol_px > 0)) return *e = "collinear_tol_px must be positive", false;
  if (!(ratio_tol > 0 && ratio_tol < 0.5)) return *e = "ratio_tol must be in (0, 0.5)", false;
  if (min_views_per_camera < 5) return *e = "min_views_per_camera must be at least 5", false;
  if (min_shared_views < 8) return *e = "min_shared_views must be at least 8", false;
  if (!(init_threshold_px > 0)) return *e = "init_threshold_px must be positive", false;
  if (max_iterations < 1) return *e = "max_iterations must be at least 1", false;
  if (threads < 1 || threads > 256) return *e = "threads must be 1..256", false;
  if (!(fps > 0 && fps <= 1e6)) return *e = "fps must be in (0, 1e6]", false;
  return mask.IsValid(e);
}

namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

double MeanFocal(const Camera& c) { return 0.5 * (c.intrinsics.fx + c.intrinsics.fy); }

// A camera of a rig being refined has moved when its pairs' two-view wand error is this
// many times the rig's typical pair error, and at least kMinBumpPx (0.1 px centroids
// give some 0.07 px; a camera moved 5 cm in a 6-camera ring, 1.1 px).
constexpr double kBumpOverTypical = 5.0;
constexpr double kMinBumpPx = 0.5;

// ---------------------------------------------------------------- extraction

// Why a camera's frame gave no wand observation.
enum class Extract { kFound, kNone, kAmbiguous, kTooMany };

// Centroids of one camera's frame beyond which the 3-marker wand is not searched for
// (the triples grow as the cube: 32 centroids are 4960).
constexpr int kMaxWandCentroids = 32;

// Picks the wand out of one camera's centroids of one frame; kFound when it is there
// unambiguously.
Extract ExtractOne(const std::vector<Centroid>& cs, const Camera& cam, const WandOptions& opt,
                   WandObservation* o) {
  const int n = opt.wand.NumMarkers();
  const Intrinsics& K = cam.intrinsics;
  const double f = MeanFocal(cam);
  if (n <= 2) {
    if (static_cast<int>(cs.size()) < n) return Extract::kNone;
    if (static_cast<int>(cs.size()) > n) return Extract::kAmbiguous;
    o->n = n;
    for (int i = 0; i < n; ++i) o->px[i] = Vec2(cs[i].x, cs[i].y);
    if (n == 2) {
      if ((o->px[0] - o->px[1]).norm() < 3.0) return Extract::kNone;
      if (o->px[1].x() < o->px[0].x()) std::swap(o->px[0], o->px[1]);
    }
    for (int i = 0; i < n; ++i) o->xn[i] = K.Undistort(o->px[i]);
    return Extract::kFound;
  }
  const int m = static_cast<int>(cs.size());
  if (m < 3) return Extract::kNone;
  if (m > kMaxWandCentroids) return Extract::kTooMany;
  std::vector<Vec2> xn(m);
  for (int i = 0; i < m; ++i) xn[i] = K.Undistort(Vec2(cs[i].x, cs[i].y));
  const double r = opt.wand.spacings[0] / opt.wand.Length();
  int found = 0;
  for (int a = 0; a < m; ++a)
    for (int b = a + 1; b < m; ++b)
      for (int c = b + 1; c < m; ++c) {
        int idx[3] = {a, b, c};
        // The ends are the farthest pair.
        double best = -1;
        int e0 = 0, e1 = 1, mid = 2;
        for (int k = 0; k < 3; ++k) {
          const int i = idx[k], j = idx[(k + 1) % 3];
          const double d = (xn[i] - xn[j]).norm();
          if (d > best) best = d, e0 = i, e1 = j, mid = idx[(k + 2) % 3];
        }
        const Vec2 ab = xn[e1] - xn[e0];
        const double len = ab.norm();
        if (len * f < 6.0) continue;
        const Vec2 am = xn[mid] - xn[e0];
        const double off_line = std::abs(ab.x() * am.y() - ab.y() * am.x()) / len * f;
        if (off_line > opt.collinear_tol_px) continue;
        const double t = am.dot(ab) / (len * len);
        const double d_fwd = std::abs(t - r), d_rev = std::abs(t - (1 - r));
        if (std::min(d_fwd, d_rev) > opt.ratio_tol) continue;
        if (++found > 1) return Extract::kAmbiguous;  // two candidate wands
        // Order so that the image ratio matches the wand's (a hint; the flip is
        // settled geometrically later).
        const int order[3] = {d_fwd <= d_rev ? e0 : e1, mid, d_fwd <= d_rev ? e1 : e0};
        o->n = 3;
        for (int k = 0; k < 3; ++k) {
          o->px[k] = Vec2(cs[order[k]].x, cs[order[k]].y);
          o->xn[k] = xn[order[k]];
        }
      }
  return found == 1 ? Extract::kFound : Extract::kNone;
}

// The unambiguous "centre" of an observation: the middle marker, the midpoint of two
// (approximate under perspective), or the single LED.
Vec2 CentreXn(const WandObservation& o) {
  if (o.n == 2) return 0.5 * (o.xn[0] + o.xn[1]);
  return o.xn[o.n / 2];
}

// Per-axis centroid sigma from an adjustment's residuals: E|e|^2 = 2 sigma^2 (1 - p/r).
double ResidualSigmaPx(const BundleSummary& bs) {
  const double r = std::max(1, bs.residuals);
  return bs.rms_px / std::sqrt(2.0 * std::max(1e-3, 1.0 - double(bs.parameters) / r));
}
// How far from its projection a detection is still taken for a marker: 5 sigmas.
double MarkerGatePx(const BundleSummary& bs) { return 5 * std::max(ResidualSigmaPx(bs), 0.01); }

// The detection of `cs` taken for wand marker i, whose projection is proj[i]: the nearest
// within `gate` px, and nearer to it than to any other marker's projection (so that no
// detection is taken for two markers); -1 when there is none.
int MarkerDetection(const std::vector<Centroid>& cs, const std::vector<Vec2>& proj,
                    const std::vector<char>& proj_ok, int i, double gate) {
  int best = -1;
  double best_d = gate;
  for (size_t j = 0; j < cs.size(); ++j) {
    const double d = (Vec2(cs[j].x, cs[j].y) - proj[i]).norm();
    if (d < best_d) best_d = d, best = static_cast<int>(j);
  }
  if (best < 0) return -1;
  const Vec2 x(cs[best].x, cs[best].y);
  for (size_t k = 0; k < proj.size(); ++k)
    if (static_cast<int>(k) != i && proj_ok[k] && (x - proj[k]).norm() <= best_d) return -1;
  return best;
}

Vec2 ProjectNormalized(const CameraPose& pose, const Vec3& X, bool* ok) {
  const Vec3 p = pose.CamFromWorld(X);
  *ok = p.z() > 1e-9;
  return Vec2(p.x() / p.z(), p.y() / p.z());
}

// ---------------------------------------------------------------- initialisation

class Initialiser {
 public:
  Initialiser(const WandOptions& opt, const Rig& rig, std::vector<WandObservation>* obs,
              int num_frames)
      : opt_(opt), rig_(rig), obs_(*obs), n_(opt.wand.NumMarkers()), offsets_(opt.wand.Offsets()) {
    const int C = rig.size();
    at_.assign(num_frames, std::vector<int>(C, -1));
    for (size_t i = 0; i < obs_.size(); ++i) at_[obs_[i].frame][obs_[i].camera] = static_cast<int>(i);
    registered_.assign(C, false);
    poses_.assign(C, CameraPose());
    frames_.assign(num_frames, Frame());
  }

  // Runs the whole initialisation; fills poses (cam_from_world, world = the first
  // camera's frame). Throws Error naming a camera that cannot be placed.
  void Run() {
    const int C = rig_.size();
    auto [a, b] = BestPair();
    Register(a, CameraPose());
    CameraPose rel;
    double scale = 0;
    if (!RelativePose(a, b, &rel, &scale))
      throw Error("wand calibration: cameras '" + rig_.cameras[a].name + "' and '" +
                  rig_.cameras[b].name +
                  "' share views but their relative pose cannot be found (wand too still?)");
    Register(b, rel);
    scale_camera_ = b;
    TriangulateAll(-1);
    for (int added = 2; added < C; ++added) {
      // The camera with most 2D-3D matches goes next; PnP if there are enough.
      int best = -1, best_count = -1;
      for (int c = 0; c < C; ++c) {
        if (registered_[c]) continue;
        const int k = CountMatches(c);
        if (k > best_count) best = c, best_count = k;
      }
      CameraPose pose;
      if (best_count >= opt_.min_shared_views && PnP(best, &pose)) {
        Register(best, pose);
      } else {
        // A camera that never sees a point together with two calibrated cameras: chain
        // over the calibrated camera it shares most views with.
        int c_new = -1, c_old = -1, shared = 0;
        for (int c = 0; c < C; ++c) {
          if (registered_[c]) continue;
          for (int r = 0; r < C; ++r) {
            if (!registered_[r]) continue;
            const int k = Shared(c, r);
            if (k > shared) shared = k, c_new = c, c_old = r;
          }
        }
        if (c_new < 0 || shared < opt_.min_shared_views || n_ == 1) {
          const int c = c_new >= 0 ? c_new : best;
          throw Error("wand calibration: camera '" + rig_.cameras[c].name +
                      "' shares too few wand views with the calibrated cameras (" +
                      std::to_string(std::max(shared, best_count)) + ", need " +
                      std::to_string(opt_.min_shared_views) +
                      (n_ == 1 ? " seen together with two calibrated cameras: a single LED gives "
                                 "no scale for a chained pair)"
                               : ")"));
        }
        CameraPose relc;
        double s2 = 0;
        if (!RelativePose(c_old, c_new, &relc, &s2))
          throw Error("wand calibration: camera '" + rig_.cameras[c_new].name +
                      "': no consistent relative pose with '" + rig_.cameras[c_old].name + "'");
        const CameraPose& po = poses_[c_old];
        Register(c_new, CameraPose::FromRt(relc.R() * po.R(), relc.R() * po.tvec + relc.tvec));
      }
      TriangulateAll(-1);
    }
    (void)scale;
  }

  // Every camera registered at the rig's pose, every frame triangulated from them.
  void FromPoses() {
    for (int c = 0; c < rig_.size(); ++c) Register(c, rig_.cameras[c].pose);
    TriangulateAll(-1);
  }

  // Re-poses cameras of a given rig whose observations disagree with the others
  // (a bumped camera); returns their indices. Each pair of cameras is judged by its own
  // two-view fit of the wand (how far the wand triangulated from the two alone
  // reprojects from what each saw): a pair with a moved camera disagrees, a pair of
  // unmoved ones does not. A camera is judged by the lower median of its pairs, so that
  // it is named only when it disagrees with most of its partners (a moved camera spoils
  // any triangulation it takes part in, and judging each camera against points the
  // others triangulated named cameras that had not moved). The worst is re-posed from
  // the others' points, and the rest judged again. A camera with fewer than two
  // partners cannot be told from its partner and is left to the bundle adjustment.
  std::vector<int> StartFromRig() {
    const int C = rig_.size();
    for (int c = 0; c < C; ++c) Register(c, rig_.cameras[c].pose);
    std::vector<int> bumped;
    std::vector<bool> reposed(size_t(C), false);
    std::vector<std::vector<double>> pair(size_t(C), std::vector<double>(size_t(C), -1));
    auto judge = [&](int a, int b) { pair[size_t(a)][size_t(b)] = pair[size_t(b)][size_t(a)] = PairErrorPx(a, b); };
    for (int a = 0; a < C; ++a)
      for (int b = a + 1; b < C; ++b) judge(a, b);
    for (;;) {
      std::vector<double> score(size_t(C), -1);
      std::vector<double> scores;
      for (int c = 0; c < C; ++c) {
        std::vector<double> e;
        for (int o = 0; o < C; ++o)
          if (o != c && pair[size_t(c)][size_t(o)] >= 0) e.push_back(pair[size_t(c)][size_t(o)]);
        if (e.size() < 2) continue;
        std::sort(e.begin(), e.end());
        score[size_t(c)] = e[(e.size() - 1) / 2];
        scores.push_back(score[size_t(c)]);
      }
      if (scores.empty()) break;
      // Moved: far above what the rig's unmoved pairs show (their centroid noise), and
      // above kMinBumpPx; or above bumped_threshold_px whatever the others show.
      std::nth_element(scores.begin(), scores.begin() + scores.size() / 2, scores.end());
      const double typical = scores[scores.size() / 2];
      double worst_px = std::min(opt_.bumped_threshold_px, std::max(kMinBumpPx, kBumpOverTypical * typical));
      int worst = -1;
      for (int c = 0; c < C; ++c)
        if (!reposed[size_t(c)] && score[size_t(c)] > worst_px) worst = c, worst_px = score[size_t(c)];
      if (worst < 0) break;
      TriangulateAll(worst);
      CameraPose pose;
      if (!PnP(worst, &pose))
        throw Error("wand calibration: camera '" + rig_.cameras[worst].name +
                    "' moved and cannot be re-posed from the new wave");
      poses_[worst] = pose;
      reposed[size_t(worst)] = true;
      bumped.push_back(worst);
      for (int o = 0; o < C; ++o)
        if (o != worst) judge(worst, o);
    }
    TriangulateAll(-1);
    std::sort(bumped.begin(), bumped.end());
    return bumped;
  }

  // The median over the frames cameras a and b share of the RMS reprojection error (px,
  // by the mean of their focal lengths) of the wand triangulated from the two alone;
  // -1 with fewer than 10 such frames.
  double PairErrorPx(int a, int b) const {
    std::vector<double> errs;
    const double f = 0.5 * (MeanFocal(rig_.cameras[a]) + MeanFocal(rig_.cameras[b]));
    for (size_t fr = 0; fr < at_.size(); ++fr) {
      if (at_[fr][a] < 0 || at_[fr][b] < 0) continue;
      const WandObservation &oa = obs_[at_[fr][a]], &ob = obs_[at_[fr][b]];
      double best = std::numeric_limits<double>::infinity();
      for (int fl = 0; fl < (n_ == 1 ? 1 : 2); ++fl) {
        double err = 0;
        for (int i = 0; i < n_ && std::isfinite(err); ++i) {
          Vec3 X;
          const Vec2 xa = oa.xn[i], xb = ob.xn[fl ? n_ - 1 - i : i];
          bool ok1 = false, ok2 = false;
          if (TriangulateNormalized({poses_[a], poses_[b]}, {xa, xb}, &X)) {
            err += (ProjectNormalized(poses_[a], X, &ok1) - xa).squaredNorm() +
                   (ProjectNormalized(poses_[b], X, &ok2) - xb).squaredNorm();
          }
          if (!ok1 || !ok2) err = std::numeric_limits<double>::infinity();  // behind a camera
        }
        best = std::min(best, err);
      }
      errs.push_back(std::isfinite(best) ? f * std::sqrt(best / (2 * n_)) : 1e9);
    }
    if (errs.size() < 10) return -1;
    std::nth_element(errs.begin(), errs.begin() + errs.size() / 2, errs.end());
    return errs[errs.size() / 2];
  }

  const std::vector<CameraPose>& poses() const { return poses_; }
  int reference() const { return reference_; }
  int scale_camera() const { return scale_camera_; }
  bool FrameValid(int f) const { return frames_[f].valid; }
  const std::array<Vec3, 3>& FrameMarkers(int f) const { return frames_[f].m; }

 private:
  struct Frame {
    bool valid = false;
    std::array<Vec3, 3> m{};
  };

  void Register(int c, const CameraPose& p) {
    if (reference_ < 0) reference_ = c;
    registered_[c] = true;
    poses_[c] = p;
  }

  int Shared(int a, int b) const {
    int k = 0;
    for (const auto& row : at_) k += row[a] >= 0 && row[b] >= 0;
    return k;
  }

  std::pair<int, int> BestPair() const {
    const int C = rig_.size();
    int best = -1, ba = 0, bb = 1;
    for (int a = 0; a < C; ++a)
      for (int b = a + 1; b < C; ++b) {
        const int k = Shared(a, b);
        if (k > best) best = k, ba = a, bb = b;
      }
    if (best < opt_.min_shared_views)
      throw Error("wand calibration: no two cameras see the wand together often enough (best: '" +
                  rig_.cameras[ba].name + "' and '" + rig_.cameras[bb].name + "', " +
                  std::to_string(std::max(best, 0)) + " frames, need " +
                  std::to_string(opt_.min_shared_views) + ")");
    return {ba, bb};
  }

  // Sum of squared normalized errors of the frame's markers in an observation, with the
  // better flip (set in *flip when given).
  double FlipError(const WandObservation& o, const CameraPose& pose, const Frame& fr,
                   bool* flip) const {
    double e[2] = {0, 0};
    for (int fl = 0; fl < 2; ++fl)
      for (int i = 0; i < o.n; ++i) {
        bool ok;
        const Vec2 x = ProjectNormalized(pose, fr.m[i], &ok);
        e[fl] += ok ? (x - o.xn[fl ? o.n - 1 - i : i]).squaredNorm() : 1e6;
      }
    const bool f = e[1] < e[0];
    if (flip) *flip = f;
    return std::sqrt(e[f] / o.n);
  }

  // Two-view pose of b relative to a (cam_b_from_cam_a), metric for a wand.
  bool RelativePose(int a, int b, CameraPose* rel, double* scale) {
    std::vector<cv::Point2d> p1, p2;
    std::vector<int> frames;
    for (size_t f = 0; f < at_.size(); ++f) {
      const int i = at_[f][a], j = at_[f][b];
      if (i < 0 || j < 0) continue;
      const Vec2 x1 = CentreXn(obs_[i]), x2 = CentreXn(obs_[j]);
      p1.emplace_back(x1.x(), x1.y());
      p2.emplace_back(x2.x(), x2.y());
      frames.push_back(static_cast<int>(f));
    }
    if (static_cast<int>(p1.size()) < opt_.min_shared_views) return false;
    const double f = 0.5 * (MeanFocal(rig_.cameras[a]) + MeanFocal(rig_.cameras[b]));
    const cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
    cv::Mat mask;
    cv::Mat E = cv::findEssentialMat(p1, p2, K, cv::RANSAC, 0.9999, opt_.init_threshold_px / f,
                                     5000, mask);
    if (E.rows < 3) return false;
    E = E.rowRange(0, 3).clone();
    cv::Mat Rm, tm;
    const int good = cv::recoverPose(E, p1, p2, K, Rm, tm, mask);
    if (good < std::max(8, opt_.min_shared_views / 2)) return false;
    Eigen::Matrix3d R;
    Vec3 t;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R(r, c) = Rm.at<double>(r, c);
      t(r) = tm.at<double>(r);
    }
    // Scale from the wand: triangulate its ends in a's frame with a unit baseline.
    std::vector<CameraPose> two = {CameraPose(), CameraPose::FromRt(R, t)};
    std::vector<double> lengths;
    for (size_t k = 0; k < frames.size(); ++k) {
      if (!mask.at<uchar>(static_cast<int>(k))) continue;
      const WandObservation& oa = obs_[at_[frames[k]][a]];
      const WandObservation& ob = obs_[at_[frames[k]][b]];
      if (oa.n < 2) continue;
      double best = 1e300, len = 0;
      for (int fl = 0; fl < 2; ++fl) {
        Vec3 e0, e1;
        if (!TriangulateNormalized(two, {oa.xn[0], ob.xn[fl ? ob.n - 1 : 0]}, &e0) ||
            !TriangulateNormalized(two, {oa.xn[oa.n - 1], ob.xn[fl ? 0 : ob.n - 1]}, &e1))
          continue;
        double err = 0;
        for (const auto& [X, xa, xb] : {std::tuple{e0, oa.xn[0], ob.xn[fl ? ob.n - 1 : 0]},
                                        std::tuple{e1, oa.xn[oa.n - 1], ob.xn[fl ? 0 : ob.n - 1]}}) {
          bool ok1, ok2;
          err += (ProjectNormalized(two[0], X, &ok1) - xa).squaredNorm() +
                 (ProjectNormalized(two[1], X, &ok2) - xb).squaredNorm();
          if (!ok1 || !ok2) err += 1e6;
        }
        if (err < best) best = err, len = (e1 - e0).norm();
      }
      if (best < 1e5 && len > 0) lengths.push_back(len);
    }
    double s = 1.0;
    if (n_ >= 2) {
      if (lengths.size() < 5) return false;
      std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
      s = opt_.wand.Length() / lengths[lengths.size() / 2];
    }
    *rel = CameraPose::FromRt(R, s * t);
    *scale = s;
    return rel->tvec.allFinite();
  }

  int CountMatches(int c) const {
    int k = 0;
    for (size_t f = 0; f < at_.size(); ++f) k += at_[f][c] >= 0 && frames_[f].valid;
    return k;
  }

  bool PnP(int c, CameraPose* pose) {
    std::vector<cv::Point3d> X;
    std::vector<cv::Point2d> x;
    std::vector<int> frames;
    for (size_t f = 0; f < at_.size(); ++f) {
      const int i = at_[f][c];
      if (i < 0 || !frames_[f].valid) continue;
      const auto& m = frames_[f].m;
      const Vec3 centre = n_ == 2 ? Vec3(0.5 * (m[0] + m[1])) : m[n_ / 2];
      const Vec2 xc = CentreXn(obs_[i]);
      X.emplace_back(centre.x(), centre.y(), centre.z());
      x.emplace_back(xc.x(), xc.y());
      frames.push_back(static_cast<int>(f));
    }
    if (static_cast<int>(X.size()) < 6) return false;
    const double foc = MeanFocal(rig_.cameras[c]);
    const cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
    cv::Mat rv, tv;
    std::vector<int> inl;
    if (!cv::solvePnPRansac(X, x, K, cv::noArray(), rv, tv, false, 1000,
                            static_cast<float>(opt_.init_threshold_px / foc), 0.999, inl,
                            cv::SOLVEPNP_EPNP) ||
        static_cast<int>(inl.size()) < 6)
      return false;
    CameraPose p;
    p.rvec = Vec3(rv.at<double>(0), rv.at<double>(1), rv.at<double>(2));
    p.tvec = Vec3(tv.at<double>(0), tv.at<double>(1), tv.at<double>(2));
    // Refine on every marker of the inlier frames, flips settled with the first pose.
    std::vector<cv::Point3d> X2;
    std::vector<cv::Point2d> x2;
    for (int k : inl) {
      const int f = frames[k];
      WandObservation& o = obs_[at_[f][c]];
      bool flip = false;
      FlipError(o, p, frames_[f], &flip);
      for (int i = 0; i < o.n; ++i) {
        const Vec3& M = frames_[f].m[i];
        const Vec2& xi = o.xn[flip ? o.n - 1 - i : i];
        X2.emplace_back(M.x(), M.y(), M.z());
        x2.emplace_back(xi.x(), xi.y());
      }
    }
    cv::solvePnP(X2, x2, K, cv::noArray(), rv, tv, true, cv::SOLVEPNP_ITERATIVE);
    p.rvec = Vec3(rv.at<double>(0), rv.at<double>(1), rv.at<double>(2));
    p.tvec = Vec3(tv.at<double>(0), tv.at<double>(1), tv.at<double>(2));
    if (!p.rvec.allFinite() || !p.tvec.allFinite()) return false;
    *pose = p;
    return true;
  }

  // Triangulates every frame seen by two registered cameras (but not `exclude`).
  void TriangulateAll(int exclude) {
    const int C = rig_.size();
    for (size_t f = 0; f < frames_.size(); ++f) {
      std::vector<int> cams;
      for (int c = 0; c < C; ++c)
        if (registered_[c] && c != exclude && at_[f][c] >= 0) cams.push_back(c);
      frames_[f].valid = false;
      if (cams.size() < 2) continue;
      TriangulateFrame(static_cast<int>(f), cams);
    }
  }

  void TriangulateFrame(int f, std::vector<int> cams) {
    Frame& fr = frames_[f];
    // Flips relative to the first camera, chosen by two-view triangulation.
    const int ref = cams[0];
    WandObservation& oref = obs_[at_[f][ref]];
    std::vector<bool> flip(cams.size(), false);
    flip[0] = false;
    for (size_t k = 1; k < cams.size(); ++k) {
      const WandObservation& o = obs_[at_[f][cams[k]]];
      double best = 1e300;
      for (int fl = 0; fl < (n_ == 1 ? 1 : 2); ++fl) {
        double err = 0;
        for (int i = 0; i < n_; ++i) {
          Vec3 X;
          const Vec2 xa = oref.xn[i], xb = o.xn[fl ? n_ - 1 - i : i];
          if (!TriangulateNormalized({poses_[ref], poses_[cams[k]]}, {xa, xb}, &X)) {
            err += 1e6;
            continue;
          }
          bool ok1, ok2;
          err += (ProjectNormalized(poses_[ref], X, &ok1) - xa).squaredNorm() +
                 (ProjectNormalized(poses_[cams[k]], X, &ok2) - xb).squaredNorm();
          if (!ok1 || !ok2) err += 1e6;
        }
        if (err < best) best = err, flip[k] = fl == 1;
      }
    }
    // Multi-view triangulation, dropping the worst camera while any is off.
    const double thr = opt_.init_threshold_px;
    while (cams.size() >= 2) {
      bool ok = true;
      for (int i = 0; i < n_ && ok; ++i) {
        std::vector<CameraPose> ps;
        std::vector<Vec2> xs;
        for (size_t k = 0; k < cams.size(); ++k) {
          const WandObservation& o = obs_[at_[f][cams[k]]];
          ps.push_back(poses_[cams[k]]);
          xs.push_back(o.xn[flip[k] ? n_ - 1 - i : i]);
        }
        ok = TriangulateNormalized(ps, xs, &fr.m[i]);
      }
      if (!ok) return;
      double worst = 0;
      size_t wk = 0;
      for (size_t k = 0; k < cams.size(); ++k) {
        const WandObservation& o = obs_[at_[f][cams[k]]];
        double e = 0;
        for (int i = 0; i < n_; ++i) {
          bool okp;
          const Vec2 x = ProjectNormalized(poses_[cams[k]], fr.m[i], &okp);
          e = std::max(e, okp ? (x - o.xn[flip[k] ? n_ - 1 - i : i]).norm() * MeanFocal(rig_.cameras[cams[k]])
                              : 1e9);
        }
        if (e > worst) worst = e, wk = k;
      }
      if (worst <= thr) break;
      if (wk == 0) {
        // The reference itself is off: drop it and start again from the next camera.
        cams.erase(cams.begin());
        if (cams.size() < 2) return;
        TriangulateFrame(f, cams);
        return;
      }
      cams.erase(cams.begin() + static_cast<long>(wk));
      flip.erase(flip.begin() + static_cast<long>(wk));
    }
    if (cams.size() < 2) return;
    if (n_ >= 2) {
      const double len = (fr.m[n_ - 1] - fr.m[0]).norm();
      // A reconstructed wand far from its length means a wrong match.
      if (len < 0.5 * opt_.wand.Length() || len > 2 * opt_.wand.Length()) return;
      // An unequally spaced wand fixes which end is marker 0.
      if (n_ == 3 && opt_.wand.spacings[0] != opt_.wand.spacings[1]) {
        const bool d01_longer = (fr.m[1] - fr.m[0]).norm() > (fr.m[2] - fr.m[1]).norm();
        if (d01_longer != (opt_.wand.spacings[0] > opt_.wand.spacings[1])) std::swap(fr.m[0], fr.m[2]);
      }
    }
    fr.valid = true;
  }

  const WandOptions& opt_;
  const Rig& rig_;
  std::vector<WandObservation>& obs_;
  int n_;
  std::vector<double> offsets_;
  std::vector<std::vector<int>> at_;
  std::vector<bool> registered_;
  std::vector<CameraPose> poses_;
  std::vector<Frame> frames_;
  int reference_ = -1;
  int scale_camera_ = -1;
};

// One frame's wand triangulated jointly: its markers collinear at the known ratios of
// their offsets along it, the length free. Gauss-Newton on the reprojection error of the
// frame's observations, from the adjustment's wand. On success fills the length and its
// variance per unit pixel variance (first order: the (length, length) entry of the
// inverse of J^T J). The offsets are those of the wand, so ratios[i] = offsets[i] / length.
struct FreeLengthWand {
  double length = 0;
  double var_per_px2 = 0;
};
bool TriangulateWandFreeLength(const std::vector<Camera>& cams,
                               const std::vector<const WandObservation*>& obs,
                               const std::vector<double>& offsets, const std::array<double, 6>& start,
                               FreeLengthWand* out) {
  const int n = static_cast<int>(offsets.size());
  const double nominal = offsets.back();
  Vec3 P(start[0], start[1], start[2]);
  Vec3 d(start[3], start[4], start[5]);
  double L = nominal;
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  Mat6 H;
  for (int it = 0; it < 10; ++it) {
    d.normalize();
    // Tangent basis of the sphere at d.
    const Vec3 b1 = d.unitOrthogonal(), b2 = d.cross(b1);
    H.setZero();
    Vec6 g = Vec6::Zero();
    for (const WandObservation* o : obs) {
      const Camera& cam = cams[o->camera];
      const Eigen::Matrix3d R = cam.pose.R();
      for (int i = 0; i < n; ++i) {
        const double ratio = offsets[i] / nominal;
        const Vec3 X = P + L * ratio * d;
        Vec2 px;
        Eigen::Matrix<double, 2, 3> Jc;
        if (!cam.intrinsics.ProjectCam(cam.pose.CamFromWorld(X), &px, &Jc)) return false;
        const Eigen::Matrix<double, 2, 3> Jw = Jc * R;
        Eigen::Matrix<double, 2, 6> J;
        J.block<2, 3>(0, 0) = Jw;
        J.col(3) = Jw * (L * ratio * b1);
        J.col(4) = Jw * (L * ratio * b2);
        J.col(5) = Jw * (ratio * d);
        const Vec2 e = px - o->Px(i);
        H += J.transpose() * J;
        g += J.transpose() * e;
      }
    }
    const Eigen::LDLT<Mat6> ldlt(H);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
    const Vec6 step = -ldlt.solve(g);
    if (!step.allFinite()) return false;
    P += step.head<3>();
    d += step(3) * b1 + step(4) * b2;
    L += step(5);
    if (step.norm() < 1e-10) break;
  }
  const Mat6 cov = H.ldlt().solve(Mat6::Identity());  // at the (last) linearisation point
  if (!(L > 0) || !cov.allFinite()) return false;
  out->length = L;
  out->var_per_px2 = cov(5, 5);
  return true;
}

// Rotation (and origin) that make Z point up: cameras are mounted upright, so the mean
// of their image "up" directions (-y axis) is the world's up.
Similarity UprightFrame(const Rig& rig, int reference, const std::vector<Vec3>& points) {
  Vec3 up = Vec3::Zero();
  for (const Camera& c : rig.cameras) up -= c.pose.R().row(1).transpose();
  Similarity s;
  if (up.norm() < 1e-9) return s;
  const Vec3 z = up.normalized();
  Vec3 x = rig.cameras[reference].pose.R().row(2).transpose();
  x = (x - z * z.dot(x));
  if (x.norm() < 1e-6) x = (Vec3::UnitX() - z * z.x());
  x.normalize();
  const Vec3 y = z.cross(x);
  s.R.row(0) = x;
  s.R.row(1) = y;
  s.R.row(2) = z;
  // Origin under the middle of the waved volume, at the lowest wand height reached.
  if (!points.empty()) {
    Vec3 mean = Vec3::Zero();
    std::vector<double> heights;
    for (const Vec3& p : points) {
      mean += s.R * p;
      heights.push_back((s.R * p).z());
    }
    mean /= static_cast<double>(points.size());
    std::nth_element(heights.begin(), heights.begin() + heights.size() / 100, heights.end());
    s.t = -Vec3(mean.x(), mean.y(), heights[heights.size() / 100]);
  }
  return s;
}

}  // namespace

// ---------------------------------------------------------------- the calibration

WandSummary CalibrateRigFromWand(const Detections& input, const WandOptions& opt, Rig* rig) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("wand calibration: " + err);
  const int C = rig->size();
  if (C < 2) throw Error("wand calibration needs at least two cameras (the rig has " +
                         std::to_string(C) + ")");
  if (input.num_cameras != C)
    throw Error("wand calibration: the detections have " + std::to_string(input.num_cameras) +
                " cameras, the rig " + std::to_string(C));
  for (const Camera& c : rig->cameras) {
    const Intrinsics& K = c.intrinsics;
    if (!(K.fx > 0 && K.fy > 0 && std::isfinite(K.cx) && std::isfinite(K.cy)))
      throw Error("wand calibration: camera '" + c.name + "' has no valid intrinsics");
  }
  const int n = opt.wand.NumMarkers();

  // 0. Static spots (reflections, lamps, other cameras' strobes) masked: a wand is never
  // held still for most of a wave.
  Detections masked;
  std::vector<StaticSpot> spots;
  long masked_detections = 0;
  if (opt.mask.enabled) {
    masked = input;
    spots = MaskStaticDetections(&masked, opt.fps, opt.mask, &masked_detections);
  }
  const Detections& det = spots.empty() ? input : masked;

  // 1. The wand in every camera and frame.
  std::vector<WandObservation> obs;
  std::vector<int> views(C, 0), ambiguous(C, 0), crowded(C, 0);
  // Camera frames left out for stray centroids, which the adjusted wand may take back.
  std::vector<std::vector<char>> stray(det.num_frames(), std::vector<char>(C, 0));
  for (int f = 0; f < det.num_frames(); ++f)
    for (int c = 0; c < C; ++c) {
      WandObservation o;
      o.frame = f;
      o.camera = c;
      const Extract e = ExtractOne(det.frames[f][c], rig->cameras[c], opt, &o);
      ambiguous[c] += e == Extract::kAmbiguous;
      crowded[c] += e == Extract::kTooMany;
      stray[f][c] = e == Extract::kAmbiguous || e == Extract::kTooMany;
      if (e != Extract::kFound) continue;
      obs.push_back(o);
      ++views[c];
    }
  // Frames left out for stray centroids (reflections, other markers), said as such: they
  // do show the wand, but not unambiguously. `recovered` of them were taken back.
  const auto strays_said = [&](int c, int recovered) {
    if (ambiguous[c] == 0 && crowded[c] == 0) return std::string();
    std::string t = std::to_string(ambiguous[c] + crowded[c]) + " frames with stray centroids (";
    if (ambiguous[c] > 0)
      t += std::to_string(ambiguous[c]) + (n <= 2 ? " with more centroids than the wand's markers"
                                                  : " with two or more candidate wands");
    if (crowded[c] > 0)
      t += std::string(ambiguous[c] > 0 ? ", " : "") + std::to_string(crowded[c]) + " with over " +
           std::to_string(kMaxWandCentroids) + " centroids";
    t += ")";
    if (recovered > 0) t += ", of which " + std::to_string(recovered) + " were picked out by the other cameras' wand";
    const int lost = ambiguous[c] + crowded[c] - recovered;
    if (lost > 0) t += "; " + std::to_string(lost) + " left out: mask reflections, or remove other markers from the volume";
    return t;
  };
  for (int c = 0; c < C; ++c) {
    std::string strays = strays_said(c, 0);
    if (!strays.empty()) strays = "; " + strays;
    if (views[c] == 0)
      throw Error("wand calibration: camera '" + rig->cameras[c].name + "' never saw the wand (no frame with " +
                  (n > 2 ? "3 markers in a line" : "exactly " + std::to_string(n) + " marker" + (n > 1 ? "s" : "")) +
                  ")" + strays);
    if (views[c] < opt.min_views_per_camera)
      throw Error("wand calibration: camera '" + rig->cameras[c].name + "' saw the wand in only " +
                  std::to_string(views[c]) + " frames (need " +
                  std::to_string(opt.min_views_per_camera) + ")" + strays);
    // Points along a single image line cannot fix a pose.
    Vec2 mean = Vec2::Zero();
    int k = 0;
    for (const WandObservation& o : obs)
      if (o.camera == c) mean += o.px[o.n / 2], ++k;
    mean /= k;
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const WandObservation& o : obs)
      if (o.camera == c) cov += (o.px[o.n / 2] - mean) * (o.px[o.n / 2] - mean).transpose();
    cov /= k;
    const double minor = std::sqrt(MinorEigenvalueSym2(cov));
    if (minor < 5.0)
      throw Error("wand calibration: camera '" + rig->cameras[c].name +
                  "' saw the wand only along a line (spread " + std::to_string(minor) +
                  " px across it): wave it through the whole volume");
  }

  // 2. Initial poses.
  Initialiser init(opt, *rig, &obs, det.num_frames());
  std::vector<int> bumped;
  if (opt.refine_existing) {
    for (const Camera& c : rig->cameras)
      if (!c.has_pose) throw Error("wand calibration: refining needs a pose for camera '" + c.name + "'");
    bumped = init.StartFromRig();
  } else {
    init.Run();
  }

  // 3. Bundle adjustment, from an initialiser's poses and wands.
  const auto make_problem = [&](const Initialiser& from, const std::vector<Camera>& cameras,
                                std::vector<WandObservation> all) {
    WandBundleProblem q;
    q.offsets = opt.wand.Offsets();
    q.cameras = cameras;
    for (int c = 0; c < C; ++c) q.cameras[c].pose = from.poses()[c];
    q.fixed_camera = from.reference() >= 0 ? from.reference() : 0;
    q.scale_camera = from.scale_camera() >= 0 ? from.scale_camera() : (q.fixed_camera + 1) % C;
    q.wands.assign(det.num_frames(), {0, 0, 0, 0, 0, 1});
    q.frame_used.assign(det.num_frames(), false);
    for (int f = 0; f < det.num_frames(); ++f) {
      if (!from.FrameValid(f)) continue;
      const auto& m = from.FrameMarkers(f);
      if (n == 1) {
        q.wands[f] = {m[0].x(), m[0].y(), m[0].z(), 0, 0, 0};
      } else {
        const Vec3 d = (m[n - 1] - m[0]).normalized();
        Vec3 p0 = Vec3::Zero();
        for (int i = 0; i < n; ++i) p0 += m[i] - q.offsets[i] * d;
        p0 /= n;
        q.wands[f] = {p0.x(), p0.y(), p0.z(), d.x(), d.y(), d.z()};
      }
      q.frame_used[f] = true;
    }
    // Flips and gross mismatches against the initial wands.
    for (WandObservation& o : all) {
      if (!q.frame_used[o.frame]) {
        o.inlier = false;
        continue;
      }
      double e[2] = {0, 0};
      for (int fl = 0; fl < (n == 1 ? 1 : 2); ++fl) {
        o.flipped = fl == 1;
        for (int i = 0; i < n; ++i) e[fl] = std::max(e[fl], WandMarkerError(q, o, i).norm());
      }
      o.flipped = n > 1 && e[1] < e[0];
      o.inlier = std::min(e[0], n == 1 ? e[0] : e[1]) < 4 * opt.init_threshold_px;
    }
    q.obs = std::move(all);
    return q;
  };
  WandBundleProblem p = make_problem(init, rig->cameras, obs);
  BundleOptions bo;
  bo.robust_loss_px = opt.robust_loss_px;
  bo.outlier_sigmas = opt.outlier_sigmas;
  bo.refine_intrinsics = opt.refine_intrinsics;
  bo.max_iterations = opt.max_iterations;
  bo.threads = opt.threads;
  BundleSummary bs = RunWandBundle(bo, &p);

  // 3b. Camera frames left out for stray centroids, taken back where the wand the other
  // cameras see picks out its markers (each the nearest detection within 5 sigmas, and
  // nearer to its marker's image than to the others'); adjusted again in 3c.
  std::vector<int> recovered(C, 0);
  size_t taken_back = 0;
  {
    const double gate = MarkerGatePx(bs);
    std::vector<Vec2> proj(static_cast<size_t>(n));
    std::vector<char> proj_ok(static_cast<size_t>(n));
    const size_t before = p.obs.size();
    for (int f = 0; f < det.num_frames() && opt.recover_stray_frames; ++f) {
      if (!p.frame_used[f]) continue;
      for (int c = 0; c < C; ++c) {
        if (!stray[f][c]) continue;
        const Camera& cam = p.cameras[c];
        bool all = true;
        for (int k = 0; k < n; ++k) all &= (proj_ok[k] = cam.Project(WandMarker(p, f, k), &proj[k])) != 0;
        if (!all) continue;
        WandObservation o;
        o.frame = f;
        o.camera = c;
        o.n = n;
        for (int k = 0; k < n && all; ++k) {
          const int j = MarkerDetection(det.frames[f][c], proj, proj_ok, k, gate);
          if (j < 0) {
            all = false;
            break;
          }
          o.px[k] = Vec2(det.frames[f][c][j].x, det.frames[f][c][j].y);
          o.xn[k] = cam.intrinsics.Undistort(o.px[k]);
        }
        if (!all) continue;
        p.obs.push_back(o);
        ++recovered[c];
      }
    }
    taken_back = p.obs.size() - before;
  }
  // 3c. Whatever the first adjustment set aside (views beyond 4 init thresholds of the
  // initial wands, views and whole frames dropped while a badly started camera was still
  // far off) is judged again from the adjusted poses: every frame triangulated anew
  // from them, as a refinement of an existing rig starts, and adjusted again. A wave
  // the first pass kept whole is not run twice.
  std::vector<int> views_of_frame(det.num_frames(), 0);
  for (const WandObservation& o : p.obs) ++views_of_frame[o.frame];
  int set_aside = 0;
  for (const WandObservation& o : p.obs)
    set_aside += views_of_frame[o.frame] >= 2 && (!o.inlier || !p.frame_used[o.frame]);
  if (set_aside > 0 || taken_back > 0) {
    Rig adjusted = *rig;
    for (int c = 0; c < C; ++c) adjusted.cameras[c] = p.cameras[c];
    std::vector<WandObservation> all = p.obs;
    for (WandObservation& o : all) o.inlier = true, o.flipped = false;
    Initialiser again(opt, adjusted, &all, det.num_frames());
    again.FromPoses();
    WandBundleProblem q = make_problem(again, p.cameras, all);
    q.fixed_camera = p.fixed_camera;
    q.scale_camera = p.scale_camera;
    const double first_initial_rms = bs.initial_rms_px, first_seconds = bs.seconds;
    const int first_iterations = bs.iterations;
    BundleSummary bq = RunWandBundle(bo, &q);
    bq.initial_rms_px = first_initial_rms;
    bq.seconds += first_seconds;
    bq.iterations += first_iterations;
    p = std::move(q);
    bs = bq;
  }
  std::vector<std::string> early_warnings;
  for (int c = 0; c < C; ++c)
    if (ambiguous[c] + crowded[c] - recovered[c] > det.num_frames() / 10)
      early_warnings.push_back("camera '" + rig->cameras[c].name + "': " + strays_said(c, recovered[c]));

  for (const Camera& c : p.cameras)
    if (!c.pose.rvec.allFinite() || !c.pose.tvec.allFinite() || !std::isfinite(c.intrinsics.fx))
      throw Error("wand calibration: the adjustment diverged for camera '" + c.name + "'");

  // 4. World frame.
  std::vector<Vec3> pts;
  for (int f = 0; f < det.num_frames(); ++f)
    if (p.frame_used[f])
      for (int i = 0; i < n; ++i) pts.push_back(WandMarker(p, f, i));
  Rig out = *rig;
  for (int c = 0; c < C; ++c) {
    out.cameras[c].pose = p.cameras[c].pose;
    out.cameras[c].intrinsics = p.cameras[c].intrinsics;
    out.cameras[c].has_pose = true;
  }
  if (opt.upright && !opt.refine_existing) {
    const Similarity s = UprightFrame(out, p.fixed_camera, pts);
    TransformRig(s, &out);
    for (auto& w : p.wands) {
      const Vec3 a = s(Vec3(w[0], w[1], w[2]));
      const Vec3 d = s.R * Vec3(w[3], w[4], w[5]);
      w = {a.x(), a.y(), a.z(), d.x(), d.y(), d.z()};
    }
    p.cameras = out.cameras;
  }

  // 5. Quality.
  WandSummary s;
  s.warnings = early_warnings;
  s.static_spots = static_cast<int>(spots.size());
  s.masked_detections = masked_detections;
  s.converged = bs.converged;
  s.message = bs.message;
  s.iterations = bs.iterations;
  s.initial_rms_px = bs.initial_rms_px;
  s.bundle_seconds = bs.seconds;
  s.rms_px = bs.rms_px;
  s.parameters = bs.parameters;
  s.observations = bs.residuals / 2;
  for (int f = 0; f < det.num_frames(); ++f) s.frames_used += p.frame_used[f];
  s.cameras.resize(C);
  constexpr int kGrid = 8;
  std::vector<std::vector<int>> cells(C, std::vector<int>(kGrid * kGrid, 0));
  std::vector<double> sq(C, 0), ray(C, 0);
  std::vector<std::vector<bool>> seen(C, std::vector<bool>(det.num_frames(), false));
  for (const WandObservation& o : p.obs) {
    CameraQuality& q = s.cameras[o.camera];
    if (!p.frame_used[o.frame]) continue;
    if (!o.inlier) {
      ++q.outliers;
      continue;
    }
    seen[o.camera][o.frame] = true;
    const Camera& cam = p.cameras[o.camera];
    for (int i = 0; i < o.n; ++i) {
      const Vec2 e = WandMarkerError(p, o, i);
      sq[o.camera] += e.squaredNorm();
      ray[o.camera] += RayDistance(cam, o.Px(i), WandMarker(p, o.frame, i));
      ++q.points;
      const int gx = std::clamp(static_cast<int>(o.Px(i).x() / cam.intrinsics.width * kGrid), 0, kGrid - 1);
      const int gy = std::clamp(static_cast<int>(o.Px(i).y() / cam.intrinsics.height * kGrid), 0, kGrid - 1);
      ++cells[o.camera][gy * kGrid + gx];
      s.residuals.push_back({o.camera, o.Px(i), e});
    }
  }
  for (int c = 0; c < C; ++c) {
    CameraQuality& q = s.cameras[c];
    q.name = rig->cameras[c].name;
    q.static_spots = static_cast<int>(std::count_if(spots.begin(), spots.end(), [c](const StaticSpot& t) { return t.camera == c; }));
    q.recovered_views = recovered[c];
    s.recovered_views += recovered[c];
    q.views = static_cast<int>(std::count(seen[c].begin(), seen[c].end(), true));
    q.rms_px = q.points ? std::sqrt(sq[c] / q.points) : 0;
    q.ray_residual_mm = q.points ? 1000 * ray[c] / q.points : 0;
    q.coverage = std::count_if(cells[c].begin(), cells[c].end(), [](int k) { return k > 0; }) /
                 double(kGrid * kGrid);
    q.poor_coverage = q.coverage < 0.5 || q.points < 100;
    if (q.poor_coverage) {
      char buf[200];
      std::snprintf(buf, sizeof(buf),
                    "camera '%s': poor coverage (%d points over %.0f%% of the image): wave the "
                    "wand through the whole of its view",
                    q.name.c_str(), q.points, 100 * q.coverage);
      q.warning = buf;
      s.warnings.push_back(buf);
    }
  }
  for (int c : bumped)
    s.warnings.push_back("camera '" + rig->cameras[c].name + "' had moved and was re-posed");
  // Wand length from free triangulation of each marker with the final rig: an honest
  // check of the scale, independent of the constraint used in the adjustment.
  if (n >= 2) {
    // The same frames' wands triangulated jointly (collinear at the known spacing ratios,
    // the length free): the shape constraint adds the middle marker of a 3-marker wand.
    std::vector<double> lengths, expected_var, joint_lengths;
    double joint_var = 0;
    std::vector<std::vector<const WandObservation*>> by_frame(det.num_frames());
    for (const WandObservation& o : p.obs)
      if (o.inlier && p.frame_used[o.frame]) by_frame[o.frame].push_back(&o);
    const double sigma = ResidualSigmaPx(bs);
    // Each end marker is triangulated from every camera with a detection at its image,
    // not only from the cameras whose view of the whole wand was identified and kept: a
    // view with another marker hidden or displaced still sees this one. The adjusted
    // wand only says which detection is which marker (the nearest within 5 sigmas, and
    // nearer to this marker's image than to any other's); the position is the
    // detections' own.
    const double gate = MarkerGatePx(bs);
    std::vector<Vec2> proj(static_cast<size_t>(n));
    std::vector<char> proj_ok(static_cast<size_t>(n));
    for (int f = 0; f < det.num_frames(); ++f) {
      if (by_frame[f].size() < 2) continue;
      Vec3 ends[2];
      std::vector<const Camera*> used[2];
      bool ok = true;
      for (int e = 0; e < 2 && ok; ++e) {
        const int i = e == 0 ? 0 : n - 1;
        std::vector<Vec2> xs;
        for (int c = 0; c < static_cast<int>(p.cameras.size()) && c < det.num_cameras; ++c) {
          const Camera& cam = p.cameras[c];  // every camera is posed by now
          for (int k = 0; k < n; ++k) proj_ok[k] = cam.Project(WandMarker(p, f, k), &proj[k]);
          if (!proj_ok[i]) continue;
          const int j = MarkerDetection(det.frames[f][c], proj, proj_ok, i, gate);
          if (j < 0) continue;
          used[e].push_back(&cam);
          xs.push_back(Vec2(det.frames[f][c][j].x, det.frames[f][c][j].y));
        }
        ok = used[e].size() >= 2 && TriangulatePixels(used[e], xs, &ends[e]);
      }
      if (!ok) continue;
      FreeLengthWand joint;
      if (!TriangulateWandFreeLength(p.cameras, by_frame[f], p.offsets, p.wands[f], &joint)) continue;
      joint_lengths.push_back(joint.length);
      joint_var += joint.var_per_px2;
      lengths.push_back((ends[1] - ends[0]).norm());
      // What the centroid noise alone makes of the length: first-order propagation of
      // the residual sigma through each end's triangulation.
      const Vec3 dir = (ends[1] - ends[0]).normalized();
      double var = 0;
      for (int e = 0; e < 2; ++e) {
        Eigen::Matrix3d info = Eigen::Matrix3d::Zero();
        for (const Camera* cam : used[e]) {
          Eigen::Vector2d px;
          Eigen::Matrix<double, 2, 3> J;
          if (!cam->intrinsics.ProjectCam(cam->pose.CamFromWorld(ends[e]), &px, &J)) continue;
          const Eigen::Matrix<double, 2, 3> Jw = J * cam->pose.R();
          info += Jw.transpose() * Jw;
        }
        var += dir.dot(info.ldlt().solve(dir));
      }
      expected_var.push_back(var);
    }
    if (!lengths.empty()) {
      const auto mean_sd = [](const std::vector<double>& v, double* mean, double* sd) {
        double m = 0, var = 0;
        for (double l : v) m += l;
        m /= v.size();
        for (double l : v) var += (l - m) * (l - m);
        *mean = m;
        *sd = std::sqrt(var / std::max<size_t>(1, v.size() - 1));
      };
      double mean, sd;
      mean_sd(lengths, &mean, &sd);
      s.wand_length_frames = static_cast<int>(lengths.size());
      s.wand_length_mean_mm = 1000 * mean;
      s.wand_length_std_mm = 1000 * sd;
      mean_sd(joint_lengths, &mean, &sd);
      s.wand_length_joint_mean_mm = 1000 * mean;
      s.wand_length_joint_std_mm = 1000 * sd;
      double ev = 0;
      for (double v : expected_var) ev += v;
      s.wand_length_noise_std_mm = 1000 * sigma * std::sqrt(ev / expected_var.size());
      s.wand_length_joint_noise_std_mm = 1000 * sigma * std::sqrt(joint_var / joint_lengths.size());
    }
  }
  *rig = out;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

}  // namespace mocap::calib
