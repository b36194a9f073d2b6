// File helpers.
#include "core/fileio.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "core/error.h"

namespace mocap {

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open: " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw Error(path + ": read error");
  return ss.str();
}

namespace {
// Temporary files being written, for the signal handler to remove: fixed slots, so that
// the handler touches no allocator.
constexpr int kTempSlots = 16;
constexpr size_t kTempPathMax = 4096;
char g_temp_path[kTempSlots][kTempPathMax];
std::atomic<int> g_temp_used[kTempSlots];

int RegisterTemp(const std::string& tmp) {
  if (tmp.size() >= kTempPathMax) return -1;
  for (int i = 0; i < kTempSlots; ++i) {
    int expected = 0;
    if (g_temp_used[i].compare_exchange_strong(expected, 2)) {  // 2: being filled
      std::memcpy(g_temp_path[i], tmp.c_str(), tmp.size() + 1);
      g_temp_used[i].store(1);
      return i;
    }
  }
  return -1;
}
void ReleaseTemp(int slot) {
  if (slot >= 0) g_temp_used[slot].store(0);
}

void RemoveTempsAndDie(int sig) {
  for (int i = 0; i < kTempSlots; ++i)
    if (g_temp_used[i].load() == 1) ::unlink(g_temp_path[i]);
  // Said on the way out (write(2) is safe in a handler): the files written whole so far
  // stay, the one being written does not.
  static const char kMsg[] = "\nerror: interrupted; files written whole so far are kept, none half-written\n";
  [[maybe_unused]] const ssize_t n = ::write(2, kMsg, sizeof(kMsg) - 1);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

// Unlinks the temporary file and releases its slot when a write fails or ends.
struct TempFile {
  std::string path;
  int slot;
  bool keep = false;
  explicit TempFile(std::string p) : path(std::move(p)), slot(RegisterTemp(path)) {}
  ~TempFile() {
    if (!keep) ::unlink(path.c_str());
    ReleaseTemp(slot);
  }
};
}  // namespace

bool SamePath(const std::string& a, const std::string& b) {
  std::error_code ec;
  const auto pa = std::filesystem::weakly_canonical(a, ec);
  if (ec) return false;
  const auto pb = std::filesystem::weakly_canonical(b, ec);
  return !ec && pa == pb;
}

void RemoveTempFilesOnSignal() {
  // A signal the process was started ignoring (a background job's SIGINT) stays ignored.
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction old {};
    if (::sigaction(sig, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;
    std::signal(sig, RemoveTempsAndDie);
  }
}

void WriteFileAtomic(const std::string& path_in, std::string_view data) {
  // Through a symbolic link: replace the file it points to, and keep the link.
  std::string path = path_in;
  std::error_code ec;
  if (std::filesystem::is_symlink(path_in, ec)) {
    const auto target = std::filesystem::weakly_canonical(path_in, ec);
    if (!ec) path = target.string();
  }
  // An existing file keeps its permissions; one that may not be written is not replaced.
  mode_t mode = 0644;
  struct stat st;
  if (::stat(path.c_str(), &st) == 0) {
    if (::access(path.c_str(), W_OK) != 0) throw Error(path_in + ": cannot write: " + std::strerror(errno));
    mode = st.st_mode & 07777;
  }
  std::random_device rd;
  TempFile tf(path + ".tmp" + std::to_string(::getpid()) + "-" + std::to_string(rd() % 100000));
  const std::string& tmp = tf.path;
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  if (fd < 0) throw Error(path_in + ": cannot create: " + std::strerror(errno));
  ::fchmod(fd, mode);
  size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string why = std::strerror(errno);
      ::close(fd);
      throw Error(path_in + ": write failed: " + why);
    }
    done += static_cast<size_t>(n);
  }
  if (::close(fd) != 0) throw Error(path_in + ": write failed on close");
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    throw Error(path_in + ": cannot rename into place: " + std::strerror(errno));
  tf.keep = true;
}

}  // namespace mocap
