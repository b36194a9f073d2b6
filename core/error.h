// Errors a user can cause (bad input, bad configuration). Programmer bugs are asserts;
// algorithm outcomes are Summary structs. The message of an Error names the file and
// the place ("walk.bvh:12: ..." or "take.c3d: byte 512: ...").
#pragma once
#include <stdexcept>
#include <string>

namespace mocap {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A command-line usage error (exit status 2).
class UsageError : public Error {
 public:
  using Error::Error;
};

inline std::string AtLine(const std::string& file, long line) {
  return file + ":" + std::to_string(line < 1 ? 1 : line) + ": ";  // an empty file's line 1
}
inline std::string AtByte(const std::string& file, long long offset) {
  return file + ": byte " + std::to_string(offset) + ": ";
}

}  // namespace mocap
