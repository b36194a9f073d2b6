// The viewer's data and HTTP server: library readers in, the page's JSON out.
#include "apps/pipeline/viewer_server.h"

#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cmath>
#include <limits>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <thread>

#include "core/error.h"
#include "core/fileio.h"
#include "formats/asf_amc.h"
#include "formats/bvh.h"
#include "formats/c3d.h"
#include "formats/convert.h"
#include "formats/image_io.h"
#include "formats/rig_json.h"
#include "formats/trc.h"
#include "formats/json_text.h"

#ifdef MOCAP_HAVE_HTTPLIB
#include <httplib.h>
#endif

namespace mocap {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// 0.1 mm is far below what any optical system resolves, and keeps the JSON short.
double Round4(double v) { return std::round(v * 1e4) / 1e4; }
double Round2(double v) { return std::round(v * 100.0) / 100.0; }

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
std::string Ext(const std::string& p) { return LowerExtension(p); }

// Marker frame index for a session frame, by time.
int MapFrame(int frame, double from_fps, double to_fps, int to_frames) {
  if (from_fps <= 0 || to_fps <= 0) return frame < to_frames ? frame : -1;
  const int f = static_cast<int>(std::lround(frame / from_fps * to_fps));
  return f >= 0 && f < to_frames ? f : -1;
}

}  // namespace

// ---------------------------------------------------------------------------
// Conversions

json MarkersToViewerJson(const MarkerTrajectories& m, const std::string& residual_unit) {
  json j;
  j["fps"] = m.fps;
  j["num_frames"] = m.num_frames;
  j["labels"] = m.labels;
  json pts = json::array();
  bool any_residual = false;
  for (size_t i = 0; i < m.points.size(); ++i) {
    const Eigen::Vector3d& p = m.points[i];
    for (int a = 0; a < 3; ++a) {
      if (std::isnan(p[a])) pts.push_back(nullptr);
      else pts.push_back(Round4(p[a]));
    }
    if (i < m.residual.size() && m.residual[i] > 0) any_residual = true;
  }
  j["points"] = std::move(pts);
  // A TRC file carries no residuals (the reader leaves 0 everywhere): say "unknown"
  // rather than colouring every sample as gap-filled.
  if (any_residual) {
    json r = json::array();
    for (size_t i = 0; i < m.points.size(); ++i) {
      const bool gap = std::isnan(m.points[i].x());
      r.push_back(gap ? -1.0 : Round2(i < m.residual.size() ? m.residual[i] : 0.0));
    }
    j["residual"] = std::move(r);
    j["residual_unit"] = residual_unit;
  } else {
    j["residual"] = nullptr;
    j["residual_unit"] = "";
  }
  return j;
}

json MotionToViewerJson(const Skeleton& skel, const Motion& motion) {
  json j;
  j["fps"] = motion.frame_time > 0 ? 1.0 / motion.frame_time : 0.0;
  j["num_frames"] = motion.num_frames;
  json joints = json::array();
  for (const Joint& J : skel.joints)
    joints.push_back({{"name", J.name}, {"parent", J.parent}, {"end_site", J.end_site}});
  j["joints"] = std::move(joints);
  json pos = json::array();
  std::vector<Eigen::Isometry3d> world;
  std::vector<double> zero(size_t(std::max(0, skel.num_channels())), 0.0);
  for (int f = 0; f < motion.num_frames; ++f) {
    const double* v = motion.num_channels == skel.num_channels() ? motion.frame(f) : zero.data();
    skel.ForwardKinematics(v, &world);
    for (const auto& T : world)
      for (int a = 0; a < 3; ++a) pos.push_back(Round4(T.translation()[a]));
  }
  j["positions"] = std::move(pos);
  return j;
}

json RigToViewerJson(const Rig& rig) {
  json cams = json::array();
  for (const Camera& c : rig.cameras) {
    const Intrinsics& K = c.intrinsics;
    json cj = {{"name", c.name},     {"width", K.width}, {"height", K.height},
               {"fx", K.fx},         {"fy", K.fy},       {"cx", K.cx},
               {"cy", K.cy},         {"model", LensModelName(K.model)},
               {"has_pose", c.has_pose}};
    const Eigen::Matrix3d R = c.pose.R();
    const Eigen::Vector3d C = c.pose.CentreInWorld();
    cj["centre"] = {C.x(), C.y(), C.z()};
    json r = json::array();
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) r.push_back(R(i, k));
    cj["R"] = std::move(r);
    cams.push_back(std::move(cj));
  }
  return {{"cameras", std::move(cams)}};
}

