// JSON parsing with placed errors and duplicate-key checks.
#include "formats/json_text.h"

#include <set>
#include <vector>

#include "core/error.h"
#include "formats/text.h"

namespace mocap {

using nlohmann::json;

json ParseJsonText(std::string_view text, const std::string& path, const std::string& what) {
  std::vector<std::set<std::string>> keys;  // of each object being read
  std::string duplicate;
  const json::parser_callback_t cb = [&](int, json::parse_event_t ev, json& parsed) {
    if (ev == json::parse_event_t::object_start) {
      keys.emplace_back();
    } else if (ev == json::parse_event_t::object_end) {
      if (!keys.empty()) keys.pop_back();
    } else if (ev == json::parse_event_t::key && !keys.empty() && duplicate.empty()) {
      const std::string k = parsed.get<std::string>();
      if (!keys.back().insert(k).second) duplicate = k;
    }
    return true;
  };
  json j;
  try {
    j = json::parse(text.begin(), text.end(), cb);
  } catch (const json::parse_error& e) {
    throw Error(AtByte(path, static_cast<long long>(e.byte)) + what + ": " + ShortJsonMessage(e.what()));
  } catch (const json::exception& e) {
    // A number out of range ("number overflow parsing '1e400'"): placed at the first
    // occurrence of the quoted literal.
    const std::string_view msg = e.what();
    const size_t a = msg.find('\''), b = a == std::string_view::npos ? a : msg.find('\'', a + 1);
    if (b != std::string_view::npos && b > a + 1) {
      const size_t at = text.find(msg.substr(a + 1, b - a - 1));
      if (at != std::string_view::npos)
        throw Error(AtByte(path, static_cast<long long>(at)) + what + ": " + ShortJsonMessage(msg));
    }
    throw Error(path + ": " + what + ": " + ShortJsonMessage(msg));
  }
  if (!duplicate.empty()) throw Error(path + ": " + what + ": the key '" + duplicate + "' appears twice in one object");
  return j;
}

void ThrowJsonTypeError(const std::string& path, const nlohmann::json::exception& e) {
  throw Error(path + ": " + ShortJsonMessage(e.what()));
}

}  // namespace mocap
