// Marker trajectories as CSV for spreadsheets and pandas: one header row, one row per
// frame, comma separated, empty cells for gaps.
//   frame,time_s,LFWT_x_mm,LFWT_y_mm,LFWT_z_mm,RFWT_x_mm,...
// frame counts from 0, time is frame / rate in seconds, coordinates in the unit the
// column names end with (mm or m). Labels holding commas or quotes are quoted (RFC
// 4180). pandas: pd.read_csv("markers.csv", index_col="frame").
#pragma once
#include <string>
#include <string_view>

#include "core/markers.h"

namespace mocap {

struct MarkersCsvWriteOptions {
  std::string units = "mm";  // "mm" or "m"
  int precision = -1;        // digits after the decimal point (-1: 10 nm, 5 digits of mm, 8 of m)
};

MarkerTrajectories ReadMarkersCsv(const std::string& path);
// The rate comes from the time column (its median step); 0 rows or 1 row give 120 Hz.
MarkerTrajectories ParseMarkersCsv(std::string_view text, const std::string& path_for_errors);
std::string MarkersCsvToString(const MarkerTrajectories& m, const MarkersCsvWriteOptions& opt = {});
void WriteMarkersCsv(const std::string& path, const MarkerTrajectories& m,
                     const MarkersCsvWriteOptions& opt = {});

}  // namespace mocap
