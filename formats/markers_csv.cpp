// Marker CSV reader and writer.
#include "formats/markers_csv.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/fileio.h"
#include "formats/text.h"

namespace mocap {

namespace {
// Splits one CSV record (no embedded newlines) into unquoted fields.
bool SplitCsv(std::string_view line, std::vector<std::string>* out) {
  out->clear();
  std::string cur;
  bool quoted = false, was_quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"') {
        if (i + 1 < line.size() && line[i + 1] == '"') cur += '"', ++i;
        else quoted = false;
      } else {
        cur += c;
      }
    } else if (c == '"' && cur.empty() && !was_quoted) {
      quoted = was_quoted = true;
    } else if (c == ',') {
      out->push_back(cur);
      cur.clear();
      was_quoted = false;
    } else {
      cur += c;
    }
  }
  if (quoted) return false;
  out->push_back(cur);
  return true;
}
std::string Quote(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) {
    if (c == '\n' || c == '\r') c = ' ';
    o += c;
    if (c == '"') o += '"';
  }
  return o + "\"";
}
}  // namespace

// A frame's time step may differ from the median step by this fraction of it.
constexpr double kCsvStepTolerance = 0.25;

MarkerTrajectories ParseMarkersCsv(std::string_view text, const std::string& path) {
  LineReader lr(text);
  std::string_view line;
  long ln = 0;
  std::vector<std::string> f;
  if (!lr.Next(&line, &ln)) throw Error(path + ": empty file");
  if (StartsWith(line, "\xEF\xBB\xBF")) line.remove_prefix(3);
  if (!SplitCsv(line, &f)) throw Error(AtLine(path, ln) + "unterminated quote");
  if (f.size() < 2 || Trim(f[0]) != "frame" || Trim(f[1]) != "time_s")
    throw Error(AtLine(path, ln) + "expected the header frame,time_s,<label>_x_mm,...");
  if ((f.size() - 2) % 3 != 0) throw Error(AtLine(path, ln) + "marker columns must come in x, y, z triples");
  std::vector<std::string> labels;
  double scale = 0;
  for (size_t c = 2; c < f.size(); c += 3) {
    const std::string x(Trim(f[c]));
    std::string unit;
    for (const char* u : {"mm", "m"})
      if (x.size() > 3 + std::string(u).size() && x.compare(x.size() - 3 - std::string(u).size(), std::string::npos, std::string("_x_") + u) == 0) {
        unit = u;
        break;
      }
    if (unit.empty()) throw Error(AtLine(path, ln) + "column '" + x + "' should end in _x_mm or _x_m");
    const std::string label = x.substr(0, x.size() - 3 - unit.size());
    if (std::string(Trim(f[c + 1])) != label + "_y_" + unit || std::string(Trim(f[c + 2])) != label + "_z_" + unit)
      throw Error(AtLine(path, ln) + "expected " + label + "_y_" + unit + " and " + label + "_z_" + unit +
                  " after " + x);
    const double s = unit == "mm" ? 1e-3 : 1.0;
    if (scale != 0 && s != scale) throw Error(AtLine(path, ln) + "mixed units in the header");
    scale = s;
    labels.push_back(label);
  }
  const size_t nm = labels.size();
  std::vector<Eigen::Vector3d> pts;
  std::vector<double> times;
  std::vector<long> lines;
  while (lr.Next(&line, &ln)) {
    if (Trim(line).empty()) continue;
    if (!SplitCsv(line, &f)) throw Error(AtLine(path, ln) + "unterminated quote");
    if (f.size() != 2 + 3 * nm)
      throw Error(AtLine(path, ln) + std::to_string(f.size()) + " cells where the header has " +
                  std::to_string(2 + 3 * nm));
    long fr;
    double t;
    if (!ParseInt(f[0], &fr) || fr != long(times.size()))
      throw Error(AtLine(path, ln) + "frame should be " + std::to_string(times.size()));
    if (!ParseDouble(f[1], &t)) throw Error(AtLine(path, ln) + "bad time '" + f[1] + "'");
    if (!times.empty() && !(t > times.back())) throw Error(AtLine(path, ln) + "time does not increase");
    times.push_back(t);
    lines.push_back(ln);
    if (times.size() > 100000000) throw Error(AtLine(path, ln) + "too many rows");
    for (size_t k = 0; k < nm; ++k) {
      Eigen::Vector3d p;
      int present = 0;
      for (int a = 0; a < 3; ++a) {
        const std::string_view cell = Trim(f[2 + 3 * k + a]);
        if (cell.empty()) continue;
        ++present;
        if (!ParseDouble(cell, &p[a]))
          throw Error(AtLine(path, ln) + "bad number '" + std::string(cell) + "' for " + labels[k]);
      }
      if (present != 0 && present != 3) throw Error(AtLine(path, ln) + labels[k] + " has a partial sample");
      pts.push_back(present ? Eigen::Vector3d(p * scale) : MissingPoint());
    }
  }
  MarkerTrajectories m;
  m.fps = 120.0;
  if (times.size() >= 2) {
    // Every step must be within kCsvStepTolerance of the median step (printed times
    // jitter; a pause or a dropped row must not be squeezed out); the rate is that of
    // the mean step.
    std::vector<double> d;
    for (size_t i = 1; i < times.size(); ++i) d.push_back(times[i] - times[i - 1]);
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    const double median = d[d.size() / 2];
    for (size_t i = 1; i < times.size(); ++i)
      if (std::abs(times[i] - times[i - 1] - median) > kCsvStepTolerance * median)
        throw Error(AtLine(path, lines[i]) + "the time steps by " + std::to_string(times[i] - times[i - 1]) +
                    " s where the other rows step by " + std::to_string(median) +
                    " s: the rows are not evenly spaced");
    m.fps = double(times.size() - 1) / (times.back() - times.front());
    // Rates are nearly always whole numbers; undo the rounding of printed times.
    if (std::abs(m.fps - std::round(m.fps)) < 1e-3 * m.fps) m.fps = std::round(m.fps);
  }
  m.Resize(static_cast<int>(times.size()), labels);
  for (size_t i = 0; i < pts.size(); ++i) {
    m.points[i] = pts[i];
    if (!std::isnan(pts[i].x())) m.residual[i] = 0.0f;
  }
  return m;
}

