// Synthetic sessions: a rig, a performer and a performance, the rendered frames and
// the ground truth of every stage, written as a session folder (CONTRACT.md).
//   truth/rig.json        the true rig
//   truth/motion.bvh      the true skeleton motion (cm, Y up)
//   truth/markers.trc     the true 3D marker positions (every marker, every frame)
//   truth/markerset.json  the marker set with its offsets
//   truth/views.csv       per frame, camera and marker: true pixel, depth, visibility
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "core/markers.h"
#include "core/markerset.h"
#include "core/rig.h"
#include "core/skeleton.h"
#include "data-synth/performer.h"
#include "data-synth/render.h"
#include "data-synth/rig.h"

namespace mocap::synth {

struct SynthSessionOptions {
  StudioOptions rig;
  PerformanceOptions performance;
  RenderOptions render;
  bool write_frames = true;      // frames/<camera>/<index>.png
  std::string frame_ext = "png"; // "png" or "pgm"
  int png_compression = 1;       // 0..9
  int threads = 0;               // 0: one per core
  bool IsValid(std::string* error) const;
};

struct SynthTruth {
  Rig rig;
  Skeleton skeleton;
  MarkerSet markerset;
  Motion motion;
  MarkerTrajectories markers;
  std::vector<std::vector<std::vector<MarkerView>>> views;  // frame x camera x marker
  std::vector<std::vector<WorldCapsule>> body;              // frame x capsule
  double fps() const { return markers.fps; }
};

// Everything but the pixels.
SynthTruth MakeSynthTruth(const SynthSessionOptions& opt);
// One camera's frame.
Image RenderTruthFrame(const SynthTruth& truth, const RenderOptions& opt, int frame, int camera);

using SynthProgress = std::function<void(long done, long total)>;
// Renders every camera's every frame into DIR/frames/CAM/ (threads 0: one per core).
void WriteTruthFrames(const std::string& dir, const SynthTruth& truth, const RenderOptions& render,
                      const std::string& frame_ext, int png_compression, int threads,
                      const SynthProgress& progress = {});
// Writes truth/markers.trc, truth/markerset.json and truth/views.csv (every visible
// marker's image, LABELS[k] naming marker k).
void WriteMarkerTruth(const std::string& dir, const SynthTruth& truth, const std::vector<std::string>& labels);
// Writes session.json, rig.json, truth/ and (if asked) frames/.
void WriteSynthSession(const std::string& dir, const SynthSessionOptions& opt, const SynthTruth& truth,
                       const SynthProgress& progress = {});

// Reads a synthetic session's truth/ (throws Error when absent).
SynthTruth ReadSynthTruth(const std::string& session_dir);

}  // namespace mocap::synth
