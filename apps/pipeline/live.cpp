// The live pipeline: detection on the recorder's live threads, gathering by frame
// index, and one reconstruction thread (correspond + triangulate, online labelling,
// OSC streaming).
#include "apps/pipeline/live.h"

#include <lo/lo.h>
#include <time.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "reconstruct/reconstruct.h"

namespace mocap {

namespace {

constexpr uint32_t kNtpUnixOffset = 2208988800u;  // seconds from 1900 (NTP) to 1970 (Unix)

double ThreadCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

lo_timetag TimeTag(uint64_t unix_ns) {
  lo_timetag t;
  t.sec = uint32_t(unix_ns / 1000000000u) + kNtpUnixOffset;
  t.frac = uint32_t(((unix_ns % 1000000000u) << 32) / 1000000000u);
  return t;
}

}  // namespace

bool LiveOptions::IsValid(std::string* error) const {
  if (!detect.IsValid(error) || !correspond.IsValid(error) || !track.IsValid(error) ||
      !label.IsValid(error))
    return false;
  if (reorder_frames < 1 || reorder_frames > 10000) {
    if (error) *error = "reorder window must be 1..10000 frames";
    return false;
  }
  if (!osc.empty()) {
    const size_t colon = osc.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == osc.size() ||
        osc.find_first_not_of("0123456789", colon + 1) != std::string::npos) {
      if (error) *error = "OSC target must be HOST:PORT, got '" + osc + "'";
      return false;
    }
  }
  return true;
}

nlohmann::json LiveSummary::ToJson() const {
  return nlohmann::json{{"frames_detected", frames_detected},
                        {"frames_reconstructed", frames_reconstructed},
                        {"frames_incomplete", frames_incomplete},
                        {"frames_late", frames_late},
                        {"points", points},
                        {"labelled_samples", labelled},
                        {"osc_bundles", osc_bundles},
                        {"osc_errors", osc_errors},
                        {"detect_cpu_seconds", detect_seconds},
                        {"reconstruct_seconds", reconstruct_seconds},
                        {"latency_ms_median", latency_ms_median},
                        {"latency_ms_max", latency_ms_max},
                        {"tpose_frame", start.tpose_frame},
                        {"tpose_fit_rms_m", start.tpose_fit_rms},
                        {"labelled_at_start", start.labelled_tracks}};
}

LivePipeline::LivePipeline(const Rig& rig, double fps, const MarkerSet& ms, const Skeleton& skel,
                           const LiveOptions& opt)
    : rig_(rig),
      fps_(fps),
      ms_(ms),
      opt_(opt),
      ncam_(rig.size()),
      labeller_(ms, skel, fps, opt.track, opt.label),
      matcher_(rig, opt.correspond),
      tracker_(opt.track) {
  std::string why;
  if (!opt_.IsValid(&why)) throw UsageError("live: " + why);
  if (ncam_ == 0) throw Error("live: the rig has no cameras");
  if (!opt_.osc.empty()) {
    const size_t colon = opt_.osc.rfind(':');
    const std::string host = opt_.osc.substr(0, colon), port = opt_.osc.substr(colon + 1);
    lo_address a = lo_address_new(host.c_str(), port.c_str());
    if (!a) throw Error("live: cannot use OSC target " + opt_.osc);
    osc_ = a;
  }
  thread_ = std::thread([this] { ReconstructLoop(); });
}

LivePipeline::~LivePipeline() {
  Finish();
  if (osc_) lo_address_free(static_cast<lo_address>(osc_));
}

std::function<void(int, int64_t, const capture::Frame&)> LivePipeline::Callback() {
  return [this](int camera, int64_t frame, const capture::Frame& f) { OnFrame(camera, frame, f); };
}

