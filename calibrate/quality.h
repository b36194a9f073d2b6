// Calibration quality output: a PNG per camera showing the residuals across its image
// (each observation a dot coloured by its error, the mean error vector of each grid cell
// drawn magnified), so that a lens model that does not fit or a corner never reached
// shows at a glance.
#pragma once
#include <string>
#include <vector>

#include "calibrate/wand.h"

namespace mocap::calib {

// Writes the plot of camera `camera` (index into the rig) atomically as a PNG.
void WriteResidualPlot(const std::string& path, const Camera& cam, int camera,
                       const std::vector<Residual>& residuals);

// How far refining moved a camera's projection: the largest distance in pixels, over a
// 9 x 9 grid of the image, between the pixel the given intrinsics put a ray at and the
// pixel the refined ones put it at.
double IntrinsicsShiftPx(const Intrinsics& given, const Intrinsics& refined);

// A reprojection RMS above this is far beyond centroid or corner noise (0.05-0.5 px):
// a wrong wand spacing or board size, wrong intrinsics or a bumped camera.
constexpr double kHighRmsPx = 1.0;

// The warnings of a refinement of intrinsics that moved a camera's projection by more
// than max(2 px, 10 x its RMS): views that do not fill the image and the depth leave
// the intrinsics undetermined, and a solver then moves them freely.
std::vector<std::string> IntrinsicsShiftWarnings(const Rig& given, const Rig& refined,
                                                 const std::vector<double>& rms_px);

}  // namespace mocap::calib
