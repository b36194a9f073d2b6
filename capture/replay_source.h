// A recorded session played back as a camera: the frames of one camera of a session
// (frame store or PNG/PGM files) with their recorded ids and timestamps, optionally
// paced at the session's frame rate.
#pragma once
#include <memory>
#include <string>

#include "capture/source.h"

namespace mocap::capture {

// `camera` is a name from session.json. Throws Error when the session or camera is not there.
std::unique_ptr<CameraSource> OpenReplayCamera(const std::string& session_dir,
                                               const std::string& camera, bool realtime = false);

}  // namespace mocap::capture
