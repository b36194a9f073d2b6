// One interface for every camera the suite records from: GigE Vision / USB3 Vision
// cameras through Aravis, V4L2 devices (webcams, USB cameras), the synthetic studio
// (data-synth rendered at the requested rate) and the replay of a recorded session.
// Camera ids say which: "aravis:<device id>", "v4l2:/dev/videoN", "synth:<index>",
// "replay:<session dir>:<camera name>".
#pragma once
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "capture/frame_store.h"
#include "core/image.h"

namespace mocap::capture {

// What `mocap capture list` shows about a camera.
struct CameraInfo {
  std::string interface;  // "aravis" | "v4l2" | "synthetic" | "replay"
  std::string id;         // full id, accepted by OpenCamera
  std::string serial;     // serial number ("" if the device has none)
  std::string vendor, model;
  std::string address;    // IP address, device node, session folder
  std::string protocol;   // "GigEVision" | "USB3Vision" | "V4L2" | ...
};

enum class TriggerMode {
  kFreeRun,   // the camera runs at its own frame rate
  kSoftware,  // one frame per SoftwareTrigger() call (all cameras triggered together)
  kHardware,  // one frame per pulse on `trigger_line` (a sync box)
};

// A camera feature as the device names it, with its current value.
struct Feature {
  std::string name;
  std::string type;   // "integer" | "float" | "enum" | "bool" | "string" | "command"
  std::string value;  // "" for commands
  bool writable = false;
};

// One frame as it arrives.
struct Frame {
  Image image;
  int64_t frame_id = 0;         // the camera's frame counter (gaps = frames it lost)
  uint64_t device_time_ns = 0;  // the camera's own timestamp
  uint64_t host_time_ns = 0;    // CLOCK_REALTIME when the host received it
  // CLOCK_REALTIME when the recorder took it from the source (0: not recorded). The same
  // as host_time_ns but for the driver's hand-over, except for a source on a virtual
  // clock (an unpaced synthetic camera or replay), whose host times are not the host's.
  uint64_t received_ns = 0;
};

enum class GrabStatus { kFrame, kTimeout, kEnd, kError };

class CameraSource {
 public:
  virtual ~CameraSource() = default;
  virtual CameraInfo info() const = 0;
  virtual std::vector<Feature> Features() = 0;
  // Settings; each throws Error when the camera refuses or does not have the feature.
  virtual void SetExposure(double microseconds) = 0;
  virtual void SetGain(double db) = 0;
  virtual void SetFrameRate(double fps) = 0;
  virtual double FrameRate() = 0;
  // Region of interest in sensor pixels.
  virtual void SetRegion(int x, int y, int width, int height) = 0;
  // "Mono8" or "Mono16" (GenICam names); sources convert what the device sends.
  virtual void SetPixelFormat(const std::string& format) = 0;
  virtual void SetTrigger(TriggerMode mode, const std::string& line = "Line1") = 0;
  // Whether the camera can be triggered (true for kFreeRun always).
  virtual bool HasTrigger(TriggerMode mode) = 0;
  virtual void SoftwareTrigger() = 0;
  virtual void Start() = 0;
  virtual void Stop() = 0;
  // Waits up to `timeout_ms` for the next frame. kEnd: the source has no more frames
  // (replay, finite synthetic source); kError: the frame was damaged on its way (an
  // incomplete GigE frame) and `error` says why.
  virtual GrabStatus Grab(Frame* frame, int timeout_ms, std::string* error = nullptr) = 0;
  // Frames the device or its driver reported lost (e.g. Aravis buffer underruns).
  virtual int64_t DriverDrops() { return 0; }
  // Whether frames come at the camera's own rate (every real camera). A source that
  // delivers each frame as soon as it is asked for (an unpaced synthetic camera) returns
  // false: the recorder then stops taking its frames once it is warm, so that waiting for
  // slower cameras does not carry it frames ahead of them.
  virtual bool Paced() const { return true; }
};

struct ListOptions {
  bool aravis = true;
  bool v4l2 = true;
  bool synthetic = true;      // list the synthetic studio's cameras too
  std::string synth_rig = "studio-8";
};

// Every reachable camera; a backend that fails to enumerate adds a note to `notes`.
std::vector<CameraInfo> ListCameras(const ListOptions& opt = {},
                                    std::vector<std::string>* notes = nullptr);

// Options that only some sources use.
struct OpenOptions {
  std::string synth_rig = "studio-8";  // data-synth rig spec for synth: cameras
  uint64_t synth_seed = 1;
  double synth_seconds = 0;   // length of the synthetic performance (0: 10 s, looped)
  bool synth_realtime = true; // pace synthetic frames at the frame rate
  bool replay_realtime = false;
};

// Opens a camera by id (see the top of this file). A bare name is matched against the
// listed cameras' ids and serial numbers. Throws Error with a clear message when the
// camera is not there.
std::unique_ptr<CameraSource> OpenCamera(const std::string& id, const OpenOptions& opt = {});

// CLOCK_REALTIME in nanoseconds: the host timestamp of every source.
uint64_t HostNowNs();

// One time base for the sources of a kind that run at once (genlocked synthetic cameras,
// replays), set when the first of them joins, as a sync box starts with the first camera
// armed: frame k of every one of them has the same timestamp.
class SharedTimeBase {
 public:
  struct Start {
    std::chrono::steady_clock::time_point steady;
    uint64_t host_ns = 0;
  };
  Start Join();  // a source starting
  void Leave();  // a source that joined, stopping

 private:
  std::mutex mu_;
  int running_ = 0;
  Start start_;
};

}  // namespace mocap::capture