void ReprojectionResiduals(const Rig& rig, const Detections& det, double session_fps,
                           const MarkerTrajectories& m, double gate_px,
                           std::vector<float>* residual_px, std::vector<uint8_t>* matched) {
  residual_px->assign(m.points.size(), -1.0f);
  matched->assign(m.points.size(), 0);
  const int C = std::min(det.num_cameras, rig.size());
  const double g2 = gate_px * gate_px;
  for (int f = 0; f < m.num_frames; ++f) {
    const int sf = MapFrame(f, m.fps, session_fps, det.num_frames());
    if (sf < 0) continue;
    for (int k = 0; k < m.num_markers(); ++k) {
      if (!m.valid(f, k)) continue;
      double sq = 0;
      int n = 0;
      for (int c = 0; c < C; ++c) {
        const Camera& cam = rig.cameras[c];
        Eigen::Vector2d px;
        if (!cam.has_pose || !cam.Project(m.at(f, k), &px) || !cam.InImage(px)) continue;
        double best = g2;
        bool found = false;
        for (const Centroid& d : det.frames[sf][c]) {
          const double dx = d.x - px.x(), dy = d.y - px.y(), d2 = dx * dx + dy * dy;
          if (d2 <= best) best = d2, found = true;
        }
        if (found) sq += best, ++n;
      }
      if (n > 0) {
        const size_t i = m.index(f, k);
        (*residual_px)[i] = static_cast<float>(std::sqrt(sq / n));
        (*matched)[i] = static_cast<uint8_t>(std::min(n, 255));
      }
    }
  }
}

// ---------------------------------------------------------------------------
// The scene

void ViewerScene::Open(const std::vector<std::string>& paths) {
  for (const auto& p : paths) OpenOne(p, paths);
  AttachResiduals();
}

void ViewerScene::OpenOne(const std::string& path, const std::vector<std::string>& all) {
  if (fs::is_directory(path)) return OpenFolder(path, all);
  if (!fs::exists(path)) throw Error(path + ": not found");
  const std::string e = Ext(path);
  if (e == ".trc") return AddMarkers(path, ReadTrc(path), "");
  if (e == ".c3d") {
    const C3dFile f = ReadC3dFile(path);
    return AddMarkers(path, f.markers, f.point_units);
  }
  if (e == ".bvh") {
    const BvhFile b = ReadBvh(path);
    return AddMotion(path, b.skeleton, b.motion);
  }
  if (e == ".asf") {
    // Shown on its own only when no .amc of the same command line uses it.
    for (const auto& o : all)
      if (Ext(o) == ".amc") return;
    const AsfSkeleton asf = ReadAsf(path);
    AmcMotion amc;
    amc.num_frames = 1;
    amc.num_values = asf.num_values();
    amc.values.assign(size_t(amc.num_values), 0.0);
    Skeleton s;
    Motion m;
    AsfAmcToMotion(asf, amc, AsfConvertOptions{}, &s, &m);
    return AddMotion(path, s, m);
  }
  if (e == ".amc") {
    std::string asf_path;
    for (const auto& o : all)
      if (Ext(o) == ".asf") asf_path = o;
    if (asf_path.empty()) asf_path = AsfBesideAmc(path);
    if (asf_path.empty())
      throw UsageError(path + ": give the skeleton (.asf) with the motion (none, or several, beside it)");
    const AsfSkeleton asf = ReadAsf(asf_path);
    const AmcMotion amc = ReadAmc(path, asf);
    Skeleton s;
    Motion m;
    AsfAmcToMotion(asf, amc, AsfConvertOptions{}, &s, &m);
    return AddMotion(path, s, m);
  }
  if (e == ".json") {
    json j;
    try {
      j = json::parse(ReadFile(path));
    } catch (const json::exception& ex) {
      throw Error(path + ": not valid JSON (" + ex.what() + ")");
    }
    const std::string format = StringOr(j, "format");
    if (format == "mocap-session/1") return AddSession(fs::path(path).parent_path().string());
    if (format == "mocap-rig/1" || (j.is_object() && j.contains("cameras")))
      return AddRig(path, ReadRigJson(path).rig);
    throw UsageError(path + ": not a rig.json or session.json (format '" + format + "')");
  }
  throw UsageError(path + ": the viewer opens .trc .c3d .bvh .asf .amc, rig.json and session folders");
}

