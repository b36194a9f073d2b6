// The process-wide warning sink (see warn.h).
#include "core/warn.h"

#include <cstdio>
#include <mutex>

namespace mocap {
namespace {
std::mutex& Mutex() {
  static std::mutex m;
  return m;
}
WarningSink& Sink() {
  static WarningSink s;
  return s;
}
}  // namespace

WarningSink SetWarningSink(WarningSink sink) {
  std::lock_guard<std::mutex> lock(Mutex());
  WarningSink old = std::move(Sink());
  Sink() = std::move(sink);
  return old;
}

void Warn(const std::string& message) {
  std::lock_guard<std::mutex> lock(Mutex());
  if (Sink()) {
    Sink()(message);
    return;
  }
  std::fprintf(stderr, "warning: %s\n", message.c_str());
}

}  // namespace mocap
