// Board patterns, their rendering through a distorting camera, board poses and board
// sessions with ground truth.
#include "data-synth/board.h"

#include <apriltag/apriltag.h>
#include <apriltag/common/image_u8.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <random>
#include <thread>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/fileio.h"
#include "core/parallel.h"
#include "core/rotation.h"
#include "formats/image_io.h"
#include "formats/rig_json.h"
#include "formats/session.h"

namespace mocap::synth {

namespace fs = std::filesystem;

// ---------------------------------------------------------------- patterns

BoardPattern BoardPattern::Chessboard(int cols, int rows, double s) {
  if (cols < 2 || rows < 2 || !(s > 0)) throw UsageError("chessboard: needs 2x2 inner corners and a positive square");
  BoardPattern b;
  b.kind_ = Kind::kChessboard;
  // Squares (cols + 1) x (rows + 1); square (i, j) spans [(i - 1) s, i s] x [(j - 1) s, j s],
  // black where i + j is even (the top-left square is black), y down the printed sheet.
  b.cols_ = cols + 1;
  b.rows_ = rows + 1;
  b.cell_ = s;
  b.grid_origin_ = Eigen::Vector2d(-s, -s);
  b.cell_code_.resize(b.cols_ * b.rows_);
  for (int j = 0; j < b.rows_; ++j)
    for (int i = 0; i < b.cols_; ++i) b.cell_code_[j * b.cols_ + i] = (i + j) % 2 == 0 ? -2 : -1;
  b.front_ = Eigen::Vector3d(0, 0, -1);
  b.min_ = Eigen::Vector2d(-2 * s, -2 * s);  // one white square all round
  b.max_ = Eigen::Vector2d((cols + 1) * s, (rows + 1) * s);
  for (int id = 0; id < cols * rows; ++id) b.points_.emplace_back((id % cols) * s, (id / cols) * s, 0);
  return b;
}

BoardPattern BoardPattern::Charuco(int sx, int sy, double s, double m, int dictionary) {
  if (sx < 2 || sy < 2 || !(s > 0) || !(m > 0) || m >= s)
    throw UsageError("charuco: needs 2x2 squares and a marker smaller than the square");
  const auto dict = cv::aruco::getPredefinedDictionary(dictionary);
  const auto board = cv::aruco::CharucoBoard::create(sx, sy, static_cast<float>(s), static_cast<float>(m), dict);
  BoardPattern b;
  b.kind_ = Kind::kCharuco;
  b.cols_ = sx;
  b.rows_ = sy;
  b.cell_ = s;
  b.modules_ = dict->markerSize + 2;
  b.cell_code_.assign(sx * sy, -2);  // squares without a marker are black
  // The markers where OpenCV puts them (its objPoints: corners clockwise from the
  // marker's top-left), drawn with OpenCV's own bits: the layout is the detector's.
  for (size_t k = 0; k < board->ids.size(); ++k) {
    const auto& c = board->objPoints[k];
    Code code;
    code.origin = Eigen::Vector2d(c[0].x, c[0].y);
    code.du = Eigen::Vector2d(c[1].x - c[0].x, c[1].y - c[0].y) / b.modules_;
    code.dv = Eigen::Vector2d(c[3].x - c[0].x, c[3].y - c[0].y) / b.modules_;
    cv::Mat img;
    cv::aruco::drawMarker(dict, board->ids[k], b.modules_, img, 1);
    for (int v = 0; v < b.modules_; ++v)
      for (int u = 0; u < b.modules_; ++u) code.bits.push_back(img.at<uint8_t>(v, u) > 127 ? 1 : 0);
    const Eigen::Vector2d centre = code.origin + 0.5 * b.modules_ * (code.du + code.dv);
    const int ix = static_cast<int>(std::floor(centre.x() / s)), iy = static_cast<int>(std::floor(centre.y() / s));
    if (ix < 0 || iy < 0 || ix >= sx || iy >= sy) throw Error("charuco: OpenCV placed a marker off the board");
    b.cell_code_[iy * sx + ix] = static_cast<int>(b.codes_.size());
    b.codes_.push_back(code);
  }
  // The printed side: marker images are not mirrored when seen from it.
  const Code& c0 = b.codes_.at(0);
  const double cross = c0.du.x() * c0.dv.y() - c0.du.y() * c0.dv.x();
  b.front_ = Eigen::Vector3d(0, 0, cross > 0 ? -1 : 1);
  b.min_ = Eigen::Vector2d(-0.5 * s, -0.5 * s);
  b.max_ = Eigen::Vector2d((sx + 0.5) * s, (sy + 0.5) * s);
  for (const auto& p : board->chessboardCorners) b.points_.emplace_back(p.x, p.y, 0);
  return b;
}

BoardPattern BoardPattern::AprilGrid(int cols, int rows, double tag, double spacing, const std::string& family) {
  if (cols < 1 || rows < 1 || !(tag > 0) || !(spacing > 0))
    throw UsageError("aprilgrid: needs 1x1 tags, a positive tag side and spacing");
  apriltag_family_t* fam = nullptr;
  void (*destroy)(apriltag_family_t*) = nullptr;
  if (family == "tag36h11") fam = tag36h11_create(), destroy = tag36h11_destroy;
  else if (family == "tag25h9") fam = tag25h9_create(), destroy = tag25h9_destroy;
  else if (family == "tag16h5") fam = tag16h5_create(), destroy = tag16h5_destroy;
  else throw UsageError("aprilgrid: unknown AprilTag family '" + family + "'");
  BoardPattern b;
  b.kind_ = Kind::kAprilGrid;
  b.cols_ = cols;
  b.rows_ = rows;
  b.inner_ = tag;
  b.cell_ = tag * (1 + spacing);
  b.modules_ = fam->width_at_border;
  if (static_cast<uint32_t>(cols * rows) > fam->ncodes) {
    const std::string msg = "aprilgrid: a " + std::to_string(cols) + "x" + std::to_string(rows) + " grid needs " +
                            std::to_string(cols * rows) + " tags, " + family + " has " + std::to_string(fam->ncodes);
    destroy(fam);
    throw UsageError(msg);
  }
  const int border = (fam->total_width - fam->width_at_border) / 2;
  const double mod = tag / b.modules_;
  b.cell_code_.resize(cols * rows);
  for (int i = 0; i < cols * rows; ++i) {
    image_u8_t* im = apriltag_to_image(fam, i);
    Code code;
    // Tag image rows run down the sheet, board y runs up (Kalibr): the image's top-left
    // module is at the tag's top-left corner.
    const double x0 = (i % cols) * b.cell_, y0 = (i / cols) * b.cell_;
    code.origin = Eigen::Vector2d(x0, y0 + tag);
    code.du = Eigen::Vector2d(mod, 0);
    code.dv = Eigen::Vector2d(0, -mod);
    for (int v = 0; v < b.modules_; ++v)
      for (int u = 0; u < b.modules_; ++u)
        code.bits.push_back(im->buf[(v + border) * im->stride + u + border] > 127 ? 1 : 0);
    // What image_u8_destroy does (Debian's libapriltag.so does not export it).
    std::free(im->buf);
    std::free(im);
    b.cell_code_[i] = i;
    b.codes_.push_back(code);
  }
  destroy(fam);
  b.front_ = Eigen::Vector3d(0, 0, 1);  // y up, x right: seen from +z
  const double gap = spacing * tag;
  b.grid_origin_ = Eigen::Vector2d(0, 0);
  b.min_ = Eigen::Vector2d(-2 * gap, -2 * gap);
  b.max_ = Eigen::Vector2d(cols * b.cell_ + gap, rows * b.cell_ + gap);
  for (int id = 0; id < 4 * cols * rows; ++id) {
    const int t = id / 4, k = id % 4;
    const double x = (t % cols) * b.cell_ + ((k == 1 || k == 2) ? tag : 0);
    const double y = (t / cols) * b.cell_ + (k >= 2 ? tag : 0);
    b.points_.emplace_back(x, y, 0);
  }
  return b;
}

double BoardPattern::Reflectance(double x, double y) const {
  if (x < min_.x() || y < min_.y() || x >= max_.x() || y >= max_.y()) return -1;
  const double lx = x - grid_origin_.x(), ly = y - grid_origin_.y();
  const int ix = static_cast<int>(std::floor(lx / cell_)), iy = static_cast<int>(std::floor(ly / cell_));
  if (kind_ == Kind::kAprilGrid) {
    if (ix < -1 || iy < -1 || ix >= cols_ || iy >= rows_) return 1;
    const double fx = lx - ix * cell_, fy = ly - iy * cell_;
    if (fx >= inner_ || fy >= inner_ || ix < 0 || iy < 0) return 1;
  } else if (ix < 0 || iy < 0 || ix >= cols_ || iy >= rows_) {
    return 1;  // the white margin
  }
  const int c = cell_code_[iy * cols_ + ix];
  if (c == -2) return 0;
  if (c == -1) return 1;
  const Code& code = codes_[c];
  const Eigen::Vector2d d(x - code.origin.x(), y - code.origin.y());
  // The code axes are perpendicular: project on each.
  const double u = d.dot(code.du) / code.du.squaredNorm(), v = d.dot(code.dv) / code.dv.squaredNorm();
  if (u < 0 || v < 0 || u >= modules_ || v >= modules_) return 1;
  return code.bits[static_cast<int>(v) * modules_ + static_cast<int>(u)];
}

// ---------------------------------------------------------------- rendering

bool BoardRenderOptions::IsValid(std::string* e) const {
  if (supersample < 1 || supersample > 16) return *e = "supersample must be 1..16", false;
  if (!(black >= 0 && white <= 255 && black < white)) return *e = "need 0 <= black < white <= 255", false;
  if (!(background >= 0 && background <= 255)) return *e = "background must be 0..255", false;
  if (!(blur_sigma >= 0 && blur_sigma <= 5)) return *e = "blur must be 0..5 px", false;
  if (!(noise_sigma >= 0 && noise_sigma <= 50)) return *e = "noise must be 0..50 grey levels", false;
  return true;
}

namespace {

struct BoardInCamera {
  Eigen::Matrix3d R;  // cam_from_board
  Eigen::Vector3d t;
  bool front_seen = false;  // the camera is on the printed side
};

BoardInCamera Relate(const Camera& cam, const BoardPattern& board, const CameraPose& wfb) {
  BoardInCamera b;
  const Eigen::Matrix3d Rcw = cam.pose.R();
  b.R = Rcw * wfb.R();
  b.t = Rcw * wfb.tvec + cam.pose.tvec;
  const Eigen::Vector3d cam_in_board = -(b.R.transpose() * b.t);
  b.front_seen = cam_in_board.dot(board.front()) > 0;
  return b;
}

// Largest normalized radius the image reaches (at its corners), to tell projections
// that a distortion polynomial folds back into the image from real ones.
double MaxImageRadius(const Intrinsics& K) {
  double r = 0;
  for (double x : {-0.5, K.width - 0.5})
    for (double y : {-0.5, K.height - 0.5}) r = std::max(r, K.Undistort(Eigen::Vector2d(x, y)).norm());
  return r;
}

}  // namespace

Image RenderBoardView(const Camera& cam, const BoardPattern& board, const CameraPose& wfb,
                      const BoardRenderOptions& opt, int view, int camera_index) {
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("board render: " + err);
  const Intrinsics& K = cam.intrinsics;
  const int W = K.width, H = K.height;
  const BoardInCamera bc = Relate(cam, board, wfb);
  cv::Mat f(H, W, CV_32F, cv::Scalar(opt.background));
  // The board's outline in the image bounds the pixels to supersample; anything odd
  // (part of it behind the camera, beyond the lens' field) means the whole image.
  int x0 = 0, y0 = 0, x1 = W - 1, y1 = H - 1;
  {
    const double rmax = 1.2 * MaxImageRadius(K);
    bool whole = false;
    double bx0 = 1e30, by0 = 1e30, bx1 = -1e30, by1 = -1e30;
    const Eigen::Vector2d lo = board.min(), hi = board.max();
    constexpr int kSteps = 64;
    for (int e = 0; e < 4 && !whole; ++e)
      for (int k = 0; k <= kSteps; ++k) {
        const double s = static_cast<double>(k) / kSteps;
        const Eigen::Vector2d q = e == 0 ? Eigen::Vector2d(lo.x() + s * (hi.x() - lo.x()), lo.y())
                                  : e == 1 ? Eigen::Vector2d(hi.x(), lo.y() + s * (hi.y() - lo.y()))
                                  : e == 2 ? Eigen::Vector2d(lo.x() + s * (hi.x() - lo.x()), hi.y())
                                           : Eigen::Vector2d(lo.x(), lo.y() + s * (hi.y() - lo.y()));
        const Eigen::Vector3d pc = bc.R * Eigen::Vector3d(q.x(), q.y(), 0) + bc.t;
        Eigen::Vector2d px;
        if (pc.z() <= 1e-6 || Eigen::Vector2d(pc.x() / pc.z(), pc.y() / pc.z()).norm() > rmax ||
            !K.ProjectCam(pc, &px)) {
          whole = true;
          break;
        }
        bx0 = std::min(bx0, px.x()), by0 = std::min(by0, px.y());
        bx1 = std::max(bx1, px.x()), by1 = std::max(by1, px.y());
      }
    if (!whole) {
      if (bx1 < -1 || by1 < -1 || bx0 > W || by0 > H) x1 = -1;  // nothing to draw
      x0 = std::max(0, static_cast<int>(std::floor(bx0)) - 2);
      y0 = std::max(0, static_cast<int>(std::floor(by0)) - 2);
      x1 = x1 < 0 ? -1 : std::min(W - 1, static_cast<int>(std::ceil(bx1)) + 2);
      y1 = std::min(H - 1, static_cast<int>(std::ceil(by1)) + 2);
    }
  }
  if (x1 >= x0 && y1 >= y0) {
    // Undistorted normalized coordinates at the pixel centres around the region,
    // interpolated bilinearly between them for the subsamples (the distortion is smooth:
    // the interpolation error is far below a thousandth of a pixel).
    const int gw = x1 - x0 + 3, gh = y1 - y0 + 3;
    std::vector<Eigen::Vector2d> grid(static_cast<size_t>(gw) * gh);
    for (int j = 0; j < gh; ++j)
      for (int i = 0; i < gw; ++i) grid[j * gw + i] = K.Undistort(Eigen::Vector2d(x0 - 1 + i, y0 - 1 + j));
    // Board point from a normalized ray: the plane's homography, inverted.
    Eigen::Matrix3d Hm;
    Hm.col(0) = bc.R.col(0);
    Hm.col(1) = bc.R.col(1);
    Hm.col(2) = bc.t;
    const Eigen::Matrix3d Hinv = Hm.inverse();
    const int ss = opt.supersample;
    const double back = 0.5 * (opt.background + opt.white);  // the board's unprinted back
    for (int y = y0; y <= y1; ++y) {
      float* row = f.ptr<float>(y);
      for (int x = x0; x <= x1; ++x) {
        double sum = 0;
        for (int b = 0; b < ss; ++b)
          for (int a = 0; a < ss; ++a) {
            const double sx = x + (a + 0.5) / ss - 0.5, sy = y + (b + 0.5) / ss - 0.5;
            const double gx = sx - (x0 - 1), gy = sy - (y0 - 1);
            const int ix = std::min(static_cast<int>(gx), gw - 2), iy = std::min(static_cast<int>(gy), gh - 2);
            const double wx = gx - ix, wy = gy - iy;
            const Eigen::Vector2d xn = (1 - wy) * ((1 - wx) * grid[iy * gw + ix] + wx * grid[iy * gw + ix + 1]) +
                                       wy * ((1 - wx) * grid[(iy + 1) * gw + ix] + wx * grid[(iy + 1) * gw + ix + 1]);
            const Eigen::Vector3d q = Hinv * Eigen::Vector3d(xn.x(), xn.y(), 1.0);
            double v = opt.background;
            if (q.z() > 0) {
              const double r = board.Reflectance(q.x() / q.z(), q.y() / q.z());
              if (r >= 0) v = bc.front_seen ? opt.black + r * (opt.white - opt.black) : back;
            }
            sum += v;
          }
        row[x] = static_cast<float>(sum / (ss * ss));
      }
    }
  }
  if (opt.blur_sigma > 0) cv::GaussianBlur(f, f, cv::Size(0, 0), opt.blur_sigma);
  std::mt19937_64 rng(opt.seed * 1000003ULL + static_cast<uint64_t>(view) * 7919ULL + static_cast<uint64_t>(camera_index));
  std::normal_distribution<double> g(0.0, opt.noise_sigma > 0 ? opt.noise_sigma : 1.0);
  Image img(W, H, 8);
  for (int y = 0; y < H; ++y) {
    const float* row = f.ptr<float>(y);
    uint8_t* out = img.row8(y);
    for (int x = 0; x < W; ++x) {
      const double v = row[x] + (opt.noise_sigma > 0 ? g(rng) : 0.0);
      out[x] = static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
  }
  return img;
}

std::vector<BoardPointTruth> TrueBoardPoints(const Camera& cam, const BoardPattern& board,
                                             const CameraPose& wfb, double margin_px) {
  std::vector<BoardPointTruth> out;
  const BoardInCamera bc = Relate(cam, board, wfb);
  if (!bc.front_seen) return out;
  for (size_t id = 0; id < board.points().size(); ++id) {
    const Eigen::Vector3d pc = bc.R * board.points()[id] + bc.t;
    Eigen::Vector2d px;
    if (pc.z() <= 1e-6 || !cam.intrinsics.ProjectCam(pc, &px) || !cam.InImage(px, margin_px)) continue;
    // A projection that a distortion polynomial folded back into the image is not real.
    const Eigen::Vector2d back = cam.intrinsics.Undistort(px);
    if ((back - Eigen::Vector2d(pc.x() / pc.z(), pc.y() / pc.z())).norm() > 1e-6) continue;
    out.push_back({static_cast<int>(id), px});
  }
  return out;
}

// ---------------------------------------------------------------- poses

bool BoardViewsOptions::IsValid(std::string* e) const {
  if (views < 1 || views > 100000) return *e = "views must be 1..100000", false;
  if (!(tilt_max_deg >= 0 && tilt_max_deg < 80)) return *e = "tilt must be 0..80 degrees", false;
  if (!(roll_max_deg >= 0 && roll_max_deg <= 180)) return *e = "roll must be 0..180 degrees", false;
  if (!(fill_min > 0.02 && fill_min <= fill_max && fill_max <= 3)) return *e = "need 0.02 < fill_min <= fill_max <= 3", false;
  if (!(volume_radius_m >= 0 && volume_radius_m < 100)) return *e = "volume radius must be 0..100 m", false;
  return true;
}

namespace {

// The point closest (least squares) to every camera's optical axis.
Eigen::Vector3d AimPoint(const Rig& rig) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Camera& c : rig.cameras) {
    const Eigen::Vector3d d = c.pose.R().row(2).transpose();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P;
    b += P * c.pose.CentreInWorld();
  }
  return A.ldlt().solve(b);
}

}  // namespace