void LivePipeline::OnFrame(int camera, int64_t frame, const capture::Frame& f) {
  if (camera < 0 || camera >= ncam_) throw Error("live: camera " + std::to_string(camera) + " is not in the rig");
  const Camera& cam = rig_.cameras[size_t(camera)];
  if (f.image.width != cam.intrinsics.width || f.image.height != cam.intrinsics.height)
    throw Error("live: camera " + cam.name + " delivers " + std::to_string(f.image.width) + "x" +
                std::to_string(f.image.height) + " frames but the rig says " +
                std::to_string(cam.intrinsics.width) + "x" + std::to_string(cam.intrinsics.height));
  const double t0 = ThreadCpuSeconds();
  std::vector<Centroid> c = DetectMarkers(f.image, opt_.detect);
  detect_ns_ += int64_t((ThreadCpuSeconds() - t0) * 1e9);
  bool notify = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++sum_.frames_detected;
    if (int64_t(det_.size()) <= frame) det_.resize(size_t(frame) + 1);
    auto& slot = det_[size_t(frame)];
    if (slot.empty()) slot.resize(size_t(ncam_));
    slot[size_t(camera)] = c;
    if (frame < next_ || stopped_) {
      ++sum_.frames_late;
      return;
    }
    Pending& p = pending_[frame];
    if (p.have.empty()) {
      p.have.assign(size_t(ncam_), 0);
      p.centroids.resize(size_t(ncam_));
    }
    if (p.have[size_t(camera)]) return;  // the recorder never sends one twice
    p.have[size_t(camera)] = 1;
    p.centroids[size_t(camera)] = std::move(c);
    ++p.count;
    p.host_time_ns = std::max(p.host_time_ns, f.host_time_ns);
    p.received_ns = std::max(p.received_ns, f.received_ns ? f.received_ns : f.host_time_ns);
    max_seen_ = std::max(max_seen_, frame);
    // Hand over, in frame order, every index that is complete or given up on.
    while (!pending_.empty()) {
      auto it = pending_.begin();
      if (it->second.count < ncam_ && max_seen_ < it->first + opt_.reorder_frames) break;
      next_ = it->first + 1;
      ready_.emplace_back(it->first, std::move(it->second));
      pending_.erase(it);
      notify = true;
    }
  }
  if (notify) cv_.notify_one();
}

void LivePipeline::ReconstructLoop() {
  std::vector<std::pair<int64_t, Pending>> work;
  while (true) {
    bool last = false;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return !ready_.empty() || finishing_; });
      if (finishing_) {
        // Whatever is still waiting for a camera is reconstructed as it is.
        for (auto& [k, p] : pending_) ready_.emplace_back(k, std::move(p));
        pending_.clear();
        stopped_ = true;
        last = true;
      }
      work.swap(ready_);
    }
    for (auto& [k, p] : work) Process(k, std::move(p));
    work.clear();
    if (last) break;
  }
  std::vector<LabelledFrame> out;
  labeller_.Finish(&out);
  for (const LabelledFrame& lf : out) {
    const auto h = host_times_.find(lf.frame);
    Send(lf, h == host_times_.end() ? Times{} : h->second);
    if (h != host_times_.end()) host_times_.erase(h);
  }
  std::lock_guard<std::mutex> lock(mu_);
  sum_.start = labeller_.start_summary();
}

void LivePipeline::Process(int64_t frame, Pending&& p) {
  const double t0 = ThreadCpuSeconds();
  // Runs of kMatchRunFrames frame indices, each with a tracker of its own, as the offline
  // reconstruction matches them (the tracker's memory stays bounded, too).
  const int64_t run = frame / kMatchRunFrames;
  if (run != run_) {
    tracker_ = PointTracker(opt_.track);
    run_ = run;
  }
  predictions_.clear();
  if (opt_.correspond.seed) tracker_.Predict(int(frame), &predictions_);
  std::vector<Point3D> pts;
  matcher_.Match(p.centroids, predictions_, &pts);
  tracker_.Add(int(frame), pts);
  host_times_[frame] = Times{p.host_time_ns, p.received_ns};
  std::vector<LabelledFrame> out;
  labeller_.Add(int(frame), pts, &out);
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++sum_.frames_reconstructed;
    sum_.frames_incomplete += p.count < ncam_;
    sum_.points += int64_t(pts.size());
    sum_.reconstruct_seconds += ThreadCpuSeconds() - t0;
  }
  for (const LabelledFrame& lf : out) {
    const auto h = host_times_.find(lf.frame);
    Send(lf, h == host_times_.end() ? Times{} : h->second);
    if (h != host_times_.end()) host_times_.erase(h);
  }
}

