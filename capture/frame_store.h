// The frame store: a chunked, append-only, checksummed file of recorded frames that a
// session keeps beside (or instead of) frames/<camera>/<index>.png. It is what the
// recorder writes, because one sequential file is as fast as the disk and survives a
// crash: every chunk (one frame) carries a header checksum and a payload checksum, so a
// reader stops at the first torn chunk, and `RecoverStore` cuts the torn tail off, steps
// over damage inside the file and rebuilds the index. Readers can open a store while it is being written.
//
// Layout inside SESSION/store/ (all integers little-endian; see docs/capture.md):
//   store.json   {"format": "mocap-framestore/1", "cameras": [...]}
//   frames.mfs   chunks back to back: 96-byte header + payload (the pixels)
//   index.mfi    32-byte entries (offset, camera, frame, size, crc) in file order; a
//                cache that lags the data and is rebuilt by recovery
//   reserve      space set aside at creation and freed when the disk fills, so that the
//                index and session.json can still be written
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/image.h"

namespace mocap::capture {

// Thrown by the writer when the disk is full; the store is left consistent (the torn
// chunk removed) and can be closed normally.
class DiskFullError : public Error {
 public:
  using Error::Error;
};

// What the store keeps about each frame besides its pixels.
struct FrameMeta {
  int camera = 0;              // index into the store's camera list
  int frame = 0;               // frame index in the session (frames of one index are simultaneous)
  int64_t frame_id = 0;        // the camera's own frame counter
  uint64_t device_time_ns = 0; // the camera's timestamp (its own clock)
  uint64_t host_time_ns = 0;   // when the host received the frame (CLOCK_REALTIME)
  uint16_t flags = 0;          // bit flags kept as given (none defined yet: 0)
};

struct StoreWriterOptions {
  int index_batch = 16;         // index entries buffered before they are written
  double sync_interval_s = 1.0; // fdatasync at most this often (0: never; the OS decides)
  int64_t reserve_bytes = 1 << 20;  // freed on a full disk for the index and session.json
};

class FrameStoreWriter {
 public:
  // Creates SESSION/store/; throws Error if a store is already there or on I/O failure.
  FrameStoreWriter(const std::string& session_dir, const std::vector<std::string>& cameras,
                   const StoreWriterOptions& opt = {});
  ~FrameStoreWriter();
  FrameStoreWriter(const FrameStoreWriter&) = delete;
  FrameStoreWriter& operator=(const FrameStoreWriter&) = delete;

  // Appends one frame as one chunk. Throws DiskFullError when the disk is full (the
  // chunk is then not in the store) and Error for other I/O failures.
  void Append(const FrameMeta& meta, const Image& img);
  // Writes buffered index entries; with `durable`, also fdatasyncs data and index.
  void Flush(bool durable);
  // Flushes durably and closes; safe to call twice. Removes the reserve file.
  void Close();

  int64_t records() const { return records_; }
  int64_t bytes() const { return offset_; }
  bool disk_full() const { return disk_full_; }

 private:
  void FlushIndex();
  void ReleaseReserve();
  std::string dir_;
  StoreWriterOptions opt_;
  int data_fd_ = -1;
  int index_fd_ = -1;
  int64_t offset_ = 0;
  int64_t records_ = 0;
  uint64_t seq_ = 0;
  std::vector<uint8_t> index_buf_;
  double last_sync_ = 0;
  bool disk_full_ = false;
};

// One chunk as the reader knows it.
struct StoreEntry {
  FrameMeta meta;
  int64_t offset = 0;  // of the chunk header in frames.mfs
  int width = 0, height = 0, bits = 8;
  int64_t payload_size = 0;
};

class FrameStoreReader {
 public:
  // Opens SESSION/store/; throws Error naming the file when it is not a store.
  explicit FrameStoreReader(const std::string& session_dir);
  ~FrameStoreReader();
  FrameStoreReader(const FrameStoreReader&) = delete;
  FrameStoreReader& operator=(const FrameStoreReader&) = delete;

  static bool Exists(const std::string& session_dir);

  // Picks up chunks appended since the last call (the store may be being written).
  void Refresh();

  const std::vector<std::string>& cameras() const { return cameras_; }
  int frame_count() const { return frame_count_; }  // highest frame index + 1
  const std::vector<StoreEntry>& entries() const { return entries_; }  // in file order
  // The entry of (camera, frame), or nullptr when the store has no such frame.
  const StoreEntry* Find(int camera, int frame) const;
  // Reads and checks (both checksums) one frame; throws Error naming the file and
  // byte offset when it is damaged. Thread-safe.
  Image Read(const StoreEntry& e) const;
  // Bytes of frames.mfs covered by whole chunks and skipped spans (the rest is a torn
  // tail, or damage that recovery has not yet stepped over).
  int64_t valid_bytes() const { return valid_end_; }
  // Bytes of the spans that recovery marked damaged and readers step over.
  int64_t skipped_bytes() const { return skipped_bytes_; }
  int64_t file_bytes() const;

 private:
  void Add(const StoreEntry& e);
  void StepOverSkips(int64_t limit);  // advances valid_end_ over skipped spans before `limit`
  std::string dir_, data_path_;
  std::vector<std::string> cameras_;
  int data_fd_ = -1;
  std::vector<StoreEntry> entries_;
  std::vector<std::vector<int>> by_camera_;  // [camera][frame] -> entry, -1 if absent
  int frame_count_ = 0;
  int64_t valid_end_ = 0;
  int64_t skipped_bytes_ = 0;
  int64_t index_read_ = 0;  // bytes of index.mfi consumed
  bool index_ok_ = true;    // stop trusting the index after its first bad entry
};

struct RecoverSummary {
  int64_t chunks_kept = 0;
  int64_t bytes_kept = 0;       // of frames.mfs after recovery (skipped spans included)
  int64_t bytes_dropped = 0;    // the torn tail cut off
  int64_t chunks_skipped = 0;   // damaged spans inside the file, stepped over
  int64_t bytes_skipped = 0;
  std::vector<std::string> skipped;  // each newly skipped span: where, why, how long
  int frame_count = 0;          // highest frame index kept + 1
  std::string stopped_because;  // why the scan ended before the end of the file ("" if it did not)
};

// Checks every chunk of SESSION/store/ (both checksums) and keeps every whole one:
// a damaged chunk inside the file is marked as a skipped span (its header rewritten, so
// that readers step over it; a damaged header's span reaches the next whole chunk),
// and what follows the last whole chunk, the torn tail a crash leaves, is cut off.
// index.mfi is rewritten from the chunks. Throws Error if there is no store.
RecoverSummary RecoverStore(const std::string& session_dir);

}  // namespace mocap::capture
