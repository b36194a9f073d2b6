// The subcommand table of the `mocap` binary. Each cli/cmd_*.cpp file registers its
// commands with a static Registrar; main() builds the CLI11 app from the table.
// A command's Setup adds its options to a CLI11 subcommand and returns the function
// that runs it once the arguments are parsed (returning the exit status).
#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace mocap::cli {

using Runner = std::function<int()>;
struct Command {
  std::string group;  // "" for a top-level command, else e.g. "calibrate" for "calibrate rig"
  std::string name;
  std::string help;
  std::function<Runner(CLI::App*)> setup;
};

std::vector<Command>& Registry();

// Registrar("demo", help, setup) adds `mocap demo`; Registrar("calibrate", "rig", help,
// setup) adds `mocap calibrate rig` (the group is created on first use).
struct Registrar {
  Registrar(std::string name, std::string help, std::function<Runner(CLI::App*)> setup) {
    Registry().push_back({"", std::move(name), std::move(help), std::move(setup)});
  }
  Registrar(std::string group, std::string name, std::string help,
            std::function<Runner(CLI::App*)> setup) {
    Registry().push_back({std::move(group), std::move(name), std::move(help), std::move(setup)});
  }
};

// Progress on stderr for long work: "\r<label> 42%", only when stderr is a terminal,
// otherwise a line every 10 %.
class Progress {
 public:
  Progress(std::string label, long total);
  void Update(long done);
  void Done();
  const std::string& label() const { return label_; }

 private:
  std::string label_;
  long total_;
  int last_ = -1;
  bool tty_;
};

}  // namespace mocap::cli
