// Small text-parsing helpers shared by the text formats: line iteration with numbers,
// field splitting, strict number parsing (no NaN/inf accepted).
#pragma once
#include <string>
#include <string_view>
#include <vector>

namespace mocap {

class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  // Next line without its terminator (LF or CRLF); false at the end.
  bool Next(std::string_view* line, long* lineno);

 private:
  std::string_view text_;
  size_t pos_ = 0;
  long line_ = 0;
};

std::string_view Trim(std::string_view s);
bool StartsWith(std::string_view s, std::string_view p);
void SplitFields(std::string_view s, char sep, std::vector<std::string_view>* out);
void SplitWhitespace(std::string_view s, std::vector<std::string_view>* out);
// Strict parsers: the whole (trimmed) field must be a finite number.
// A JSON library's message made fit for one error line: without its "[json.exception...]"
// tag, and cut short (it may quote a whole long string it was reading).
std::string ShortJsonMessage(std::string_view what);
bool ParseDouble(std::string_view s, double* v);
bool ParseInt(std::string_view s, long* v);

}  // namespace mocap
