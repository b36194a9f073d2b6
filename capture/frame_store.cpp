// The frame store: chunk encoding, the append-only writer, the reader that follows a
// growing file, and recovery after a crash.
#include "capture/frame_store.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "capture/crc32c.h"
#include "core/fileio.h"
#include "formats/json_text.h"

namespace mocap::capture {

namespace fs = std::filesystem;

namespace {

constexpr uint32_t kChunkMagic = 0x3153464Du;  // "MFS1"
constexpr uint16_t kVersion = 1;
constexpr size_t kHeaderSize = 96;
constexpr size_t kIndexEntrySize = 32;
constexpr int kCodecRaw = 0;
// A span that recovery found damaged in the middle of the file: the header is rewritten
// so that readers step over the span (its length in the payload-bytes field) and the
// chunks after it stay readable.
constexpr int kCodecSkip = 255;
constexpr uint64_t kMaxSkipBytes = uint64_t(1) << 46;

template <typename T>
void Put(uint8_t* p, size_t at, T v) {
  std::memcpy(p + at, &v, sizeof(T));  // x86/ARM Linux: little-endian, as the format says
}
template <typename T>
T Get(const uint8_t* p, size_t at) {
  T v;
  std::memcpy(&v, p + at, sizeof(T));
  return v;
}

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::string Errno(const std::string& what) { return what + ": " + std::strerror(errno); }

void EncodeHeader(uint8_t* h, uint64_t seq, const FrameMeta& m, const Image& img,
                  uint32_t payload_crc) {
  std::memset(h, 0, kHeaderSize);
  Put<uint32_t>(h, 0, kChunkMagic);
  Put<uint16_t>(h, 4, kVersion);
  Put<uint16_t>(h, 6, kHeaderSize);
  Put<uint64_t>(h, 8, seq);
  Put<uint64_t>(h, 16, img.data.size());
  Put<uint32_t>(h, 24, static_cast<uint32_t>(m.camera));
  Put<uint32_t>(h, 28, static_cast<uint32_t>(m.frame));
  Put<uint32_t>(h, 32, static_cast<uint32_t>(img.width));
  Put<uint32_t>(h, 36, static_cast<uint32_t>(img.height));
  Put<uint8_t>(h, 40, static_cast<uint8_t>(img.bits));
  Put<uint8_t>(h, 41, kCodecRaw);
  Put<uint16_t>(h, 42, m.flags);
  Put<uint32_t>(h, 44, payload_crc);
  Put<int64_t>(h, 48, m.frame_id);
  Put<uint64_t>(h, 56, m.device_time_ns);
  Put<uint64_t>(h, 64, m.host_time_ns);
  Put<uint64_t>(h, 72, img.data.size());  // decoded size (equal while only raw is written)
  Put<uint32_t>(h, 92, Crc32c(h, 92));
}

// The header of a skipped span of `span` bytes (header included).
void EncodeSkip(uint8_t* h, int64_t span) {
  std::memset(h, 0, kHeaderSize);
  Put<uint32_t>(h, 0, kChunkMagic);
  Put<uint16_t>(h, 4, kVersion);
  Put<uint16_t>(h, 6, kHeaderSize);
  Put<uint64_t>(h, 16, uint64_t(span) - kHeaderSize);
  Put<uint8_t>(h, 41, kCodecSkip);
  Put<uint32_t>(h, 92, Crc32c(h, 92));
}

// Parses a header; "" if valid, else why not. A skipped span is valid only where `skip`
// is given (it is then set; otherwise false).
std::string DecodeHeader(const uint8_t* h, StoreEntry* e, uint32_t* payload_crc,
                         bool* skip = nullptr) {
  if (skip) *skip = false;
  if (Get<uint32_t>(h, 0) != kChunkMagic) return "no chunk header (bad magic)";
  if (Get<uint32_t>(h, 92) != Crc32c(h, 92)) return "chunk header checksum mismatch";
  if (Get<uint16_t>(h, 4) != kVersion) return "unsupported chunk version";
  if (Get<uint16_t>(h, 6) != kHeaderSize) return "unexpected chunk header size";
  e->payload_size = static_cast<int64_t>(Get<uint64_t>(h, 16));
  if (Get<uint8_t>(h, 41) == kCodecSkip) {
    if (!skip) return "a skipped (damaged) span, not a frame";
    if (uint64_t(e->payload_size) > kMaxSkipBytes) return "implausible skipped span";
    *skip = true;
    return "";
  }
  e->meta.camera = static_cast<int>(Get<uint32_t>(h, 24));
  e->meta.frame = static_cast<int>(Get<uint32_t>(h, 28));
  e->width = static_cast<int>(Get<uint32_t>(h, 32));
  e->height = static_cast<int>(Get<uint32_t>(h, 36));
  e->bits = Get<uint8_t>(h, 40);
  const int codec = Get<uint8_t>(h, 41);
  e->meta.flags = Get<uint16_t>(h, 42);
  *payload_crc = Get<uint32_t>(h, 44);
  e->meta.frame_id = Get<int64_t>(h, 48);
  e->meta.device_time_ns = Get<uint64_t>(h, 56);
  e->meta.host_time_ns = Get<uint64_t>(h, 64);
  if (codec != kCodecRaw) return "unknown codec " + std::to_string(codec);
  if (e->bits != 8 && e->bits != 16) return "bits per pixel not 8 or 16";
  if (e->width <= 0 || e->height <= 0 || e->width > 65536 || e->height > 65536)
    return "implausible frame size";
  if (e->meta.frame < 0 || e->meta.camera < 0) return "negative frame or camera index";
  if (e->payload_size != int64_t(e->width) * e->height * (e->bits / 8))
    return "payload size does not match the frame size";
  return "";
}

void EncodeIndex(uint8_t* p, const StoreEntry& e) {
  std::memset(p, 0, kIndexEntrySize);
  Put<uint64_t>(p, 0, e.offset);
  Put<uint32_t>(p, 8, e.meta.camera);
  Put<uint32_t>(p, 12, e.meta.frame);
  Put<uint64_t>(p, 16, kHeaderSize + e.payload_size);
  Put<uint32_t>(p, 28, Crc32c(p, 28));
}

bool PreadAll(int fd, void* buf, size_t n, int64_t off) {
  auto* p = static_cast<uint8_t*>(buf);
  while (n > 0) {
    const ssize_t r = ::pread(fd, p, n, off);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= size_t(r);
    off += r;
  }
  return true;
}

std::string StoreDir(const std::string& session) { return (fs::path(session) / "store").string(); }

std::vector<std::string> ReadCameras(const std::string& dir) {
  const std::string path = (fs::path(dir) / "store.json").string();
  const nlohmann::json j = ParseJsonText(ReadFile(path), path);
  if (!j.is_object() || StringOr(j, "format") != "mocap-framestore/1")
    throw Error(path + ": 'format' must be \"mocap-framestore/1\"");
  if (!j.contains("cameras") || !j["cameras"].is_array())
    throw Error(path + ": 'cameras' must be an array of names");
  std::vector<std::string> cams;
  for (const auto& c : j["cameras"]) {
    if (!c.is_string()) throw Error(path + ": 'cameras' must hold names");
    cams.push_back(c);
  }
  return cams;
}

}  // namespace

// ---------------------------------------------------------------- writer

FrameStoreWriter::FrameStoreWriter(const std::string& session_dir,
                                   const std::vector<std::string>& cameras,
                                   const StoreWriterOptions& opt)
    : dir_(StoreDir(session_dir)), opt_(opt) {
  if (fs::exists(fs::path(dir_) / "frames.mfs"))
    throw Error(dir_ + ": a frame store is already there");
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) throw Error(dir_ + ": cannot create: " + ec.message());
  WriteFileAtomic((fs::path(dir_) / "store.json").string(),
                  nlohmann::json{{"format", "mocap-framestore/1"}, {"cameras", cameras}}.dump(2) +
                      "\n");
  if (opt_.reserve_bytes > 0) {
    const std::string rp = (fs::path(dir_) / "reserve").string();
    const int fd = ::open(rp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) throw Error(Errno(rp));
    const int rc = ::posix_fallocate(fd, 0, opt_.reserve_bytes);
    ::close(fd);
    if (rc != 0) {
      fs::remove(rp, ec);
      throw Error(rp + ": cannot set space aside: " + std::strerror(rc));
    }
  }
  const std::string dp = (fs::path(dir_) / "frames.mfs").string();
  data_fd_ = ::open(dp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (data_fd_ < 0) throw Error(Errno(dp));
  const std::string ip = (fs::path(dir_) / "index.mfi").string();
  index_fd_ = ::open(ip.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_APPEND | O_CLOEXEC, 0644);
  if (index_fd_ < 0) throw Error(Errno(ip));
  // The files exist from here on: make their directory entries durable.
  const int dfd = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  last_sync_ = Now();
}

FrameStoreWriter::~FrameStoreWriter() {
  try {
    Close();
  } catch (const std::exception&) {
    // Destructors do not throw; a caller that cares calls Close() itself.
  }
}

void FrameStoreWriter::ReleaseReserve() {
  std::error_code ec;
  fs::remove(fs::path(dir_) / "reserve", ec);
}

void FrameStoreWriter::Append(const FrameMeta& meta, const Image& img) {
  if (data_fd_ < 0) throw Error(dir_ + ": store is closed");
  if (disk_full_) throw DiskFullError(dir_ + ": disk full");
  if (img.data.size() != size_t(img.width) * img.height * img.bytes_per_pixel())
    throw Error(dir_ + ": frame buffer does not match its size");
  uint8_t header[kHeaderSize];
  EncodeHeader(header, seq_, meta, img, Crc32c(img.data.data(), img.data.size()));
  iovec iov[2] = {{header, kHeaderSize},
                  {const_cast<uint8_t*>(img.data.data()), img.data.size()}};
  const int64_t start = offset_;
  size_t total = kHeaderSize + img.data.size(), done = 0;
  while (done < total) {
    // Advance the iovecs past what is already written.
    iovec v[2];
    int n = 0;
    size_t skip = done;
    for (const iovec& s : iov) {
      if (skip >= s.iov_len) {
        skip -= s.iov_len;
        continue;
      }
      v[n++] = {static_cast<uint8_t*>(s.iov_base) + skip, s.iov_len - skip};
      skip = 0;
    }
    const ssize_t w = ::pwritev(data_fd_, v, n, start + int64_t(done));
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      const int err = w < 0 ? errno : ENOSPC;
      // Remove the torn chunk so that the file ends on a whole chunk.
      if (::ftruncate(data_fd_, start) != 0) { /* the reader and recovery skip it anyway */ }
      if (err == ENOSPC || err == EDQUOT) {
        disk_full_ = true;
        ReleaseReserve();
        throw DiskFullError(dir_ + "/frames.mfs: disk full after " + std::to_string(records_) +
                            " frames");
      }
      errno = err;
      throw Error(Errno(dir_ + "/frames.mfs"));
    }
    done += size_t(w);
  }
  StoreEntry e;
  e.meta = meta;
  e.offset = start;
  e.payload_size = int64_t(img.data.size());
  const size_t at = index_buf_.size();
  index_buf_.resize(at + kIndexEntrySize);
  EncodeIndex(index_buf_.data() + at, e);
  offset_ += int64_t(total);
  ++records_;
  ++seq_;
  if (int(index_buf_.size() / kIndexEntrySize) >= opt_.index_batch) FlushIndex();
  if (opt_.sync_interval_s > 0 && Now() - last_sync_ >= opt_.sync_interval_s) Flush(true);
}

