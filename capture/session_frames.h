// Reading a session's frames whatever their layout: the frame store (store/, what the
// recorder writes) or frames/<camera>/<index>.png|.pgm (the interchange layout). Every
// command that reads frames goes through this, so that both layouts work everywhere.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "capture/frame_store.h"
#include "core/image.h"
#include "formats/session.h"

namespace mocap::capture {

enum class FrameLayout { kNone, kStore, kFiles };

class SessionFrames {
 public:
  // Opens SESSION; session.json must be readable. A session whose recording was
  // interrupted (no final session.json figures) is readable too: the store says what
  // is there. Throws Error naming the file.
  explicit SessionFrames(const std::string& session_dir);

  const SessionInfo& info() const { return info_; }
  const std::vector<std::string>& cameras() const { return info_.cameras; }
  // Frames per camera: session.json's frame_count, or what the store holds if more
  // (an interrupted recording).
  int frame_count() const { return frame_count_; }
  FrameLayout layout() const { return layout_; }

  bool Has(int camera, int frame) const;
  // The frame, or an empty Image when the session has none for (camera, frame)
  // (a dropped frame). Throws Error when it is there but unreadable or damaged.
  Image Read(int camera, int frame, FrameMeta* meta = nullptr) const;
  Image Read(const std::string& camera, int frame) const;

  // The frame store, when the session has one (for timestamps and refreshing).
  FrameStoreReader* store() const { return store_.get(); }

 private:
  std::string dir_;
  SessionInfo info_;
  FrameLayout layout_ = FrameLayout::kNone;
  int frame_count_ = 0;
  std::vector<int> store_camera_;  // session camera -> store camera (-1 if absent)
  std::unique_ptr<FrameStoreReader> store_;
};

}  // namespace mocap::capture
