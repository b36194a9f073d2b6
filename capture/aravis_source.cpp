// The Aravis camera source: settings through GenICam features, frames from an Aravis
// stream with a small pool of buffers that are handed back as soon as they are copied.
#include "capture/aravis_source.h"

#include <arv.h>

#include <cstring>
#include <mutex>

#include "core/error.h"

namespace mocap::capture {

namespace {

// Aravis keeps a process-wide device list; discovery and opening are serialised.
std::mutex& AravisMutex() {
  static std::mutex m;
  return m;
}

std::string TakeError(GError* err, const std::string& what) {
  std::string msg = what + ": " + (err && err->message ? err->message : "unknown Aravis error");
  if (err) g_error_free(err);
  return msg;
}

std::string Str(const char* s) { return s ? s : ""; }

const char* StatusName(ArvBufferStatus s) {
  switch (s) {
    case ARV_BUFFER_STATUS_SUCCESS: return "success";
    case ARV_BUFFER_STATUS_CLEARED: return "cleared";
    case ARV_BUFFER_STATUS_TIMEOUT: return "timeout (packets missing)";
    case ARV_BUFFER_STATUS_MISSING_PACKETS: return "missing packets";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return "wrong packet id";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: return "size mismatch";
    case ARV_BUFFER_STATUS_FILLING: return "still filling";
    case ARV_BUFFER_STATUS_ABORTED: return "aborted";
    default: return "failed";
  }
}

class AravisSource : public CameraSource {
 public:
  AravisSource(ArvCamera* cam, CameraInfo info) : cam_(cam), info_(std::move(info)) {}
  ~AravisSource() override {
    Stop();
    g_clear_object(&cam_);
  }

  CameraInfo info() const override { return info_; }

  std::vector<Feature> Features() override {
    std::vector<Feature> out;
    ArvDevice* dev = arv_camera_get_device(cam_);
    ArvGc* gc = dev ? arv_device_get_genicam(dev) : nullptr;
    if (gc) Walk(gc, "Root", &out, 0);
    return out;
  }

