// The whole pipeline on a synthetic session: synthesize, detect, reconstruct, label,
// solve, export, and measure every stage against the ground truth.
#pragma once
#include <functional>
#include <string>

#include "data-synth/session_synth.h"
#include "formats/report.h"
#include "reconstruct/reconstruct.h"
#include "retarget/ik.h"

namespace mocap {

struct DemoOptions {
  synth::SynthSessionOptions synth;  // the session (frames are rendered in memory)
  DetectOptions detect;
  ReconstructOptions reconstruct;
  IKOptions ik;
  double dropout = 0;                // fraction of marker views hidden at random, per camera
                                     // and frame (as by a passing occluder); in the truth too
  std::string out_dir;               // where the session and results go
  bool save_frames = false;          // also write frames/ as PNG
  std::string report_html;           // also write the visual reconstruction report here
  int threads = 0;                   // 0: one per core
  bool IsValid(std::string* error) const;
};

struct DemoResult {
  Report report;
  std::string session_dir, markers_path, motion_path;
};

// progress(stage, done, total)
using StageProgress = std::function<void(const std::string&, long, long)>;

DemoResult RunDemo(const DemoOptions& opt, const StageProgress& progress = {});

// Hides each in-front, unoccluded marker view with probability `fraction` (marks it
// occluded, so it is not rendered and does not count as seen) and recomputes which of
// the remaining views merge. Deterministic for a seed.
void ApplyDropouts(synth::SynthTruth* truth, double fraction, uint64_t seed);

// Renders every frame of a synthetic session in memory and detects markers in it.
Detections DetectSynthetic(const synth::SynthTruth& truth, const synth::RenderOptions& render,
                           const DetectOptions& detect, int threads, double* render_seconds,
                           double* detect_seconds, const std::function<void(long, long)>& progress = {});

// Writes marker trajectories by extension (.c3d, .trc, .csv).
void WriteMarkers(const std::string& path, const MarkerTrajectories& m);
MarkerTrajectories ReadMarkers(const std::string& path);

}  // namespace mocap