void ViewerScene::OpenFolder(const std::string& path, const std::vector<std::string>& all) {
  if (fs::exists(fs::path(path) / "session.json")) return AddSession(path);
  // A results folder (a demo's --out): the sessions and files in it, in name order.
  std::vector<fs::path> entries;
  for (const auto& d : fs::directory_iterator(path)) entries.push_back(d.path());
  std::sort(entries.begin(), entries.end());
  const std::set<std::string> known = {".trc", ".c3d", ".bvh", ".asf", ".amc"};
  std::vector<std::string> inner;
  for (const auto& p : entries) {
    if (fs::is_directory(p) && fs::exists(p / "session.json")) inner.push_back(p.string());
    else if (fs::is_regular_file(p) && known.count(Ext(p.string()))) inner.push_back(p.string());
    else if (fs::is_regular_file(p) && Lower(p.filename().string()) == "rig.json") inner.push_back(p.string());
  }
  if (inner.empty())
    throw Error(path + ": no session, marker, motion or rig file in this folder");
  for (const auto& p : inner) OpenOne(p, inner);
  (void)all;
}

void ViewerScene::AddMarkers(const std::string& path, MarkerTrajectories m, const std::string& unit) {
  ViewerItem it;
  it.kind = "markers";
  it.path = path;
  it.name = fs::path(path).filename().string();
  it.json = MarkersToViewerJson(m, unit);
  it.markers = std::move(m);
  items_.push_back(std::move(it));
}

void ViewerScene::AddMotion(const std::string& path, const Skeleton& s, const Motion& m) {
  ViewerItem it;
  it.kind = "motion";
  it.path = path;
  it.name = fs::path(path).filename().string();
  it.json = MotionToViewerJson(s, m);
  items_.push_back(std::move(it));
}

void ViewerScene::AddRig(const std::string& path, const Rig& rig) {
  ViewerItem it;
  it.kind = "rig";
  it.path = path;
  it.name = fs::path(path).filename().string();
  it.json = RigToViewerJson(rig);
  it.rig = rig;
  items_.push_back(std::move(it));
}

void ViewerScene::AddSession(const std::string& dir) {
  ViewerItem it;
  it.kind = "session";
  it.path = dir;
  it.name = fs::path(dir).filename().string();
  if (it.name.empty()) it.name = fs::path(dir).parent_path().filename().string();
  const SessionInfo info = ReadSessionInfo(dir);
  it.frames = std::make_shared<const capture::SessionFrames>(dir);
  json j = {{"fps", info.fps},
            {"frame_count", info.frame_count},
            {"cameras", info.cameras},
            {"has_frames", it.frames->layout() != capture::FrameLayout::kNone}};
  const fs::path rig_path = fs::path(dir) / "rig.json";
  if (fs::exists(rig_path)) {
    it.rig = ReadRigJson(rig_path.string()).rig;
    j["rig"] = RigToViewerJson(*it.rig);
  } else {
    j["rig"] = nullptr;
  }
  const fs::path det_path = fs::path(dir) / "detections.csv";
  if (fs::exists(det_path)) {
    it.detections = ReadDetectionsCsv(det_path.string(), info);
    json per_frame = json::array();
    for (const auto& f : it.detections->frames) {
      size_t n = 0;
      for (const auto& c : f) n += c.size();
      per_frame.push_back(n);
    }
    j["detections_per_frame"] = std::move(per_frame);
  } else {
    j["detections_per_frame"] = nullptr;
  }
  it.json = std::move(j);
  it.session = info;
  items_.push_back(std::move(it));
}

// Marker files without residuals (TRC) get reprojection residuals against the
// detections of a session opened with them, so that residual colouring means something.
void ViewerScene::AttachResiduals() {
  const ViewerItem* session = nullptr;
  for (const auto& it : items_)
    if (it.kind == "session" && it.rig && it.detections) session = &it;
  if (!session) return;
  Rig rig;  // in the session's camera order
  for (const auto& name : session->session->cameras) {
    const int k = session->rig->Find(name);
    if (k < 0) return;
    rig.cameras.push_back(session->rig->cameras[k]);
  }
  for (auto& it : items_) {
    if (it.kind != "markers" || !it.json["residual"].is_null()) continue;
    std::vector<float> res;
    std::vector<uint8_t> cams;
    ReprojectionResiduals(rig, *session->detections, session->session->fps, *it.markers, 3.0, &res, &cams);
    json r = json::array(), c = json::array();
    for (size_t i = 0; i < res.size(); ++i) {
      r.push_back(res[i] < 0 ? -1.0 : Round2(std::max(res[i], 0.01f)));
      c.push_back(cams[i]);
    }
    it.json["residual"] = std::move(r);
    it.json["residual_unit"] = "px";
    it.json["residual_source"] = "reprojection into " + session->name;
    it.json["cameras"] = std::move(c);
  }
}

