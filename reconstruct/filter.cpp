// Trajectory filters.
#include "reconstruct/filter.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/rotation.h"

namespace mocap {

bool FilterOptions::IsValid(std::string* e) const {
  if (method != "none" && method != "butterworth" && method != "hampel" && method != "wma")
    return *e = "filter must be none, butterworth, hampel or wma", false;
  if (!(cutoff_hz > 0)) return *e = "cut-off must be positive", false;
  if (order < 2 || order > 8 || order % 2) return *e = "order must be 2, 4, 6 or 8", false;
  if (window < 3 || window % 2 == 0 || window > 999) return *e = "window must be odd, 3..999", false;
  if (!(hampel_k > 0)) return *e = "hampel k must be positive", false;
  return true;
}

namespace {

struct Biquad {
  double b0, b1, b2, a1, a2;
  std::vector<double> Run(const std::vector<double>& x) const {
    std::vector<double> y(x.size());
    double x1 = x.empty() ? 0 : x[0], x2 = x1, y1 = x1, y2 = x1;  // start at rest at x[0]
    for (size_t n = 0; n < x.size(); ++n) {
      const double v = b0 * x[n] + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
      x2 = x1;
      x1 = x[n];
      y2 = y1;
      y1 = v;
      y[n] = v;
    }
    return y;
  }
};

// Sections of a digital Butterworth low-pass by the bilinear transform with prewarping.
std::vector<Biquad> Design(double fc, double fs, int order) {
  const double K = std::tan(kPi * fc / fs);
  std::vector<Biquad> s;
  for (int k = 0; k < order / 2; ++k) {
    // Pole pair angle of the analogue prototype.
    const double theta = kPi * (2.0 * k + 1) / (2.0 * order);
    const double q = 1.0 / (2.0 * std::sin(theta));
    const double norm = 1.0 / (1.0 + K / q + K * K);
    Biquad b;
    b.b0 = K * K * norm;
    b.b1 = 2 * b.b0;
    b.b2 = b.b0;
    b.a1 = 2 * (K * K - 1) * norm;
    b.a2 = (1 - K / q + K * K) * norm;
    s.push_back(b);
  }
  return s;
}

}  // namespace

std::vector<double> ButterworthZeroPhase(const std::vector<double>& x, double fc, double fs, int order) {
  if (x.size() < 2) return x;
  if (!(fc < fs / 2)) throw UsageError("butterworth cut-off must be below half the frame rate");
  const auto sections = Design(fc, fs, order);
  // Odd reflection at both ends keeps the ends' value and slope.
  const size_t n = x.size();
  const size_t pad = std::min(n - 1, static_cast<size_t>(3 * order * std::ceil(fs / fc / 4) + 3));
  std::vector<double> ext;
  ext.reserve(n + 2 * pad);
  for (size_t i = pad; i >= 1; --i) ext.push_back(2 * x[0] - x[i]);
  ext.insert(ext.end(), x.begin(), x.end());
  for (size_t i = 1; i <= pad; ++i) ext.push_back(2 * x[n - 1] - x[n - 1 - i]);
  for (const Biquad& b : sections) ext = b.Run(ext);
  std::reverse(ext.begin(), ext.end());
  for (const Biquad& b : sections) ext = b.Run(ext);
  std::reverse(ext.begin(), ext.end());
  return std::vector<double>(ext.begin() + pad, ext.begin() + pad + n);
}

int HampelFilter(std::vector<double>* x, int window, double k) {
  const int n = static_cast<int>(x->size()), h = window / 2;
  const std::vector<double> in = *x;
  int replaced = 0;
  std::vector<double> w, dev;
  for (int i = 0; i < n; ++i) {
    const int a = std::max(0, i - h), b = std::min(n - 1, i + h);
    w.assign(in.begin() + a, in.begin() + b + 1);
    std::nth_element(w.begin(), w.begin() + w.size() / 2, w.end());
    const double med = w[w.size() / 2];
    dev.clear();
    for (int j = a; j <= b; ++j) dev.push_back(std::abs(in[j] - med));
    std::nth_element(dev.begin(), dev.begin() + dev.size() / 2, dev.end());
    const double mad = 1.4826 * dev[dev.size() / 2];
    if (std::abs(in[i] - med) > k * mad && mad > 0) {
      (*x)[i] = med;
      ++replaced;
    }
  }
  return replaced;
}

std::vector<double> WeightedMovingAverage(const std::vector<double>& x, int window) {
  const int n = static_cast<int>(x.size()), h = window / 2;
  std::vector<double> y(n);
  for (int i = 0; i < n; ++i) {
    double s = 0, ws = 0;
    for (int j = std::max(0, i - h); j <= std::min(n - 1, i + h); ++j) {
      const double w = h + 1 - std::abs(j - i);
      s += w * x[j];
      ws += w;
    }
    y[i] = s / ws;
  }
  return y;
}

void FilterTrajectories(MarkerTrajectories* m, const FilterOptions& o, int* spikes) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("filter: " + err);
  int total_spikes = 0;
  if (o.method == "none") {
    if (spikes) *spikes = 0;
    return;
  }
  for (int k = 0; k < m->num_markers(); ++k) {
    int f = 0;
    while (f < m->num_frames) {
      if (!m->valid(f, k)) {
        ++f;
        continue;
      }
      int g = f;
      while (g < m->num_frames && m->valid(g, k)) ++g;
      // Run f..g-1.
      for (int a = 0; a < 3; ++a) {
        std::vector<double> x;
        for (int i = f; i < g; ++i) x.push_back(m->at(i, k)[a]);
        if (o.method == "butterworth") {
          if (x.size() >= 4) x = ButterworthZeroPhase(x, o.cutoff_hz, m->fps, o.order);
        } else if (o.method == "hampel") {
          total_spikes += HampelFilter(&x, o.window, o.hampel_k);
        } else {
          x = WeightedMovingAverage(x, o.window);
        }
        for (int i = f; i < g; ++i) m->at(i, k)[a] = x[i - f];
      }
      f = g;
    }
  }
  if (spikes) *spikes = total_spikes;
}

}  // namespace mocap