  void SetExposure(double us) override {
    GError* err = nullptr;
    arv_camera_set_exposure_time(cam_, us, &err);
    if (err) throw Error(TakeError(err, info_.id + ": cannot set exposure"));
  }
  void SetGain(double db) override {
    GError* err = nullptr;
    arv_camera_set_gain(cam_, db, &err);
    if (err) throw Error(TakeError(err, info_.id + ": cannot set gain"));
  }
  void SetFrameRate(double fps) override {
    GError* err = nullptr;
    arv_camera_set_frame_rate(cam_, fps, &err);
    if (err) throw Error(TakeError(err, info_.id + ": cannot set frame rate"));
  }
  double FrameRate() override {
    GError* err = nullptr;
    const double f = arv_camera_get_frame_rate(cam_, &err);
    if (err) {
      g_error_free(err);
      return 0;
    }
    return f;
  }
  void SetRegion(int x, int y, int w, int h) override {
    GError* err = nullptr;
    arv_camera_set_region(cam_, x, y, w, h, &err);
    if (err) throw Error(TakeError(err, info_.id + ": cannot set region of interest"));
  }
  void SetPixelFormat(const std::string& f) override {
    GError* err = nullptr;
    arv_camera_set_pixel_format_from_string(cam_, f.c_str(), &err);
    if (err) throw Error(TakeError(err, info_.id + ": cannot set pixel format " + f));
  }
  bool HasTrigger(TriggerMode m) override {
    if (m == TriggerMode::kFreeRun) return true;
    GError* err = nullptr;
    if (m == TriggerMode::kSoftware) {
      const bool ok = arv_camera_is_software_trigger_supported(cam_, &err);
      if (err) g_error_free(err);
      return ok;
    }
    guint n = 0;
    const char** src = arv_camera_dup_available_trigger_sources(cam_, &n, &err);
    if (err) g_error_free(err);
    bool line = false;
    for (guint i = 0; src && i < n; ++i)
      if (std::strncmp(src[i], "Line", 4) == 0) line = true;
    g_free(src);
    return line;
  }
  void SetTrigger(TriggerMode m, const std::string& line) override {
    GError* err = nullptr;
    if (m == TriggerMode::kFreeRun) {
      arv_camera_clear_triggers(cam_, &err);
    } else {
      // FrameStart trigger on the given source; Aravis picks the selector.
      arv_camera_set_trigger(cam_, m == TriggerMode::kSoftware ? "Software" : line.c_str(), &err);
      if (!err) LiftFrameRateLimit();
    }
    if (err) throw Error(TakeError(err, info_.id + ": cannot set the trigger"));
  }
  // Triggered, the trigger sets the rate. A frame-rate limit at the trigger rate makes
  // the camera refuse a trigger that comes a little early (software triggers jitter with
  // the host's scheduling, a sync box's with its clock). So the limit is switched off
  // where the camera can, and otherwise set to its highest value. A camera that refuses
  // either keeps its limit.
  void LiftFrameRateLimit() {
    GError* err = nullptr;
    if (arv_camera_is_feature_available(cam_, "AcquisitionFrameRateEnable", &err) && !err) {
      arv_camera_set_boolean(cam_, "AcquisitionFrameRateEnable", FALSE, &err);
    } else if (!err && arv_camera_is_feature_available(cam_, "AcquisitionFrameRate", &err) && !err) {
      // The feature itself: arv_camera_set_frame_rate would switch the trigger off.
      double lo = 0, hi = 0;
      arv_camera_get_float_bounds(cam_, "AcquisitionFrameRate", &lo, &hi, &err);
      if (!err && hi > 0) arv_camera_set_float(cam_, "AcquisitionFrameRate", hi, &err);
    }
    if (err) g_error_free(err);
  }
  void SoftwareTrigger() override {
    GError* err = nullptr;
    arv_camera_software_trigger(cam_, &err);
    if (err) g_error_free(err);  // a camera that stopped answering shows up as missing frames
  }

  void Start() override {
    if (stream_) return;
    GError* err = nullptr;
    arv_camera_set_acquisition_mode(cam_, ARV_ACQUISITION_MODE_CONTINUOUS, &err);
    if (err) g_clear_error(&err);  // some cameras lack the feature and are continuous anyway
    stream_ = arv_camera_create_stream(cam_, nullptr, nullptr, &err);
    if (!stream_) throw Error(TakeError(err, info_.id + ": cannot open the stream"));
    const guint payload = arv_camera_get_payload(cam_, &err);
    if (err) throw Error(TakeError(err, info_.id + ": cannot read the payload size"));
    // Enough buffers to ride out a short stall of the consumer; beyond that Aravis
    // counts underruns, which DriverDrops() reports.
    for (int i = 0; i < 32; ++i) arv_stream_push_buffer(stream_, arv_buffer_new(payload, nullptr));
    arv_camera_start_acquisition(cam_, &err);
    if (err) {
      g_clear_object(&stream_);
      throw Error(TakeError(err, info_.id + ": cannot start acquisition"));
    }
  }

  void Stop() override {
    if (!stream_) return;
    GError* err = nullptr;
    arv_camera_stop_acquisition(cam_, &err);
    if (err) g_error_free(err);
    guint64 done = 0, failures = 0, underruns = 0;
    arv_stream_get_statistics(stream_, &done, &failures, &underruns);
    final_drops_ = int64_t(failures + underruns);
    g_clear_object(&stream_);
  }

