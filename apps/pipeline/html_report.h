// Visual reports as one self-contained HTML file (inline SVG pictures, no external
// files or scripts), so that a user sees at once whether a calibration is good and a
// take is clean:
//   reconstruction: markers per frame, gaps and fills per marker, residual histogram,
//                   cameras per sample, label confidence per marker;
//   calibration:    per-camera residual maps over the image, wand length histogram,
//                   coverage of the volume (top and side views).
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "calibrate/wand.h"
#include "core/detections.h"
#include "core/markers.h"
#include "core/rig.h"
#include "formats/report.h"

namespace mocap {

// ---- reconstruction ----

struct LabelConfidenceOptions {
  int partners = 3;              // markers a marker is checked against (the most rigid ones)
  double tolerance_m = 0.015;    // a distance further than this from its median breaks rigidity
  double min_shared = 0.3;       // a partner must be seen with the marker in this fraction of frames
  double rigid_mad_m = 0.004;    // a partner's distance varies (median absolute deviation) at most this
};

// Per labelled marker: the fraction of its frames in which its distances to the markers
// rigidly attached to it (up to `partners`) stay within tolerance of their medians. A marker that swaps
// label with another, or jumps, breaks those distances. NaN for unlabelled markers or
// markers without a rigid partner.
std::vector<double> LabelConfidence(const MarkerTrajectories& m, const LabelConfidenceOptions& opt = {},
                                    std::vector<int>* first_bad_frame = nullptr);

// Writes the reconstruction report atomically. `figures` (may be null) is the command's
// figures table; `source` says what was reconstructed (a path), shown under the title.
// Residuals are read as the reconstruction writes them: -1 gap, 0 gap-filled, >0 pixels.
void WriteReconstructionReportHtml(const std::string& path, const MarkerTrajectories& markers,
                                   const Report* figures = nullptr, const std::string& source = "");

// ---- calibration ----

struct CalibrationReportData {
  Rig rig;                                      // the calibrated rig
  std::vector<calib::Residual> residuals;       // every observation of the adjustment
  std::vector<calib::CameraQuality> cameras;    // per-camera figures (may be empty)
  std::vector<double> wand_lengths_mm;          // per frame, end to end, freely triangulated
  double wand_length_nominal_mm = 0;            // 0: unknown (single LED)
  std::vector<Eigen::Vector3d> points_in_world;  // triangulated wand markers
  std::vector<int> points_cameras;               // cameras that saw each point (same length)
  std::vector<std::string> warnings;
  std::string source;                            // what was calibrated (a path)
};

// Fills the report's data from a wand calibration: the summary's residuals and camera
// figures, and the wand triangulated frame by frame with the calibrated rig (wand
// lengths, volume coverage). `detections` are the ones calibrated from, cameras in
// the rig's order.
CalibrationReportData MakeCalibrationReportData(const Rig& rig, const Detections& detections,
                                                const calib::WandSummary& summary,
                                                const calib::WandSpec& wand, int threads = 0);

void WriteCalibrationReportHtml(const std::string& path, const CalibrationReportData& data,
                                const Report* figures = nullptr);

}  // namespace mocap
