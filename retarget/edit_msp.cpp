// Multiresolution filter bank on motion (Bruderlin and Williams 1995).
#include "retarget/edit_msp.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "retarget/edit_filter.h"
#include "retarget/edit_rotation.h"

namespace mocap::edit {

bool MspOptions::IsValid(std::string* e) const {
  for (double g : gains)
    if (!std::isfinite(g)) return *e = "gains must be finite", false;
  if (!std::isfinite(dc_gain)) return *e = "the DC gain must be finite", false;
  if (levels < 0 || levels > 30) return *e = "levels must be 0..30", false;
  if (boundary != "reflect" && boundary != "hold") return *e = "boundary must be reflect or hold", false;
  return true;
}

int MspLevels(int frames) {
  int fb = 0;
  while (fb < 30 && (int64_t{1} << (fb + 1)) <= frames) ++fb;
  return fb;
}

std::vector<Eigen::VectorXd> MspBands(const Eigen::VectorXd& x, int levels, const std::string& boundary) {
  static constexpr double kKernel[5] = {1.0 / 16, 1.0 / 4, 3.0 / 8, 1.0 / 4, 1.0 / 16};
  const int n = static_cast<int>(x.size());
  std::vector<Eigen::VectorXd> out;
  Eigen::VectorXd g = x;
  for (int k = 0; k < levels; ++k) {
    const int step = 1 << k;  // taps 2^k apart: 2^k - 1 zeros between them
    const int pad = 2 * step;
    Eigen::VectorXd e;
    if (boundary == "hold") {
      e.resize(n + 2 * pad);
      e.head(pad).setConstant(g[0]);
      e.segment(pad, n) = g;
      e.tail(pad).setConstant(g[n - 1]);
    } else {
      e = OddExtend(g, pad);
    }
    Eigen::VectorXd next(n);
    for (int i = 0; i < n; ++i) {
      double s = 0;
      for (int t = 0; t < 5; ++t) s += kKernel[t] * e[pad + i + (t - 2) * step];
      next[i] = s;
    }
    out.push_back(g - next);
    g = std::move(next);
  }
  out.push_back(g);
  return out;
}

Motion MultiresolutionFilter(const Skeleton& skel, const Motion& motion, const MspOptions& opt,
                             MspSummary* summary) {
  std::string err;
  if (!opt.IsValid(&err)) throw Error("msp: " + err);
  const int n = motion.num_frames;
  const int fb = opt.levels > 0 ? opt.levels : MspLevels(n);
  if (opt.levels > 0 && (int64_t{1} << opt.levels) > n)
    throw UsageError("msp: " + std::to_string(opt.levels) + " bands need at least " +
                std::to_string(1 << opt.levels) + " frames; the motion has " + std::to_string(n));
  if (static_cast<int>(opt.gains.size()) > fb)
    throw UsageError("msp: " + std::to_string(opt.gains.size()) + " gains given but a motion of " +
                std::to_string(n) + " frames has " + std::to_string(fb) + " bands");
  if (n < 2) return motion;
  std::vector<char> joint_on(skel.num_joints(), opt.joints.empty());
  for (const std::string& name : opt.joints) {
    const int j = skel.Find(name);
    if (j < 0) throw Error("msp: no joint named " + name);
    joint_on[j] = 1;
  }
  const MotionSignals s = ToSignals(skel, motion);
  const ChannelLayout& L = s.layout;
  const int ns = static_cast<int>(L.scalars.size());
  // Which joint owns each signal column.
  std::vector<int> owner(L.num_signals());
  for (int j = 0; j < skel.num_joints(); ++j) {
    const Joint& J = skel.joints[j];
    for (int c = 0; c < ns; ++c)
      if (L.scalars[c] >= J.first_channel && L.scalars[c] < J.first_channel + int(J.channels.size())) owner[c] = j;
  }
  for (size_t r = 0; r < L.rotations.size(); ++r)
    for (int t = 0; t < 3; ++t) owner[ns + 3 * r + t] = L.rotations[r].joint;

  Eigen::MatrixXd x = s.x;
  std::vector<double> energy(fb + 1, 0.0);
  long count = 0;
  for (int c = 0; c < x.cols(); ++c) {
    const bool angle = c >= ns || L.scalar_is_angle[c];
    if ((angle ? !opt.rotations : !opt.positions) || !joint_on[owner[c]]) continue;
    const auto bands = MspBands(s.x.col(c), fb, opt.boundary);
    Eigen::VectorXd y = opt.dc_gain * bands[fb];
    for (int k = fb - 1; k >= 0; --k) {
      const double g = k < static_cast<int>(opt.gains.size()) ? opt.gains[k] : 1.0;
      y += g * bands[k];
    }
    for (int k = 0; k <= fb; ++k) energy[k] += bands[k].squaredNorm();
    count += n;
    x.col(c) = y;
  }
  if (summary) {
    summary->levels = fb;
    summary->band_rms.assign(fb + 1, 0.0);
    for (int k = 0; k <= fb; ++k) summary->band_rms[k] = count ? std::sqrt(energy[k] / count) : 0.0;
  }
  return FromSignals(s, x, motion);
}

}  // namespace mocap::edit
