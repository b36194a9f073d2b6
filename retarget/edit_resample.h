// Sampling a skeleton motion between its frames, and resampling to another frame rate.
// Rotations of 3-axis joints interpolate on the sphere (linear: slerp between
// neighbouring frames; cubic: Catmull-Rom on the unrolled rotation signal), written back
// as Euler angles continuous from frame to frame; positions and 1-/2-axis angles
// interpolate as scalars (angles unwrapped first). Never a lerp of Euler channels
// across a wrap.
#pragma once
#include <string>

#include "core/skeleton.h"
#include "retarget/edit_rotation.h"

namespace mocap::edit {

struct ResampleOptions {
  std::string interpolation = "cubic";  // "cubic" (Catmull-Rom on the sphere) or "linear" (slerp)
  bool IsValid(std::string* error) const;
};

// Evaluates a motion at fractional frame positions.
class MotionSampler {
 public:
  MotionSampler(const Skeleton& skel, const Motion& motion, bool cubic);
  // The frame at fractional position u (clamped to [0, frames - 1]) into `out` (a full
  // frame of values). Rotations are written closest to `near` (a neighbouring output
  // frame), or to the input frame nearest u when `near` is null.
  void Sample(double u, const double* near, double* out) const;
  const MotionSignals& signals() const { return s_; }

 private:
  MotionSignals s_;
  const Motion& m_;
  bool cubic_;
};

// Number of output frames covering the input's time span at the new rate.
int ResampledFrames(int frames, double fps_in, double fps_out);

// The motion at `fps` (output frame i at time i / fps of the input's clock).
// This is the library entry point for `mocap edit resample` and `mocap convert --fps`.
Motion ResampleMotionTo(const Skeleton& skel, const Motion& motion, double fps,
                        const ResampleOptions& opt = {});

}  // namespace mocap::edit
