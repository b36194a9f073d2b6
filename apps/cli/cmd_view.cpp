// `mocap view PATH... [--port N] [--no-browser]`: the web viewer on 127.0.0.1 for
// sessions, rigs, marker files and motions. Serves until Ctrl+C (SIGINT) or SIGTERM.
#include <spawn.h>
#include <sys/wait.h>

#include <cstdio>
#include <iostream>
#include <memory>
#include <thread>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "apps/pipeline/viewer_server.h"

extern char** environ;

namespace mocap::cli {
namespace {

struct ViewArgs {
  std::vector<std::string> paths;
  ViewerOptions o;
  bool no_browser = false;
};

// Opens the URL in the desktop's browser without waiting for it; false if xdg-open
// could not be started.
bool LaunchBrowser(const std::string& url) {
  pid_t pid;
  std::string prog = "xdg-open";
  char* argv[] = {prog.data(), const_cast<char*>(url.c_str()), nullptr};
  if (posix_spawnp(&pid, "xdg-open", nullptr, nullptr, argv, environ) != 0) return false;
  std::thread([pid] {
    int status;
    waitpid(pid, &status, 0);
  }).detach();
  return true;
}

Runner SetupView(CLI::App* app) {
  auto a = std::make_shared<ViewArgs>();
  app->add_option("paths", a->paths,
                  "session folders, rig.json, marker files (.trc .c3d), motions (.bvh, .asf + .amc)")
      ->required();
  app->add_option("--port", a->o.port, "port on 127.0.0.1 (0: any free port)")->capture_default_str();
  app->add_flag("--no-browser", a->no_browser, "print the URL instead of opening a browser");
  app->add_option("--page", a->o.page_dir, "folder of the built viewer page (default: beside the binary)");
  return [a] {
    ViewerOptions o = a->o;
    if (o.page_dir.empty()) o.page_dir = FindViewerPage();
    if (o.page_dir.empty())
      throw Error(
          "view: the viewer page was not built (node and npm were not found when mocap was built); "
          "install them (scripts/install-deps.sh) and rebuild, or point MOCAP_VIEWER_DIR at a built page");
    Validate(o, "view");
    ViewerScene scene;
    scene.Open(a->paths);
    for (const auto& it : scene.items()) std::cerr << "  " << it.kind << ": " << it.path << "\n";
    ViewerServer server(scene, o);
    server.Bind();
    ServeUntilSignal(&server, [&](const std::string& url) {
      std::cout << "mocap view: " << url << " (Ctrl+C to stop)" << std::endl;
      if (!a->no_browser && !LaunchBrowser(url))
        std::cerr << "mocap view: could not start xdg-open; open the URL above in a browser\n";
    });
    std::cerr << "mocap view: stopped\n";
    return 0;
  };
}

Registrar view("view", "the web viewer (127.0.0.1) for sessions, rigs, markers and motions", SetupView);

}  // namespace
}  // namespace mocap::cli