void LivePipeline::Send(const LabelledFrame& lf, Times times) {
  const uint64_t host_time_ns = times.host_time_ns;
  const int nl = lf.num_labelled();
  if (osc_) {
    lo_address a = static_cast<lo_address>(osc_);
    const int64_t every = std::max<int64_t>(1, std::llround(fps_));
    int rc = 0;
    if (sum_.osc_bundles % every == 0) {
      // The labels, once a second, so that a receiver that joins late learns them.
      lo_message m = lo_message_new();
      for (const MarkerDef& d : ms_.markers) lo_message_add_string(m, d.name.c_str());
      rc |= lo_send_message(a, "/mocap/labels", m);
      lo_message_free(m);
    }
    lo_bundle b = lo_bundle_new(host_time_ns ? TimeTag(host_time_ns) : LO_TT_IMMEDIATE);
    lo_message fm = lo_message_new();
    lo_message_add_int32(fm, lf.frame);
    lo_message_add_int64(fm, int64_t(host_time_ns));
    lo_message_add_int32(fm, nl);
    lo_message_add_int32(fm, int(lf.unlabelled.size()));
    lo_bundle_add_message(b, "/mocap/frame", fm);
    for (size_t l = 0; l < lf.labelled.size(); ++l) {
      const Eigen::Vector3d& p = lf.labelled[l];
      if (std::isnan(p.x())) continue;
      lo_message m = lo_message_new();
      lo_message_add_string(m, ms_.markers[l].name.c_str());
      lo_message_add_int32(m, int(l));
      lo_message_add_float(m, float(p.x()));
      lo_message_add_float(m, float(p.y()));
      lo_message_add_float(m, float(p.z()));
      lo_bundle_add_message(b, "/mocap/marker", m);
    }
    for (size_t k = 0; k < lf.unlabelled.size(); ++k) {
      const Eigen::Vector3d& p = lf.unlabelled[k];
      lo_message m = lo_message_new();
      lo_message_add_int32(m, int(k));
      lo_message_add_float(m, float(p.x()));
      lo_message_add_float(m, float(p.y()));
      lo_message_add_float(m, float(p.z()));
      lo_bundle_add_message(b, "/mocap/unlabelled", m);
    }
    rc |= lo_send_bundle(a, b) < 0 ? -1 : 0;
    lo_bundle_free_recursive(b);
    std::lock_guard<std::mutex> lock(mu_);
    ++sum_.osc_bundles;
    sum_.osc_errors += rc < 0;
  }
  if (times.received_ns) {
    // From the recorder taking the frame (the latest camera's) to its markers going out.
    const double ms = (double(capture::HostNowNs()) - double(times.received_ns)) * 1e-6;
    latencies_ms_.push_back(ms);
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    sum_.labelled += nl;
  }
  if (on_frame) on_frame(lf);
  if (opt_.keep_points) frames_.push_back(lf);
}

void LivePipeline::Finish() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (finishing_) {
      if (!thread_.joinable()) return;
    }
    finishing_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

Detections LivePipeline::detections(int frame_count) const {
  std::lock_guard<std::mutex> lock(mu_);
  Detections d;
  d.Resize(frame_count, ncam_);
  for (int f = 0; f < frame_count && f < int(det_.size()); ++f)
    if (!det_[size_t(f)].empty()) d.frames[size_t(f)] = det_[size_t(f)];
  return d;
}

MarkerTrajectories LivePipeline::markers(int frame_count) const {
  MarkerTrajectories m;
  m.fps = fps_;
  m.Resize(frame_count, ms_.Labels());
  for (const LabelledFrame& lf : frames_) {
    if (lf.frame < 0 || lf.frame >= frame_count) continue;
    for (size_t l = 0; l < lf.labelled.size(); ++l) {
      if (std::isnan(lf.labelled[l].x())) continue;
      const size_t k = m.index(lf.frame, int(l));
      m.points[k] = lf.labelled[l];
      m.residual[k] = std::max(lf.residual[l], 1e-6f);  // > 0: measured, not filled
      m.cameras[k] = lf.cameras[l];
    }
  }
  return m;
}

LiveSummary LivePipeline::summary() const {
  std::lock_guard<std::mutex> lock(mu_);
  LiveSummary s = sum_;
  s.detect_seconds = double(detect_ns_.load()) * 1e-9;
  if (!latencies_ms_.empty()) {
    std::vector<double> l = latencies_ms_;
    std::sort(l.begin(), l.end());
    s.latency_ms_median = l[l.size() / 2];
    s.latency_ms_max = l.back();
  }
  return s;
}

}  // namespace mocap
