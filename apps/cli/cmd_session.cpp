// `mocap session recover|export-png|info`: completing and converting recorded sessions.
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "capture/recorder.h"
#include "capture/session_frames.h"
#include "formats/json_text.h"

namespace mocap::cli {
namespace {

using namespace mocap::capture;

Runner SetupRecover(CLI::App* app) {
  auto dir = std::make_shared<std::string>();
  app->add_option("SESSION", *dir, "session folder")->required();
  return [dir] {
    RequireDir(*dir, "session");
    const RecoverReport r = RecoverSession(*dir);
    std::printf("%s: %lld frames kept (%.1f MB), %lld bytes of torn tail removed; %d frames "
                "per camera in session.json (was '%s')\n",
                dir->c_str(), (long long)r.store.chunks_kept, r.store.bytes_kept / 1e6,
                (long long)r.store.bytes_dropped, r.frame_count,
                r.previous_state.empty() ? "?" : r.previous_state.c_str());
    for (const std::string& why : r.store.skipped) std::printf("  damaged, stepped over: %s\n", why.c_str());
    if (r.store.chunks_skipped > 0)
      std::printf("  %lld damaged span(s) in the store, %lld bytes, are stepped over\n",
                  (long long)r.store.chunks_skipped, (long long)r.store.bytes_skipped);
    if (!r.store.stopped_because.empty()) std::printf("  scan stopped: %s\n", r.store.stopped_because.c_str());
    const SessionInfo info = ReadSessionInfo(*dir);
    for (size_t i = 0; i < info.cameras.size(); ++i)
      std::printf("  %-10s %lld frames\n", info.cameras[i].c_str(), (long long)r.frames_per_camera[i]);
    return 0;
  };
}

Runner SetupExport(CLI::App* app) {
  auto dir = std::make_shared<std::string>();
  auto level = std::make_shared<int>(1);
  app->add_option("SESSION", *dir, "session folder")->required();
  app->add_option("--compression", *level, "PNG compression 0..9 (lossless at every level)")
      ->capture_default_str();
  return [dir, level] {
    RequireDir(*dir, "session");
    if (*level < 0 || *level > 9) throw UsageError("--compression must be 0..9");
    SessionFrames frames(*dir);
    if (!frames.store()) throw Error(*dir + ": no frame store (frames/ is already the PNG layout)");
    Progress p("exporting", long(frames.store()->entries().size()));
    const int64_t n = ExportPng(*dir, *level, [&](int64_t d, int64_t) { p.Update(long(d)); });
    p.Done();
    std::printf("%s: wrote %lld PNG frames into frames/\n", dir->c_str(), (long long)n);
    return 0;
  };
}

Runner SetupSessionInfo(CLI::App* app) {
  auto dir = std::make_shared<std::string>();
  app->add_option("SESSION", *dir, "session folder")->required();
  return [dir] {
    RequireDir(*dir, "session");
    SessionFrames frames(*dir);
    const char* layout = frames.layout() == FrameLayout::kStore   ? "frame store"
                         : frames.layout() == FrameLayout::kFiles ? "PNG/PGM files"
                                                                  : "no frames";
    std::printf("%s: %d frames x %zu cameras at %g fps (%s)\n", dir->c_str(), frames.frame_count(),
                frames.cameras().size(), frames.info().fps, layout);
    auto cap = frames.info().extra.find("capture");
    if (cap != frames.info().extra.end())
      std::printf("  recording state: %s\n", StringOr(*cap, "state", "?").c_str());
    for (size_t c = 0; c < frames.cameras().size() && frames.layout() != FrameLayout::kNone; ++c) {
      int have = 0;
      for (int f = 0; f < frames.frame_count(); ++f) have += frames.Has(int(c), f);
      std::printf("  %-10s %d frames\n", frames.cameras()[c].c_str(), have);
    }
    // A session of centroids only (a live take with --no-frames, a synthetic one without
    // frames) holds no frame to count per camera: say what it does hold.
    const std::filesystem::path det = std::filesystem::path(*dir) / "detections.csv";
    if (std::filesystem::exists(det))
      std::printf("  detections.csv (%.1f MB)\n", double(std::filesystem::file_size(det)) / 1e6);
    else if (frames.layout() == FrameLayout::kNone)
      std::printf("  no frames and no detections.csv\n");
    return 0;
  };
}

Registrar recover("session", "recover",
                  "complete a session whose recording was interrupted (kill, crash, power loss)",
                  SetupRecover);
Registrar export_png("session", "export-png",
                     "write a recorded session's frames as frames/<camera>/<index>.png",
                     SetupExport);
Registrar info("session", "info", "what a session holds: frames per camera, layout, state",
               SetupSessionInfo);

}  // namespace
}  // namespace mocap::cli
