// The synthetic studio as a camera: each source is one camera of a data-synth rig
// watching a synthetic performer (a walk), rendered by data-synth at the requested
// frame rate. Frames are deterministic for (rig, seed, frame rate, frame index), which
// is what lets tests compare a recording bit for bit with what was rendered.
#pragma once
#include <memory>
#include <string>

#include "capture/source.h"
#include "core/rig.h"

namespace mocap::capture {

struct SynthSourceOptions {
  std::string rig = "studio-8";  // data-synth rig spec ("studio-8", "ring:N:WxH")
  int camera = 0;                // which camera of the rig
  uint64_t seed = 1;             // performance and sensor noise
  double seconds = 10.0;         // performance length; frames beyond it loop
  bool realtime = true;          // deliver frame k at start + k / fps (else at once)
};

std::unique_ptr<CameraSource> OpenSynthCamera(const SynthSourceOptions& opt);

// The rig a synthetic source renders with (for writing rig.json beside the session).
Rig SynthRig(const std::string& spec);

}  // namespace mocap::capture
