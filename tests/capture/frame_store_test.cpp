// The frame store: lossless round trips, reading while writing, torn tails, damaged
// chunks, recovery after the writer is killed, and a full disk.
#include "capture/frame_store.h"

#include <fcntl.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "capture/crc32c.h"
#include "core/fileio.h"
#include "capture/recorder.h"
#include "capture/session_frames.h"
#include "core/warn.h"
#include "formats/image_io.h"
#include "formats/session.h"
#include "test_util.h"

namespace mocap::capture {
namespace {

namespace fs = std::filesystem;
using mocap::testing::TempDir;

// A frame whose pixels depend on (camera, frame), so that mix-ups show.
Image Pattern(int w, int h, int bits, int cam, int frame) {
  Image img(w, h, bits);
  std::mt19937 rng(uint32_t(cam * 7919 + frame));
  for (auto& b : img.data) b = uint8_t(rng());
  return img;
}

FrameMeta Meta(int cam, int frame) {
  FrameMeta m;
  m.camera = cam;
  m.frame = frame;
  m.frame_id = 1000 + frame;
  m.device_time_ns = uint64_t(frame) * 8333333ull;
  m.host_time_ns = 1700000000000000000ull + uint64_t(frame) * 8333333ull + uint64_t(cam);
  m.flags = uint16_t(frame % 5 == 0 ? 1 : 0);
  return m;
}

TEST(Crc32c, KnownValueAndIncremental) {
  const char* s = "123456789";
  EXPECT_EQ(Crc32c(s, 9), 0xE3069283u);  // the CRC-32C check value
  EXPECT_EQ(Crc32c(s + 4, 5, Crc32c(s, 4)), 0xE3069283u);
  std::vector<uint8_t> big(100003);
  for (size_t i = 0; i < big.size(); ++i) big[i] = uint8_t(i * 31 + 7);
  uint32_t inc = 0;
  for (size_t at = 0; at < big.size(); at += 977)
    inc = Crc32c(big.data() + at, std::min<size_t>(977, big.size() - at), inc);
  EXPECT_EQ(inc, Crc32c(big.data(), big.size()));
}

TEST(FrameStore, RoundTripIsLossless8And16Bit) {
  TempDir d("store-rt");
  {
    FrameStoreWriter w(d.str(), {"a", "b"});
    for (int f = 0; f < 6; ++f) {
      w.Append(Meta(0, f), Pattern(33, 17, 8, 0, f));
      w.Append(Meta(1, f), Pattern(20, 9, 16, 1, f));
    }
    w.Close();
  }
  EXPECT_FALSE(fs::exists(fs::path(d.str()) / "store" / "reserve"));
  FrameStoreReader r(d.str());
  ASSERT_EQ(r.cameras(), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(r.frame_count(), 6);
  ASSERT_EQ(r.entries().size(), 12u);
  EXPECT_EQ(r.valid_bytes(), r.file_bytes());
  for (int f = 0; f < 6; ++f) {
    for (int c = 0; c < 2; ++c) {
      const StoreEntry* e = r.Find(c, f);
      ASSERT_NE(e, nullptr);
      const Image img = r.Read(*e);
      const Image want = c == 0 ? Pattern(33, 17, 8, 0, f) : Pattern(20, 9, 16, 1, f);
      EXPECT_EQ(img.width, want.width);
      EXPECT_EQ(img.bits, want.bits);
      EXPECT_EQ(img.data, want.data);
      const FrameMeta m = Meta(c, f);
      EXPECT_EQ(e->meta.frame_id, m.frame_id);
      EXPECT_EQ(e->meta.device_time_ns, m.device_time_ns);
      EXPECT_EQ(e->meta.host_time_ns, m.host_time_ns);
      EXPECT_EQ(e->meta.flags, m.flags);
    }
  }
  EXPECT_EQ(r.Find(0, 6), nullptr);
  EXPECT_EQ(r.Find(2, 0), nullptr);
}

TEST(FrameStore, RefusesToOverwriteAStore) {
  TempDir d("store-twice");
  { FrameStoreWriter w(d.str(), {"a"}); }
  EXPECT_THROW(FrameStoreWriter(d.str(), {"a"}), Error);
}

TEST(FrameStore, ReadsWithoutIndexAndWhileBeingWritten) {
  TempDir d("store-live");
  StoreWriterOptions o;
  o.index_batch = 1000;  // the index lags far behind: the reader must follow the data
  o.sync_interval_s = 0;
  FrameStoreWriter w(d.str(), {"a"}, o);
  for (int f = 0; f < 3; ++f) w.Append(Meta(0, f), Pattern(16, 16, 8, 0, f));
  FrameStoreReader r(d.str());
  EXPECT_EQ(r.frame_count(), 3);
  for (int f = 3; f < 7; ++f) w.Append(Meta(0, f), Pattern(16, 16, 8, 0, f));
  r.Refresh();
  EXPECT_EQ(r.frame_count(), 7);
  EXPECT_EQ(r.Read(*r.Find(0, 6)).data, Pattern(16, 16, 8, 0, 6).data);
  w.Close();
  r.Refresh();
  EXPECT_EQ(r.entries().size(), 7u);  // the index written at close adds nothing twice
  // Without the index at all, the same frames.
  fs::remove(fs::path(d.str()) / "store" / "index.mfi");
  FrameStoreReader r2(d.str());
  EXPECT_EQ(r2.entries().size(), 7u);
}

TEST(FrameStore, TornTailIsIgnoredAndRecoveryCutsIt) {
  TempDir d("store-torn");
  {
    FrameStoreWriter w(d.str(), {"a"});
    for (int f = 0; f < 5; ++f) w.Append(Meta(0, f), Pattern(40, 30, 8, 0, f));
  }
  const fs::path data = fs::path(d.str()) / "store" / "frames.mfs";
  const auto whole = fs::file_size(data);
  const auto chunk = whole / 5;
  // Half of a sixth chunk, as a kill in the middle of a write leaves it.
  {
    std::string bytes;
    {
      std::ifstream in(data, std::ios::binary);
      bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    std::ofstream out(data, std::ios::binary | std::ios::app);
    out.write(bytes.data() + chunk * 4, std::streamsize(chunk / 2));
  }
  {
    FrameStoreReader r(d.str());
    EXPECT_EQ(r.entries().size(), 5u);
    EXPECT_EQ(r.valid_bytes(), int64_t(whole));
  }
  const RecoverSummary s = RecoverStore(d.str());
  EXPECT_EQ(s.chunks_kept, 5);
  EXPECT_EQ(s.bytes_dropped, int64_t(chunk / 2));
  EXPECT_EQ(s.frame_count, 5);
  EXPECT_NE(s.stopped_because.find("cut short"), std::string::npos) << s.stopped_because;
  EXPECT_EQ(fs::file_size(data), whole);
  EXPECT_EQ(fs::file_size(fs::path(d.str()) / "store" / "index.mfi"), 5u * 32u);
}

TEST(FrameStore, DamagedPayloadIsReportedWithItsOffset) {
  TempDir d("store-damaged");
  {
    FrameStoreWriter w(d.str(), {"a"});
    for (int f = 0; f < 3; ++f) w.Append(Meta(0, f), Pattern(40, 30, 8, 0, f));
  }
  const fs::path data = fs::path(d.str()) / "store" / "frames.mfs";
  const int64_t chunk = int64_t(fs::file_size(data) / 3);
  {
    std::fstream io(data, std::ios::binary | std::ios::in | std::ios::out);
    io.seekp(chunk + 96 + 100);  // a byte inside frame 1's pixels
    io.put('\x5a');
    io.seekp(chunk + 96 + 101);
    io.put('\xa5');
  }
  FrameStoreReader r(d.str());
  EXPECT_NO_THROW(r.Read(*r.Find(0, 0)));
  try {
    r.Read(*r.Find(0, 1));
    FAIL() << "damage not detected";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("checksum"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("byte " + std::to_string(chunk + 96)), std::string::npos)
        << e.what();
  }
  // Recovery steps over the damaged frame and keeps the frames on both sides of it.
  const RecoverSummary s = RecoverStore(d.str());
  EXPECT_EQ(s.chunks_kept, 2);
  EXPECT_EQ(s.chunks_skipped, 1);
  EXPECT_EQ(s.bytes_skipped, chunk);
  EXPECT_EQ(s.bytes_dropped, 0);
  ASSERT_EQ(s.skipped.size(), 1u);
  EXPECT_NE(s.skipped[0].find("byte " + std::to_string(chunk)), std::string::npos) << s.skipped[0];
  EXPECT_NE(s.skipped[0].find("frame 1"), std::string::npos) << s.skipped[0];
  FrameStoreReader after(d.str());
  EXPECT_EQ(after.entries().size(), 2u);
  EXPECT_EQ(after.skipped_bytes(), chunk);
  EXPECT_EQ(after.valid_bytes(), 3 * chunk);
  EXPECT_EQ(after.Find(0, 1), nullptr);
  EXPECT_EQ(after.Read(*after.Find(0, 2)).data, Pattern(40, 30, 8, 0, 2).data);
  // A second recovery finds nothing new.
  const RecoverSummary again = RecoverStore(d.str());
  EXPECT_EQ(again.chunks_kept, 2);
  EXPECT_EQ(again.chunks_skipped, 1);
  EXPECT_TRUE(again.skipped.empty());
}

// A store.json that lost a camera: its whole frames are not damage. Recovery refuses,
// changes nothing, and recovers everything once store.json is right again.
TEST(FrameStore, ADamagedStoreJsonIsRefusedAndNothingIsChanged) {
  TempDir d("store-json");
  {
    FrameStoreWriter w(d.str(), {"a", "b"});
    for (int f = 0; f < 3; ++f)
      for (int c = 0; c < 2; ++c) w.Append(Meta(c, f), Pattern(20, 10, 8, c, f));
  }
  const fs::path dir = fs::path(d.str()) / "store";
  const std::string data_before = ReadFile((dir / "frames.mfs").string());
  const std::string good_json = ReadFile((dir / "store.json").string());
  WriteFileAtomic((dir / "store.json").string(), R"({"format": "mocap-framestore/1", "cameras": ["a"]})");
  try {
    RecoverStore(d.str());
    FAIL() << "recovered with a camera missing from store.json";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("store.json is damaged"), std::string::npos) << e.what();
  }
  EXPECT_EQ(ReadFile((dir / "frames.mfs").string()), data_before);
  WriteFileAtomic((dir / "store.json").string(), good_json);
  const RecoverSummary s = RecoverStore(d.str());
  EXPECT_EQ(s.chunks_kept, 6);
  EXPECT_EQ(s.chunks_skipped, 0);
}

// A damaged chunk header hides the chunk's length: recovery finds the next whole chunk
// and keeps everything from there, also through the index and while following headers.
TEST(FrameStore, DamagedHeaderInsideTheFileIsSteppedOver) {
  TempDir d("store-damaged-header");
  const int n = 6;
  {
    FrameStoreWriter w(d.str(), {"a", "b"});
    for (int f = 0; f < n / 2; ++f)
      for (int c = 0; c < 2; ++c) w.Append(Meta(c, f), Pattern(40, 30, 16, c, f));
  }
  const fs::path data = fs::path(d.str()) / "store" / "frames.mfs";
  const int64_t chunk = int64_t(fs::file_size(data) / n);
  {
    std::fstream io(data, std::ios::binary | std::ios::in | std::ios::out);
    io.seekp(2 * chunk + 30);  // inside chunk 2's header (camera a, frame 1)
    io.put('\x77');
  }
  {
    FrameStoreReader before(d.str());
    EXPECT_LT(before.valid_bytes(), before.file_bytes());  // a reader stops at the damage
  }
  const RecoverSummary s = RecoverStore(d.str());
  EXPECT_EQ(s.chunks_kept, n - 1);
  EXPECT_EQ(s.chunks_skipped, 1);
  EXPECT_EQ(s.bytes_skipped, chunk);
  ASSERT_EQ(s.skipped.size(), 1u);
  EXPECT_NE(s.skipped[0].find("header checksum"), std::string::npos) << s.skipped[0];
  for (const bool with_index : {true, false}) {
    if (!with_index) fs::remove(fs::path(d.str()) / "store" / "index.mfi");
    FrameStoreReader r(d.str());
    EXPECT_EQ(r.entries().size(), size_t(n - 1)) << with_index;
    EXPECT_EQ(r.valid_bytes(), r.file_bytes()) << with_index;
    EXPECT_EQ(r.Find(0, 1), nullptr);
    for (int f = 0; f < n / 2; ++f)
      for (int c = 0; c < 2; ++c) {
        if (c == 0 && f == 1) continue;
        ASSERT_NE(r.Find(c, f), nullptr) << c << " " << f;
        EXPECT_EQ(r.Read(*r.Find(c, f)).data, Pattern(40, 30, 16, c, f).data);
      }
  }
}

// A writer process killed with SIGKILL at an arbitrary moment: recovery keeps exactly the
// chunks that were written whole, and every one of them reads back intact.
TEST(FrameStore, RecoversEveryWholeFrameAfterSigkill) {
  for (int trial = 0; trial < 3; ++trial) {
    TempDir d("store-kill-" + std::to_string(trial));
    // The writer says when its first frames are down, so that the kill, whatever the
    // machine's load, lands while it writes and after something whole is on disk.
    int ready[2];
    ASSERT_EQ(::pipe(ready), 0);
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      ::close(ready[0]);
      try {
        StoreWriterOptions o;
        o.sync_interval_s = 0;
        FrameStoreWriter w(d.str(), {"a", "b"}, o);
        for (int f = 0;; ++f) {
          for (int c = 0; c < 2; ++c) w.Append(Meta(c, f), Pattern(256, 200, 8, c, f % 50));
          if (f == 3 && ::write(ready[1], "r", 1) != 1) ::_exit(4);
        }
      } catch (...) {
        ::_exit(3);
      }
    }
    ::close(ready[1]);
    char byte = 0;
    ASSERT_EQ(::read(ready[0], &byte, 1), 1);
    ::close(ready[0]);
    ::usleep(useconds_t(trial * 37000));
    ::kill(child, SIGKILL);
    int st = 0;
    ::waitpid(child, &st, 0);
    ASSERT_TRUE(WIFSIGNALED(st));
    int64_t whole_before = 0;
    {
      FrameStoreReader r(d.str());
      whole_before = int64_t(r.entries().size());
    }
    ASSERT_GT(whole_before, 0);
    const RecoverSummary s = RecoverStore(d.str());
    EXPECT_EQ(s.chunks_kept, whole_before);
    FrameStoreReader r(d.str());
    ASSERT_EQ(int64_t(r.entries().size()), whole_before);
    for (const StoreEntry& e : r.entries())
      ASSERT_EQ(r.Read(e).data, Pattern(256, 200, 8, e.meta.camera, e.meta.frame % 50).data);
  }
}

// A real full disk (a small tmpfs): the writer says so, the torn chunk is gone and the
// index and a session.json still fit in the space the reserve gave back.
TEST(FrameStore, FullDiskEndsCleanly) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to mount a small tmpfs";
  TempDir d("store-full");
  const std::string mnt = d / "mnt";
  fs::create_directories(mnt);
  if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=3m") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
  struct Unmount {
    std::string p;
    ~Unmount() { ::umount2(p.c_str(), MNT_DETACH); }
  } unmount{mnt};
  const std::string session = mnt + "/take";
  fs::create_directories(session);
  int64_t written = 0;
  bool full = false;
  {
    FrameStoreWriter w(session, {"a"});
    try {
      for (int f = 0; f < 1000; ++f, ++written) w.Append(Meta(0, f), Pattern(300, 200, 8, 0, f));
    } catch (const DiskFullError& e) {
      full = true;
      EXPECT_NE(std::string(e.what()).find("disk full"), std::string::npos);
    }
    EXPECT_TRUE(w.disk_full());
    w.Close();
  }
  ASSERT_TRUE(full);
  EXPECT_GT(written, 5);
  SessionInfo info;
  info.fps = 100;
  info.frame_count = int(written);
  info.cameras = {"a"};
  EXPECT_NO_THROW(WriteSessionInfo(session, info));
  FrameStoreReader r(session);
  EXPECT_EQ(int64_t(r.entries().size()), written);
  EXPECT_EQ(r.valid_bytes(), r.file_bytes());
  for (const StoreEntry& e : r.entries()) EXPECT_NO_THROW(r.Read(e));
}

TEST(SessionFrames, ReadsPngSessionsAndStoreSessionsAlike) {
  TempDir d("sf");
  const std::string png = d / "png", store = d / "store";
  SessionInfo info;
  info.fps = 60;
  info.frame_count = 3;
  info.cameras = {"cam0", "cam1"};
  fs::create_directories(png);
  fs::create_directories(store);
  WriteSessionInfo(png, info);
  WriteSessionInfo(store, info);
  {
    FrameStoreWriter w(store, info.cameras);
    for (int f = 0; f < 3; ++f)
      for (int c = 0; c < 2; ++c) {
        if (c == 1 && f == 1) continue;  // a dropped frame
        const Image img = Pattern(24, 16, c == 0 ? 8 : 16, c, f);
        w.Append(Meta(c, f), img);
        fs::create_directories(fs::path(FramePath(png, info.cameras[size_t(c)], f)).parent_path());
        WriteImage(FramePath(png, info.cameras[size_t(c)], f), img);
      }
  }
  SessionFrames a(png), b(store);
  EXPECT_EQ(a.layout(), FrameLayout::kFiles);
  EXPECT_EQ(b.layout(), FrameLayout::kStore);
  for (int f = 0; f < 3; ++f)
    for (int c = 0; c < 2; ++c) {
      EXPECT_EQ(a.Has(c, f), !(c == 1 && f == 1));
      EXPECT_EQ(b.Has(c, f), !(c == 1 && f == 1));
      const Image ia = a.Read(c, f), ib = b.Read(c, f);
      EXPECT_EQ(ia.data, ib.data);
      EXPECT_EQ(ia.bits, ib.bits);
    }
  EXPECT_TRUE(b.Read("cam1", 1).empty());
  EXPECT_THROW(b.Read("nope", 0), Error);
}

TEST(SessionFrames, WarnsOfDamageTheStoreStopsAt) {
  TempDir d("sf-damaged");
  const std::string dir = d.str();
  SessionInfo info;
  info.fps = 60;
  info.frame_count = 4;
  info.cameras = {"cam0"};
  WriteSessionInfo(dir, info);
  {
    FrameStoreWriter w(dir, info.cameras);
    for (int f = 0; f < 4; ++f) w.Append(Meta(0, f), Pattern(24, 16, 8, 0, f));
  }
  const fs::path data = fs::path(dir) / "store" / "frames.mfs";
  const int64_t chunk = int64_t(fs::file_size(data) / 4);
  {
    std::fstream io(data, std::ios::binary | std::ios::in | std::ios::out);
    io.seekp(chunk + 8);  // frame 1's header (its sequence number, 1)
    io.put('\x77');
  }
  fs::remove(fs::path(dir) / "store" / "index.mfi");
  std::vector<std::string> warnings;
  const WarningSink old = SetWarningSink([&](const std::string& m) { warnings.push_back(m); });
  {
    SessionFrames before(dir);
    EXPECT_FALSE(before.Has(0, 2));
  }
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("from byte " + std::to_string(chunk)), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[0].find("session recover"), std::string::npos) << warnings[0];
  RecoverSession(dir);
  warnings.clear();
  {
    SessionFrames after(dir);
    EXPECT_TRUE(after.Has(0, 2));
    EXPECT_TRUE(after.Has(0, 3));
    EXPECT_FALSE(after.Has(0, 1));
  }
  EXPECT_TRUE(warnings.empty());
  SetWarningSink(old);
}

}  // namespace
}  // namespace mocap::capture
