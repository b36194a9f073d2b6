// Marker set JSON reader and writer.
#include "formats/markerset_json.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "formats/json_text.h"
#include "formats/text.h"
#include "core/error.h"
#include "core/fileio.h"

namespace mocap {

using nlohmann::json;

namespace {
MarkerSet MarkerSetFromJson(const json& j, const std::string& path);
}  // namespace

MarkerSet ParseMarkerSetJson(const std::string& text, const std::string& path) {
  const json j = ParseJsonText(text, path);
  return ReadingJson(path, [&] { return MarkerSetFromJson(j, path); });
}

namespace {
MarkerSet MarkerSetFromJson(const json& j, const std::string& path) {
  if (!j.is_object() || j.value("format", "") != "mocap-markerset/1")
    throw Error(path + ": not a marker set (format \"mocap-markerset/1\" expected)");
  MarkerSet ms;
  ms.name = j.value("name", "");
  if (!j.contains("markers") || !j["markers"].is_array()) throw Error(path + ": 'markers' must be an array");
  for (size_t i = 0; i < j["markers"].size(); ++i) {
    const json& m = j["markers"][i];
    const std::string where = path + ": marker " + std::to_string(i) + ": ";
    if (!m.is_object() || !m.contains("name") || !m["name"].is_string())
      throw Error(where + "needs a 'name'");
    MarkerDef d;
    d.name = m["name"];
    d.segment = m.value("segment", "");
    if (!d.segment.empty() && !m.contains("offset"))
      throw Error(where + "'" + d.name + "' rides on '" + d.segment + "' but has no 'offset' (3 numbers, metres)");
    if (m.contains("offset")) {
      const json& o = m["offset"];
      if (!o.is_array() || o.size() != 3) throw Error(where + "'offset' must be 3 numbers");
      for (int a = 0; a < 3; ++a) {
        if (!o[a].is_number() || !std::isfinite(o[a].get<double>()))
          throw Error(where + "'offset' must be 3 finite numbers");
        d.offset_in_segment[a] = o[a];
      }
    }
    if (ms.Find(d.name) >= 0) throw Error(where + "duplicate marker '" + d.name + "'");
    ms.markers.push_back(d);
  }
  if (ms.markers.empty()) throw Error(path + ": the marker set has no markers");
  return ms;
}
}  // namespace

MarkerSet ReadMarkerSetJson(const std::string& path) { return ParseMarkerSetJson(ReadFile(path), path); }

std::string MarkerSetToJson(const MarkerSet& ms) {
  json j = {{"format", "mocap-markerset/1"}, {"name", ms.name}};
  json arr = json::array();
  for (const MarkerDef& d : ms.markers)
    arr.push_back({{"name", d.name},
                   {"segment", d.segment},
                   {"offset", {d.offset_in_segment.x(), d.offset_in_segment.y(), d.offset_in_segment.z()}}});
  j["markers"] = arr;
  return j.dump(2) + "\n";
}

void WriteMarkerSetJson(const std::string& path, const MarkerSet& ms) {
  WriteFileAtomic(path, MarkerSetToJson(ms));
}

}  // namespace mocap
