// Target specifications and detectors: OpenCV's chessboard finder with sub-pixel
// refinement, OpenCV's ArUco/ChArUco (4.6 contrib) with a check of every interpolated
// corner, and AprilGrids through the AprilTag library.
#include "calibrate/target.h"

#include <apriltag/apriltag.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <sstream>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace mocap::calib {

namespace {

std::vector<std::string> Split(const std::string& s, char c) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, c)) out.push_back(item);
  return out;
}

double ParsePositive(const std::string& s, const std::string& what, const std::string& spec) {
  size_t pos = 0;
  double v = 0;
  try {
    v = std::stod(s, &pos);
  } catch (...) {
    pos = 0;
  }
  if (pos == 0 || pos != s.size() || !(v > 0) || !std::isfinite(v))
    throw UsageError("target '" + spec + "': " + what + " must be a positive number, not '" + s + "'");
  return v;
}

int ArucoDictionary(const std::string& name, const std::string& spec) {
  static const std::map<std::string, int> dicts = {
      {"4x4_50", cv::aruco::DICT_4X4_50},     {"4x4_100", cv::aruco::DICT_4X4_100},
      {"4x4_250", cv::aruco::DICT_4X4_250},   {"5x5_100", cv::aruco::DICT_5X5_100},
      {"5x5_250", cv::aruco::DICT_5X5_250},   {"6x6_250", cv::aruco::DICT_6X6_250},
      {"7x7_250", cv::aruco::DICT_7X7_250},   {"original", cv::aruco::DICT_ARUCO_ORIGINAL}};
  auto it = dicts.find(name);
  if (it == dicts.end()) throw UsageError("target '" + spec + "': unknown ArUco dictionary '" + name + "'");
  return it->second;
}

cv::Mat ToGray(const Image& img) {
  if (img.bits == 8) return cv::Mat(img.height, img.width, CV_8U, const_cast<uint8_t*>(img.data.data())).clone();
  cv::Mat m16(img.height, img.width, CV_16U, const_cast<uint8_t*>(img.data.data()));
  // 16-bit frames often hold fewer significant bits (10- or 12-bit sensors, a PGM of
  // maximum value 1023): scaled by the brightest pixel, not by 1/256, the board keeps
  // its contrast.
  double lo = 0, hi = 0;
  cv::minMaxLoc(m16, &lo, &hi);
  cv::Mat m8;
  m16.convertTo(m8, CV_8U, 255.0 / std::max(hi, 255.0));
  return m8;
}

bool DetectChessboard(const cv::Mat& gray, const TargetSpec& spec, BoardView* v) {
  std::vector<cv::Point2f> corners;
  const cv::Size pattern(spec.cols, spec.rows);
  // OpenCV 4.6's quad detector can run for minutes on images full of square-like blobs
  // that hold no such board (a ChArUco board, OpenCV issue 23558). The sector-based
  // detector is not prone to it: the quad detector (whose corners, refined below, are
  // OpenCV's reference) runs only where the sector-based one finds the board, and where
  // it then fails, the sector-based corners are taken.
  std::vector<cv::Point2f> sb;
  if (!cv::findChessboardCornersSB(gray, pattern, sb, cv::CALIB_CB_NORMALIZE_IMAGE)) return false;
  if (!cv::findChessboardCorners(gray, pattern, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE |
                                     cv::CALIB_CB_FAST_CHECK))
    corners = sb;
  cv::cornerSubPix(gray, corners, cv::Size(11, 11), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.001));
  for (size_t i = 0; i < corners.size(); ++i) {
    v->ids.push_back(static_cast<int>(i));
    v->px.emplace_back(corners[i].x, corners[i].y);
  }
  return true;
}

