// The V4L2 camera source: libv4l2 for open/ioctl/mmap (it adds format emulation on
// devices that need it), memory-mapped streaming buffers, frames converted to grayscale.
#include "capture/v4l2_source.h"

#include <fcntl.h>
#include <libv4l2.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"

namespace mocap::capture {

namespace fs = std::filesystem;

std::string FourccName(uint32_t f) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) s[size_t(i)] = char((f >> (8 * i)) & 0xff);
  return s;
}

Image ConvertV4l2Buffer(const uint8_t* data, size_t size, int w, int h, uint32_t fourcc,
                        int bpl) {
  if (!data || w <= 0 || h <= 0) throw Error("V4L2: empty buffer");
  auto need = [&](size_t n) {
    if (size < n)
      throw Error("V4L2: " + FourccName(fourcc) + " buffer of " + std::to_string(size) +
                  " bytes is shorter than a " + std::to_string(w) + "x" + std::to_string(h) +
                  " frame (" + std::to_string(n) + ")");
  };
  switch (fourcc) {
    case V4L2_PIX_FMT_GREY:
    case V4L2_PIX_FMT_NV12:
    case V4L2_PIX_FMT_NV21:
    case V4L2_PIX_FMT_YUV420:
    case V4L2_PIX_FMT_YVU420: {
      // Planar and semi-planar YUV start with the full-resolution luma plane.
      const size_t stride = bpl > 0 ? size_t(bpl) : size_t(w);
      need(stride * (h - 1) + w);
      Image img(w, h, 8);
      for (int y = 0; y < h; ++y) std::memcpy(img.row8(y), data + stride * y, size_t(w));
      return img;
    }
    case V4L2_PIX_FMT_Y16:
    case V4L2_PIX_FMT_Y10:
    case V4L2_PIX_FMT_Y12: {
      const size_t stride = bpl > 0 ? size_t(bpl) : size_t(2 * w);
      need(stride * (h - 1) + 2 * size_t(w));
      Image img(w, h, 16);
      for (int y = 0; y < h; ++y) {
        const uint8_t* s = data + stride * y;
        uint16_t* d = img.row16(y);
        for (int x = 0; x < w; ++x) d[x] = uint16_t(s[2 * x] | (s[2 * x + 1] << 8));
      }
      return img;
    }
    case V4L2_PIX_FMT_YUYV:
    case V4L2_PIX_FMT_YVYU:
    case V4L2_PIX_FMT_UYVY: {
      const size_t stride = bpl > 0 ? size_t(bpl) : size_t(2 * w);
      need(stride * (h - 1) + 2 * size_t(w));
      const int off = fourcc == V4L2_PIX_FMT_UYVY ? 1 : 0;  // where Y sits in each pair
      Image img(w, h, 8);
      for (int y = 0; y < h; ++y) {
        const uint8_t* s = data + stride * y + off;
        uint8_t* d = img.row8(y);
        for (int x = 0; x < w; ++x) d[x] = s[2 * x];
      }
      return img;
    }
    case V4L2_PIX_FMT_RGB24:
    case V4L2_PIX_FMT_BGR24: {
      const size_t stride = bpl > 0 ? size_t(bpl) : size_t(3 * w);
      need(stride * (h - 1) + 3 * size_t(w));
      const bool rgb = fourcc == V4L2_PIX_FMT_RGB24;
      Image img(w, h, 8);
      for (int y = 0; y < h; ++y) {
        const uint8_t* s = data + stride * y;
        uint8_t* d = img.row8(y);
        for (int x = 0; x < w; ++x) {
          const int r = s[3 * x + (rgb ? 0 : 2)], g = s[3 * x + 1], b = s[3 * x + (rgb ? 2 : 0)];
          d[x] = uint8_t((77 * r + 150 * g + 29 * b + 128) >> 8);  // BT.601 luma, rounded
        }
      }
      return img;
    }
    case V4L2_PIX_FMT_MJPEG:
    case V4L2_PIX_FMT_JPEG: {
      const cv::Mat buf(1, int(size), CV_8U, const_cast<uint8_t*>(data));
      const cv::Mat m = cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
      if (m.empty() || m.cols != w || m.rows != h)
        throw Error("V4L2: MJPEG frame does not decode to " + std::to_string(w) + "x" +
                    std::to_string(h));
      Image img(w, h, 8);
      for (int y = 0; y < h; ++y) std::memcpy(img.row8(y), m.ptr(y), size_t(w));
      return img;
    }
    default:
      throw Error("V4L2: pixel format " + FourccName(fourcc) + " is not supported");
  }
}

