// Synthetic calibration-board views: the printed pattern of a chessboard, a ChArUco board
// (the markers' bits from OpenCV's ArUco dictionaries) or a Kalibr AprilGrid (the tags'
// bits from the AprilTag library's families), rendered through any camera of a rig (both
// lens models) by supersampling every pixel, with optical blur and sensor noise, at board
// poses chosen so that boards are often partly out of view; the ground truth of every
// point is kept. Deterministic for a seed.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/rig.h"

namespace mocap::synth {

// The board as printed, in its own frame (metres, z = 0). Point ids and positions are
// those of calib::TargetSpec (docs/calibration.md, "Targets").
class BoardPattern {
 public:
  // `inner_cols` x `inner_rows` inner corners, with a white margin of one square.
  static BoardPattern Chessboard(int inner_cols, int inner_rows, double square);
  // OpenCV 4.6's CharucoBoard::create(squares_x, squares_y, square, marker, dictionary);
  // `aruco_dictionary` is a cv::aruco::PREDEFINED_DICTIONARY_NAME.
  static BoardPattern Charuco(int squares_x, int squares_y, double square, double marker,
                              int aruco_dictionary);
  // Kalibr's AprilGrid: tag i at row i / cols, column i % cols, pitch tag (1 + spacing),
  // y up the sheet; family "tag36h11", "tag25h9" or "tag16h5". Kalibr's small black
  // squares between the tags' corners are left out: where they touch a tag's border the
  // AprilTag 3 detector's segmentation merges them with it and loses the tag.
  static BoardPattern AprilGrid(int cols, int rows, double tag, double spacing, const std::string& family);

  // 0 (black) .. 1 (white) at a board point; -1 off the board.
  double Reflectance(double x, double y) const;
  // Unit normal (board frame) on the printed side: the side a camera must be on.
  const Eigen::Vector3d& front() const { return front_; }
  // The board's extent with its margin.
  const Eigen::Vector2d& min() const { return min_; }
  const Eigen::Vector2d& max() const { return max_; }
  Eigen::Vector2d centre() const { return 0.5 * (min_ + max_); }
  // Position of every point id.
  const std::vector<Eigen::Vector3d>& points() const { return points_; }

 private:
  enum class Kind { kChessboard, kCharuco, kAprilGrid } kind_ = Kind::kChessboard;
  int cols_ = 0, rows_ = 0;     // squares (chessboard, ChArUco) or tags (AprilGrid)
  double cell_ = 0;             // square side, or tag pitch
  Eigen::Vector2d grid_origin_{0, 0};  // where square / tag (0, 0) starts
  double inner_ = 0;            // AprilGrid: tag side (black border to black border)
  int modules_ = 0;             // bits along a marker's side, border included
  // Per square / tag: -2 black square, -1 white square, else an index into codes_.
  std::vector<int> cell_code_;
  // Per code: where its module grid starts, its two axes (one module each), its bits
  // (modules_ x modules_, row-major, 1 = white).
  struct Code {
    Eigen::Vector2d origin, du, dv;
    std::vector<uint8_t> bits;
  };
  std::vector<Code> codes_;
  Eigen::Vector3d front_{0, 0, -1};
  Eigen::Vector2d min_{0, 0}, max_{0, 0};
  std::vector<Eigen::Vector3d> points_;
};

struct BoardRenderOptions {
  int supersample = 4;         // subsamples per pixel along each axis
  double black = 30;           // grey level of the board's black
  double white = 220;          // and of its white
  double background = 90;      // grey level of the room behind the board
  double blur_sigma = 0.5;     // optical blur, pixels (0: none)
  double noise_sigma = 2.0;    // Gaussian sensor noise, grey levels
  uint64_t seed = 1;
  bool IsValid(std::string* error) const;
};

// Renders the board at `world_from_board` through `cam` (8 bits). `view` and `camera_index`
// seed the noise.
Image RenderBoardView(const Camera& cam, const BoardPattern& board, const CameraPose& world_from_board,
                      const BoardRenderOptions& opt, int view, int camera_index);

// The true pixels of the points that a camera sees in one view: in front of the camera,
// on the printed side of the board, and at least `margin_px` inside the image.
struct BoardPointTruth {
  int id = 0;
  Eigen::Vector2d px{0, 0};
};
std::vector<BoardPointTruth> TrueBoardPoints(const Camera& cam, const BoardPattern& board,
                                             const CameraPose& world_from_board, double margin_px = 0);

struct BoardViewsOptions {
  int views = 30;
  double tilt_max_deg = 40;       // board normal up to this off the direction to its camera
  double roll_max_deg = 30;       // and turned about its normal up to this
  // Rigs of one camera: the board fills this fraction of the image's width...
  double fill_min = 0.35, fill_max = 0.8;
  // ...with its centre anywhere in the image (edge views are partly out of view).
  // Rigs of several cameras: the board's centre within this of the point the cameras
  // look at, facing a camera picked in turn.
  double volume_radius_m = 0.8;
  uint64_t seed = 1;
  bool IsValid(std::string* error) const;
};

// Board poses (world_from_board) for a rig.
std::vector<CameraPose> MakeBoardPoses(const Rig& rig, const BoardPattern& board, const BoardViewsOptions& opt);

using BoardProgress = std::function<void(long done, long total)>;

// Writes a board session (CONTRACT.md): session.json (frame_count = views; "kind":
// "board", "target"), frames/<camera>/<view>.png, intrinsics.json (the rig without
// poses) and truth/: rig.json, board_poses.csv (view, rvec, tvec of world_from_board)
// and board_points.csv (view, camera, id, x, y: true pixels of the points seen).
void WriteBoardSession(const std::string& dir, const Rig& rig, const BoardPattern& board,
                       const std::string& target_spec, const std::vector<CameraPose>& world_from_board,
                       const BoardRenderOptions& opt, int threads = 0, const BoardProgress& progress = {});

}  // namespace mocap::synth
