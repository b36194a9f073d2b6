// Parsing a JSON document the way every reader of the suite's JSON files wants it: an
// error names the file and the byte (also for a number out of range, which the JSON
// library reports without a place), and a key given twice in one object is an error
// rather than silently the last one.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace mocap {

// Throws mocap::Error "PATH: byte N: invalid JSON: ..." (WHAT instead of "invalid JSON").
nlohmann::json ParseJsonText(std::string_view text, const std::string& path,
                             const std::string& what = "invalid JSON");

}  // namespace mocap
