// SessionFrames: the frame store when the session has one, else PNG/PGM files.
#include "capture/session_frames.h"

#include <filesystem>

#include "core/error.h"
#include "core/warn.h"
#include "formats/image_io.h"
#include "formats/json_text.h"

namespace mocap::capture {

namespace fs = std::filesystem;

SessionFrames::SessionFrames(const std::string& dir) : dir_(dir) {
  info_ = ReadSessionInfo(dir);
  frame_count_ = info_.frame_count;
  if (FrameStoreReader::Exists(dir)) {
    store_ = std::make_unique<FrameStoreReader>(dir);
    layout_ = FrameLayout::kStore;
    for (const std::string& c : info_.cameras) {
      int k = -1;
      for (size_t i = 0; i < store_->cameras().size(); ++i)
        if (store_->cameras()[i] == c) k = int(i);
      store_camera_.push_back(k);
    }
    frame_count_ = std::max(frame_count_, store_->frame_count());
    // Damage the reader stops at is reported, unless the recording may still be going.
    const auto cap = info_.extra.find("capture");
    const bool recording = cap != info_.extra.end() && cap->is_object() &&
                           StringOr(*cap, "state") == "recording";
    const int64_t unread = store_->file_bytes() - store_->valid_bytes();
    if (unread > 0 && !recording)
      Warn((fs::path(dir) / "store" / "frames.mfs").string() + ": the " + std::to_string(unread) +
           " bytes from byte " + std::to_string(store_->valid_bytes()) +
           " are damaged or cut short and are not read; `mocap session recover " + dir +
           "` keeps every whole frame after the damage");
  } else if (SessionHasFrames(dir, info_)) {
    layout_ = FrameLayout::kFiles;
  }
}

bool SessionFrames::Has(int camera, int frame) const {
  if (camera < 0 || camera >= int(info_.cameras.size()) || frame < 0) return false;
  if (layout_ == FrameLayout::kStore) {
    if (store_->Find(store_camera_[size_t(camera)], frame)) return true;
  }
  // PNGs written next to a store (export-png, or another tool) count as well.
  return !FindFrame(dir_, info_.cameras[size_t(camera)], frame).empty();
}

Image SessionFrames::Read(int camera, int frame, FrameMeta* meta) const {
  if (camera < 0 || camera >= int(info_.cameras.size()))
    throw Error(dir_ + ": no camera " + std::to_string(camera));
  if (layout_ == FrameLayout::kStore) {
    if (const StoreEntry* e = store_->Find(store_camera_[size_t(camera)], frame)) {
      if (meta) *meta = e->meta;
      return store_->Read(*e);
    }
  }
  const std::string p = FindFrame(dir_, info_.cameras[size_t(camera)], frame);
  if (p.empty()) return Image();
  if (meta) {
    *meta = FrameMeta();
    meta->camera = camera;
    meta->frame = frame;
    meta->frame_id = frame;
  }
  return ReadImage(p);
}

Image SessionFrames::Read(const std::string& camera, int frame) const {
  for (size_t i = 0; i < info_.cameras.size(); ++i)
    if (info_.cameras[i] == camera) return Read(int(i), frame);
  throw Error(dir_ + ": no camera named '" + camera + "' in session.json");
}

}  // namespace mocap::capture
