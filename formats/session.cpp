// Session directory reading and writing.
#include "formats/session.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <tuple>

#include "core/error.h"
#include "core/fileio.h"
#include "core/warn.h"
#include "formats/json_text.h"
#include "formats/text.h"

namespace mocap {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
SessionInfo SessionInfoFromJson(const json& j, const std::string& path);
}  // namespace

SessionInfo ReadSessionInfo(const std::string& dir) {
  const std::string path = (fs::path(dir) / "session.json").string();
  if (!fs::is_directory(dir)) throw Error(dir + ": not a session directory");
  const json j = ParseJsonText(ReadFile(path), path);
  return ReadingJson(path, [&] { return SessionInfoFromJson(j, path); });
}

namespace {
SessionInfo SessionInfoFromJson(const json& j, const std::string& path) {
  if (!j.is_object()) throw Error(path + ": not a JSON object");
  if (j.value("format", "") != "mocap-session/1")
    throw Error(path + ": 'format' must be \"mocap-session/1\"");
  SessionInfo s;
  if (!j.contains("fps") || !j["fps"].is_number() || !(j["fps"].get<double>() >= 1e-3) ||
      !(j["fps"].get<double>() <= 1e6))
    throw Error(path + ": 'fps' must be a frame rate from 0.001 to 1e6 frames per second");
  s.fps = j["fps"];
  if (!j.contains("frame_count") || !j["frame_count"].is_number_integer() ||
      j["frame_count"].get<long long>() < 0 || j["frame_count"].get<long long>() > 100000000)
    throw Error(path + ": 'frame_count' must be a whole number from 0 to 1e8");
  s.frame_count = j["frame_count"];
  if (!j.contains("cameras") || !j["cameras"].is_array())
    throw Error(path + ": 'cameras' must be an array of names");
  for (const auto& c : j["cameras"]) {
    if (!c.is_string() || c.get<std::string>().empty())
      throw Error(path + ": 'cameras' must hold non-empty names");
    if (const std::string why = CameraNameProblem(c.get<std::string>()); !why.empty())
      throw Error(path + ": " + why);
    if (std::find(s.cameras.begin(), s.cameras.end(), c.get<std::string>()) != s.cameras.end())
      throw Error(path + ": camera '" + c.get<std::string>() + "' is listed twice");
    s.cameras.push_back(c);
  }
  if (s.cameras.empty()) throw Error(path + ": 'cameras' is empty (a session names at least one camera)");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (it.key() != "format" && it.key() != "fps" && it.key() != "frame_count" &&
        it.key() != "cameras")
      s.extra[it.key()] = it.value();
  return s;
}
}  // namespace

void WriteSessionInfo(const std::string& dir, const SessionInfo& s) {
  json j = json::object();
  j["format"] = "mocap-session/1";
  j["fps"] = s.fps;
  j["frame_count"] = s.frame_count;
  j["cameras"] = s.cameras;
  for (auto it = s.extra.begin(); it != s.extra.end(); ++it) j[it.key()] = it.value();
  WriteFileAtomic((fs::path(dir) / "session.json").string(), j.dump(2) + "\n");
}

std::string FramePath(const std::string& dir, const std::string& camera, int index,
                      const std::string& ext) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06d.%s", index, ext.c_str());
  return (fs::path(dir) / "frames" / camera / name).string();
}

std::string FindFrame(const std::string& dir, const std::string& camera, int index) {
  for (const char* ext : {"png", "pgm"}) {
    const std::string p = FramePath(dir, camera, index, ext);
    if (fs::exists(p)) return p;
  }
  return "";
}

std::string CameraNameProblem(const std::string& name) {
  if (name.empty()) return "a camera name is empty";
  if (name == "." || name == "..") return "camera name '" + name + "' is not a folder name";
  for (unsigned char c : name)
    if (c == '/' || c == '\\' || c < 0x20 || c == 0x7f)
      return "camera name '" + name + "' holds a path separator or control character";
  // detections.csv separates its fields with commas and does not quote them.
  if (name.find(',') != std::string::npos) return "camera name '" + name + "' holds a comma";
  return "";
}

bool SessionHasFrames(const std::string& dir, const SessionInfo& info) {
  return !info.cameras.empty() && fs::is_directory(fs::path(dir) / "frames" / info.cameras[0]);
}