json ViewerScene::SceneJson() const {
  json items = json::array();
  int frames = 0;
  double fps = 0;
  for (size_t i = 0; i < items_.size(); ++i) {
    const ViewerItem& it = items_[i];
    items.push_back({{"id", i}, {"kind", it.kind}, {"name", it.name}, {"path", it.path}});
    int n = 0;
    double r = 0;
    if (it.kind == "session") n = it.json["frame_count"], r = it.json["fps"];
    else if (it.kind != "rig") n = it.json["num_frames"], r = it.json["fps"];
    if (n > frames) frames = n, fps = r;
  }
  return {{"items", std::move(items)}, {"num_frames", frames}, {"fps", fps}};
}

const ViewerItem& ViewerScene::SessionItem(int item) const {
  if (item < 0 || item >= static_cast<int>(items_.size()) || items_[item].kind != "session")
    throw Error("item " + std::to_string(item) + " is not a session");
  return items_[item];
}

json ViewerScene::CameraViewJson(int item, int camera, int frame) const {
  const ViewerItem& s = SessionItem(item);
  const SessionInfo& info = *s.session;
  if (camera < 0 || camera >= static_cast<int>(info.cameras.size()))
    throw Error(s.path + ": no camera " + std::to_string(camera));
  if (frame < 0 || frame >= info.frame_count) throw Error(s.path + ": no frame " + std::to_string(frame));
  const std::string& name = info.cameras[camera];
  json j = {{"camera", name}, {"frame", frame}};
  const Camera* cam = nullptr;
  if (s.rig) {
    const int k = s.rig->Find(name);
    if (k >= 0) cam = &s.rig->cameras[k];
  }
  j["width"] = cam ? cam->intrinsics.width : 0;
  j["height"] = cam ? cam->intrinsics.height : 0;
  j["has_image"] = s.frames && s.frames->Has(camera, frame);
  json det = json::array();
  if (s.detections && frame < s.detections->num_frames())
    for (const Centroid& c : s.detections->frames[frame][camera]) det.push_back({Round2(c.x), Round2(c.y)});
  j["detections"] = std::move(det);
  json proj = json::array();
  if (cam && cam->has_pose) {
    for (size_t i = 0; i < items_.size(); ++i) {
      if (!items_[i].markers) continue;
      const MarkerTrajectories& m = *items_[i].markers;
      const int f = MapFrame(frame, info.fps, m.fps, m.num_frames);
      if (f < 0) continue;
      for (int k = 0; k < m.num_markers(); ++k) {
        Eigen::Vector2d px;
        if (!m.valid(f, k) || !cam->Project(m.at(f, k), &px) || !cam->InImage(px)) continue;
        proj.push_back({{"item", i}, {"marker", k}, {"label", m.labels[k]}, {"x", Round2(px.x())},
                        {"y", Round2(px.y())}});
      }
    }
  }
  j["projected"] = std::move(proj);
  return j;
}

bool ViewerScene::FrameImage8(int item, int camera, int frame, Image* out) const {
  const ViewerItem& s = SessionItem(item);
  const SessionInfo& info = *s.session;
  if (camera < 0 || camera >= static_cast<int>(info.cameras.size())) return false;
  if (!s.frames || !s.frames->Has(camera, frame)) return false;
  Image img = s.frames->Read(camera, frame);
  if (img.empty()) return false;
  if (img.bits == 16) {
    // Stretch to the frame's own peak: IR frames rarely use the top bits.
    uint16_t peak = 1;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) peak = std::max(peak, img.row16(y)[x]);
    Image o(img.width, img.height, 8);
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) o.row8(y)[x] = static_cast<uint8_t>(img.row16(y)[x] * 255u / peak);
    img = std::move(o);
  }
  *out = std::move(img);
  return true;
}