  GrabStatus Grab(Frame* f, int timeout_ms, std::string* error) override {
    if (!stream_) return GrabStatus::kEnd;
    ArvBuffer* b = arv_stream_timeout_pop_buffer(stream_, guint64(timeout_ms) * 1000);
    if (!b) return GrabStatus::kTimeout;
    const ArvBufferStatus st = arv_buffer_get_status(b);
    GrabStatus rc = GrabStatus::kFrame;
    if (st != ARV_BUFFER_STATUS_SUCCESS) {
      if (error) *error = std::string("incomplete frame: ") + StatusName(st);
      f->frame_id = Unwrap(arv_buffer_get_frame_id(b));
      rc = GrabStatus::kError;
    } else {
      size_t size = 0;
      const auto* data = static_cast<const uint8_t*>(arv_buffer_get_image_data(b, &size));
      try {
        ConvertGenicamBuffer(data, size, arv_buffer_get_image_width(b),
                             arv_buffer_get_image_height(b), arv_buffer_get_image_pixel_format(b),
                             &f->image);  // into the recorder's recycled buffer
        f->frame_id = Unwrap(arv_buffer_get_frame_id(b));
        f->device_time_ns = arv_buffer_get_timestamp(b);
        f->host_time_ns = arv_buffer_get_system_timestamp(b);
        if (f->host_time_ns == 0) f->host_time_ns = HostNowNs();
      } catch (const Error& e) {
        if (error) *error = e.what();
        rc = GrabStatus::kError;
      }
    }
    arv_stream_push_buffer(stream_, b);
    return rc;
  }

  int64_t DriverDrops() override {
    if (!stream_) return final_drops_;
    guint64 done = 0, failures = 0, underruns = 0;
    arv_stream_get_statistics(stream_, &done, &failures, &underruns);
    return int64_t(failures + underruns);
  }

 private:
  void Walk(ArvGc* gc, const char* name, std::vector<Feature>* out, int depth) {
    ArvGcNode* node = arv_gc_get_node(gc, name);
    if (!node || depth > 16) return;
    if (ARV_IS_GC_CATEGORY(node)) {
      for (const GSList* l = arv_gc_category_get_features(ARV_GC_CATEGORY(node)); l; l = l->next)
        Walk(gc, static_cast<const char*>(l->data), out, depth + 1);
      return;
    }
    if (!ARV_IS_GC_FEATURE_NODE(node)) return;
    ArvGcFeatureNode* fn = ARV_GC_FEATURE_NODE(node);
    GError* err = nullptr;
    const bool ok = arv_gc_feature_node_is_implemented(fn, &err) &&
                    arv_gc_feature_node_is_available(fn, &err);
    if (err) g_clear_error(&err);
    if (!ok) return;
    Feature f;
    f.name = name;
    if (ARV_IS_GC_COMMAND(node)) f.type = "command";
    else if (ARV_IS_GC_ENUMERATION(node)) f.type = "enum";
    else if (ARV_IS_GC_BOOLEAN(node)) f.type = "bool";
    else if (ARV_IS_GC_FLOAT(node)) f.type = "float";
    else if (ARV_IS_GC_INTEGER(node)) f.type = "integer";
    else if (ARV_IS_GC_STRING(node)) f.type = "string";
    else f.type = "other";
    if (f.type != "command") {
      f.value = Str(arv_gc_feature_node_get_value_as_string(fn, &err));
      if (err) g_clear_error(&err);
    }
    const ArvGcAccessMode am = arv_gc_feature_node_get_actual_access_mode(fn);
    f.writable = am == ARV_GC_ACCESS_MODE_RW || am == ARV_GC_ACCESS_MODE_WO;
    out->push_back(std::move(f));
  }

  // GigE Vision block ids are 16 bits and skip 0 when they wrap (65535 -> 1): make them
  // a running 64-bit count so that gaps and order stay meaningful in long recordings.
  int64_t Unwrap(guint64 raw) {
    if (!have_raw_ || raw > 0xffff || last_raw_ > 0xffff) {
      have_raw_ = true;
      last_raw_ = raw;
      return int64_t(raw) + wrap_offset_;
    }
    if (raw < last_raw_ && last_raw_ - raw > 0x8000) wrap_offset_ += 0xffff;
    last_raw_ = raw;
    return int64_t(raw) + wrap_offset_;
  }
  bool have_raw_ = false;
  guint64 last_raw_ = 0;
  int64_t wrap_offset_ = 0;