void FrameStoreWriter::FlushIndex() {
  size_t done = 0;
  while (done < index_buf_.size()) {
    const ssize_t w = ::write(index_fd_, index_buf_.data() + done, index_buf_.size() - done);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      // The index is a cache that recovery rebuilds; a full disk here is not fatal.
      if (errno == ENOSPC || errno == EDQUOT || w == 0) {
        disk_full_ = true;
        ReleaseReserve();
        index_buf_.clear();
        return;
      }
      throw Error(Errno(dir_ + "/index.mfi"));
    }
    done += size_t(w);
  }
  index_buf_.clear();
}

void FrameStoreWriter::Flush(bool durable) {
  if (data_fd_ < 0) return;
  FlushIndex();
  if (durable) {
    ::fdatasync(data_fd_);
    ::fdatasync(index_fd_);
    last_sync_ = Now();
  }
}

void FrameStoreWriter::Close() {
  if (data_fd_ < 0) return;
  Flush(true);
  ::close(data_fd_);
  ::close(index_fd_);
  data_fd_ = index_fd_ = -1;
  ReleaseReserve();
}

// ---------------------------------------------------------------- reader

bool FrameStoreReader::Exists(const std::string& session_dir) {
  return fs::exists(fs::path(StoreDir(session_dir)) / "frames.mfs");
}

