// Filters for marker trajectories, applied per marker to each run of consecutive
// samples (gaps are never bridged): a zero-phase Butterworth low-pass, a Hampel spike
// remover, and a weighted (triangular) moving average.
#pragma once
#include <string>
#include <vector>

#include "core/markers.h"

namespace mocap {

struct FilterOptions {
  std::string method = "none";  // none | butterworth | hampel | wma
  double cutoff_hz = 6.0;       // butterworth cut-off
  int order = 4;                // butterworth order, even (2, 4, 6, 8): cascaded sections
  int window = 7;               // hampel / wma window, odd, samples
  double hampel_k = 3.0;        // hampel: spikes beyond k scaled MADs are replaced
  bool IsValid(std::string* error) const;
};

// Zero-phase (forward-backward) Butterworth low-pass of one signal, ends padded by
// odd reflection. The response of the pair is |H|^2 (the cut-off is the -6 dB point of
// the cascade, as with scipy's filtfilt).
std::vector<double> ButterworthZeroPhase(const std::vector<double>& x, double cutoff_hz,
                                         double rate_hz, int order);
// Replaces samples further than k * 1.4826 * MAD from the window's median; returns how many.
int HampelFilter(std::vector<double>* x, int window, double k);
std::vector<double> WeightedMovingAverage(const std::vector<double>& x, int window);

// Filters every marker in place; filled samples are filtered like measured ones.
void FilterTrajectories(MarkerTrajectories* m, const FilterOptions& opt, int* spikes = nullptr);

}  // namespace mocap
