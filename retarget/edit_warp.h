// Motion warping (Witkin and Popovic, SIGGRAPH 1995). A time warp t = g(t') maps output
// time to input time through time constraints (t_j, t'_j): a monotone C1 cubic
// (Fritsch-Carlson) through them, slope 1 beyond the first and last. A value warp
// theta'(t) = a(t) theta(g(t)) + b(t) per channel meets key constraints (theta_i, t_i)
// exactly; a and b are C1 cubic splines between a channel's keys (held, or eased back to
// the identity over `falloff_frames`, outside them), so the motion's own detail is kept.
#pragma once
#include <string>
#include <vector>

#include "core/skeleton.h"

namespace mocap::edit {

// The channel's value at an output frame.
struct KeyConstraint {
  int channel = -1;   // index into a frame's values
  int frame = 0;      // output frame
  double value = 0;   // channel units: radians or metres
};

// The input's pose at `source_frame` appears at output frame `target_frame`.
struct TimeConstraint {
  double source_frame = 0;
  double target_frame = 0;
};

struct WarpOptions {
  std::vector<KeyConstraint> keys;
  std::vector<TimeConstraint> times;
  std::string mode = "offset";          // keys set the offset b (a = 1) or the scale a (b = 0)
  double falloff_frames = 0;            // > 0: a and b return to identity this far outside the keys
  std::string interpolation = "cubic";  // sampling the time-warped motion: linear or cubic
  bool IsValid(std::string* error) const;
};

struct WarpSummary {
  int frames_in = 0, frames_out = 0;
  int keys = 0, time_constraints = 0;
  double max_key_error = 0;  // |theta'(t_i) - theta_i| after warping, channel units
};

// The time warp g as a function of output frame (for inspection and tests): the input
// frame shown at output frame t', and the output length.
struct TimeWarp {
  std::vector<double> target, source;  // knots, target increasing
  std::vector<double> slope;           // dg/dt' at the knots
  int output_frames = 0;
  double operator()(double t_out) const;
};
TimeWarp MakeTimeWarp(const std::vector<TimeConstraint>& times, int input_frames);

Motion WarpMotion(const Skeleton& skel, const Motion& motion, const WarpOptions& opt,
                  WarpSummary* summary = nullptr);

}  // namespace mocap::edit
