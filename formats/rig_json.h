// rig.json ("mocap-rig/1"): cameras with intrinsics and poses. Unknown keys are kept
// in `extra` on read and ignored otherwise.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "core/rig.h"

namespace mocap {

struct RigFile {
  Rig rig;
  nlohmann::json extra = nlohmann::json::object();  // top-level keys besides format/cameras
};

RigFile ReadRigJson(const std::string& path);
RigFile ParseRigJson(const std::string& text, const std::string& path_for_errors);
std::string RigToJson(const Rig& rig, const nlohmann::json& extra = nlohmann::json::object());
void WriteRigJson(const std::string& path, const Rig& rig,
                  const nlohmann::json& extra = nlohmann::json::object());

}  // namespace mocap