namespace {

int Xioctl(int fd, unsigned long req, void* arg) {
  int r;
  do r = v4l2_ioctl(fd, req, arg);
  while (r == -1 && errno == EINTR);
  return r;
}

std::string Err(const std::string& what) { return what + ": " + std::strerror(errno); }

// Formats in the order we ask for them: raw grayscale first, then what webcams offer.
constexpr uint32_t kPreferred[] = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y16,   V4L2_PIX_FMT_Y12,
                                   V4L2_PIX_FMT_Y10,  V4L2_PIX_FMT_YUYV,  V4L2_PIX_FMT_UYVY,
                                   V4L2_PIX_FMT_NV12, V4L2_PIX_FMT_YUV420, V4L2_PIX_FMT_MJPEG,
                                   V4L2_PIX_FMT_RGB24, V4L2_PIX_FMT_BGR24};

bool IsCaptureDevice(const v4l2_capability& cap) {
  const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps
                                                                   : cap.capabilities;
  return (caps & V4L2_CAP_VIDEO_CAPTURE) && (caps & V4L2_CAP_STREAMING);
}

class V4l2Source : public CameraSource {
 public:
  V4l2Source(int fd, CameraInfo info) : fd_(fd), info_(std::move(info)) { ChooseFormat(0, 0); }
  ~V4l2Source() override {
    Stop();
    v4l2_close(fd_);
  }
  CameraInfo info() const override { return info_; }

  std::vector<Feature> Features() override {
    std::vector<Feature> out;
    out.push_back({"PixelFormat", "enum", FourccName(fourcc_), true});
    out.push_back({"Width", "integer", std::to_string(width_), true});
    out.push_back({"Height", "integer", std::to_string(height_), true});
    v4l2_queryctrl q{};
    q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
    while (Xioctl(fd_, VIDIOC_QUERYCTRL, &q) == 0) {
      if (!(q.flags & V4L2_CTRL_FLAG_DISABLED) && q.type != V4L2_CTRL_TYPE_CTRL_CLASS) {
        v4l2_control c{};
        c.id = q.id;
        Feature f;
        f.name = reinterpret_cast<const char*>(q.name);
        f.type = q.type == V4L2_CTRL_TYPE_BOOLEAN ? "bool"
                 : q.type == V4L2_CTRL_TYPE_MENU  ? "enum"
                 : q.type == V4L2_CTRL_TYPE_BUTTON ? "command" : "integer";
        if (f.type != "command" && Xioctl(fd_, VIDIOC_G_CTRL, &c) == 0)
          f.value = std::to_string(c.value);
        f.writable = !(q.flags & (V4L2_CTRL_FLAG_READ_ONLY | V4L2_CTRL_FLAG_GRABBED));
        out.push_back(f);
      }
      q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
    }
    return out;
  }