std::vector<CameraPose> MakeBoardPoses(const Rig& rig, const BoardPattern& board, const BoardViewsOptions& opt) {
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("board views: " + err);
  if (rig.cameras.empty()) throw UsageError("board views: the rig has no cameras");
  for (const Camera& c : rig.cameras)
    if (!c.has_pose) throw UsageError("board views: camera '" + c.name + "' has no pose");
  std::mt19937_64 rng(opt.seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto sym = [&](double m) { return (2 * u(rng) - 1) * m; };
  const Eigen::Vector3d aim = rig.size() > 1 ? AimPoint(rig) : Eigen::Vector3d::Zero();
  const Eigen::Vector2d extent = board.max() - board.min();
  std::vector<CameraPose> poses;
  for (int v = 0; v < opt.views; ++v) {
    const Camera& cam = rig.cameras[v % rig.size()];
    const Intrinsics& K = cam.intrinsics;
    Eigen::Vector3d centre;
    if (rig.size() == 1) {
      const double fill = opt.fill_min + u(rng) * (opt.fill_max - opt.fill_min);
      const double depth = K.fx * extent.x() / (fill * K.width);
      const Eigen::Vector2d px((0.1 + 0.8 * u(rng)) * K.width, (0.1 + 0.8 * u(rng)) * K.height);
      const Eigen::Vector2d xn = K.Undistort(px);
      centre = cam.pose.R().transpose() * (depth * Eigen::Vector3d(xn.x(), xn.y(), 1) - cam.pose.tvec);
    } else {
      Eigen::Vector3d d;
      do d = Eigen::Vector3d(sym(1), sym(1), sym(1));
      while (d.squaredNorm() > 1);
      centre = aim + opt.volume_radius_m * d;
    }
    // Face the camera, tilted about two axes across the line of sight, turned about the normal.
    const Eigen::Matrix3d Rcw = cam.pose.R();
    const Eigen::Vector3d to_cam = (cam.pose.CentreInWorld() - centre).normalized();
    Eigen::Vector3d e1 = Rcw.row(0).transpose();
    e1 = (e1 - e1.dot(to_cam) * to_cam).normalized();
    const Eigen::Vector3d e2 = to_cam.cross(e1);
    const Eigen::Vector3d n = Eigen::AngleAxisd(Deg2Rad(sym(opt.tilt_max_deg)), e1) *
                              (Eigen::AngleAxisd(Deg2Rad(sym(opt.tilt_max_deg)), e2) * to_cam);
    Eigen::Vector3d xb = Rcw.row(0).transpose();
    xb = (xb - xb.dot(n) * n).normalized();
    xb = Eigen::AngleAxisd(Deg2Rad(sym(opt.roll_max_deg)), n) * xb;
    const Eigen::Vector3d zb = board.front().z() * n;  // front() is (0, 0, +-1)
    const Eigen::Vector3d yb = zb.cross(xb);
    Eigen::Matrix3d Rwb;
    Rwb << xb, yb, zb;
    const Eigen::Vector2d c = board.centre();
    poses.push_back(CameraPose::FromRt(Rwb, centre - Rwb * Eigen::Vector3d(c.x(), c.y(), 0)));
  }
  return poses;
}

// ---------------------------------------------------------------- sessions

void WriteBoardSession(const std::string& dir, const Rig& rig, const BoardPattern& board,
                       const std::string& target_spec, const std::vector<CameraPose>& poses,
                       const BoardRenderOptions& opt, int threads, const BoardProgress& progress) {
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("board render: " + err);
  fs::create_directories(fs::path(dir) / "truth");
  for (const Camera& c : rig.cameras) fs::create_directories(fs::path(dir) / "frames" / c.name);
  SessionInfo info;
  info.fps = 1;
  info.frame_count = static_cast<int>(poses.size());
  for (const Camera& c : rig.cameras) info.cameras.push_back(c.name);
  info.extra["kind"] = "board";
  info.extra["target"] = target_spec;
  // Frames, (view, camera) pairs over the threads.
  const long total = static_cast<long>(poses.size()) * rig.size();
  std::atomic<long> done{0};
  std::mutex mu;
  const int nt = threads > 0 ? threads : static_cast<int>(std::min(2u, std::thread::hardware_concurrency()));
  try {
    ParallelFor(static_cast<int>(total), nt, [&](int k) {
      const int v = k / rig.size(), c = k % rig.size();
      const Image img = RenderBoardView(rig.cameras[c], board, poses[v], opt, v, c);
      WriteImage(FramePath(dir, rig.cameras[c].name, v), img);
      const long d = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(mu);
        progress(d, total);
      }
    });
  } catch (const std::exception& e) {
    throw Error(dir + ": " + e.what());
  }
  // Truth.
  Rig bare = rig;
  for (Camera& c : bare.cameras) c.has_pose = false;
  WriteRigJson((fs::path(dir) / "intrinsics.json").string(), bare);
  WriteRigJson((fs::path(dir) / "truth" / "rig.json").string(), rig,
               {{"board", {{"target", target_spec}, {"views", poses.size()}}}});
  std::string poses_csv = "view,rx,ry,rz,tx,ty,tz\n", points_csv = "view,camera,id,x,y\n";
  char buf[256];
  for (size_t v = 0; v < poses.size(); ++v) {
    const CameraPose& p = poses[v];
    std::snprintf(buf, sizeof(buf), "%zu,%.12g,%.12g,%.12g,%.12g,%.12g,%.12g\n", v, p.rvec.x(), p.rvec.y(),
                  p.rvec.z(), p.tvec.x(), p.tvec.y(), p.tvec.z());
    poses_csv += buf;
    for (const Camera& c : rig.cameras)
      for (const BoardPointTruth& t : TrueBoardPoints(c, board, p)) {
        std::snprintf(buf, sizeof(buf), "%zu,%s,%d,%.6f,%.6f\n", v, c.name.c_str(), t.id, t.px.x(), t.px.y());
        points_csv += buf;
      }
  }
  WriteFileAtomic((fs::path(dir) / "truth" / "board_poses.csv").string(), poses_csv);
  WriteFileAtomic((fs::path(dir) / "truth" / "board_points.csv").string(), points_csv);
  WriteSessionInfo(dir, info);
}

}  // namespace mocap::synth