// ---------------------------------------------------------------------------
// The server

bool ViewerOptions::IsValid(std::string* e) const {
  if (port < 0 || port > 65535) return *e = "port must be 0..65535", false;
  if (page_dir.empty()) return *e = "no page folder", false;
  return true;
}

std::string FindViewerPage() {
  std::vector<fs::path> candidates;
  if (const char* env = std::getenv("MOCAP_VIEWER_DIR")) candidates.emplace_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    candidates.push_back(exe.parent_path() / "viewer");
    candidates.push_back(exe.parent_path().parent_path() / "share" / "mocap" / "viewer");
  }
  for (const auto& c : candidates)
    if (fs::is_regular_file(c / "index.html")) return c.string();
  return "";
}

#ifdef MOCAP_HAVE_HTTPLIB

struct ViewerServer::Impl {
  const ViewerScene& scene;
  ViewerOptions opt;
  httplib::Server svr;
  int port = 0;
  Impl(const ViewerScene& s, const ViewerOptions& o) : scene(s), opt(o) {}
};

namespace {

// A whole number from 0 to 2^31 - 1 (an index); anything else is refused, not wrapped.
int ParseIndex(const std::string& v, const std::string& what) {
  errno = 0;
  char* end = nullptr;
  const long long n = std::strtoll(v.c_str(), &end, 10);
  if (v.empty() || *end || errno == ERANGE || n < 0 || n > std::numeric_limits<int>::max())
    throw Error(what + " '" + v + "' is not an index");
  return static_cast<int>(n);
}

// A query parameter missing or not an index: the request is malformed (400), where an
// index that names nothing is not found (404).
struct BadRequest : Error {
  using Error::Error;
};

int IntParam(const httplib::Request& req, const char* key) {
  if (!req.has_param(key)) throw BadRequest(std::string("missing parameter '") + key + "'");
  try {
    return ParseIndex(req.get_param_value(key), std::string("parameter '") + key + "'");
  } catch (const Error& e) {
    throw BadRequest(e.what());
  }
}

void SendJson(httplib::Response& res, const json& j) {
  res.set_content(j.dump(), "application/json");
  res.set_header("Cache-Control", "no-store");
}

}  // namespace

ViewerServer::ViewerServer(const ViewerScene& scene, const ViewerOptions& opt)
    : impl_(std::make_unique<Impl>(scene, opt)) {
  std::string err;
  if (!opt.IsValid(&err)) throw UsageError("view: " + err);
  httplib::Server& svr = impl_->svr;
  Impl* im = impl_.get();
  // An open browser tab keeps connections alive; a short timeout lets Stop() return fast.
  svr.set_keep_alive_timeout(1);
  // Only pages served from this origin may talk to us (no DNS rebinding from elsewhere).
  svr.set_pre_routing_handler([im](const httplib::Request& req, httplib::Response& res) {
    const std::string host = req.get_header_value("Host");
    const std::string port = std::to_string(im->port);
    if (host == "127.0.0.1:" + port || host == "localhost:" + port)
      return httplib::Server::HandlerResponse::Unhandled;
    res.status = 403;
    res.set_content("forbidden host", "text/plain");
    return httplib::Server::HandlerResponse::Handled;
  });
  svr.Get("/api/scene", [im](const httplib::Request&, httplib::Response& res) {
    SendJson(res, im->scene.SceneJson());
  });
  svr.Get(R"(/api/item/(\d+))", [im](const httplib::Request& req, httplib::Response& res) {
    size_t i = 0;
    try {
      i = static_cast<size_t>(ParseIndex(req.matches[1], "item"));
    } catch (const Error& e) {
      res.status = 404;
      return SendJson(res, {{"error", e.what()}});
    }
    if (i >= im->scene.items().size()) {
      res.status = 404;
      return SendJson(res, {{"error", "no item " + std::to_string(i)}});
    }
    SendJson(res, im->scene.items()[i].json);
  });
  svr.Get(R"(/api/session/(\d+)/view)", [im](const httplib::Request& req, httplib::Response& res) {
    try {
      SendJson(res, im->scene.CameraViewJson(ParseIndex(req.matches[1], "session"), IntParam(req, "camera"),
                                             IntParam(req, "frame")));
    } catch (const BadRequest& e) {
      res.status = 400;
      SendJson(res, {{"error", e.what()}});
    } catch (const Error& e) {
      res.status = 404;
      SendJson(res, {{"error", e.what()}});
    }
  });
  svr.Get(R"(/api/session/(\d+)/image)", [im](const httplib::Request& req, httplib::Response& res) {
    try {
      Image img;
      if (!im->scene.FrameImage8(ParseIndex(req.matches[1], "session"), IntParam(req, "camera"), IntParam(req, "frame"),
                                 &img)) {
        res.status = 404;
        return SendJson(res, {{"error", "no image for this frame"}});
      }
      res.set_header("X-Width", std::to_string(img.width));
      res.set_header("X-Height", std::to_string(img.height));
      res.set_content(reinterpret_cast<const char*>(img.data.data()), img.data.size(),
                      "application/octet-stream");
    } catch (const BadRequest& e) {
      res.status = 400;
      SendJson(res, {{"error", e.what()}});
    } catch (const Error& e) {
      res.status = 404;
      SendJson(res, {{"error", e.what()}});
    }
  });
  svr.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    std::string what = "internal error";
    try {
      std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    res.status = 500;
    SendJson(res, {{"error", what}});
  });
  if (!svr.set_mount_point("/", opt.page_dir))
    throw Error(opt.page_dir + ": the viewer page folder cannot be served");
  svr.set_file_extension_and_mimetype_mapping("js", "text/javascript");
}