  void SetControl(uint32_t id, int value, const char* what) {
    v4l2_control c{};
    c.id = id;
    c.value = value;
    if (Xioctl(fd_, VIDIOC_S_CTRL, &c) != 0) throw Error(Err(info_.id + ": cannot set " + what));
  }
  // V4L2 exposure is in units of 100 us.
  void SetExposure(double us) override {
    SetControl(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, "manual exposure");
    SetControl(V4L2_CID_EXPOSURE_ABSOLUTE, std::max(1, int(us / 100.0 + 0.5)), "exposure");
  }
  // V4L2 gain is in device units, not dB: the value is passed through.
  void SetGain(double g) override { SetControl(V4L2_CID_GAIN, int(g + 0.5), "gain"); }
  void SetFrameRate(double fps) override {
    v4l2_streamparm p{};
    p.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    p.parm.capture.timeperframe.numerator = 1000;
    p.parm.capture.timeperframe.denominator = uint32_t(fps * 1000 + 0.5);
    if (Xioctl(fd_, VIDIOC_S_PARM, &p) != 0) throw Error(Err(info_.id + ": cannot set frame rate"));
  }
  double FrameRate() override {
    v4l2_streamparm p{};
    p.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(fd_, VIDIOC_G_PARM, &p) != 0 || p.parm.capture.timeperframe.numerator == 0) return 0;
    return double(p.parm.capture.timeperframe.denominator) / p.parm.capture.timeperframe.numerator;
  }
  void SetRegion(int x, int y, int w, int h) override {
    if (x != 0 || y != 0) {
      v4l2_selection s{};
      s.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      s.target = V4L2_SEL_TGT_CROP;
      s.r = {x, y, uint32_t(w), uint32_t(h)};
      if (Xioctl(fd_, VIDIOC_S_SELECTION, &s) != 0)
        throw Error(Err(info_.id + ": cannot crop to the region of interest"));
    }
    ChooseFormat(w, h);
  }
  void SetPixelFormat(const std::string& f) override {
    want16_ = f == "Mono16";
    if (f != "Mono8" && f != "Mono16") throw Error(info_.id + ": pixel format must be Mono8 or Mono16");
    ChooseFormat(width_, height_);
  }
  bool HasTrigger(TriggerMode m) override { return m == TriggerMode::kFreeRun; }
  void SetTrigger(TriggerMode m, const std::string&) override {
    if (m != TriggerMode::kFreeRun)
      throw Error(info_.id + ": V4L2 devices have no trigger input; record free-running");
  }
  void SoftwareTrigger() override {}

  void Start() override {
    if (streaming_) return;
    released_ = false;
    v4l2_requestbuffers rb{};
    rb.count = 8;
    rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    rb.memory = V4L2_MEMORY_MMAP;
    if (Xioctl(fd_, VIDIOC_REQBUFS, &rb) != 0 || rb.count < 2)
      throw Error(Err(info_.id + ": cannot get streaming buffers"));
    for (uint32_t i = 0; i < rb.count; ++i) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      if (Xioctl(fd_, VIDIOC_QUERYBUF, &b) != 0) throw Error(Err(info_.id + ": QUERYBUF"));
      void* p = v4l2_mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
      if (p == MAP_FAILED) throw Error(Err(info_.id + ": cannot map buffer"));
      maps_.push_back({p, b.length});
      if (Xioctl(fd_, VIDIOC_QBUF, &b) != 0) throw Error(Err(info_.id + ": QBUF"));
    }
    v4l2_buf_type t = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(fd_, VIDIOC_STREAMON, &t) != 0) throw Error(Err(info_.id + ": cannot start streaming"));
    streaming_ = true;
  }
  void Stop() override {
    if (streaming_) {
      v4l2_buf_type t = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      Xioctl(fd_, VIDIOC_STREAMOFF, &t);
      streaming_ = false;
    }
    for (auto& m : maps_) v4l2_munmap(m.first, m.second);
    maps_.clear();
    if (!released_) {
      v4l2_requestbuffers rb{};
      rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      rb.memory = V4L2_MEMORY_MMAP;
      Xioctl(fd_, VIDIOC_REQBUFS, &rb);  // count 0 frees the driver's buffers
      released_ = true;
    }
  }

  GrabStatus Grab(Frame* f, int timeout_ms, std::string* error) override {
    if (!streaming_) return GrabStatus::kEnd;
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, timeout_ms);
    if (r == 0) return GrabStatus::kTimeout;
    if (r < 0) {
      if (error) *error = Err("poll");
      return errno == EINTR ? GrabStatus::kTimeout : GrabStatus::kError;
    }
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (Xioctl(fd_, VIDIOC_DQBUF, &b) != 0) {
      if (errno == EAGAIN) return GrabStatus::kTimeout;
      if (error) *error = Err(info_.id + ": DQBUF");
      return errno == ENODEV ? GrabStatus::kEnd : GrabStatus::kError;  // unplugged
    }
    GrabStatus rc = GrabStatus::kFrame;
    try {
      if (b.flags & V4L2_BUF_FLAG_ERROR) throw Error("driver marked the frame damaged");
      f->image = ConvertV4l2Buffer(static_cast<const uint8_t*>(maps_[b.index].first), b.bytesused,
                                   width_, height_, fourcc_, bpl_);
      f->frame_id = b.sequence;
      f->device_time_ns = uint64_t(b.timestamp.tv_sec) * 1000000000ull +
                          uint64_t(b.timestamp.tv_usec) * 1000ull;
      f->host_time_ns = HostNowNs();
    } catch (const Error& e) {
      if (error) *error = e.what();
      rc = GrabStatus::kError;
    }
    Xioctl(fd_, VIDIOC_QBUF, &b);
    return rc;
  }

 private:
  // Picks the first preferred format the device (or libv4l2's emulation) takes.
  void ChooseFormat(int w, int h) {
    v4l2_format cur{};
    cur.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(fd_, VIDIOC_G_FMT, &cur) != 0) throw Error(Err(info_.id + ": cannot read format"));
    if (w <= 0) w = int(cur.fmt.pix.width);
    if (h <= 0) h = int(cur.fmt.pix.height);
    for (uint32_t want : kPreferred) {
      if (!want16_ && (want == V4L2_PIX_FMT_Y16 || want == V4L2_PIX_FMT_Y12 || want == V4L2_PIX_FMT_Y10))
        continue;
      v4l2_format f{};
      f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      f.fmt.pix.width = uint32_t(w);
      f.fmt.pix.height = uint32_t(h);
      f.fmt.pix.pixelformat = want;
      f.fmt.pix.field = V4L2_FIELD_NONE;
      if (Xioctl(fd_, VIDIOC_S_FMT, &f) == 0 && f.fmt.pix.pixelformat == want) {
        width_ = int(f.fmt.pix.width);
        height_ = int(f.fmt.pix.height);
        fourcc_ = want;
        bpl_ = int(f.fmt.pix.bytesperline);
        return;
      }
    }
    throw Error(info_.id + ": the device offers no pixel format the suite can convert");
  }

  int fd_;
  CameraInfo info_;
  int width_ = 0, height_ = 0, bpl_ = 0;
  uint32_t fourcc_ = 0;
  bool want16_ = false;
  bool streaming_ = false;
  bool released_ = true;
  std::vector<std::pair<void*, size_t>> maps_;

};

}  // namespace

