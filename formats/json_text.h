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

[[noreturn]] void ThrowJsonTypeError(const std::string& path, const nlohmann::json::exception& e);

// Runs F, which reads a parsed document; a JSON library error it throws (a key of the
// wrong type) comes back as mocap::Error naming the file.
template <typename F>
auto ReadingJson(const std::string& path, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const nlohmann::json::exception& e) {
    ThrowJsonTypeError(path, e);
  }
}
// A string member, or "" when it is absent or not a string.
inline std::string StringOr(const nlohmann::json& j, const char* key, const std::string& fallback = "") {
  if (!j.is_object()) return fallback;
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : fallback;
}

}  // namespace mocap
