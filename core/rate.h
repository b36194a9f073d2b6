// Frame rates as files carry them: a frame time printed with a few digits (CMU's BVH
// files give .0083333 for 1/120 s) stands for the round rate it was printed from.
#pragma once
#include <cmath>

namespace mocap {

// Whether two frame times are one rate: within 0.1%, so that a time printed with few
// digits still matches.
inline bool SameFrameTime(double a, double b) { return std::abs(a - b) <= 1e-3 * std::abs(b); }

// The rate `rate` stands for: the whole rate r, or the NTSC rate r / 1.001, when it is
// within 2e-5 of it (the rounding of a frame time printed with 7 decimals, as .0083333 is
// 4e-6 from 1/120 s); otherwise `rate` itself. No camera runs 2e-5 from a round rate,
// while 29.97 Hz is 1e-3 from 30 Hz and stands for 30/1.001.
inline double NominalRate(double rate) {
  if (!(rate > 0) || !std::isfinite(rate)) return rate;
  const double whole = std::round(rate);
  const double ntsc = std::round(rate * 1.001) / 1.001;
  for (const double r : {whole, ntsc})
    if (r > 0 && std::abs(rate - r) <= 2e-5 * r) return r;
  return rate;
}

// The number of frames at `fps_out` covering the time span of `frames` frames at
// `fps_in` (both taken at their nominal rates): frame i at time i / fps_out, the last
// no later than the last input frame.
inline double ResampledFrameCount(int frames, double fps_in, double fps_out) {
  if (frames <= 0) return 0;
  return std::floor((frames - 1) * NominalRate(fps_out) / NominalRate(fps_in) * (1 + 1e-12)) + 1;
}

}  // namespace mocap
