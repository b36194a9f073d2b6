// The recorder: capture threads (one per camera, plus a trigger thread per camera in
// software-trigger mode), one disk thread, an optional live thread, and the session
// bookkeeping (session.json before, during and after).
#include "capture/recorder.h"

#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <mutex>
#include <thread>

#include "capture/bounded_queue.h"
#include "capture/session_frames.h"
#include "capture/sync.h"
#include "core/error.h"
#include "formats/image_io.h"
#include "formats/session.h"
#include "formats/json_text.h"

namespace mocap::capture {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

std::string IsoNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

const char* TriggerName(TriggerMode m) {
  return m == TriggerMode::kFreeRun ? "free-run" : m == TriggerMode::kSoftware ? "software"
                                                                               : "hardware";
}

// Frames are shared between the disk and live queues (no copy) and their buffers go
// back to their camera's pool when the last holder lets go, so that a recording in
// steady state allocates (and page-faults in) no new frame memory.
class FramePool {
 public:
  std::shared_ptr<Frame> Get() {
    std::unique_ptr<Frame> f;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!free_.empty()) {
        f = std::move(free_.back());
        free_.pop_back();
      }
    }
    if (!f) f = std::make_unique<Frame>();
    return std::shared_ptr<Frame>(f.release(), [this](Frame* p) { Put(p); });
  }

 private:
  // Holds at most what was in flight at once, which the queues bound.
  void Put(Frame* p) {
    std::lock_guard<std::mutex> lock(mu_);
    free_.emplace_back(p);
  }
  std::mutex mu_;
  std::vector<std::unique_ptr<Frame>> free_;
};

struct Item {
  int cam = 0;
  int64_t frame = 0;
  uint16_t flags = 0;
  std::shared_ptr<const Frame> f;
};

// Per-camera state shared between the main, capture and disk threads.
struct CamState {
  std::atomic<bool> got_first{false};
  std::atomic<bool> done{false};
  std::atomic<bool> excluded{false};  // never delivered: not waited for
  std::atomic<uint64_t> latest_time_ns{0};  // host time of its latest warm-up frame
  std::atomic<bool> acked{false};            // has stopped warming up
  std::atomic<bool> settled{false};          // interrupted: at the furthest index written
  std::vector<uint64_t> times;               // host time of each written frame (disk thread)
  CameraReport rep;                   // capture-thread counters (read after join)
  int64_t written = 0, dropped_disk = 0, max_written = -1;  // disk-thread counters
};

}  // namespace

bool RecordOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!(fps > 0 && fps <= 10000)) return fail("fps must be in (0, 10000]");
  if (!(seconds > 0 && seconds * fps <= 1e8)) return fail("seconds must be positive (at most 1e8 frames)");
  if (std::lround(seconds * fps) < 1)
    return fail("seconds x fps rounds to no frame (at least one frame period: " + std::to_string(1 / fps) + " s)");
  if (queue_bytes < (size_t(1) << 20)) return fail("the frame queue needs at least 1 MB (--queue-mb)");
  if (!(stall_timeout_s > 0)) return fail("stall timeout must be positive");
  if (!(store.sync_interval_s >= 0 && store.sync_interval_s < 1e6))
    return fail("sync interval must be 0 (never) or a positive number of seconds");
  if (!(exposure_us >= 0 && exposure_us < 1e8)) return fail("exposure must be 0 (the camera's) or a positive number of microseconds");
  if (!region.empty() && region.size() != 4) return fail("region is x,y,width,height");
  if (!pixel_format.empty() && pixel_format != "Mono8" && pixel_format != "Mono16")
    return fail("pixel format must be Mono8 or Mono16");
  if (queue_frames < 1) return fail("queue must hold at least one frame");
  if (live_threads < 1 || live_threads > 64) return fail("live threads must be 1..64");
  if (!store_frames && !live) return fail("recording without frames needs a live consumer");
  for (size_t i = 0; i < names.size(); ++i) {
    if (const std::string why = CameraNameProblem(names[i]); !why.empty()) return fail(why);
    for (size_t j = 0; j < i; ++j)
      if (names[j] == names[i]) return fail("camera name '" + names[i] + "' given twice");
  }
  return true;
}

