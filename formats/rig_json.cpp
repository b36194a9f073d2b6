// rig.json reader and writer with errors that name the file, camera and key.
#include "formats/rig_json.h"

#include <cmath>
#include <cstdio>

#include "formats/json_text.h"
#include "formats/text.h"
#include "core/error.h"
#include "core/fileio.h"

namespace mocap {

namespace {
using nlohmann::json;

double Num(const json& o, const char* key, const std::string& where) {
  if (!o.contains(key)) throw Error(where + "missing key '" + key + "'");
  const json& v = o[key];
  if (!v.is_number()) throw Error(where + "'" + key + "' is not a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw Error(where + "'" + key + "' is not finite");
  return d;
}

void Vec(const json& o, const char* key, size_t min_n, size_t max_n, double* out, size_t* n_out,
         const std::string& where) {
  if (!o.contains(key)) throw Error(where + "missing key '" + key + "'");
  const json& v = o[key];
  if (!v.is_array() || v.size() < min_n || v.size() > max_n)
    throw Error(where + "'" + key + "' must be an array of " + std::to_string(min_n) +
                (min_n == max_n ? "" : " to " + std::to_string(max_n)) + " numbers");
  for (size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number()) throw Error(where + "'" + key + "' holds a non-number");
    out[i] = v[i].get<double>();
    if (!std::isfinite(out[i])) throw Error(where + "'" + key + "' holds a non-finite number");
  }
  if (n_out) *n_out = v.size();
}
}  // namespace

RigFile ParseRigJson(const std::string& text, const std::string& path) {
  const json j = ParseJsonText(text, path);
  if (!j.is_object()) throw Error(path + ": not a JSON object");
  if (j.contains("format") && j["format"] != "mocap-rig/1")
    throw Error(path + ": unsupported format '" + j["format"].dump() + "' (expected mocap-rig/1)");
  RigFile rf;
  // A single-camera intrinsics file may be a bare camera object.
  json cams;
  if (j.contains("cameras")) {
    cams = j["cameras"];
  } else if (j.contains("fx")) {
    cams = json::array({j});
  } else {
    throw Error(path + ": missing key 'cameras'");
  }
  if (!cams.is_array()) throw Error(path + ": 'cameras' must be an array");
  for (size_t i = 0; i < cams.size(); ++i) {
    const json& c = cams[i];
    const std::string where = path + ": camera " + std::to_string(i) + ": ";
    try {
      if (!c.is_object()) throw Error(where + "not an object");
      for (const char* k : {"name", "model"})
        if (c.contains(k) && !c[k].is_string()) throw Error(where + "'" + k + "' must be a string");
      Camera cam;
      cam.name = c.value("name", "cam" + std::to_string(i));
      if (c.contains("serial") && c["serial"].is_string()) cam.serial = c["serial"];
      Intrinsics& K = cam.intrinsics;
      const double w = Num(c, "width", where), h = Num(c, "height", where);
      if (w < 1 || h < 1 || w > 100000 || h > 100000 || w != std::floor(w) || h != std::floor(h))
        throw Error(where + "width/height must be whole numbers from 1 to 100000");
      K.width = static_cast<int>(w);
      K.height = static_cast<int>(h);
      const std::string model = c.value("model", "pinhole-radtan");
      if (!ParseLensModel(model, &K.model))
        throw Error(where + "unknown lens model '" + model + "' (pinhole-radtan or fisheye-kb)");
      K.fx = Num(c, "fx", where);
      K.fy = Num(c, "fy", where);
      K.cx = Num(c, "cx", where);
      K.cy = Num(c, "cy", where);
      if (K.fx <= 0 || K.fy <= 0) throw Error(where + "fx and fy must be positive");
      // Under a pixel of focal length no lens images anything (fy 1e-300 once reached
      // the wand calibration as a camera pair without a relative pose).
      if (K.fx < 1 || K.fy < 1) throw Error(where + "fx and fy must be at least 1 pixel");
      if (K.fx > 1e7 || K.fy > 1e7 || std::abs(K.cx) > 1e7 || std::abs(K.cy) > 1e7)
        throw Error(where + "fx, fy, cx and cy must be under 1e7 pixels");
      K.dist.fill(0.0);
      if (c.contains("dist")) {
        size_t n = 0;
        Vec(c, "dist", 0, static_cast<size_t>(K.NumDist()), K.dist.data(), &n, where);
        // Finite but beyond any lens (OpenCV's rational models stay within hundreds).
        for (size_t i = 0; i < n; ++i)
          if (!(std::abs(K.dist[i]) <= 1e4)) {
            char buf[64];
            std::snprintf(buf, sizeof(buf), "%g", K.dist[i]);
            throw Error(where + "dist[" + std::to_string(i) + "] = " + buf + " is beyond any lens (|coefficient| over 10000)");
          }
      }
      cam.has_pose = c.contains("rvec") || c.contains("tvec");
      if (cam.has_pose) {
        Vec(c, "rvec", 3, 3, cam.pose.rvec.data(), nullptr, where);
        Vec(c, "tvec", 3, 3, cam.pose.tvec.data(), nullptr, where);
        // Finite but beyond any rig: a turn of 1e300 radians has no rotation to it.
        if (!(cam.pose.rvec.norm() <= 1e3))
          throw Error(where + "'rvec' is no rotation (a Rodrigues vector longer than 1000 radians)");
        if (!(cam.pose.tvec.cwiseAbs().maxCoeff() <= 1e6))
          throw Error(where + "'tvec' puts the camera more than 1000 km away");
      }
      if (rf.rig.Find(cam.name) >= 0) throw Error(where + "duplicate camera name '" + cam.name + "'");
      rf.rig.cameras.push_back(cam);
    } catch (const json::exception& e) {  // a key of the wrong type
      throw Error(where + ShortJsonMessage(e.what()));
    }
  }
  for (auto it = j.begin(); it != j.end(); ++it)
    if (it.key() != "format" && it.key() != "cameras") rf.extra[it.key()] = it.value();
  return rf;
}

RigFile ReadRigJson(const std::string& path) { return ParseRigJson(ReadFile(path), path); }

std::string RigToJson(const Rig& rig, const json& extra) {
  json j = json::object();
  j["format"] = "mocap-rig/1";
  json cams = json::array();
  for (const Camera& c : rig.cameras) {
    const Intrinsics& K = c.intrinsics;
    // A calibration that went wrong must fail here rather than write null into rig.json.
    bool finite = std::isfinite(K.fx) && std::isfinite(K.fy) && std::isfinite(K.cx) && std::isfinite(K.cy);
    for (int k = 0; k < K.NumDist(); ++k) finite = finite && std::isfinite(K.dist[size_t(k)]);
    if (c.has_pose) finite = finite && c.pose.rvec.allFinite() && c.pose.tvec.allFinite();
    if (!finite) throw Error("camera '" + c.name + "': its calibration holds a value that is not a finite number");
    json o;
    o["name"] = c.name;
    if (!c.serial.empty()) o["serial"] = c.serial;
    o["width"] = K.width;
    o["height"] = K.height;
    o["model"] = LensModelName(K.model);
    o["fx"] = K.fx;
    o["fy"] = K.fy;
    o["cx"] = K.cx;
    o["cy"] = K.cy;
    o["dist"] = std::vector<double>(K.dist.begin(), K.dist.begin() + K.NumDist());
    if (c.has_pose) {
      o["rvec"] = {c.pose.rvec.x(), c.pose.rvec.y(), c.pose.rvec.z()};
      o["tvec"] = {c.pose.tvec.x(), c.pose.tvec.y(), c.pose.tvec.z()};
    }
    cams.push_back(o);
  }
  j["cameras"] = cams;
  for (auto it = extra.begin(); it != extra.end(); ++it) j[it.key()] = it.value();
  return j.dump(2) + "\n";
}

void WriteRigJson(const std::string& path, const Rig& rig, const json& extra) {
  std::string text;
  try {
    text = RigToJson(rig, extra);
  } catch (const Error& e) {
    throw Error(path + ": not written: " + e.what());
  }
  WriteFileAtomic(path, text);
}

}  // namespace mocap
