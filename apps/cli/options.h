// CLI helpers shared by the command files: binding options structs to flags, checking
// paths, and the output conventions (summary on stdout, --report JSON).
#pragma once
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/fileio.h"
#include "core/markerset.h"
#include "core/skeleton.h"
#include "formats/convert.h"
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
  if (p.empty()) throw UsageError("--out must name a file");
  const auto parent = std::filesystem::path(p).parent_path();
  if (!parent.empty() && !std::filesystem::is_directory(parent))
    throw Error(p + ": output folder " + parent.string() + " does not exist");
  std::error_code ec;
  if (std::filesystem::is_directory(p, ec)) throw Error(p + ": is a folder; give a file name to write");
}
// An output must not replace one of the command's inputs (editing a motion file in place
// is allowed where a command says so; a session's own files never are).
// Refuses an output that is one of SESSION's inputs: session.json, rig.json (unless the
// command writes the session's calibration), detections.csv, anything under frames/,
// truth/ or store/, or the folder itself.
inline void RequireOutputOutsideSession(const std::string& out, const std::string& session,
                                        bool may_write_rig_json = false) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path o = fs::weakly_canonical(out, ec);
  if (ec) return;
  const fs::path s = fs::weakly_canonical(session, ec);
  if (ec) return;
  if (o == s) throw UsageError(out + ": the output would replace the session folder " + session);
  for (const char* f : {"session.json", "rig.json", "detections.csv"})
    if (o == s / f && !(may_write_rig_json && std::string(f) == "rig.json")) throw UsageError(out + ": the output would replace the session's own " + f);
  for (const char* d : {"frames", "truth", "store"}) {
    const fs::path dir = s / d;
    auto mismatch = std::mismatch(dir.begin(), dir.end(), o.begin(), o.end());
    if (mismatch.first == dir.end())
      throw UsageError(out + ": the output would be written into the session's " + d + "/ folder");
  }
}
// A frame rate given on the command line: a finite positive number of frames per second.
inline void RequireRate(double fps, const std::string& flag) {
  if (!(std::isfinite(fps) && fps > 0 && fps <= 1e6))
    throw UsageError(flag + " must be a frame rate in frames per second (0 < fps <= 1e6)");
}
// Refuses OUT when it is one of INPUTS (empty entries skipped): an output written there
// would replace what the command reads, and a report over a take loses the take. An AMC
// output also writes its ASF beside it, which must not be an input either.
inline void RequireNotAnInput(const std::string& out, const std::vector<std::string>& inputs) {
  if (out.empty()) return;
  std::vector<std::string> outs = {out};
  if (LowerExtension(out) == ".amc") outs.push_back(std::filesystem::path(out).replace_extension(".asf").string());
  for (const std::string& o : outs)
    for (const std::string& in : inputs)
      if (!in.empty() && SamePath(o, in)) throw UsageError(o + ": the output would replace the input " + in);
}
// Runs F; an Error it throws (other than a usage error) comes back with FILE in front,
// so that its one line names the input the work was on.
template <typename F>
void NamingFile(const std::string& file, F&& f) {
  try {
    f();
  } catch (const UsageError&) {
    throw;
  } catch (const Error& e) {
    throw Error(file + ": " + e.what());
  }
}
// Every command's --report and --report-html: never one of the command's other paths
// (an input, --out, --path, a session folder's own files). Run before each command.
inline void CheckReportsReplaceNothing(const CLI::App& app) {
  std::vector<std::pair<std::string, std::string>> values;  // option name, value
  for (const CLI::Option* o : app.get_options()) {
    if (o->count() == 0) continue;
    for (const std::string& v : o->results())
      if (!v.empty()) values.push_back({o->get_name(), v});
  }
  for (const auto& [rname, report] : values) {
    if (rname != "--report" && rname != "--report-html") continue;
    for (const auto& [name, v] : values) {
      if (name == rname) continue;
      if (SamePath(report, v)) throw UsageError(report + ": the " + rname.substr(2) + " would replace " + v + " (" + name + ")");
      std::error_code ec;
      // A session the command reads, or the one it writes with --out.
      if (std::filesystem::is_regular_file(std::filesystem::path(v) / "session.json", ec) || name == "--out")
        RequireOutputOutsideSession(report, v, false);
    }
    RequireOutput(report);
  }
}
inline std::string FormatNumber(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}
// An output folder (created when missing): its parent must exist, and it must not be a file.
inline void RequireOutputFolder(const std::string& p) {
  if (p.empty()) throw UsageError("--out must name a folder");
  if (std::filesystem::exists(p) && !std::filesystem::is_directory(p))
    throw Error(p + ": output folder is a file");
  if (!std::filesystem::exists(p)) RequireOutput(p);
}
// A session folder a command creates: new, or empty. Writing into one that holds files
// would leave the old session's frames, store or detections beside the new ones, and
// they would be read as the new session's.
inline void RequireNewSessionFolder(const std::string& out) {
  namespace fs = std::filesystem;
  if (out.empty()) throw UsageError("--out must name a folder");
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec)) throw Error(out + ": exists and is not a folder");
  if (fs::is_directory(out, ec) && !fs::is_empty(out, ec)) {
    const std::string first = fs::directory_iterator(out)->path().filename().string();
    throw Error(out + ": the folder already holds files (" + first +
                ", ...); a session is written into a new or empty folder");
  }
}
// A name made safe as a file name inside an output folder (a camera named "../x" or
// "a/b" must not write elsewhere): anything but letters, digits, '-', '_' and '.'
// becomes '_', and a leading '.' too.
inline std::string SafeFileName(const std::string& name) {
  std::string s = name.empty() ? std::string("_") : name;
  for (char& c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) c = '_';
  if (s[0] == '.') s[0] = '_';
  return s;
}
template <typename Opt>
void Validate(const Opt& o, const std::string& what) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError(what + ": " + err);
}
// The marker set (cmu-41, or a marker-set file) and skeleton (built in, or a BVH file)
// a command labels or solves with; a marker on a segment the skeleton lacks is an error
// naming the file (cmd_pipeline.cpp).
// `skeleton_hint`: how the command is given another skeleton (empty: it cannot be).
void LoadBody(const std::string& markerset, const std::string& skeleton, MarkerSet* ms, Skeleton* sk,
              const std::string& skeleton_hint = " (give the skeleton the marker set belongs to with --skeleton)");

inline void EmitReport(const Report& r, const std::string& json_path) {
  std::fputs(r.Table().c_str(), stdout);
  if (!json_path.empty()) r.WriteJson(json_path);
}

}  // namespace mocap::cli