bool DetectCharuco(const cv::Mat& gray, const TargetSpec& spec, BoardView* v) {
  auto dict = cv::aruco::getPredefinedDictionary(ArucoDictionary(spec.dictionary, spec.text));
  auto board = cv::aruco::CharucoBoard::create(spec.cols, spec.rows, static_cast<float>(spec.square),
                                               static_cast<float>(spec.marker), dict);
  std::vector<std::vector<cv::Point2f>> mc;
  std::vector<int> mids;
  auto params = cv::aruco::DetectorParameters::create();
  params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  cv::aruco::detectMarkers(gray, dict, mc, mids, params);
  if (mids.size() < 2) return false;
  std::vector<cv::Point2f> cc;
  std::vector<int> cids;
  cv::aruco::interpolateCornersCharuco(mc, mids, gray, board, cc, cids);
  if (cids.empty()) return false;
  // interpolateCornersCharuco can place a corner on the wrong square: keep a corner only
  // where the homography of the markers next to it predicts it within a few pixels.
  std::map<int, int> marker_at;
  for (size_t k = 0; k < mids.size(); ++k) marker_at[mids[k]] = static_cast<int>(k);
  const auto& nearest = board->nearestMarkerIdx;
  const auto& obj = board->objPoints;
  for (size_t k = 0; k < cids.size(); ++k) {
    const int id = cids[k];
    std::vector<cv::Point2f> src, dst;
    for (int mi : nearest[id]) {
      const int marker_id = board->ids[mi];
      auto it = marker_at.find(marker_id);
      if (it == marker_at.end()) continue;
      for (int c = 0; c < 4; ++c) {
        src.emplace_back(obj[mi][c].x, obj[mi][c].y);
        dst.push_back(mc[it->second][c]);
      }
    }
    if (src.size() < 4) continue;
    const cv::Mat H = cv::findHomography(src, dst, 0);
    if (H.empty()) continue;
    const cv::Point3f cp = board->chessboardCorners[id];
    std::vector<cv::Point2f> in{{cp.x, cp.y}}, out;
    cv::perspectiveTransform(in, out, H);
    const double side_px = std::sqrt(std::abs(cv::contourArea(dst)) / (src.size() / 4));
    if (cv::norm(out[0] - cc[k]) > 0.15 * side_px + 1.0) continue;
    // interpolateCornersCharuco's own refinement leaves the corners half a pixel off on
    // rendered boards (BoardDetect.Charuco): refine each on the chessboard's saddle with a
    // window of a quarter of the marker's side (smaller ones slide onto the corners of
    // the markers next to it).
    std::vector<cv::Point2f> one{cc[k]};
    const int half = std::clamp(static_cast<int>(0.25 * side_px), 2, 8);
    cv::cornerSubPix(gray, one, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 0.001));
    if (cv::norm(one[0] - out[0]) > 0.15 * side_px + 1.0) continue;
    v->ids.push_back(id);
    v->px.emplace_back(one[0].x, one[0].y);
  }
  return v->ids.size() >= 4;
}

struct TagFamily {
  apriltag_family_t* f = nullptr;
  std::string name;
  ~TagFamily() {
    if (!f) return;
    if (name == "tag36h11") tag36h11_destroy(f);
    else if (name == "tag25h9") tag25h9_destroy(f);
    else tag16h5_destroy(f);
  }
};

bool DetectAprilGrid(const cv::Mat& gray, const TargetSpec& spec, BoardView* v) {
  TagFamily fam;
  fam.name = spec.dictionary;
  if (fam.name == "tag36h11") fam.f = tag36h11_create();
  else if (fam.name == "tag25h9") fam.f = tag25h9_create();
  else fam.f = tag16h5_create();
  apriltag_detector_t* td = apriltag_detector_create();
  apriltag_detector_add_family(td, fam.f);
  td->quad_decimate = 1.0;  // full resolution: corners as precise as the image allows
  td->refine_edges = 1;
  td->nthreads = 1;
  image_u8_t im{gray.cols, gray.rows, static_cast<int32_t>(gray.step), const_cast<uint8_t*>(gray.data)};
  zarray_t* dets = apriltag_detector_detect(td, &im);
  const int ntags = spec.cols * spec.rows;
  std::vector<cv::Point2f> pts;
  std::vector<int> ids;
  for (int i = 0; i < zarray_size(dets); ++i) {
    apriltag_detection_t* d;
    zarray_get(dets, i, &d);
    if (d->id < 0 || d->id >= ntags || d->hamming > 1) continue;
    // AprilTag gives the corners counter-clockwise from the tag's bottom-left in its own
    // frame (x right, y up), which is Kalibr's order: 4 * id + k.
    for (int k = 0; k < 4; ++k) {
      pts.emplace_back(static_cast<float>(d->p[k][0]), static_cast<float>(d->p[k][1]));
      ids.push_back(4 * d->id + k);
    }
  }
  apriltag_detections_destroy(dets);
  apriltag_detector_destroy(td);
  if (ids.size() < 8) return false;
  // The library puts pixel centres at +0.5 (its (0, 0) is the top-left pixel's corner);
  // ours, as OpenCV's, at integers. Its edge-refined corners are good to a few hundredths
  // of a pixel on rendered tags (BoardDetect.*); cornerSubPix on a tag's L-shaped corner
  // is worse (it can slide along an edge), so it is not used.
  for (cv::Point2f& p : pts) p -= cv::Point2f(0.5f, 0.5f);
  for (size_t i = 0; i < ids.size(); ++i) {
    v->ids.push_back(ids[i]);
    v->px.emplace_back(pts[i].x, pts[i].y);
  }
  return true;
}

}  // namespace

