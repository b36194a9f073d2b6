// Motion signal processing (Bruderlin and Williams, SIGGRAPH 1995): a multiresolution
// filter bank on every degree of freedom. The low-pass sequence G_0 = signal,
// G_{k+1} = w_k * G_k convolves with the kernel (1/16, 1/4, 3/8, 1/4, 1/16) expanded by
// 2^k - 1 zeros between its taps; band k is L_k = G_k - G_{k+1}; the edited signal is
// g_dc G_fb + sum_k g_k L_k, which is the signal itself when every gain is 1.
// Rotations of 3-axis joints go through the unrolled rotation signal (edit_rotation.h).
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/skeleton.h"

namespace mocap::edit {

struct MspOptions {
  std::vector<double> gains;         // per band, finest (highest frequencies) first; missing: 1
  double dc_gain = 1.0;              // gain of the lowest band G_fb
  int levels = 0;                    // bands fb; 0: the most with 2^fb <= frames
  std::string boundary = "reflect";  // signal ends: "reflect" (odd, 2 x_0 - x_k) or "hold"
  bool rotations = true;             // process rotation channels
  bool positions = true;             // process position channels
  std::vector<std::string> joints;   // only these joints (empty: all)
  bool IsValid(std::string* error) const;
};

struct MspSummary {
  int levels = 0;                    // bands used
  std::vector<double> band_rms;      // per band, RMS over the processed signals (radians/metres)
};

// The band count for a signal of `frames`: the largest fb with 2^fb <= frames.
int MspLevels(int frames);
// Bands L_0..L_{levels-1} followed by G_levels, each the length of x.
std::vector<Eigen::VectorXd> MspBands(const Eigen::VectorXd& x, int levels,
                                      const std::string& boundary);

Motion MultiresolutionFilter(const Skeleton& skel, const Motion& motion, const MspOptions& opt,
                             MspSummary* summary = nullptr);

}  // namespace mocap::edit
