// The `mocap` command line: one binary, subcommands from the registry.
// Exit status: 0 success, 2 usage error, 1 any other failure ("error: ..." on stderr).
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <memory>
#include <tuple>
#include <iostream>

#include "apps/cli/command.h"
#include "core/error.h"
#include "core/fileio.h"

namespace mocap::cli {

namespace {
std::string GroupHelp(const std::string& g) {
  if (g == "calibrate") return "camera intrinsics, rig poses and the floor";
  if (g == "capture") return "list cameras and record sessions";
  if (g == "synth") return "write synthetic sessions with ground truth";
  if (g == "graph") return "motion graphs: build once, walk many times";
  if (g == "session") return "recover and export recorded sessions";
  if (g == "edit") return "motion editing: filter, resample, multiresolution filtering, warp, blend";
  return "";
}
}  // namespace

std::vector<Command>& Registry() {
  static std::vector<Command> r;
  return r;
}

Progress::Progress(std::string label, long total)
    : label_(std::move(label)), total_(total), tty_(::isatty(2)) {}

void Progress::Update(long done) {
  const int pct = total_ > 0 ? static_cast<int>(100 * done / total_) : 100;
  if (pct == last_) return;
  if (tty_) {
    std::fprintf(stderr, "\r%s %3d%%", label_.c_str(), pct);
  } else if (pct / 25 != last_ / 25 || last_ < 0) {
    std::fprintf(stderr, "%s %d%%\n", label_.c_str(), pct);
  }
  last_ = pct;
}

void Progress::Done() {
  if (tty_) std::fprintf(stderr, "\r%s done\n", label_.c_str());
  else if (last_ < 100) std::fprintf(stderr, "%s 100%%\n", label_.c_str());
  last_ = 100;
}

}  // namespace mocap::cli

int main(int argc, char** argv) {
  using namespace mocap::cli;
  CLI::App app{"mocap: optical motion capture from camera rig to skeleton animation"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "mocap 0.1.0");
  // Usage errors read like every other error: one "error: ..." line, then a pointer to help.
  app.failure_message([](const CLI::App*, const CLI::Error& e) {
    return "error: " + std::string(e.what()) + "\nRun with --help for more information.\n";
  });
  Runner runner;
  std::map<std::string, CLI::App*> groups;
  auto group_app = [&](const std::string& g) {
    auto it = groups.find(g);
    if (it != groups.end()) return it->second;
    CLI::App* a = app.add_subcommand(g, GroupHelp(g));
    a->require_subcommand(1);
    groups[g] = a;
    return a;
  };
  // Top-level commands in name order, so that --help lists them alphabetically.
  std::vector<const Command*> cmds;
  for (const Command& c : Registry()) cmds.push_back(&c);
  std::sort(cmds.begin(), cmds.end(), [](const Command* a, const Command* b) {
    return std::tie(a->group.empty() ? a->name : a->group, a->name) <
           std::tie(b->group.empty() ? b->name : b->group, b->name);
  });
  for (const Command* c : cmds) {
    CLI::App* parent = c->group.empty() ? &app : group_app(c->group);
    CLI::App* sub = parent->add_subcommand(c->name, c->help);
    auto r = std::make_shared<Runner>(c->setup(sub));
    sub->final_callback([r, sub, &runner] {
      runner = [r, sub] {
        mocap::cli::CheckReportsReplaceNothing(*sub);
        return (*r)();
      };
    });
  }
  mocap::RemoveTempFilesOnSignal();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  try {
    return runner ? runner() : 2;
  } catch (const mocap::UsageError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const mocap::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << "error: out of memory\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
