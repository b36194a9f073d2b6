// Signal filters on skeleton motion and marker trajectories: the zero-phase Butterworth
// low-pass (forward-backward, as scipy.signal.filtfilt and MotionBuilder's Butterworth
// filter) and the Gaussian. Rotations are filtered through their unrolled rotation
// signal (edit_rotation.h), never as Euler channels across a wrap.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/markers.h"
#include "core/skeleton.h"

namespace mocap::edit {

struct FilterOptions {
  std::string kind = "butterworth";  // "butterworth" (zero-phase low-pass) or "gaussian"
  double cutoff_hz = 6.0;            // Butterworth: the zero-phase gain is 1/2 here
  int order = 2;                     // Butterworth order of one pass (zero-phase: twice)
  double sigma_seconds = 0.025;      // Gaussian: standard deviation in seconds
  bool rotations = true;             // filter rotation channels
  bool positions = true;             // filter position channels (and marker coordinates)
  bool IsValid(std::string* error) const;
};

// One second-order (or first-order: b2 = a2 = 0) section, a0 = 1, unit gain at DC.
struct Biquad {
  double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;
};
// The digital Butterworth low-pass of `order` (1..8) by the bilinear transform with
// pre-warping, as second-order sections; cutoff is where one pass has gain 1/sqrt(2).
std::vector<Biquad> ButterworthLowPass(int order, double cutoff_hz, double fps);
// Gain of the zero-phase (forward-backward) filter at `freq_hz`: |H|^2.
double ZeroPhaseGain(const std::vector<Biquad>& sections, double freq_hz, double fps);
// Normalised Gaussian kernel, radius ceil(4 sigma) frames.
std::vector<double> GaussianKernel(double sigma_frames);

// Filters one signal in place. The ends are extended by odd reflection (2 x_0 - x_k), so
// that a straight line passes unchanged and the ends do not droop; the Butterworth
// passes start from the steady state of their first value (scipy's filtfilt does the
// same with lfilter_zi).
void FilterSignal(const FilterOptions& opt, double fps, Eigen::Ref<Eigen::VectorXd> x);

// Filtered motion: position channels as signals, rotations as unrolled rotation signals
// (3-axis joints) or unwrapped angles (1- and 2-axis joints).
Motion FilterMotion(const Skeleton& skel, const Motion& motion, const FilterOptions& opt);
// Filtered marker coordinates; each gap-free run of a marker is filtered on its own and
// gaps stay gaps.
MarkerTrajectories FilterMarkers(const MarkerTrajectories& m, const FilterOptions& opt);

// The signal extended by `pad` samples at both ends by odd reflection (repeatedly when
// pad >= n). Shared with the multiresolution filter bank.
Eigen::VectorXd OddExtend(const Eigen::Ref<const Eigen::VectorXd>& x, int pad);

}  // namespace mocap::edit