MarkerTrajectories ReadMarkersCsv(const std::string& path) { return ParseMarkersCsv(ReadFile(path), path); }

std::string MarkersCsvToString(const MarkerTrajectories& m, const MarkersCsvWriteOptions& opt) {
  if (opt.units != "mm" && opt.units != "m") throw Error("CSV writer: units must be mm or m");
  if (!(m.fps > 0)) throw Error("CSV writer: frame rate must be positive");
  const double s = opt.units == "mm" ? 1000.0 : 1.0;
  const int digits = opt.precision >= 0 ? opt.precision : (opt.units == "mm" ? 5 : 8);  // 10 nm either way
  std::string o = "frame,time_s";
  for (const std::string& l : m.labels)
    for (const char* a : {"_x_", "_y_", "_z_"}) o += "," + Quote(l + a + opt.units);
  o += "\n";
  char buf[128];
  for (int f = 0; f < m.num_frames; ++f) {
    std::snprintf(buf, sizeof(buf), "%d,%.9g", f, f / m.fps);
    o += buf;
    for (int k = 0; k < m.num_markers(); ++k) {
      if (!m.valid(f, k)) {
        o += ",,,";
        continue;
      }
      const Eigen::Vector3d& p = m.at(f, k);
      std::snprintf(buf, sizeof(buf), ",%.*f,%.*f,%.*f", digits, p.x() * s, digits, p.y() * s, digits,
                    p.z() * s);
      o += buf;
    }
    o += "\n";
  }
  return o;
}

void WriteMarkersCsv(const std::string& path, const MarkerTrajectories& m, const MarkersCsvWriteOptions& opt) {
  WriteFileAtomic(path, MarkersCsvToString(m, opt));
}

}  // namespace mocap
