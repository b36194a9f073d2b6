// Test helpers for the capture suite: running commands (optionally inside a network
// namespace) and a fixture that owns a private network namespace with two loopback
// addresses and the arv-fake-gv-camera-0.8 processes in it, so that GigE Vision
// discovery and streaming stay on the test's own loopback. Everything it starts it
// stops in its destructor.
#pragma once
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace mocap::testing {

struct CommandResult {
  int status = -1;  // exit status, or 128 + signal
  std::string output;  // stdout and stderr
};

// Runs a shell command, collecting its output.
inline CommandResult RunShell(const std::string& cmd) {
  CommandResult r;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), p)) > 0) r.output.append(buf, n);
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  return r;
}

inline bool HaveProgram(const std::string& name) {
  return RunShell("command -v " + name + " >/dev/null").status == 0;
}

// Starts argv in the background with output to `log`; returns the pid (-1 on failure).
inline pid_t Spawn(const std::vector<std::string>& argv, const std::string& log) {
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawnp(&pid, args[0], &fa, nullptr, args.data(), environ) != 0) pid = -1;
  posix_spawn_file_actions_destroy(&fa);
  return pid;
}

// Sends `sig` and reaps; returns the wait status.
inline int KillAndWait(pid_t pid, int sig) {
  if (pid <= 0) return -1;
  ::kill(pid, sig);
  int st = 0;
  ::waitpid(pid, &st, 0);
  return st;
}

// Waits up to `timeout_s` for the child to exit by itself; true if it did.
inline bool WaitExit(pid_t pid, double timeout_s, int* status) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    const pid_t r = ::waitpid(pid, status, WNOHANG);
    if (r == pid) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

// Measures how late this host wakes a sleeping thread while it runs: a thread sleeps
// 2 ms at a time and keeps the largest overshoot. The fake cameras, the recorder and this
// probe are all user processes on the same host, so when the host is too loaded to wake
// the probe on time it is too loaded to hold a real-time stream too, and timing figures
// measured then say nothing about the recorder.
class HostLatencyProbe {
 public:
  HostLatencyProbe() : thread_([this] { Run(); }) {}
  ~HostLatencyProbe() { Stop(); }
  HostLatencyProbe(const HostLatencyProbe&) = delete;
  HostLatencyProbe& operator=(const HostLatencyProbe&) = delete;

  // Stops the probe; the largest wake-up delay seen, in seconds.
  double Stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
    return max_late_s_;
  }

 private:
  void Run() {
    using clock = std::chrono::steady_clock;
    constexpr auto kNap = std::chrono::milliseconds(2);
    while (!stop_.load()) {
      const auto t0 = clock::now();
      std::this_thread::sleep_for(kNap);
      const double late = std::chrono::duration<double>(clock::now() - t0 - kNap).count();
      if (late > max_late_s_) max_late_s_ = late;
    }
  }
  std::atomic<bool> stop_{false};
  double max_late_s_ = 0;  // written by the probe thread, read after join
  std::thread thread_;
};

// A private network namespace with lo up and 127.0.0.1 + 127.0.0.2, and fake GigE
// Vision cameras in it. `Skip()` says why it cannot be set up (not root, no `ip`, no
// aravis-tools); tests then GTEST_SKIP with that message.
class FakeCameraNet {
 public:
  FakeCameraNet() {
    if (::geteuid() != 0) {
      skip_ = "needs root to create a network namespace (run the tests as root)";
      return;
    }
    if (!HaveProgram("ip")) {
      skip_ = "needs the 'ip' program (iproute2)";
      return;
    }
    if (!HaveProgram("arv-fake-gv-camera-0.8")) {
      skip_ = "needs arv-fake-gv-camera-0.8 (Debian package aravis-tools)";
      return;
    }
    ns_ = "mocap-cap-" + std::to_string(::getpid()) + "-" + std::to_string(counter()++);
    RunShell("ip netns del " + ns_);
    const CommandResult r = RunShell("ip netns add " + ns_ + " && ip -n " + ns_ +
                                     " link set lo up && ip -n " + ns_ +
                                     " addr add 127.0.0.2/8 dev lo");
    if (r.status != 0) {
      skip_ = "cannot create a network namespace: " + r.output;
      RunShell("ip netns del " + ns_);
      ns_.clear();
    }
  }
  ~FakeCameraNet() {
    for (pid_t p : pids_) KillAndWait(p, SIGKILL);
    if (!ns_.empty()) RunShell("ip netns del " + ns_);
  }
  FakeCameraNet(const FakeCameraNet&) = delete;
  FakeCameraNet& operator=(const FakeCameraNet&) = delete;

  const std::string& skip() const { return skip_; }
  const std::string& ns() const { return ns_; }

  // Starts a fake camera on `address` with `serial` inside the namespace.
  pid_t StartCamera(const std::string& address, const std::string& serial, const std::string& log) {
    const pid_t p = Spawn({"ip", "netns", "exec", ns_, "arv-fake-gv-camera-0.8", "-i", address,
                           "-s", serial},
                          log);
    if (p > 0) pids_.push_back(p);
    return p;
  }
  // Starts a command inside the namespace in the background (stopped by the destructor
  // if still running).
  pid_t StartInside(const std::vector<std::string>& argv, const std::string& log) {
    std::vector<std::string> full = {"ip", "netns", "exec", ns_};
    full.insert(full.end(), argv.begin(), argv.end());
    const pid_t p = Spawn(full, log);
    if (p > 0) pids_.push_back(p);
    return p;
  }
  // Stops one process started here and forgets it.
  int Kill(pid_t pid, int sig = SIGKILL) {
    for (size_t i = 0; i < pids_.size(); ++i)
      if (pids_[i] == pid) pids_.erase(pids_.begin() + long(i));
    return KillAndWait(pid, sig);
  }
  void Forget(pid_t pid) {
    for (size_t i = 0; i < pids_.size(); ++i)
      if (pids_[i] == pid) pids_.erase(pids_.begin() + long(i));
  }
  CommandResult RunInside(const std::string& cmd) {
    return RunShell("ip netns exec " + ns_ + " " + cmd);
  }

 private:
  static int& counter() {
    static int c = 0;
    return c;
  }
  std::string skip_, ns_;
  std::vector<pid_t> pids_;
};

}  // namespace mocap::testing
