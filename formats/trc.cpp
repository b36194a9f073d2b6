// TRC reader and writer. The reader is strict about numbers and counts but keeps
// every value of files whose header under-counts markers (Gait.trc).
#include "formats/trc.h"

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "core/error.h"
#include "core/fileio.h"
#include "core/warn.h"
#include "formats/text.h"

namespace mocap {

namespace {

// "NaN", "nan", "-nan" (OpenSim's and C's spellings of a missing value).
bool IsNanWord(std::string_view w) {
  if (!w.empty() && (w[0] == '-' || w[0] == '+')) w.remove_prefix(1);
  return w.size() == 3 && (w[0] | 0x20) == 'n' && (w[1] | 0x20) == 'a' && (w[2] | 0x20) == 'n';
}
double UnitScale(std::string_view u, const std::string& path, long line) {
  const std::string s(Trim(u));
  if (s == "mm") return 1e-3;
  if (s == "cm") return 1e-2;
  if (s == "m") return 1.0;
  if (s == "in") return 0.0254;
  throw Error(AtLine(path, line) + "unknown units '" + s + "' (mm, cm, m or in)");
}
}  // namespace

MarkerTrajectories ParseTrc(std::string_view text, const std::string& path, TrcReadInfo* info) {
  if (StartsWith(text, "\xEF\xBB\xBF")) text.remove_prefix(3);  // UTF-8 byte order mark
  LineReader lr(text);
  std::string_view line;
  long ln = 0;
  std::vector<std::string_view> f;
  auto next = [&](const char* what) {
    if (!lr.Next(&line, &ln)) throw Error(path + ": file ends before " + what);
  };
  next("the PathFileType line");
  if (!StartsWith(Trim(line), "PathFileType")) throw Error(AtLine(path, ln) + "expected PathFileType");
  next("the header keys");
  SplitFields(line, '\t', &f);
  std::vector<std::string> keys;
  for (auto k : f) keys.emplace_back(Trim(k));
  next("the header values");
  SplitFields(line, '\t', &f);
  const long vals_line = ln;
  auto key = [&](const std::string& k) -> std::string_view {
    for (size_t i = 0; i < keys.size(); ++i)
      if (keys[i] == k) {
        if (i >= f.size()) throw Error(AtLine(path, vals_line) + "no value for " + k);
        return f[i];
      }
    throw Error(AtLine(path, vals_line - 1) + "missing header key " + k);
  };
  double rate;
  long nframes, nmarkers;
  if (!ParseDouble(key("DataRate"), &rate) || !(rate > 0))
    throw Error(AtLine(path, vals_line) + "DataRate must be a positive number");
  if (!ParseInt(key("NumFrames"), &nframes) || nframes < 0 || nframes > 100000000)
    throw Error(AtLine(path, vals_line) + "bad NumFrames");
  if (!ParseInt(key("NumMarkers"), &nmarkers) || nmarkers < 0 || nmarkers > 100000)
    throw Error(AtLine(path, vals_line) + "bad NumMarkers");
  const std::string units(Trim(key("Units")));
  const double scale = UnitScale(units, path, vals_line);
  next("the marker names");
  SplitFields(line, '\t', &f);
  const long names_line = ln;
  std::vector<std::string> names;
  for (size_t i = 2; i < f.size(); ++i) {
    const std::string n(Trim(f[i]));
    if (!n.empty()) names.push_back(n);
  }
  if (static_cast<long>(names.size()) > nmarkers)
    throw Error(AtLine(path, names_line) + "NumMarkers says " + std::to_string(nmarkers) + " but " +
                std::to_string(names.size()) + " names are given");
  next("the X1 Y1 Z1 line");
  if (static_cast<double>(nframes) * nmarkers > static_cast<double>(text.size()) + 16)
    throw Error(AtLine(path, vals_line) + "NumFrames x NumMarkers is more than the file holds");
  // First pass: the rows, and the widest one (some writers put more columns than
  // NumMarkers announces; keep every value rather than drop data silently).
  struct Row {
    std::string_view text;
    long line;
  };
  std::vector<Row> rows;
  rows.reserve(size_t(nframes));
  size_t widest = 0;
  while (lr.Next(&line, &ln)) {
    if (Trim(line).empty()) continue;
    if (static_cast<long>(rows.size()) >= nframes)
      throw Error(AtLine(path, ln) + "more rows than NumFrames (" + std::to_string(nframes) + ")");
    SplitFields(line, '\t', &f);
    if (f.size() < 2) throw Error(AtLine(path, ln) + "expected Frame# and Time");
    size_t last = f.size();
    while (last > 2 && Trim(f[last - 1]).empty()) --last;
    widest = std::max(widest, last);
    rows.push_back({line, ln});
  }
  if (static_cast<long>(rows.size()) != nframes)
    throw Error(AtLine(path, ln) + "NumFrames says " + std::to_string(nframes) + " but " +
                std::to_string(rows.size()) + " rows follow");
  const long data_markers = widest > 2 ? long((widest - 2 + 2) / 3) : 0;
  long count = nmarkers;
  if (data_markers > nmarkers) {
    if (info)
      info->warnings.push_back("rows hold " + std::to_string(data_markers) +
                               " markers' columns, NumMarkers says " + std::to_string(nmarkers));
    count = data_markers;
  }
  if (static_cast<long>(names.size()) < count && info)
    info->warnings.push_back(std::to_string(count - long(names.size())) + " of the " + std::to_string(count) +
                             " markers have no name in the header (read as *N, N their column)");
  while (static_cast<long>(names.size()) < count) names.push_back("*" + std::to_string(names.size() + 1));
  MarkerTrajectories m;
  m.fps = rate;
  if (const std::string r = RepeatedLabels(names); !r.empty() && info)
    info->warnings.push_back("marker names given more than once (the first is the one found by name): " + r);
  m.Resize(static_cast<int>(nframes), names);
  long first_frame = 1;
  std::optional<double> first_time;
  bool time_warned = false;
  for (long r = 0; r < nframes; ++r) {
    SplitFields(rows[r].text, '\t', &f);
    const long rl = rows[r].line;
    // Frame# counts the rows: a skipped or repeated number is a lost or doubled row,
    // which would shift every later sample in time.
    long fr;
    if (!ParseInt(Trim(f[0]), &fr) || fr < 0 || fr > 1000000000)
      throw Error(AtLine(path, rl) + "Frame# '" + std::string(Trim(f[0])) + "' is not a frame number");
    if (r == 0) first_frame = fr;
    else if (fr != first_frame + r)
      throw Error(AtLine(path, rl) + "Frame# " + std::to_string(fr) + " where " + std::to_string(first_frame + r) +
                  " follows (rows must be consecutive frames)");
    // Time: the first row's is kept (a take need not start at 0); rows off the DataRate
    // grid by more than a quarter frame are said once (the rows are taken at DataRate).
    double t;
    if (ParseDouble(Trim(f[1]), &t) && std::isfinite(t)) {
      if (r == 0) {
        first_time = t;
      } else if (first_time && !time_warned && std::abs(t - (*first_time + double(r) / rate)) > 0.25 / rate) {
        time_warned = true;
        if (info)
          info->warnings.push_back("line " + std::to_string(rl) + ": Time " + std::string(Trim(f[1])) +
                                   " is off the DataRate's grid (" + std::to_string(*first_time + double(r) / rate) +
                                   " expected); the rows are taken at DataRate");
      }
    }
    for (long k = 0; k < count; ++k) {
      const size_t c0 = 2 + 3 * size_t(k);
      if (c0 >= f.size()) break;
      Eigen::Vector3d p;
      int present = 0;
      for (int a = 0; a < 3; ++a) {
        const std::string_view cell = c0 + a < f.size() ? Trim(f[c0 + a]) : std::string_view();
        // OpenSim writes a missing marker as NaN: the same as empty cells.
        if (cell.empty() || IsNanWord(cell)) continue;
        ++present;
        if (!ParseDouble(cell, &p[a]))
          throw Error(AtLine(path, rl) + "bad number '" + std::string(cell) + "' for marker " + names[k]);
      }
      if (present == 0) continue;
      if (present != 3) throw Error(AtLine(path, rl) + "marker " + names[k] + " has a partial sample");
      const size_t i = m.index(static_cast<int>(r), static_cast<int>(k));
      m.points[i] = p * scale;
      m.residual[i] = 0.0f;
    }
  }
  if (info) {
    info->units = units;
    info->first_frame = int(first_frame);
    info->first_time = first_time;
  }
  return m;
}

MarkerTrajectories ParseTrc(std::string_view text, const std::string& path) {
  return ParseTrc(text, path, nullptr);
}

MarkerTrajectories ReadTrc(const std::string& path) {
  TrcReadInfo info;
  MarkerTrajectories m = ParseTrc(ReadFile(path), path, &info);
  for (const std::string& w : info.warnings) Warn(path + ": " + w);
  return m;
}

std::string TrcToString(const MarkerTrajectories& m, const std::string& file_name,
                        const TrcWriteOptions& opt) {
  const double s = 1.0 / UnitScale(opt.units, "TRC writer", 0);
  // By default the same 10 nm step in every unit: 5 decimals of mm, 6 of cm, 7 of in, 8 of m.
  const int digits = opt.precision >= 0 ? opt.precision : int(std::ceil(8 - std::log10(s) - 1e-9));
  if (!(m.fps > 0) || !std::isfinite(m.fps)) throw Error("TRC writer: frame rate must be positive");
  std::string o;
  char buf[256];
  o += "PathFileType\t4\t(X/Y/Z)\t" + file_name + "\n";
  o += "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";
  const int first = std::max(0, opt.first_frame);
  std::snprintf(buf, sizeof(buf), "%.6g\t%.6g\t%d\t%d\t%s\t%.6g\t%d\t%d\n", m.fps, m.fps, m.num_frames,
                m.num_markers(), opt.units.c_str(), m.fps, first, m.num_frames);
  o += buf;
  o += "Frame#\tTime";
  for (std::string l : m.labels) {
    std::replace(l.begin(), l.end(), '\t', ' ');
    o += "\t" + l + "\t\t";
  }
  o += "\n\t";
  for (int k = 0; k < m.num_markers(); ++k) {
    std::snprintf(buf, sizeof(buf), "\tX%d\tY%d\tZ%d", k + 1, k + 1, k + 1);
    o += buf;
  }
  o += "\n\n";
  const double t0 = opt.first_time ? *opt.first_time : (first >= 1 ? (first - 1) / m.fps : 0.0);
  if (!std::isfinite(t0)) throw Error("TRC writer: the first time must be a number");
  for (int f = 0; f < m.num_frames; ++f) {
    std::snprintf(buf, sizeof(buf), "%d\t%.6f", first + f, t0 + f / m.fps);
    o += buf;
    for (int k = 0; k < m.num_markers(); ++k) {
      if (!m.valid(f, k)) {
        o += "\t\t\t";
        continue;
      }
      const Eigen::Vector3d& p = m.at(f, k);
      std::snprintf(buf, sizeof(buf), "\t%.*f\t%.*f\t%.*f", digits, p.x() * s, digits, p.y() * s, digits,
                    p.z() * s);
      o += buf;
    }
    o += "\n";
  }
  return o;
}

void WriteTrc(const std::string& path, const MarkerTrajectories& m, const TrcWriteOptions& opt) {
  WriteFileAtomic(path, TrcToString(m, std::filesystem::path(path).filename().string(), opt));
}

}  // namespace mocap
