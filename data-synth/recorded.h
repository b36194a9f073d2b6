// Sessions rendered from recorded marker trajectories (a C3D or TRC take from a real
// system): the trajectories are placed in the synthetic studio and rendered through a
// rig into camera frames, with the same ground truth as a synthetic performance
// (truth/rig.json, truth/markers.trc, truth/markerset.json, truth/views.csv; no
// truth/motion.bvh, since there is no skeleton motion behind a recording).
//
// A recording carries no body, so nothing hides a marker but the other markers
// (nearer markers cover farther ones, touching images merge) and the edges of the
// image: there is no body occlusion. Samples missing in the recording stay missing.
#pragma once
#include <Eigen/Core>
#include <string>

#include "data-synth/render.h"
#include "data-synth/rig.h"
#include "data-synth/session_synth.h"

namespace mocap::synth {

struct PlacementOptions {
  std::string up = "z";          // the recording's up axis: "z" or "y" (Y up is turned to Z up)
  bool centre = true;            // move the middle of the take's floor-plane extent to the origin
  double floor_clearance = 0.0;  // metres: the lowest sample is raised to at least this height
  double start_seconds = 0.0;    // excerpt: first frame at this time
  double seconds = 0.0;          // excerpt length; 0: to the end of the take
  bool IsValid(std::string* error) const;
};

struct RecordedSessionOptions {
  StudioOptions rig;
  RenderOptions render;
  PlacementOptions placement;
  bool write_frames = true;       // frames/<camera>/<index>.png
  std::string frame_ext = "png";  // "png" or "pgm"
  int png_compression = 1;        // 0..9
  int threads = 0;                // 0: one per core
  bool IsValid(std::string* error) const;
};

// The excerpt of `m` placed in the studio (Z up, metres, centred, above the floor).
// Subject prefixes are stripped from the labels when that leaves them unique.
// `source` names the recording in error messages (a take with no frames, no markers or
// no sample at all, or a bad frame rate, is an Error naming it).
MarkerTrajectories PlaceInStudio(const MarkerTrajectories& m, const PlacementOptions& opt,
                                 const std::string& source);

// The marker set of a recording: the built-in CMU set (in the recording's order) when
// every label is one of its 41, else the labels alone (no segments: nothing to fit).
MarkerSet MarkerSetForLabels(const std::vector<std::string>& labels);

// Rig, views and marker set for trajectories already placed in the studio. The
// skeleton and motion of the result are empty and `body` holds no capsules.
SynthTruth MakeRecordedTruth(const MarkerTrajectories& placed, const RecordedSessionOptions& opt);

// Writes session.json, rig.json, truth/ and (if asked) frames/. `source` is recorded in
// session.json.
void WriteRecordedSession(const std::string& dir, const RecordedSessionOptions& opt,
                          const SynthTruth& truth, const std::string& source,
                          const SynthProgress& progress = {});

}  // namespace mocap::synth