  ArvCamera* cam_ = nullptr;
  ArvStream* stream_ = nullptr;
  CameraInfo info_;
  int64_t final_drops_ = 0;
};

}  // namespace

void ConvertGenicamBuffer(const uint8_t* data, size_t size, int width, int height, uint32_t pfnc,
                          Image* out) {
  if (!data || width <= 0 || height <= 0) throw Error("empty image buffer");
  const size_t px = size_t(width) * height;
  int bits = 0;
  if (pfnc == ARV_PIXEL_FORMAT_MONO_8) {
    if (size < px) throw Error("Mono8 buffer shorter than its image");
    bits = 8;
  } else if (pfnc == ARV_PIXEL_FORMAT_MONO_10 || pfnc == ARV_PIXEL_FORMAT_MONO_12 ||
             pfnc == ARV_PIXEL_FORMAT_MONO_14 || pfnc == ARV_PIXEL_FORMAT_MONO_16) {
    if (size < 2 * px) throw Error("16-bit buffer shorter than its image");
    bits = 16;  // little-endian on the wire and here
  } else {
    char hex[16];
    std::snprintf(hex, sizeof(hex), "0x%08x", pfnc);
    throw Error(std::string("pixel format ") + hex +
                " is not recorded (use Mono8 or Mono16: --pixel-format)");
  }
  out->width = width;
  out->height = height;
  out->bits = bits;
  out->data.resize(px * size_t(bits / 8));  // keeps the buffer when the size is unchanged
  std::memcpy(out->data.data(), data, out->data.size());
}

Image ConvertGenicamBuffer(const uint8_t* data, size_t size, int width, int height,
                           uint32_t pfnc) {
  Image img;
  ConvertGenicamBuffer(data, size, width, height, pfnc, &img);
  return img;
}

std::vector<CameraInfo> ListAravisCameras(std::vector<std::string>* notes) {
  std::lock_guard<std::mutex> lock(AravisMutex());
  std::vector<CameraInfo> out;
  arv_update_device_list();
  const unsigned n = arv_get_n_devices();
  for (unsigned i = 0; i < n; ++i) {
    CameraInfo c;
    c.interface = "aravis";
    c.id = "aravis:" + Str(arv_get_device_id(i));
    c.serial = Str(arv_get_device_serial_nbr(i));
    c.vendor = Str(arv_get_device_vendor(i));
    c.model = Str(arv_get_device_model(i));
    c.address = Str(arv_get_device_address(i));
    c.protocol = Str(arv_get_device_protocol(i));
    // Aravis' own simulated camera (interface "Fake") is not a device anyone records.
    if (c.protocol == "Fake") continue;
    out.push_back(c);
  }
  return out;
}

std::unique_ptr<CameraSource> OpenAravisCamera(const std::string& device_id) {
  std::lock_guard<std::mutex> lock(AravisMutex());
  GError* err = nullptr;
  ArvCamera* cam = arv_camera_new(device_id.c_str(), &err);
  if (!cam) throw Error(TakeError(err, "aravis:" + device_id + ": cannot open camera"));
  CameraInfo info;
  info.interface = "aravis";
  info.id = "aravis:" + device_id;
  info.serial = Str(arv_camera_get_device_serial_number(cam, &err));
  if (err) g_clear_error(&err);
  info.vendor = Str(arv_camera_get_vendor_name(cam, &err));
  if (err) g_clear_error(&err);
  info.model = Str(arv_camera_get_model_name(cam, &err));
  if (err) g_clear_error(&err);
  info.protocol = arv_camera_is_gv_device(cam) ? "GigEVision"
                  : arv_camera_is_uv_device(cam) ? "USB3Vision" : "other";
  return std::make_unique<AravisSource>(cam, info);
}

}  // namespace mocap::capture