json CameraReport::ToJson() const {
  return json{{"name", name},
              {"id", id},
              {"serial", serial},
              {"interface", interface},
              {"width", width},
              {"height", height},
              {"bits", bits},
              {"status", status},
              {"message", message},
              {"frames_written", written},
              {"missing", missing},
              {"dropped_queue", dropped_queue},
              {"dropped_disk", dropped_disk},
              {"duplicates", duplicates},
              {"out_of_sync", out_of_sync},
              {"incomplete", incomplete},
              {"device_gaps", device_gaps},
              {"driver_drops", driver_drops},
              {"live_dropped", live_dropped},
              {"late_triggers", late_triggers},
              {"max_deviation_ms", max_deviation_ms}};
}

json RecordSummary::ToJson() const {
  json cams = json::array();
  int64_t missing = 0, dq = 0, dd = 0, dup = 0, oos = 0, inc = 0, gaps = 0, written = 0, late = 0;
  for (const CameraReport& c : cameras) {
    cams.push_back(c.ToJson());
    missing += c.missing;
    dq += c.dropped_queue;
    dd += c.dropped_disk;
    dup += c.duplicates;
    oos += c.out_of_sync;
    inc += c.incomplete;
    gaps += c.device_gaps;
    late += c.late_triggers;
    written += c.written;
  }
  return json{{"state", ended},
              {"message", message},
              {"seconds", seconds},
              {"bytes", bytes},
              {"megabytes_per_second", seconds > 0 ? double(bytes) / 1e6 / seconds : 0.0},
              {"queue_peak_frames", queue_peak},
              {"totals",
               {{"frames_written", written},
                {"missing", missing},
                {"dropped_queue", dq},
                {"dropped_disk", dd},
                {"duplicates", dup},
                {"out_of_sync", oos},
                {"incomplete", inc},
                {"device_gaps", gaps},
                {"late_triggers", late}}},
              {"cameras", cams}};
}