TargetSpec TargetSpec::Parse(const std::string& text) {
  const std::vector<std::string> p = Split(text, ':');
  TargetSpec t;
  t.text = text;
  if (p.empty()) throw UsageError("target '': expected chessboard:..., charuco:... or aprilgrid:...");
  if (p[0] == "chessboard") t.type = TargetType::kChessboard;
  else if (p[0] == "charuco") t.type = TargetType::kCharuco;
  else if (p[0] == "aprilgrid") t.type = TargetType::kAprilGrid;
  else throw UsageError("target '" + text + "': unknown type '" + p[0] + "' (chessboard, charuco, aprilgrid)");
  const size_t need = t.type == TargetType::kChessboard ? 3 : 4;
  if (p.size() < need || p.size() > need + (t.type == TargetType::kChessboard ? 0 : 1))
    throw UsageError("target '" + text + "': expected " +
                     (t.type == TargetType::kChessboard ? "chessboard:COLSxROWS:SQUARE"
                      : t.type == TargetType::kCharuco  ? "charuco:COLSxROWS:SQUARE:MARKER[:DICT]"
                                                        : "aprilgrid:COLSxROWS:TAG:SPACING[:FAMILY]"));
  // OpenCV's chessboard detector needs at least 3 inner corners each way.
  const int least = t.type == TargetType::kChessboard ? 3 : 2;
  int used = 0;
  if (std::sscanf(p[1].c_str(), "%dx%d%n", &t.cols, &t.rows, &used) != 2 || used != int(p[1].size()) ||
      t.cols < least || t.rows < least || t.cols > 200 || t.rows > 200)
    throw UsageError("target '" + text + "': bad size '" + p[1] + "' (COLSxROWS, each " + std::to_string(least) +
                     "..200)");
  t.square = ParsePositive(p[2], "the square side", text);
  if (t.type == TargetType::kCharuco) {
    t.marker = ParsePositive(p[3], "the marker side", text);
    if (t.marker >= t.square) throw UsageError("target '" + text + "': the marker must be smaller than the square");
    t.dictionary = p.size() > 4 ? p[4] : "4x4_50";
    const auto dict = cv::aruco::getPredefinedDictionary(ArucoDictionary(t.dictionary, text));
    const int markers = t.cols * t.rows / 2;  // on every other square
    if (markers > dict->bytesList.rows)
      throw UsageError("target '" + text + "': a " + p[1] + " ChArUco board needs " + std::to_string(markers) +
                       " markers, dictionary " + t.dictionary + " has " + std::to_string(dict->bytesList.rows));
    // Boards with an even number of rows are laid out as OpenCV 4.6 lays them out, which
    // differs from older OpenCV's (docs/calibration.md); their corners are checked.
  } else if (t.type == TargetType::kAprilGrid) {
    t.spacing = ParsePositive(p[3], "the spacing ratio", text);
    t.dictionary = p.size() > 4 ? p[4] : "tag36h11";
    if (t.dictionary != "tag36h11" && t.dictionary != "tag25h9" && t.dictionary != "tag16h5")
      throw UsageError("target '" + text + "': unknown AprilTag family '" + t.dictionary + "'");
    TagFamily fam;
    fam.name = t.dictionary;
    fam.f = fam.name == "tag36h11" ? tag36h11_create() : fam.name == "tag25h9" ? tag25h9_create() : tag16h5_create();
    const int codes = int(fam.f->ncodes);
    if (t.cols * t.rows > codes)
      throw UsageError("target '" + text + "': a " + p[1] + " AprilGrid needs " + std::to_string(t.cols * t.rows) +
                       " tags, " + t.dictionary + " has " + std::to_string(codes));
  }
  return t;
}