std::vector<CameraInfo> ListV4l2Cameras(std::vector<std::string>* notes) {
  std::vector<CameraInfo> out;
  std::error_code ec;
  if (!fs::is_directory("/dev", ec)) return out;
  std::vector<std::string> nodes;
  for (const auto& e : fs::directory_iterator("/dev", ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("video", 0) == 0) nodes.push_back(e.path().string());
  }
  std::sort(nodes.begin(), nodes.end());
  for (const std::string& node : nodes) {
    const int fd = ::open(node.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
      if (notes) notes->push_back(Err(node));
      continue;
    }
    v4l2_capability cap{};
    if (::ioctl(fd, VIDIOC_QUERYCAP, &cap) == 0 && IsCaptureDevice(cap)) {
      CameraInfo c;
      c.interface = "v4l2";
      c.id = "v4l2:" + node;
      c.address = node;
      c.protocol = "V4L2";
      c.vendor = reinterpret_cast<const char*>(cap.driver);
      c.model = reinterpret_cast<const char*>(cap.card);
      c.serial = reinterpret_cast<const char*>(cap.bus_info);  // V4L2 has no serial; bus path
      out.push_back(c);
    }
    ::close(fd);
  }
  return out;
}

std::unique_ptr<CameraSource> OpenV4l2Camera(const std::string& device) {
  const std::string id = "v4l2:" + device;
  if (!fs::exists(device))
    throw Error(id + ": no such V4L2 device (is the camera plugged in? `mocap capture list` "
                     "shows what is attached)");
  const int fd = v4l2_open(device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    if (errno == EACCES) throw Error(Err(id) + " (add yourself to the 'video' group)");
    throw Error(Err(id + ": cannot open"));
  }
  v4l2_capability cap{};
  if (Xioctl(fd, VIDIOC_QUERYCAP, &cap) != 0) {
    const std::string m = Err(id + ": not a V4L2 device");
    v4l2_close(fd);
    throw Error(m);
  }
  if (!IsCaptureDevice(cap)) {
    v4l2_close(fd);
    throw Error(id + ": not a video capture device with streaming I/O");
  }
  CameraInfo c;
  c.interface = "v4l2";
  c.id = id;
  c.address = device;
  c.protocol = "V4L2";
  c.vendor = reinterpret_cast<const char*>(cap.driver);
  c.model = reinterpret_cast<const char*>(cap.card);
  c.serial = reinterpret_cast<const char*>(cap.bus_info);
  try {
    auto src = std::make_unique<V4l2Source>(fd, c);
    return src;
  } catch (...) {
    v4l2_close(fd);
    throw;
  }
}

}  // namespace mocap::capture
