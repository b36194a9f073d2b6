// Rendered board views for the calibration tests: the synthetic pattern of a target spec,
// and a camera's detections of boards at generated poses.
#pragma once
#include <vector>

#include "calibrate/target.h"
#include "core/rig.h"
#include "data-synth/board.h"

namespace mocap::testing {

inline synth::BoardPattern PatternFor(const calib::TargetSpec& t) {
  switch (t.type) {
    case calib::TargetType::kChessboard: return synth::BoardPattern::Chessboard(t.cols, t.rows, t.square);
    case calib::TargetType::kCharuco:
      return synth::BoardPattern::Charuco(t.cols, t.rows, t.square, t.marker, calib::ArucoDictionaryId(t.dictionary));
    default: return synth::BoardPattern::AprilGrid(t.cols, t.rows, t.square, t.spacing, t.dictionary);
  }
}

// Board poses (world_from_board) that one camera sees, from data-synth's generator.
inline std::vector<CameraPose> OneCameraBoardPoses(const Camera& cam, const synth::BoardPattern& board, int views,
                                                   uint64_t seed) {
  Rig rig;
  rig.cameras.push_back(cam);
  synth::BoardViewsOptions vo;
  vo.views = views;
  vo.seed = seed;
  return synth::MakeBoardPoses(rig, board, vo);
}

// One camera's views of the board at `poses` (world_from_board), rendered and detected.
inline std::vector<calib::BoardView> RenderAndDetect(const Camera& cam, const calib::TargetSpec& spec,
                                                     const synth::BoardPattern& board,
                                                     const std::vector<CameraPose>& poses,
                                                     const synth::BoardRenderOptions& opt, int camera_index = 0) {
  std::vector<calib::BoardView> views;
  for (size_t v = 0; v < poses.size(); ++v) {
    calib::BoardView bv;
    calib::DetectTarget(synth::RenderBoardView(cam, board, poses[v], opt, static_cast<int>(v), camera_index), spec, &bv);
    bv.name = cam.name + "/view" + std::to_string(v);
    views.push_back(bv);
  }
  return views;
}

}  // namespace mocap::testing