RecordSummary Record(const std::string& dir, std::vector<std::unique_ptr<CameraSource>>& cameras,
                     const RecordOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) throw UsageError("record: " + why);
  const int n = int(cameras.size());
  if (n == 0) throw UsageError("record: no cameras");
  if (!opt.names.empty() && int(opt.names.size()) != n)
    throw UsageError("record: " + std::to_string(opt.names.size()) + " names for " +
                     std::to_string(n) + " cameras");
  if (fs::exists(fs::path(dir) / "session.json") || FrameStoreReader::Exists(dir))
    throw Error(dir + ": already holds a session (choose a new --out folder)");
  std::vector<std::unique_ptr<CamState>> st;
  std::vector<std::string> names;
  for (int c = 0; c < n; ++c) {
    st.push_back(std::make_unique<CamState>());
    CameraReport& r = st.back()->rep;
    const CameraInfo ci = cameras[size_t(c)]->info();
    r.name = opt.names.empty() ? "cam" + std::to_string(c) : opt.names[size_t(c)];
    r.id = ci.id;
    r.serial = ci.serial;
    r.interface = ci.interface;
    names.push_back(r.name);
  }

  // Configure every camera before anything is written: a setting a camera refuses is
  // the user's to fix, and no half-made session is left behind.
  for (int c = 0; c < n; ++c) {
    CameraSource& cam = *cameras[size_t(c)];
    const std::string who = names[size_t(c)] + " (" + st[size_t(c)]->rep.id + ")";
    try {
      if (!opt.pixel_format.empty()) cam.SetPixelFormat(opt.pixel_format);
      if (!opt.region.empty()) cam.SetRegion(opt.region[0], opt.region[1], opt.region[2], opt.region[3]);
      if (opt.exposure_us > 0) cam.SetExposure(opt.exposure_us);
      if (!std::isnan(opt.gain_db)) cam.SetGain(opt.gain_db);
      if (opt.trigger != TriggerMode::kFreeRun && !cam.HasTrigger(opt.trigger))
        throw Error(std::string("has no ") + TriggerName(opt.trigger) + " trigger");
      if (opt.trigger == TriggerMode::kFreeRun) {
        try {
          cam.SetTrigger(TriggerMode::kFreeRun);
        } catch (const Error&) {
          // Cameras without trigger features are free-running already.
        }
        cam.SetFrameRate(opt.fps);
      } else {
        // The rate first: a source on a virtual clock takes its frame times from it, and
        // a camera's SetTrigger then lifts the limit it set (see AravisSource).
        try {
          cam.SetFrameRate(opt.fps);
        } catch (const Error&) {
        }
        cam.SetTrigger(opt.trigger, opt.trigger_line);
      }
    } catch (const Error& e) {
      throw Error("cannot configure camera " + who + ": " + e.what());
    }
  }
  // Only now the session folder: a refused setting leaves nothing behind.
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw Error(dir + ": cannot create: " + ec.message());

  const int64_t total = std::llround(opt.seconds * opt.fps);
  const double tol = opt.sync_tolerance_ms >= 0 ? opt.sync_tolerance_ms * 1e-3 : 0.25 / opt.fps;

  SessionInfo info;
  info.fps = opt.fps;
  info.frame_count = 0;
  info.cameras = names;
  info.extra = opt.extra;
  {
    json cams = json::array();
    for (auto& s : st)
      cams.push_back({{"name", s->rep.name}, {"id", s->rep.id}, {"serial", s->rep.serial},
                      {"interface", s->rep.interface}});
    info.extra["capture"] = {{"state", "recording"},
                             {"started", IsoNow()},
                             {"trigger", TriggerName(opt.trigger)},
                             {"sync_tolerance_ms", tol * 1e3},
                             {"frames_requested", total},
                             {"store", opt.store_frames ? "store" : "none"},
                             {"cameras", cams}};
  }
  WriteSessionInfo(dir, info);
  std::unique_ptr<FrameStoreWriter> writer;
  if (opt.store_frames) writer = std::make_unique<FrameStoreWriter>(dir, names, opt.store);

  // Start every camera; one that cannot start fails the recording before it begins.
  for (int c = 0; c < n; ++c) {
    try {
      cameras[size_t(c)]->Start();
    } catch (const Error& e) {
      for (int k = 0; k < c; ++k) cameras[size_t(k)]->Stop();
      if (writer) writer->Close();
      info.extra["capture"]["state"] = "failed";
      info.extra["capture"]["message"] = e.what();
      WriteSessionInfo(dir, info);
      throw Error(std::string("cannot start camera ") + names[size_t(c)] + ": " + e.what());
    }
  }

  FrameMatcher matcher(n, opt.fps, tol, opt.trigger != TriggerMode::kFreeRun);
  std::vector<FramePool> pools(static_cast<size_t>(n));  // before the queues: outlives their frames
  BoundedQueue<Item> queue(opt.queue_frames * size_t(n), opt.queue_bytes);
  BoundedQueue<Item> live_queue(opt.live_queue_frames, size_t(1) << 40);
  std::atomic<bool> armed{false}, go{false}, stop_all{false};
  const auto t_start = Clock::now();
  const auto trigger_epoch = t_start + std::chrono::milliseconds(20);
  const auto period = std::chrono::nanoseconds(int64_t(1e9 / opt.fps));

  auto external_stop = [&] { return stop_all.load() || (opt.stop && opt.stop->load()); };
  // Cameras on a virtual clock lose nothing by running on: when a take of such cameras
  // only is interrupted, each goes on to the furthest frame index any has written, and
  // waits there until every camera has, so that the session ends on one index for all.
  const bool all_unpaced = std::none_of(cameras.begin(), cameras.end(), [](const auto& c) { return c->Paced(); });
  std::atomic<int64_t> furthest{-1};
  auto keep_recording = [&](CamState& self, int64_t last_written) {
    if (stop_all.load()) return false;
    if (!(opt.stop && opt.stop->load())) return true;
    if (!all_unpaced) return false;
    while (!stop_all.load()) {
      if (last_written < furthest.load()) {
        self.settled = false;
        return true;
      }
      self.settled = true;
      bool all = true;
      for (const auto& o : st) all = all && (o->settled || o->done || o->excluded);
      if (all && last_written >= furthest.load()) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  };

  auto capture = [&](int c) {
    CameraSource& cam = *cameras[size_t(c)];
    CamState& s = *st[size_t(c)];
    CameraReport& r = s.rep;
    std::thread trigger;
    // Triggers of the recording that reached the camera later than the tolerance after
    // their instant: the host did not give the thread its turn in time, and the camera
    // may answer on the wrong index or, given two at once, answer one.
    std::atomic<int64_t> late_triggers{0};
    if (opt.trigger == TriggerMode::kSoftware) {
      trigger = std::thread([&] {
        const auto late = std::chrono::duration<double>(tol);
        for (int64_t k = 0; !s.done && !external_stop(); ++k) {
          const auto due = trigger_epoch + k * period;
          std::this_thread::sleep_until(due);
          if (s.done) break;
          cam.SoftwareTrigger();
          if (go && Clock::now() - due > late) ++late_triggers;
        }
      });
    }
    auto last_seen = Clock::now();
    bool have_id = false;
    int64_t last_id = 0, last_written_frame = -1;
    const auto stall = std::chrono::duration<double>(opt.stall_timeout_s);
    FramePool& pool = pools[size_t(c)];
    std::shared_ptr<Frame> fp = pool.Get();  // the buffer the next Grab fills
    std::string err;
    // Warm-up: take frames, keeping only the latest, until every camera has delivered a
    // few (cameras' first frames after starting are often irregular), then hand the
    // latest one's time to the main thread and wait for the start instant.
    // Every frame taken is stamped with when the recorder took it.
    auto grab = [&] {
      const GrabStatus g = cam.Grab(fp.get(), 100, &err);
      if (g == GrabStatus::kFrame) fp->received_ns = HostNowNs();
      return g;
    };
    bool pending = false;
    int warm_frames = 0;
    const bool paced = cam.Paced();
    while (!armed && !external_stop()) {
      if (!paced && s.got_first) {
        // Unpaced: its next frame waits until the recording starts.
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        continue;
      }
      const GrabStatus g = grab();
      if (g == GrabStatus::kFrame) {
        pending = true;
        s.latest_time_ns = fp->host_time_ns;
        if (++warm_frames >= kWarmupFrames) s.got_first = true;
      } else if (g == GrabStatus::kEnd) {
        r.status = "ended";
        r.message = "the source ended before recording began";
        break;
      } else if (g == GrabStatus::kError && r.message.empty()) {
        r.message = err;
      }
    }
    s.acked = true;
    while (!go && !external_stop()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    const bool started = pending;
    while (started && !s.excluded && keep_recording(s, last_written_frame)) {
      if (!pending) {
        const GrabStatus g = grab();
        const auto now = Clock::now();
        if (g == GrabStatus::kTimeout) {
          if (now - last_seen > stall) {
            r.status = "lost";
            char m[160];
            std::snprintf(m, sizeof(m),
                          "no frame for %.1f s after session frame %lld: the camera stopped "
                          "answering",
                          opt.stall_timeout_s, (long long)last_written_frame);
            r.message = m;
            break;
          }
          continue;
        }
        if (g == GrabStatus::kEnd) {
          r.status = "ended";
          r.message = "the source ended after session frame " + std::to_string(last_written_frame);
          break;
        }
        last_seen = now;
        if (g == GrabStatus::kError) {
          ++r.incomplete;
          if (r.message.empty()) r.message = err;
          continue;
        }
      }
      pending = false;
      last_seen = Clock::now();
      const Frame& f = *fp;
      const FrameMatcher::Match m = matcher.Assign(c, f.host_time_ns, f.device_time_ns, f.frame_id);
      if (m.frame < 0) continue;  // from before the first frame of the recording
      if (m.frame >= total) break;
      if (have_id && f.frame_id > last_id + 1 && f.frame_id - last_id < 1000000)
        r.device_gaps += f.frame_id - last_id - 1;
      have_id = true;
      last_id = f.frame_id;
      if (m.duplicate) {
        ++r.duplicates;
        continue;
      }
      if (r.width == 0) {
        r.width = f.image.width;
        r.height = f.image.height;
        r.bits = f.image.bits;
      }
      const size_t bytes = f.image.data.size();
      Item it{c, m.frame, 0, fp};
      fp = pool.Get();  // the next Grab fills another buffer; this one is shared
      if (opt.live) {
        Item shared = it;
        // A camera on a virtual clock (unpaced) loses nothing by waiting for the live
        // path, so it waits rather than have its frames refused.
        const bool pushed = paced ? live_queue.TryPush(std::move(shared), bytes)
                                  : live_queue.PushWaiting(std::move(shared), bytes,
                                                           [&] { return stop_all.load(); });
        if (!pushed) ++r.live_dropped;
      }
      if (opt.store_frames && !queue.TryPush(std::move(it), bytes)) ++r.dropped_queue;
      last_written_frame = m.frame;
      for (int64_t v = furthest.load(); v < m.frame && !furthest.compare_exchange_weak(v, m.frame);) {
      }
      if (m.frame == total - 1) break;
    }
    s.done = true;
    if (trigger.joinable()) trigger.join();
    r.late_triggers = late_triggers;
    cam.Stop();
    r.driver_drops = cam.DriverDrops();
  };

  // Disk thread.
  bool disk_full = false, write_error = false;
  std::string write_message;
  std::mutex book_mu;  // the live threads' bookkeeping when they are the recording
  int64_t written = 0;
  // Bookkeeping of a recorded frame (disk thread, or live threads without a store).
  auto book = [&](CamState& s, const Item& it) {
    ++s.written;
    if (int64_t(s.times.size()) <= it.frame) s.times.resize(size_t(it.frame) + 1, 0);
    s.times[size_t(it.frame)] = it.f->host_time_ns;
    s.max_written = std::max(s.max_written, it.frame);
    ++written;
    if (opt.progress) opt.progress(written, total * n);
  };
  std::thread disk([&] {
    if (!writer) return;
    while (true) {
      auto it = queue.Pop(std::chrono::milliseconds(100));
      if (!it) {
        if (queue.closed_and_empty()) break;
        continue;
      }
      CamState& s = *st[size_t(it->cam)];
      if (disk_full || write_error) {
        ++s.dropped_disk;
        continue;
      }
      FrameMeta meta;
      meta.camera = it->cam;
      meta.frame = int(it->frame);
      meta.frame_id = it->f->frame_id;
      meta.device_time_ns = it->f->device_time_ns;
      meta.host_time_ns = it->f->host_time_ns;
      meta.flags = it->flags;
      try {
        writer->Append(meta, it->f->image);
        book(s, *it);
      } catch (const DiskFullError& e) {
        disk_full = true;
        write_message = e.what();
        ++s.dropped_disk;
        stop_all = true;
      } catch (const Error& e) {
        write_error = true;
        write_message = e.what();
        ++s.dropped_disk;
        stop_all = true;
      }
    }
  });

  std::vector<std::thread> live;
  std::string live_message;
  std::atomic<bool> live_failed{false};
  for (int k = 0; opt.live && k < opt.live_threads; ++k) {
    live.emplace_back([&] {
      while (true) {
        auto it = live_queue.Pop(std::chrono::milliseconds(100));
        if (!it) {
          if (live_queue.closed_and_empty()) break;
          continue;
        }
        if (live_failed) continue;
        try {
          opt.live(it->cam, it->frame, *it->f);
          if (!opt.store_frames) {
            std::lock_guard<std::mutex> lock(book_mu);
            book(*st[size_t(it->cam)], *it);
          }
        } catch (const std::exception& e) {
          std::lock_guard<std::mutex> lock(book_mu);
          if (!live_failed.exchange(true)) live_message = e.what();
          // With a store the recording goes on without the live path; without one the
          // live path is the recording, and it ends.
          if (!opt.store_frames) {
            write_error = true;
            write_message = "live: " + live_message;
            stop_all = true;
          }
        }
      }
    });
  }

  std::vector<std::thread> threads;
  for (int c = 0; c < n; ++c) threads.emplace_back(capture, c);

  // Warm-up: wait for every camera's first frame, then start the clock.
  const auto warm_deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                std::chrono::duration<double>(opt.warmup_timeout_s));
  while (Clock::now() < warm_deadline && !external_stop()) {
    bool all = true;
    for (auto& s : st) all = all && (s->got_first || s->done);
    if (all) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  int delivering = 0;
  for (auto& s : st) {
    if (s->got_first) {
      ++delivering;
    } else if (!s->done) {
      s->excluded = true;
      s->rep.status = "failed";
      char m[128];
      std::snprintf(m, sizeof(m), "no frame within %.1f s of starting", opt.warmup_timeout_s);
      s->rep.message = m;
    } else if (s->rep.status == "ok") {
      s->rep.status = "failed";
    }
  }
  armed = true;
  // Frame 0 is the latest warm-up frame of the camera that delivered last: from there on
  // every camera is running. The others' earlier frames are not part of the recording.
  for (auto& s : st)
    while (!s->acked && !s->done && !external_stop())
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  uint64_t t0 = 0;
  for (auto& s : st)
    if (s->got_first && !s->excluded) t0 = std::max(t0, s->latest_time_ns.load());
  if (t0 > 0) matcher.SetStart(t0);
  go = true;
  const auto t_armed = Clock::now();

  for (auto& t : threads) t.join();
  queue.Close();
  live_queue.Close();
  disk.join();
  for (auto& t : live) t.join();
  const double elapsed = std::chrono::duration<double>(Clock::now() - t_armed).count();
  std::string close_error;
  try {
    if (writer) writer->Close();
  } catch (const Error& e) {
    close_error = e.what();
  }

  RecordSummary sum;
  sum.seconds = elapsed;
  sum.bytes = writer ? writer->bytes() : 0;
  sum.queue_peak = queue.peak();
  sum.disk_full = disk_full;
  if (delivering == 0) {
    sum.ended = "no-frames";
    sum.message = "no camera delivered a frame";
  } else if (disk_full) {
    sum.ended = "disk-full";
    sum.message = write_message;
  } else if (write_error) {
    sum.ended = "write-error";
    sum.message = write_message;
  } else if (opt.stop && opt.stop->load()) {
    sum.ended = "stopped";
    sum.message = "stopped before the end";
  } else if (std::all_of(st.begin(), st.end(), [](const auto& s) { return s->rep.status == "ended"; })) {
    // Every source ended (replays shorter than the take): the session is what they gave.
    sum.ended = "sources-ended";
    sum.message = "every camera's source ended before the take did";
  } else {
    sum.ended = "complete";
  }
  if (!close_error.empty()) sum.message += (sum.message.empty() ? "" : "; ") + close_error;
  int64_t max_written = -1;
  for (auto& s : st) max_written = std::max(max_written, s->max_written);
  bool any_ok = false;
  for (auto& s : st) any_ok = any_ok || s->rep.status == "ok";
  // A complete recording has every requested index, even if a camera's last ones were lost.
  sum.frame_count = int(sum.ended == "complete" && any_ok ? total : max_written + 1);
  std::vector<std::vector<uint64_t>> times;
  for (auto& s : st) times.push_back(s->times);
  const SyncStats sync = AnalyzeSync(times, tol);
  for (auto& s : st) {
    const size_t c = size_t(&s - &st[0]);
    s->rep.out_of_sync = sync.out_of_sync[c];
    s->rep.max_deviation_ms = sync.max_deviation_ms[c];
    CameraReport r = s->rep;
    r.written = s->written;
    r.dropped_disk = s->dropped_disk;
    r.missing = sum.frame_count - r.written;
    sum.cameras.push_back(r);
  }
  if (!live_message.empty() && opt.store_frames)
    sum.message += (sum.message.empty() ? "live: " : "; live: ") + live_message;

  info.frame_count = sum.frame_count;
  json cap = sum.ToJson();
  cap["started"] = info.extra["capture"]["started"];
  cap["trigger"] = TriggerName(opt.trigger);
  cap["sync_tolerance_ms"] = tol * 1e3;
  cap["frames_requested"] = total;
  cap["store"] = opt.store_frames ? "store" : "none";
  info.extra["capture"] = cap;
  WriteSessionInfo(dir, info);
  return sum;
}

RecoverReport RecoverSession(const std::string& dir) {
  SessionInfo info = ReadSessionInfo(dir);
  RecoverReport rep;
  auto cap = info.extra.find("capture");
  if (cap != info.extra.end() && cap->is_object()) rep.previous_state = StringOr(*cap, "state");
  rep.store = RecoverStore(dir);
  FrameStoreReader store(dir);
  rep.frame_count = store.frame_count();
  rep.frames_per_camera.assign(info.cameras.size(), 0);
  std::vector<int> map;
  for (const std::string& c : store.cameras()) {
    int k = -1;
    for (size_t i = 0; i < info.cameras.size(); ++i)
      if (info.cameras[i] == c) k = int(i);
    map.push_back(k);
  }
  for (const StoreEntry& e : store.entries()) {
    const int k = map[size_t(e.meta.camera)];
    if (k >= 0) ++rep.frames_per_camera[size_t(k)];
  }
  // A recording that finished keeps its frame count (its last indices may be empty).
  if (rep.previous_state != "complete") info.frame_count = rep.frame_count;
  else info.frame_count = std::max(info.frame_count, rep.frame_count);
  json& c = info.extra["capture"];
  if (!c.is_object()) c = json::object();
  if (rep.previous_state != "complete") c["state"] = "recovered";
  c["recovered"] = {{"previous_state", rep.previous_state},
                    {"chunks_kept", rep.store.chunks_kept},
                    {"bytes_kept", rep.store.bytes_kept},
                    {"bytes_dropped", rep.store.bytes_dropped},
                    {"chunks_skipped", rep.store.chunks_skipped},
                    {"bytes_skipped", rep.store.bytes_skipped},
                    {"skipped", rep.store.skipped},
                    {"stopped_because", rep.store.stopped_because}};
  if (c.contains("cameras") && c["cameras"].is_array()) {
    for (auto& cj : c["cameras"]) {
      for (size_t i = 0; i < info.cameras.size(); ++i) {
        if (StringOr(cj, "name") != info.cameras[i]) continue;
        cj["frames_written"] = rep.frames_per_camera[i];
        cj["missing"] = int64_t(info.frame_count) - rep.frames_per_camera[i];
      }
    }
  }
  WriteSessionInfo(dir, info);
  return rep;
}

int64_t ExportPng(const std::string& dir, int png_compression,
                  const std::function<void(int64_t, int64_t)>& progress) {
  if (!FrameStoreReader::Exists(dir)) throw Error(dir + ": no frame store to export");
  SessionFrames frames(dir);
  FrameStoreReader& store = *frames.store();
  const int64_t total = int64_t(store.entries().size());
  int64_t done = 0, wrote = 0;
  for (const StoreEntry& e : store.entries()) {
    ++done;
    if (e.meta.camera >= int(store.cameras().size())) continue;
    const std::string& cam = store.cameras()[size_t(e.meta.camera)];
    const std::string path = FramePath(dir, cam, e.meta.frame, "png");
    if (fs::exists(path)) continue;
    fs::create_directories(fs::path(path).parent_path());
    WriteImage(path, store.Read(e), png_compression);
    ++wrote;
    if (progress) progress(done, total);
  }
  return wrote;
}

}  // namespace mocap::capture