ViewerServer::~ViewerServer() = default;

int ViewerServer::Bind() {
  Impl& im = *impl_;
  // SO_REUSEADDR only: the library's default SO_REUSEPORT lets a second viewer bind the
  // same port and take part of the first one's requests.
  im.svr.set_socket_options([](int sock) {
    int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
  });
  if (im.opt.port == 0) {
    im.port = im.svr.bind_to_any_port("127.0.0.1");
    if (im.port <= 0) throw Error("view: cannot bind a port on 127.0.0.1");
  } else {
    if (!im.svr.bind_to_port("127.0.0.1", im.opt.port))
      throw Error("view: cannot listen on 127.0.0.1:" + std::to_string(im.opt.port) +
                  " (in use? try --port 0 for any free port)");
    im.port = im.opt.port;
  }
  return im.port;
}

void ViewerServer::Serve() { impl_->svr.listen_after_bind(); }
void ViewerServer::Stop() { impl_->svr.stop(); }
std::string ViewerServer::Url() const { return "http://127.0.0.1:" + std::to_string(impl_->port) + "/"; }

#else  // built without cpp-httplib

struct ViewerServer::Impl {};
ViewerServer::ViewerServer(const ViewerScene&, const ViewerOptions&) {
  throw Error("view: this mocap was built without cpp-httplib (install libcpp-httplib-dev and rebuild)");
}
ViewerServer::~ViewerServer() = default;
int ViewerServer::Bind() { return 0; }
void ViewerServer::Serve() {}
void ViewerServer::Stop() {}
std::string ViewerServer::Url() const { return ""; }

#endif

namespace {
volatile std::sig_atomic_t g_stop_signal = 0;
}  // namespace

void ServeUntilSignal(ViewerServer* server, const std::function<void(const std::string&)>& on_ready) {
  // SIGINT and SIGTERM are blocked in every thread the server starts and taken by one
  // waiting thread, which stops the server; no work happens in a signal handler.
  // A shell starts background jobs with SIGINT ignored, and an ignored signal is
  // discarded rather than left pending: give both a handler. It only sets a flag, for
  // the case that a thread started before this one (by a library) takes the signal.
  struct sigaction act {}, old_int {}, old_term {};
  g_stop_signal = 0;
  act.sa_handler = [](int sig) { g_stop_signal = sig; };
  sigemptyset(&act.sa_mask);
  sigaction(SIGINT, &act, &old_int);
  sigaction(SIGTERM, &act, &old_term);
  sigset_t set, old;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, &old);
  std::atomic<bool> done{false};
  std::thread waiter([&] {
    const timespec tick{0, 200 * 1000 * 1000};
    while (!done) {
      if (sigtimedwait(&set, nullptr, &tick) > 0 || g_stop_signal != 0) {
        // Repeated: a stop that arrives before the server thread is listening is lost.
        while (!done) {
          server->Stop();
          std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
        return;
      }
    }
  });
  std::thread serve([&] { server->Serve(); });
  if (on_ready) on_ready(server->Url());
  serve.join();
  done = true;
  waiter.join();
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
}

}  // namespace mocap
