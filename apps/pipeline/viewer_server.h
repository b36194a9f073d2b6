// The data side of `mocap view`: opens marker files (TRC, C3D), motions (BVH, ASF+AMC),
// rigs (rig.json) and session folders with the library readers, turns them into the
// plain JSON the viewer page draws, and serves the page and that JSON over HTTP on
// 127.0.0.1 only.
//
// JSON sent to the page keeps the library's frame: Z up, metres (the page converts to
// three.js's Y up). Endpoints:
//   GET /api/scene                               the opened items and the take's length
//   GET /api/item/<i>                            one item (markers, motion, rig, session)
//   GET /api/session/<i>/view?camera=C&frame=F   detections and reprojected markers
//   GET /api/session/<i>/image?camera=C&frame=F  the frame as raw 8-bit grey
//   everything else                              the bundled page (index.html, viewer.js)
#pragma once
#include <Eigen/Core>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "capture/session_frames.h"
#include "core/detections.h"
#include "core/image.h"
#include "core/markers.h"
#include "core/rig.h"
#include "core/skeleton.h"
#include "formats/session.h"

namespace mocap {

// ---- conversions to the page's JSON (also used by tests) ----

// {fps, num_frames, labels, points: [x,y,z per sample, frame-major, null for gaps],
//  residual: [per sample, -1 gap, 0 filled, >0 measured] or null when the file carries
//  none, residual_unit}
nlohmann::json MarkersToViewerJson(const MarkerTrajectories& m, const std::string& residual_unit);
// {fps, num_frames, joints: [{name, parent, end_site}], positions: [x,y,z per joint per
//  frame]} from forward kinematics of every frame.
nlohmann::json MotionToViewerJson(const Skeleton& skel, const Motion& motion);
// {cameras: [{name, width, height, fx, fy, cx, cy, model, has_pose, centre: [3],
//  R: [9] (cam_from_world, row-major)}]}
nlohmann::json RigToViewerJson(const Rig& rig);

// RMS distance (pixels) from each marker sample's reprojection to the nearest detection
// within `gate_px` in every camera, and the number of cameras that matched; -1 where
// no camera matched or the sample is a gap. The session's frames map to the markers'
// frames by time.
void ReprojectionResiduals(const Rig& rig, const Detections& det, double session_fps,
                           const MarkerTrajectories& m, double gate_px,
                           std::vector<float>* residual_px, std::vector<uint8_t>* cameras_matched);

// ---- the opened files ----

struct ViewerItem {
  std::string kind;  // "markers", "motion", "rig" or "session"
  std::string path;
  std::string name;  // file or folder name shown in the page
  nlohmann::json json;  // what /api/item/<i> serves
  // Kept for the camera view.
  std::optional<MarkerTrajectories> markers;
  std::optional<Rig> rig;                     // a session's rig (its rig.json) or a rig file
  std::optional<SessionInfo> session;
  std::optional<Detections> detections;
  std::shared_ptr<const capture::SessionFrames> frames;  // a session's frames: files or frame store
};

class ViewerScene {
 public:
  // Opens each path by its extension (.trc .c3d .bvh .asf .amc .json) or as a session
  // folder (session.json); any other folder is opened as the files inside it that the
  // viewer knows (a demo's output). An .amc takes the .asf given with it, or the only
  // .asf in its folder. Throws Error naming the file it cannot read, UsageError for a
  // path of unknown kind.
  void Open(const std::vector<std::string>& paths);
  const std::vector<ViewerItem>& items() const { return items_; }

  nlohmann::json SceneJson() const;
  // Detections of one camera in one frame of session item `item`, and the markers of
  // every marker item projected into that camera with their labels. Throws Error for an
  // index out of range.
  nlohmann::json CameraViewJson(int item, int camera, int frame) const;
  // The frame image scaled to 8 bits; false when the session has no image for it.
  bool FrameImage8(int item, int camera, int frame, Image* out) const;

 private:
  void OpenOne(const std::string& path, const std::vector<std::string>& all);
  void OpenFolder(const std::string& path, const std::vector<std::string>& all);
  void AddMarkers(const std::string& path, MarkerTrajectories m, const std::string& residual_unit);
  void AddMotion(const std::string& path, const Skeleton& s, const Motion& m);
  void AddRig(const std::string& path, const Rig& rig);
  void AddSession(const std::string& path);
  void AttachResiduals();
  const ViewerItem& SessionItem(int item) const;
  std::vector<ViewerItem> items_;
};

// ---- the server ----

struct ViewerOptions {
  int port = 8321;          // 0: any free port
  std::string page_dir;     // the bundled page (index.html, viewer.js)
  bool IsValid(std::string* error) const;
};

// Where the bundled page was put at build time or install time: $MOCAP_VIEWER_DIR, the
// folder `viewer` beside the running binary, or ../share/mocap/viewer from it. Empty
// when none holds an index.html.
std::string FindViewerPage();

class ViewerServer {
 public:
  ViewerServer(const ViewerScene& scene, const ViewerOptions& opt);
  ~ViewerServer();
  // Binds 127.0.0.1:port and returns the port bound; throws Error when it cannot.
  int Bind();
  // Serves until Stop() (from any thread); returns when the server has stopped.
  void Serve();
  void Stop();
  std::string Url() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Serves the scene until SIGINT or SIGTERM, printing the URL once bound; `on_ready` runs
// with the URL after binding (to open a browser). Returns when stopped.
void ServeUntilSignal(ViewerServer* server, const std::function<void(const std::string&)>& on_ready);

}  // namespace mocap