int TargetSpec::NumPoints() const {
  switch (type) {
    case TargetType::kChessboard: return cols * rows;
    case TargetType::kCharuco: return (cols - 1) * (rows - 1);
    default: return 4 * cols * rows;
  }
}

Eigen::Vector3d TargetSpec::Point(int id) const {
  switch (type) {
    case TargetType::kChessboard: return Eigen::Vector3d((id % cols) * square, (id / cols) * square, 0);
    case TargetType::kCharuco:
      // OpenCV's chessboardCorners: inner corner (x, y) at ((x + 1) s, (y + 1) s).
      return Eigen::Vector3d((id % (cols - 1) + 1) * square, (id / (cols - 1) + 1) * square, 0);
    default: {
      // Kalibr: tag i at row i / cols, column i % cols from the bottom-left, corners
      // counter-clockwise from the tag's bottom-left; origin at tag 0's bottom-left.
      const int tag = id / 4, k = id % 4;
      const double pitch = square * (1 + spacing);
      const double x0 = (tag % cols) * pitch, y0 = (tag / cols) * pitch;
      const double dx = (k == 1 || k == 2) ? square : 0, dy = (k >= 2) ? square : 0;
      return Eigen::Vector3d(x0 + dx, y0 + dy, 0);
    }
  }
}

int ArucoDictionaryId(const std::string& name) { return ArucoDictionary(name, name); }

bool DetectTarget(const Image& image, const TargetSpec& spec, BoardView* view) {
  view->ids.clear();
  view->px.clear();
  view->width = image.width;
  view->height = image.height;
  if (image.empty()) return false;
  const cv::Mat gray = ToGray(image);
  bool ok = false;
  switch (spec.type) {
    case TargetType::kChessboard: ok = DetectChessboard(gray, spec, view); break;
    case TargetType::kCharuco: ok = DetectCharuco(gray, spec, view); break;
    case TargetType::kAprilGrid: ok = DetectAprilGrid(gray, spec, view); break;
  }
  if (!ok) {
    view->ids.clear();
    view->px.clear();
  }
  return ok;
}

bool PlanarBoardPose(const std::vector<Eigen::Vector2d>& board_xy, const std::vector<Eigen::Vector2d>& xn,
                     CameraPose* pose) {
  if (board_xy.size() < 4 || board_xy.size() != xn.size()) return false;
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (size_t i = 0; i < xn.size(); ++i) {
    obj.emplace_back(board_xy[i].x(), board_xy[i].y(), 0);
    img.emplace_back(xn[i].x(), xn[i].y());
  }
  cv::Mat rv, tv;
  try {
    if (!cv::solvePnP(obj, img, cv::Mat::eye(3, 3, CV_64F), cv::noArray(), rv, tv, false, cv::SOLVEPNP_IPPE))
      return false;
    cv::solvePnPRefineLM(obj, img, cv::Mat::eye(3, 3, CV_64F), cv::noArray(), rv, tv);
  } catch (const cv::Exception&) {
    return false;
  }
  pose->rvec = Eigen::Vector3d(rv.at<double>(0), rv.at<double>(1), rv.at<double>(2));
  pose->tvec = Eigen::Vector3d(tv.at<double>(0), tv.at<double>(1), tv.at<double>(2));
  return pose->rvec.allFinite() && pose->tvec.allFinite() && pose->tvec.z() > 0;
}

}  // namespace mocap::calib
