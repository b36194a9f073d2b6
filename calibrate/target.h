// Calibration targets: their specification strings, the 3D positions of their points on
// the board (z = 0, metres), and their detection in grayscale images.
//
//   chessboard:COLSxROWS:SQUARE             inner corners, square side in metres
//   charuco:COLSxROWS:SQUARE:MARKER[:DICT]  squares, square and marker sides in metres,
//                                           DICT one of 4x4_50 (default) 4x4_100 4x4_250
//                                           5x5_100 5x5_250 6x6_250 7x7_250 original
//   aprilgrid:COLSxROWS:TAG:SPACING[:FAMILY] tags, tag side in metres, gap between tags as a
//                                           fraction of the tag side (Kalibr's tagSpacing),
//                                           FAMILY tag36h11 (default) or tag25h9 or tag16h5
#pragma once
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"

namespace mocap::calib {

enum class TargetType { kChessboard, kCharuco, kAprilGrid };

struct TargetSpec {
  TargetType type = TargetType::kChessboard;
  int cols = 9, rows = 6;    // inner corners (chessboard), squares (ChArUco), tags (AprilGrid)
  double square = 0.025;     // square side or tag side, metres
  double marker = 0;         // ChArUco marker side, metres
  double spacing = 0.3;      // AprilGrid gap / tag side
  std::string dictionary;    // ChArUco dictionary or AprilTag family
  std::string text;          // as given
  // Throws UsageError naming the problem.
  static TargetSpec Parse(const std::string& text);
  // Number of point ids (corners) on the target.
  int NumPoints() const;
  // Position of point `id` in the board frame (z = 0).
  Eigen::Vector3d Point(int id) const;
};

// The points of one target found in one image.
struct BoardView {
  std::string name;                 // image file or frame, for messages
  std::vector<int> ids;             // point ids (TargetSpec::Point)
  std::vector<Eigen::Vector2d> px;  // distorted pixels
  int width = 0, height = 0;        // of the image
};

// OpenCV's cv::aruco::PREDEFINED_DICTIONARY_NAME of a DICT name of the spec; throws
// UsageError for an unknown one.
int ArucoDictionaryId(const std::string& name);

// Finds the target; returns false (view.ids empty) when it is not there. Partial views
// are returned for ChArUco and AprilGrid (a chessboard must be seen whole).
bool DetectTarget(const Image& image, const TargetSpec& spec, BoardView* view);

// Pose (cam_from_board) of a planar target from its points: board coordinates (z = 0)
// and normalised undistorted image coordinates, four or more. IPPE, polished by
// Levenberg-Marquardt; false when it cannot be solved or puts the board behind the camera.
bool PlanarBoardPose(const std::vector<Eigen::Vector2d>& board_xy, const std::vector<Eigen::Vector2d>& xn,
                     CameraPose* pose);

}  // namespace mocap::calib
