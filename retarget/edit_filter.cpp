// Zero-phase Butterworth and Gaussian filters on motion and markers.
#include "retarget/edit_filter.h"

#include <cmath>
#include <cstdio>
#include <complex>

#include "core/error.h"
#include "retarget/edit_rotation.h"

namespace mocap::edit {

bool FilterOptions::IsValid(std::string* e) const {
  if (kind != "butterworth" && kind != "gaussian") return *e = "filter must be butterworth, gaussian or unroll", false;
  if (kind == "butterworth") {
    if (!(order >= 1 && order <= 8)) return *e = "Butterworth order must be 1..8", false;
    if (!(cutoff_hz > 0 && std::isfinite(cutoff_hz))) return *e = "cutoff must be > 0 Hz", false;
  } else if (!(sigma_seconds > 0 && sigma_seconds < 60)) {
    return *e = "Gaussian sigma must be in (0, 60) s", false;
  }
  return true;
}

std::vector<Biquad> ButterworthLowPass(int order, double fc, double fps) {
  if (!(order >= 1 && order <= 8)) throw Error("Butterworth: order must be 1..8");
  if (!(fc > 0 && fc < 0.5 * fps)) {
    char buf[160];
    std::snprintf(buf, sizeof(buf), "Butterworth: the cutoff (%g Hz) must be above 0 and below half the frame rate (%g Hz)",
                  fc, 0.5 * fps);
    throw Error(buf);
  }
  // Pre-warped analogue cutoff, poles on its circle, mapped by z = (2fs + s) / (2fs - s).
  const double fs2 = 2.0 * fps;
  const double wc = fs2 * std::tan(kPi * fc / fps);
  std::vector<Biquad> out;
  for (int k = 0; k < order / 2; ++k) {
    const double ang = kPi * (2.0 * k + 1 + order) / (2.0 * order);
    const std::complex<double> s = wc * std::complex<double>(std::cos(ang), std::sin(ang));
    const std::complex<double> z = (fs2 + s) / (fs2 - s);
    Biquad b;
    b.a1 = -2.0 * z.real();
    b.a2 = std::norm(z);
    const double g = (1.0 + b.a1 + b.a2) / 4.0;  // two zeros at z = -1, unit gain at DC
    b.b0 = g;
    b.b1 = 2 * g;
    b.b2 = g;
    out.push_back(b);
  }
  if (order % 2) {
    const double z = (fs2 - wc) / (fs2 + wc);  // the real pole s = -wc
    Biquad b;
    b.a1 = -z;
    b.b0 = b.b1 = (1.0 - z) / 2.0;
    out.push_back(b);
  }
  return out;
}

double ZeroPhaseGain(const std::vector<Biquad>& sec, double f, double fps) {
  const std::complex<double> z1 = std::polar(1.0, -2.0 * kPi * f / fps);  // z^-1
  std::complex<double> h = 1.0;
  for (const Biquad& b : sec)
    h *= (b.b0 + b.b1 * z1 + b.b2 * z1 * z1) / (1.0 + b.a1 * z1 + b.a2 * z1 * z1);
  return std::norm(h);
}

std::vector<double> GaussianKernel(double sigma) {
  const int r = std::max(1, static_cast<int>(std::ceil(4.0 * sigma)));
  std::vector<double> k(2 * r + 1);
  double sum = 0;
  for (int i = -r; i <= r; ++i) sum += k[i + r] = std::exp(-0.5 * i * i / (sigma * sigma));
  for (double& v : k) v /= sum;
  return k;
}

Eigen::VectorXd OddExtend(const Eigen::Ref<const Eigen::VectorXd>& x, int pad) {
  const int n = static_cast<int>(x.size());
  Eigen::VectorXd e(n + 2 * pad);
  for (int i = -pad; i < n + pad; ++i) {
    // Unfold repeated reflections: ext(i) = offset + sign * x[j].
    double offset = 0, sign = 1;
    int j = i;
    while (n > 1 && (j < 0 || j > n - 1)) {
      if (j < 0) {
        offset += sign * 2 * x[0];
        j = -j;
      } else {
        offset += sign * 2 * x[n - 1];
        j = 2 * (n - 1) - j;
      }
      sign = -sign;
    }
    e[i + pad] = n > 1 ? offset + sign * x[j] : x[0];
  }
  return e;
}

namespace {

void RunSections(const std::vector<Biquad>& sec, Eigen::VectorXd* y, bool backward) {
  const int n = static_cast<int>(y->size());
  if (n == 0) return;
  for (const Biquad& b : sec) {
    const double u = backward ? (*y)[n - 1] : (*y)[0];
    // Direct form II transposed, started in the steady state of a constant u.
    double z2 = (b.b2 - b.a2) * u;
    double z1 = (b.b1 - b.a1) * u + z2;
    for (int s = 0; s < n; ++s) {
      const int i = backward ? n - 1 - s : s;
      const double xi = (*y)[i];
      const double yi = b.b0 * xi + z1;
      z1 = b.b1 * xi - b.a1 * yi + z2;
      z2 = b.b2 * xi - b.a2 * yi;
      (*y)[i] = yi;
    }
  }
}

}  // namespace

void FilterSignal(const FilterOptions& opt, double fps, Eigen::Ref<Eigen::VectorXd> x) {
  const int n = static_cast<int>(x.size());
  if (n < 2) return;
  if (opt.kind == "butterworth") {
    const auto sec = ButterworthLowPass(opt.order, opt.cutoff_hz, fps);
    // Long enough for the passes' start-up transients to decay below 1e-12 of the
    // signal (the slowest pole's radius r: r^pad < 1e-12), so a straight line passes.
    double r = 0;
    for (const Biquad& b : sec) r = std::max(r, b.a2 > 0 ? std::sqrt(b.a2) : std::abs(b.a1));
    const int pad = std::clamp(static_cast<int>(std::ceil(std::log(1e-12) / std::log(std::max(r, 1e-3)))),
                               3 * (opt.order + 1), 100000);
    Eigen::VectorXd e = OddExtend(x, pad);
    RunSections(sec, &e, false);
    RunSections(sec, &e, true);
    x = e.segment(pad, n);
  } else {
    const auto k = GaussianKernel(opt.sigma_seconds * fps);
    const int r = static_cast<int>(k.size() / 2);
    const Eigen::VectorXd e = OddExtend(x, r);
    for (int i = 0; i < n; ++i) {
      double s = 0;
      for (int t = -r; t <= r; ++t) s += k[t + r] * e[i + r + t];
      x[i] = s;
    }
  }
}

Motion FilterMotion(const Skeleton& skel, const Motion& motion, const FilterOptions& opt) {
  std::string err;
  if (!opt.IsValid(&err)) throw Error("filter: " + err);
  if (motion.num_frames < 2) return motion;
  const double fps = 1.0 / motion.frame_time;
  const MotionSignals s = ToSignals(skel, motion);
  Eigen::MatrixXd x = s.x;
  const int ns = static_cast<int>(s.layout.scalars.size());
  for (int c = 0; c < x.cols(); ++c) {
    const bool angle = c >= ns || s.layout.scalar_is_angle[c];
    if (angle ? !opt.rotations : !opt.positions) continue;
    FilterSignal(opt, fps, x.col(c));
  }
  return FromSignals(s, x, motion);
}

MarkerTrajectories FilterMarkers(const MarkerTrajectories& m, const FilterOptions& opt) {
  std::string err;
  if (!opt.IsValid(&err)) throw Error("filter: " + err);
  MarkerTrajectories out = m;
  if (!opt.positions) return out;
  for (int k = 0; k < m.num_markers(); ++k) {
    int f = 0;
    while (f < m.num_frames) {
      if (!m.valid(f, k)) {
        ++f;
        continue;
      }
      int e = f;
      while (e < m.num_frames && m.valid(e, k)) ++e;
      for (int axis = 0; axis < 3; ++axis) {
        Eigen::VectorXd v(e - f);
        for (int i = f; i < e; ++i) v[i - f] = m.at(i, k)[axis];
        FilterSignal(opt, m.fps, v);
        for (int i = f; i < e; ++i) out.at(i, k)[axis] = v[i - f];
      }
      f = e;
    }
  }
  return out;
}

}  // namespace mocap::edit
