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

}  // namespace mocap::calib
