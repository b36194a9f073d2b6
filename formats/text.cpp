// Text-parsing helpers.
#include "formats/text.h"

#include <charconv>
#include <cmath>
#include <cstdlib>

namespace mocap {

bool LineReader::Next(std::string_view* line, long* lineno) {
  if (pos_ >= text_.size()) return false;
  size_t e = text_.find('\n', pos_);
  if (e == std::string_view::npos) e = text_.size();
  size_t end = e;
  if (end > pos_ && text_[end - 1] == '\r') --end;
  *line = text_.substr(pos_, end - pos_);
  pos_ = e + 1;
  *lineno = ++line_;
  return true;
}

std::string_view Trim(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r' || s[b] == '\n')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r' || s[e - 1] == '\n')) --e;
  return s.substr(b, e - b);
}

bool StartsWith(std::string_view s, std::string_view p) {
  return s.size() >= p.size() && s.substr(0, p.size()) == p;
}

void SplitFields(std::string_view s, char sep, std::vector<std::string_view>* out) {
  out->clear();
  size_t b = 0;
  while (true) {
    const size_t e = s.find(sep, b);
    if (e == std::string_view::npos) {
      out->push_back(s.substr(b));
      return;
    }
    out->push_back(s.substr(b, e - b));
    b = e + 1;
  }
}

void SplitWhitespace(std::string_view s, std::vector<std::string_view>* out) {
  out->clear();
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r')) ++i;
    if (i >= s.size()) break;
    size_t j = i;
    while (j < s.size() && s[j] != ' ' && s[j] != '\t' && s[j] != '\r') ++j;
    out->push_back(s.substr(i, j - i));
    i = j;
  }
}

bool ParseDouble(std::string_view s, double* v) {
  s = Trim(s);
  if (s.empty()) return false;
  if (s[0] == '+') s.remove_prefix(1);
  const char* b = s.data();
  const char* e = b + s.size();
  const auto r = std::from_chars(b, e, *v);
  if (r.ec != std::errc() || r.ptr != e) return false;
  return std::isfinite(*v);
}

bool ParseInt(std::string_view s, long* v) {
  s = Trim(s);
  if (s.empty()) return false;
  if (s[0] == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::string ShortJsonMessage(std::string_view what) {
  if (StartsWith(what, "[json.exception.")) {
    const size_t close = what.find("] ");
    if (close != std::string_view::npos) what.remove_prefix(close + 2);
  }
  constexpr size_t kMax = 200;
  if (what.size() <= kMax) return std::string(what);
  return std::string(what.substr(0, kMax)) + "...";
}

}  // namespace mocap
