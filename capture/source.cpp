// Camera discovery across backends and opening by id.
#include "capture/source.h"

#include <time.h>

#include <algorithm>

#include "capture/aravis_source.h"
#include "capture/replay_source.h"
#include "capture/synth_source.h"
#include "capture/v4l2_source.h"
#include "core/error.h"

namespace mocap::capture {

SharedTimeBase::Start SharedTimeBase::Join() {
  std::lock_guard<std::mutex> lock(mu_);
  if (running_++ == 0) start_ = {std::chrono::steady_clock::now(), HostNowNs()};
  return start_;
}

void SharedTimeBase::Leave() {
  std::lock_guard<std::mutex> lock(mu_);
  --running_;
}

uint64_t HostNowNs() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return uint64_t(ts.tv_sec) * 1000000000ull + uint64_t(ts.tv_nsec);
}

std::vector<CameraInfo> ListCameras(const ListOptions& opt, std::vector<std::string>* notes) {
  std::vector<CameraInfo> out;
  if (opt.aravis) {
    auto a = ListAravisCameras(notes);
    out.insert(out.end(), a.begin(), a.end());
  }
  if (opt.v4l2) {
    auto v = ListV4l2Cameras(notes);
    out.insert(out.end(), v.begin(), v.end());
  }
  if (opt.synthetic) {
    const Rig rig = SynthRig(opt.synth_rig);
    for (int i = 0; i < rig.size(); ++i) {
      CameraInfo c;
      c.interface = "synthetic";
      c.id = "synth:" + std::to_string(i);
      c.serial = "SYNTH-" + std::to_string(i);
      c.vendor = "mocap";
      c.model = "synthetic " + opt.synth_rig + " " + rig.cameras[size_t(i)].name;
      c.address = opt.synth_rig;
      c.protocol = "synthetic";
      out.push_back(c);
    }
  }
  return out;
}

std::unique_ptr<CameraSource> OpenCamera(const std::string& id, const OpenOptions& opt) {
  auto starts = [&](const char* p) { return id.rfind(p, 0) == 0; };
  if (starts("aravis:")) return OpenAravisCamera(id.substr(7));
  if (starts("v4l2:")) return OpenV4l2Camera(id.substr(5));
  if (starts("synth:")) {
    SynthSourceOptions so;
    so.rig = opt.synth_rig;
    so.seed = opt.synth_seed;
    so.realtime = opt.synth_realtime;
    if (opt.synth_seconds > 0) so.seconds = opt.synth_seconds;
    try {
      size_t used = 0;
      so.camera = std::stoi(id.substr(6), &used);
      if (used != id.size() - 6) throw std::invalid_argument("trailing");
    } catch (const std::exception&) {
      throw UsageError(id + ": a synthetic camera id is synth:<index>");
    }
    return OpenSynthCamera(so);
  }
  if (starts("replay:")) {
    const std::string rest = id.substr(7);
    const size_t colon = rest.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size())
      throw UsageError(id + ": a replay id is replay:<session folder>:<camera name>");
    return OpenReplayCamera(rest.substr(0, colon), rest.substr(colon + 1), opt.replay_realtime);
  }
  if (starts("/dev/")) return OpenV4l2Camera(id);
  // A bare name: a serial number or Aravis device id of an attached camera.
  ListOptions lo;
  lo.synthetic = false;
  for (const CameraInfo& c : ListCameras(lo)) {
    if (c.serial == id || c.id == "aravis:" + id || c.address == id) return OpenCamera(c.id, opt);
  }
  throw Error(id + ": no such camera (`mocap capture list` shows the attached ones; ids look "
                   "like aravis:<device>, v4l2:/dev/video0, synth:0)");
}

}  // namespace mocap::capture
