// C3D (c3d.org) marker and analog files. Reads every processor type (Intel, DEC,
// MIPS/SGI) and both integer and float point data; writes float, Intel, millimetres.
// Points come out in metres in the file's own axes (C3D files are usually Z up).
// Residuals are in the file's point units (POINT:UNITS) as C3D stores them:
// -1 for a missing sample, 0 for a filled (interpolated) one, >0 measured.
#pragma once
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/markers.h"

namespace mocap {

struct C3dAnalog {
  double rate = 0.0;                 // samples per second
  int samples_per_frame = 0;         // analog samples per point frame
  std::vector<std::string> labels;   // one per channel
  std::vector<std::string> descriptions;
  std::vector<std::string> units;
  // (num_frames * samples_per_frame) x channels, sample-major, in the channel's units
  // (offset and scales already applied).
  std::vector<double> values;
  int num_channels() const { return static_cast<int>(labels.size()); }
};

// A parameter as the file holds it, for carrying groups the suite does not interpret
// (FORCE_PLATFORM, EVENT, SUBJECTS, ...) from one C3D to another. Values are in Intel
// byte order (16-bit little-endian, IEEE floats), whatever the processor of the file.
struct C3dParameter {
  std::string name, description;
  int type = 0;           // -1 char, 1 byte, 2 int16, 4 float
  std::vector<int> dims;
  std::string data;       // count x |type| bytes
};
struct C3dGroup {
  std::string name, description;
  std::vector<C3dParameter> parameters;
};

struct C3dFile {
  MarkerTrajectories markers;             // metres
  std::vector<std::string> descriptions;  // POINT:DESCRIPTIONS, one per marker (may be empty)
  std::string point_units = "mm";         // POINT:UNITS as written in the file
  double point_scale = -0.1;              // POINT:SCALE (negative: float data)
  int first_frame = 1;                    // the header's first frame number
  // Time of the first frame where the file says it (a TRC's Time column read into this
  // struct by ReadMarkerFile); C3D files leave it unset.
  std::optional<double> first_time;
  C3dAnalog analog;
  // Facts for `mocap info` and for diagnosing odd files.
  std::string processor;                  // "Intel", "DEC" or "MIPS"
  bool float_data = true;
  long header_frames = 0;                 // frame count the header (or parameters) claim
  std::vector<std::string> warnings;      // disagreements the reader worked around
  // Every parameter as text ("GROUP:NAME" -> values joined by ", "), for info.
  std::map<std::string, std::string> parameters;
  // The parameters a writer does not make itself, by group, in file order: whole groups
  // other than POINT, ANALOG, TRIAL and MANUFACTURER, and those groups' other parameters.
  std::vector<C3dGroup> other_parameters;
};

C3dFile ReadC3dFile(const std::string& path);
C3dFile ParseC3d(std::string_view bytes, const std::string& path_for_errors);
// Only the marker trajectories (what the pipeline needs).
MarkerTrajectories ReadC3d(const std::string& path);

struct C3dWriteOptions {
  std::string units = "mm";               // POINT:UNITS: "mm" or "m"
  // |POINT:SCALE|: the resolution of the residual byte, in point units. 0 picks one
  // that fits the largest residual (at least 0.01).
  double residual_scale = 0.0;
  std::vector<std::string> descriptions;  // optional, one per marker
  const C3dAnalog* analog = nullptr;      // optional analog channels to store
  int first_frame = 1;
  // Parameters carried from another C3D (C3dFile::other_parameters). The ANALOG group's
  // are left out when no analog channels are written.
  const std::vector<C3dGroup>* other_parameters = nullptr;
};

std::string C3dToBytes(const MarkerTrajectories& m, const C3dWriteOptions& opt = {});
void WriteC3d(const std::string& path, const MarkerTrajectories& m,
              const C3dWriteOptions& opt = {});
// Writes everything a C3dFile holds (markers, descriptions, analog, other parameters),
// keeping its scale.
void WriteC3dFile(const std::string& path, const C3dFile& f);

}  // namespace mocap
