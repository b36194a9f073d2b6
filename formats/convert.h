// File-to-file conversion between the motion formats (BVH, ASF+AMC) and between the
// marker formats (C3D, TRC, CSV), chosen by extension; and a readable description of
// what a file holds. The `mocap convert` and `mocap info` commands are thin wrappers.
#pragma once
#include <optional>
#include <string>

#include "core/rotation.h"
#include "formats/c3d.h"

namespace mocap {

enum class FileKind { kBvh, kAsf, kAmc, kC3d, kTrc, kCsv, kUnknown };
FileKind KindOfPath(const std::string& path);  // by extension, case-insensitive
// The extension with its dot, lower-cased: "a/B.C3D" -> ".c3d" ("" when none).
std::string LowerExtension(const std::string& path);
bool IsMotionKind(FileKind k);
bool IsMarkerKind(FileKind k);

struct ConvertOptions {
  std::string skeleton;        // the ASF of an AMC input, or where an AMC output's ASF goes
  std::string units;           // output length unit: mm, cm, m, in, or a number per metre
  std::optional<char> up;      // output up axis 'Y' or 'Z'
  std::optional<EulerOrder> order;  // output rotation order (motions)
  std::optional<double> fps;   // resample to this rate
  std::string in_units = "cm";  // BVH input length unit (same forms as `units`)
  char in_up = 'Y';             // BVH/ASF input up axis
  double amc_fps = 120.0;       // AMC input rate (AMC files carry none)
  int precision = 0;            // 0: each format's default
};

// Converts IN to OUT; returns a one-line summary. Throws UsageError for a request that
// makes no sense (markers to a motion, unknown extension), Error for bad input.
std::string ConvertFile(const std::string& in, const std::string& out, const ConvertOptions& opt);

// A marker file (.c3d, .trc, .csv) with what it carries besides the trajectories: a
// C3D's descriptions, analog channels, residual scale and first frame number; a TRC's
// first frame number (point_scale is 0 for files other than C3D).
C3dFile ReadMarkerFile(const std::string& path);
// Resamples the trajectories (linear, gaps kept) and moves the first frame number so that
// it keeps its time; analog channels are dropped (returns whether there were any).
bool ResampleMarkerFile(C3dFile* f, double fps);
// Writes a marker file by extension, carrying what the format holds. `units` "" is the
// default: millimetres, or metres for a C3D read in metres; `precision` 0 the format's.
void WriteMarkerFile(const std::string& path, const C3dFile& f, std::string units = "", int precision = 0);

// A multi-line description: joints, channels, frames, rate, markers, gaps.
// `skeleton` is the ASF for an AMC file.
std::string DescribeFile(const std::string& path, const std::string& skeleton = "");

// "cm" -> 100 (file units per metre); also mm, m, in, or a positive number.
double ParseUnitsPerMetre(const std::string& s);

}  // namespace mocap