Detections ReadDetectionsCsv(const std::string& path, const SessionInfo& info) {
  const std::string file = ReadFile(path);
  std::string_view text = file;
  if (StartsWith(text, "\xEF\xBB\xBF")) text.remove_prefix(3);  // UTF-8 byte order mark
  Detections d;
  d.Resize(info.frame_count, static_cast<int>(info.cameras.size()));
  LineReader lines(text);
  std::string_view line;
  long lineno = 0;
  bool header = true;
  std::vector<std::string_view> f;
  while (lines.Next(&line, &lineno)) {
    if (Trim(line).empty()) continue;
    if (header) {
      header = false;
      if (!StartsWith(Trim(line), "frame"))
        throw Error(AtLine(path, lineno) + "expected the header row frame,camera,x,y[,area,intensity]");
      continue;
    }
    SplitFields(line, ',', &f);
    if (f.size() < 4) throw Error(AtLine(path, lineno) + "expected at least 4 fields");
    long frame;
    if (!ParseInt(f[0], &frame))
      throw Error(AtLine(path, lineno) + "frame '" + std::string(f[0]) + "' is not a whole number");
    if (info.frame_count == 0) throw Error(AtLine(path, lineno) + "a detection, but session.json says frame_count 0");
    if (frame < 0 || frame >= info.frame_count)
      throw Error(AtLine(path, lineno) + "frame " + std::to_string(frame) + " out of range 0.." +
                  std::to_string(info.frame_count - 1));
    const std::string cam(Trim(f[1]));
    int ci = -1;
    for (size_t i = 0; i < info.cameras.size(); ++i)
      if (info.cameras[i] == cam) ci = static_cast<int>(i);
    if (ci < 0) {
      long idx;
      if (ParseInt(f[1], &idx) && idx >= 0 && idx < static_cast<long>(info.cameras.size()))
        ci = static_cast<int>(idx);
    }
    if (ci < 0) throw Error(AtLine(path, lineno) + "unknown camera '" + cam + "'");
    Centroid c;
    double area = 0, inten = 0;
    // The optional fields may be left empty (unknown), as a spreadsheet writes them.
    const auto optional = [](std::string_view v, double* x) { return Trim(v).empty() || ParseDouble(v, x); };
    if (!ParseDouble(f[2], &c.x) || !ParseDouble(f[3], &c.y) ||
        (f.size() > 4 && !optional(f[4], &area)) || (f.size() > 5 && !optional(f[5], &inten)))
      throw Error(AtLine(path, lineno) + "expected finite numbers");
    c.area = static_cast<float>(area);
    c.intensity = static_cast<float>(inten);
    d.frames[frame][ci].push_back(c);
  }
  if (header) throw Error(path + ": empty file (no header row)");
  // A row that repeats an earlier one (same frame, camera and position: two blobs never
  // share a centroid to the digit) is read once, so that a file concatenated twice does
  // not double every marker.
  long repeats = 0;
  std::string first;
  std::vector<size_t> order;
  for (int fr = 0; fr < d.num_frames(); ++fr)
    for (int ci = 0; ci < d.num_cameras; ++ci) {
      auto& cs = d.frames[size_t(fr)][size_t(ci)];
      if (cs.size() < 2) continue;
      order.resize(cs.size());
      for (size_t i = 0; i < cs.size(); ++i) order[i] = i;
      const auto key = [&](size_t i) { return std::make_tuple(cs[i].x, cs[i].y, i); };
      std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return key(a) < key(b); });
      std::vector<char> repeat(cs.size(), 0);
      for (size_t k = 1; k < order.size(); ++k)
        if (cs[order[k]].x == cs[order[k - 1]].x && cs[order[k]].y == cs[order[k - 1]].y) repeat[order[k]] = 1;
      size_t kept = 0;
      for (size_t i = 0; i < cs.size(); ++i)
        if (!repeat[i]) cs[kept++] = cs[i];
      if (kept == cs.size()) continue;
      if (repeats == 0) first = "frame " + std::to_string(fr) + ", camera " + info.cameras[size_t(ci)];
      repeats += long(cs.size() - kept);
      cs.resize(kept);
    }
  if (repeats > 0)
    Warn(path + ": " + std::to_string(repeats) + (repeats == 1 ? " row repeats" : " rows repeat") +
         " an earlier row (same frame, camera and position; the first in " + first + ") and " +
         (repeats == 1 ? "is" : "are") + " read once");
  return d;
}

void WriteDetectionsCsv(const std::string& path, const Detections& d, const SessionInfo& info) {
  std::string out = "frame,camera,x,y,area,intensity\n";
  char buf[160];
  for (int f = 0; f < d.num_frames(); ++f)
    for (int c = 0; c < d.num_cameras; ++c)
      for (const Centroid& p : d.frames[f][c]) {
        const int n = std::snprintf(buf, sizeof(buf), "%d,%s,%.4f,%.4f,%.0f,%.1f\n", f,
                                    info.cameras[c].c_str(), p.x, p.y, p.area, p.intensity);
        out.append(buf, n);
      }
  WriteFileAtomic(path, out);
}

}  // namespace mocap
