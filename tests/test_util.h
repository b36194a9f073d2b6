// Shared helpers for the test suites: where the public sample data is, temporary folders.
#pragma once
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include <unistd.h>

namespace mocap::testing {

// The public sample data folder (../shared/data), or "" when it is not there.
inline std::string SharedData() {
  const char* env = std::getenv("MOCAP_SHARED_DATA");
  const std::string d = env ? env : MOCAP_SHARED_DATA;
  return std::filesystem::is_directory(d) ? d : "";
}

#define MOCAP_REQUIRE_SHARED_DATA(var)                                                  \
  const std::string var = ::mocap::testing::SharedData();                               \
  if (var.empty()) GTEST_SKIP() << "shared sample data not found (set MOCAP_SHARED_DATA)"

// A fresh empty folder under the build tree, removed when the object goes away.
class TempDir {
 public:
  explicit TempDir(const std::string& tag) {
    path_ = std::filesystem::path(MOCAP_TEST_BINARY_DIR) / "tmp" /
            (tag + "-" + std::to_string(::getpid()) + "-" +
             std::to_string(reinterpret_cast<uintptr_t>(this) % 1000003));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string str() const { return path_.string(); }
  std::string operator/(const std::string& n) const { return (path_ / n).string(); }

 private:
  std::filesystem::path path_;
};

}  // namespace mocap::testing
