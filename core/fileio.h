// Whole-file reading and crash-safe writing: outputs go to a temporary name in the same
// folder and are renamed into place, so no reader ever sees a half-written file.
#pragma once
#include <string>
#include <string_view>

namespace mocap {

// Reads a whole file; throws Error naming the file when it cannot.
std::string ReadFile(const std::string& path);
// Writes `data` to `path` atomically (temp file + rename); throws Error on failure.
// Through a symbolic link the file it points to is replaced; an existing file keeps its
// permissions, and one this process may not write is refused.
void WriteFileAtomic(const std::string& path, std::string_view data);
// Whether two paths name the same file (through links and "..", also for a file not yet
// there); false when either cannot be resolved.
bool SamePath(const std::string& a, const std::string& b);
// Installs SIGINT/SIGTERM/SIGHUP handlers that remove the temporary files of writes in
// progress, then end the process by the signal as before.
void RemoveTempFilesOnSignal();

}  // namespace mocap
