// Whole-file reading and crash-safe writing: outputs go to a temporary name in the same
// folder and are renamed into place, so no reader ever sees a half-written file.
#pragma once
#include <string>
#include <string_view>

namespace mocap {

// Reads a whole file; throws Error naming the file when it cannot.
std::string ReadFile(const std::string& path);
// Writes `data` to `path` atomically (temp file + rename); throws Error on failure.
void WriteFileAtomic(const std::string& path, std::string_view data);

}  // namespace mocap