FrameStoreReader::FrameStoreReader(const std::string& session_dir)
    : dir_(StoreDir(session_dir)), data_path_((fs::path(dir_) / "frames.mfs").string()) {
  if (!fs::is_directory(dir_)) throw Error(dir_ + ": no frame store in this session");
  cameras_ = ReadCameras(dir_);
  by_camera_.resize(cameras_.size());
  data_fd_ = ::open(data_path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (data_fd_ < 0) throw Error(Errno(data_path_));
  Refresh();
}

FrameStoreReader::~FrameStoreReader() {
  if (data_fd_ >= 0) ::close(data_fd_);
}

int64_t FrameStoreReader::file_bytes() const {
  struct stat st;
  return ::fstat(data_fd_, &st) == 0 ? int64_t(st.st_size) : 0;
}

void FrameStoreReader::Add(const StoreEntry& e) {
  if (e.meta.camera >= int(cameras_.size()))
    throw Error(AtByte(data_path_, e.offset) + "camera index " + std::to_string(e.meta.camera) +
                " beyond the " + std::to_string(cameras_.size()) + " cameras of store.json");
  auto& v = by_camera_[size_t(e.meta.camera)];
  if (int(v.size()) <= e.meta.frame) v.resize(size_t(e.meta.frame) + 1, -1);
  if (v[size_t(e.meta.frame)] < 0) v[size_t(e.meta.frame)] = int(entries_.size());
  entries_.push_back(e);
  frame_count_ = std::max(frame_count_, e.meta.frame + 1);
  valid_end_ = e.offset + int64_t(kHeaderSize) + e.payload_size;
}

void FrameStoreReader::Refresh() {
  const int64_t size = file_bytes();
  // 1. Index entries, trusted while they are contiguous and inside the file; the
  //    header itself is checked again when the frame is read.
  if (index_ok_) {
    const std::string ip = (fs::path(dir_) / "index.mfi").string();
    const int ifd = ::open(ip.c_str(), O_RDONLY | O_CLOEXEC);
    if (ifd >= 0) {
      struct stat st;
      const int64_t isize = ::fstat(ifd, &st) == 0 ? int64_t(st.st_size) : 0;
      const int64_t n = (isize - index_read_) / int64_t(kIndexEntrySize);
      std::vector<uint8_t> buf(size_t(std::max<int64_t>(n, 0)) * kIndexEntrySize);
      if (n > 0 && PreadAll(ifd, buf.data(), buf.size(), index_read_)) {
        for (int64_t i = 0; i < n; ++i) {
          const uint8_t* p = buf.data() + i * kIndexEntrySize;
          const int64_t off = int64_t(Get<uint64_t>(p, 0));
          const int64_t rec = int64_t(Get<uint64_t>(p, 16));
          if (off > valid_end_) StepOverSkips(off);  // recovery's skipped spans are not indexed
          if (Get<uint32_t>(p, 28) != Crc32c(p, 28) || off != valid_end_ ||
              rec < int64_t(kHeaderSize) || off + rec > size) {
            index_ok_ = false;  // from here on the data is scanned instead
            break;
          }
          // The header holds the frame's shape and timestamps: read it (96 bytes).
          uint8_t h[kHeaderSize];
          StoreEntry e;
          uint32_t crc;
          if (!PreadAll(data_fd_, h, kHeaderSize, off) || !DecodeHeader(h, &e, &crc).empty() ||
              int64_t(kHeaderSize) + e.payload_size != rec) {
            index_ok_ = false;
            break;
          }
          e.offset = off;
          Add(e);
          index_read_ += int64_t(kIndexEntrySize);
        }
      }
      ::close(ifd);
    }
  }
  // 2. Chunks written after the last indexed one: follow the headers.
  while (valid_end_ + int64_t(kHeaderSize) <= size) {
    StepOverSkips(size);
    uint8_t h[kHeaderSize];
    StoreEntry e;
    uint32_t crc;
    if (valid_end_ + int64_t(kHeaderSize) > size) break;
    if (!PreadAll(data_fd_, h, kHeaderSize, valid_end_)) break;
    if (!DecodeHeader(h, &e, &crc).empty()) break;
    if (valid_end_ + int64_t(kHeaderSize) + e.payload_size > size) break;  // still being written
    e.offset = valid_end_;
    Add(e);
  }
}

void FrameStoreReader::StepOverSkips(int64_t limit) {
  while (valid_end_ + int64_t(kHeaderSize) <= limit) {
    uint8_t h[kHeaderSize];
    StoreEntry e;
    uint32_t crc;
    bool skip = false;
    if (!PreadAll(data_fd_, h, kHeaderSize, valid_end_)) return;
    if (!DecodeHeader(h, &e, &crc, &skip).empty() || !skip) return;
    const int64_t span = int64_t(kHeaderSize) + e.payload_size;
    if (valid_end_ + span > limit) return;
    valid_end_ += span;
    skipped_bytes_ += span;
  }
}

const StoreEntry* FrameStoreReader::Find(int camera, int frame) const {
  if (camera < 0 || camera >= int(by_camera_.size()) || frame < 0) return nullptr;
  const auto& v = by_camera_[size_t(camera)];
  if (frame >= int(v.size()) || v[size_t(frame)] < 0) return nullptr;
  return &entries_[size_t(v[size_t(frame)])];
}

Image FrameStoreReader::Read(const StoreEntry& e) const {
  uint8_t h[kHeaderSize];
  StoreEntry check;
  uint32_t crc = 0;
  if (!PreadAll(data_fd_, h, kHeaderSize, e.offset))
    throw Error(AtByte(data_path_, e.offset) + "chunk header cut short");
  const std::string why = DecodeHeader(h, &check, &crc);
  if (!why.empty()) throw Error(AtByte(data_path_, e.offset) + why);
  if (check.meta.camera != e.meta.camera || check.meta.frame != e.meta.frame)
    throw Error(AtByte(data_path_, e.offset) + "chunk is not the indexed frame");
  Image img(check.width, check.height, check.bits);
  if (!PreadAll(data_fd_, img.data.data(), img.data.size(), e.offset + int64_t(kHeaderSize)))
    throw Error(AtByte(data_path_, e.offset + int64_t(kHeaderSize)) + "frame data cut short");
  if (Crc32c(img.data.data(), img.data.size()) != crc)
    throw Error(AtByte(data_path_, e.offset + int64_t(kHeaderSize)) +
                "frame data checksum mismatch (camera " + std::to_string(e.meta.camera) +
                ", frame " + std::to_string(e.meta.frame) + ")");
  return img;
}

// ---------------------------------------------------------------- recovery

namespace {

// The offset of the first whole chunk header (or skipped span) at or after `from` whose
// chunk fits in the file, or -1 when there is none.
int64_t NextChunk(int fd, int64_t from, int64_t size) {
  constexpr size_t kBlock = size_t(1) << 20;
  const uint8_t magic[4] = {'M', 'F', 'S', '1'};
  std::vector<uint8_t> buf(kBlock + 3);
  for (int64_t at = from; at + int64_t(kHeaderSize) <= size; at += int64_t(kBlock)) {
    const size_t n = size_t(std::min<int64_t>(int64_t(buf.size()), size - at));
    if (!PreadAll(fd, buf.data(), n, at)) return -1;
    for (size_t k = 0; k + 4 <= n && k < kBlock; ++k) {
      if (std::memcmp(buf.data() + k, magic, 4) != 0) continue;
      const int64_t q = at + int64_t(k);
      uint8_t h[kHeaderSize];
      StoreEntry e;
      uint32_t crc;
      bool skip = false;
      if (q + int64_t(kHeaderSize) > size || !PreadAll(fd, h, kHeaderSize, q)) return -1;
      if (!DecodeHeader(h, &e, &crc, &skip).empty()) continue;
      if (q + int64_t(kHeaderSize) + e.payload_size > size) continue;
      return q;
    }
  }
  return -1;
}

}  // namespace

RecoverSummary RecoverStore(const std::string& session_dir) {
  const std::string dir = StoreDir(session_dir);
  const std::string dp = (fs::path(dir) / "frames.mfs").string();
  if (!fs::exists(dp)) throw Error(dir + ": no frame store in this session");
  const size_t ncam = ReadCameras(dir).size();
  const int fd = ::open(dp.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) throw Error(Errno(dp));
  struct stat st;
  ::fstat(fd, &st);
  const int64_t size = st.st_size;
  RecoverSummary s;
  std::vector<uint8_t> index;
  std::vector<uint8_t> payload;
  std::vector<std::pair<int64_t, int64_t>> spans;  // damaged spans to mark: offset, length
  int64_t pos = 0;
  while (pos < size) {
    uint8_t h[kHeaderSize];
    StoreEntry e;
    uint32_t crc = 0;
    bool skip = false;
    std::string why;   // what is wrong with the chunk at pos ("" if nothing)
    int64_t span = 0;  // its length, when its header is whole and the chunk fits
    if (pos + int64_t(kHeaderSize) > size || !PreadAll(fd, h, kHeaderSize, pos)) {
      s.stopped_because = AtByte(dp, pos) + "chunk header cut short";
      break;
    }
    why = DecodeHeader(h, &e, &crc, &skip);
    if (why.empty()) {
      span = int64_t(kHeaderSize) + e.payload_size;
      if (pos + span > size) {  // the torn tail a crash leaves
        s.stopped_because = AtByte(dp, pos) + (skip ? "skipped span cut short" : "frame data cut short");
        break;
      }
      if (skip) {  // stepped over by an earlier recovery
        ++s.chunks_skipped;
        s.bytes_skipped += span;
        pos += span;
        continue;
      }
      payload.resize(size_t(e.payload_size));
      if (!PreadAll(fd, payload.data(), payload.size(), pos + int64_t(kHeaderSize)) ||
          Crc32c(payload.data(), payload.size()) != crc) {
        why = "frame data checksum mismatch (camera " + std::to_string(e.meta.camera) +
              ", frame " + std::to_string(e.meta.frame) + ")";
      } else if (size_t(e.meta.camera) >= ncam) {
        // A whole frame of a camera store.json does not list: store.json is what is
        // damaged, and nothing is touched.
        ::close(fd);
        throw Error(AtByte(dp, pos) + "a whole frame of camera index " + std::to_string(e.meta.camera) + ", but " +
                    (fs::path(dir) / "store.json").string() + " lists " + std::to_string(ncam) +
                    " camera(s): store.json is damaged; restore its camera list (session.json's cameras in "
                    "recording order) and recover again. Nothing was changed.");
      }
    }
    if (why.empty()) {
      e.offset = pos;
      const size_t at = index.size();
      index.resize(at + kIndexEntrySize);
      EncodeIndex(index.data() + at, e);
      pos += span;
      ++s.chunks_kept;
      s.frame_count = std::max(s.frame_count, e.meta.frame + 1);
      continue;
    }
    // Damage. A whole header gives the chunk's length; otherwise the next whole chunk
    // is searched for. Without one, this is the tail and is cut; with one, the span is
    // marked skipped (one 96-byte write) and the chunks after it are kept.
    const int64_t next = span > 0 ? pos + span : NextChunk(fd, pos + int64_t(kHeaderSize), size);
    if (next < 0) {
      s.stopped_because = AtByte(dp, pos) + why;
      break;
    }
    spans.push_back({pos, next - pos});
    s.skipped.push_back(AtByte(dp, pos) + why + ": " + std::to_string(next - pos) + " bytes skipped");
    ++s.chunks_skipped;
    s.bytes_skipped += next - pos;
    pos = next;
  }
  // Only now, the whole file judged, is anything written: each skipped span's header,
  // then the new end.
  for (const auto& [at, length] : spans) {
    uint8_t skip_header[kHeaderSize];
    EncodeSkip(skip_header, length);
    if (::pwrite(fd, skip_header, kHeaderSize, at) != ssize_t(kHeaderSize)) {
      const std::string msg = Errno(AtByte(dp, at) + "cannot mark the damaged span");
      ::close(fd);
      throw Error(msg);
    }
  }
  s.bytes_kept = pos;
  s.bytes_dropped = size - pos;
  if (s.bytes_dropped > 0 && ::ftruncate(fd, pos) != 0) {
    const std::string msg = Errno(dp + ": cannot cut the damaged tail");
    ::close(fd);
    throw Error(msg);
  }
  ::fsync(fd);
  ::close(fd);
  WriteFileAtomic((fs::path(dir) / "index.mfi").string(),
                  std::string_view(reinterpret_cast<const char*>(index.data()), index.size()));
  std::error_code ec;
  fs::remove(fs::path(dir) / "reserve", ec);
  return s;
}

}  // namespace mocap::capture
