// The session directory ("mocap-session/1"): session.json, optional rig.json,
// frames/<camera>/<index>.png (or .pgm), optional detections.csv, truth/ for synthetic ones.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/detections.h"
#include "core/image.h"

namespace mocap {

struct SessionInfo {
  double fps = 120.0;
  int frame_count = 0;
  std::vector<std::string> cameras;
  nlohmann::json extra = nlohmann::json::object();  // other keys, kept as they are
};

SessionInfo ReadSessionInfo(const std::string& session_dir);
void WriteSessionInfo(const std::string& session_dir, const SessionInfo& info);

// frames/<camera>/<index, 6 digits>.<ext>
std::string FramePath(const std::string& session_dir, const std::string& camera, int index,
                      const std::string& ext = "png");
// Finds the frame as .png or .pgm; empty string if neither exists.
std::string FindFrame(const std::string& session_dir, const std::string& camera, int index);
// A camera name must serve as a folder name under frames/: not empty, no '/' or '\\',
// not "." or "..", no control characters. Returns "" when it does, else why not.
std::string CameraNameProblem(const std::string& name);
bool SessionHasFrames(const std::string& session_dir, const SessionInfo& info);

// detections.csv: header "frame,camera,x,y,area,intensity"; camera by name.
Detections ReadDetectionsCsv(const std::string& path, const SessionInfo& info);
void WriteDetectionsCsv(const std::string& path, const Detections& det, const SessionInfo& info);

}  // namespace mocap
