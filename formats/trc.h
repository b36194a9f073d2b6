// TRC marker files as OpenSim reads them: tab separated, eight header keys,
// X1 Y1 Z1 ... column labels, empty cells for gaps. Millimetres by default.
#pragma once
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/markers.h"

namespace mocap {

struct TrcWriteOptions {
  std::string units = "mm";  // "mm", "cm", "m" or "in"
  int precision = -1;        // digits after the decimal point (-1: 10 nm, 5 digits of mm, 8 of m)
  int first_frame = 1;       // Frame# and OrigDataStartFrame of the first row
  // Time of the first row (row r at first_time + r / rate); unset: (first_frame - 1) /
  // rate, and 0 for a first frame of 0.
  std::optional<double> first_time;
};

// What a read noticed besides the data (for `mocap info`).
struct TrcReadInfo {
  std::string units;                  // the Units key as written
  std::vector<std::string> warnings;  // disagreements the reader worked around
  int first_frame = 1;                // the first row's Frame#
  std::optional<double> first_time;   // the first row's Time, when it is a number
};

MarkerTrajectories ReadTrc(const std::string& path);
MarkerTrajectories ParseTrc(std::string_view text, const std::string& path_for_errors);
MarkerTrajectories ParseTrc(std::string_view text, const std::string& path_for_errors,
                            TrcReadInfo* info);
std::string TrcToString(const MarkerTrajectories& m, const std::string& file_name,
                        const TrcWriteOptions& opt = {});
void WriteTrc(const std::string& path, const MarkerTrajectories& m, const TrcWriteOptions& opt = {});

}  // namespace mocap
