// CLI helpers shared by the command files: binding options structs to flags, checking
// paths, and the output conventions (summary on stdout, --report JSON).
#pragma once
#include <CLI/CLI.hpp>
#include <filesystem>
#include <string>

#include "core/error.h"
#include "formats/report.h"

namespace mocap::cli {

inline void RequireDir(const std::string& p, const char* what) {
  if (!std::filesystem::is_directory(p)) throw Error(p + ": " + what + " not found (no such folder)");
}
inline void RequireFile(const std::string& p, const char* what) {
  if (!std::filesystem::is_regular_file(p)) throw Error(p + ": " + what + " not found");
}
// Parent folder of an output must exist.
inline void RequireOutput(const std::string& p) {
  const auto parent = std::filesystem::path(p).parent_path();
  if (!parent.empty() && !std::filesystem::is_directory(parent))
    throw Error(p + ": output folder " + parent.string() + " does not exist");
}
template <typename Opt>
void Validate(const Opt& o, const std::string& what) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError(what + ": " + err);
}
inline void EmitReport(const Report& r, const std::string& json_path) {
  std::fputs(r.Table().c_str(), stdout);
  if (!json_path.empty()) r.WriteJson(json_path);
}

}  // namespace mocap::cli
