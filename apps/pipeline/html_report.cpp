// HTML reports with inline SVG pictures: one file, readable offline, printable.
#include "apps/pipeline/html_report.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <numeric>
#include <sstream>

#include "core/fileio.h"
#include "reconstruct/reconstruct.h"

namespace mocap {

namespace {

std::string Esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

std::string Num(double v, int digits = 2) {
  if (!std::isfinite(v)) return "–";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// Green, yellow, red over [0, max].
std::string Ramp(double v, double max) {
  const double t = std::clamp(max > 0 ? v / max : 0.0, 0.0, 1.0);
  const double g[3] = {46, 204, 113}, y[3] = {241, 196, 15}, r[3] = {231, 76, 60};
  const double* a = t < 0.5 ? g : y;
  const double* b = t < 0.5 ? y : r;
  const double u = t < 0.5 ? 2 * t : 2 * (t - 0.5);
  char s[32];
  std::snprintf(s, sizeof s, "rgb(%d,%d,%d)", int(a[0] + (b[0] - a[0]) * u), int(a[1] + (b[1] - a[1]) * u),
                int(a[2] + (b[2] - a[2]) * u));
  return s;
}

// A small SVG writer: a picture in its own pixel units, scaled to the page's width.
class Svg {
 public:
  Svg(double w, double h, const std::string& label) : w_(w), h_(h) {
    o_ << "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 " << w << " " << h
       << "\" role=\"img\" aria-label=\"" << Esc(label) << "\">";
  }
  void Rect(double x, double y, double w, double h, const std::string& fill, const std::string& extra = "") {
    o_ << "<rect x=\"" << Num(x, 1) << "\" y=\"" << Num(y, 1) << "\" width=\"" << Num(std::max(w, 0.0), 1)
       << "\" height=\"" << Num(std::max(h, 0.0), 1) << "\" fill=\"" << fill << "\" " << extra << "/>";
  }
  void Line(double x0, double y0, double x1, double y1, const std::string& stroke, double width = 1,
            const std::string& extra = "") {
    o_ << "<line x1=\"" << Num(x0, 1) << "\" y1=\"" << Num(y0, 1) << "\" x2=\"" << Num(x1, 1) << "\" y2=\""
       << Num(y1, 1) << "\" stroke=\"" << stroke << "\" stroke-width=\"" << width << "\" " << extra << "/>";
  }
  void Circle(double x, double y, double r, const std::string& fill) {
    o_ << "<circle cx=\"" << Num(x, 1) << "\" cy=\"" << Num(y, 1) << "\" r=\"" << r << "\" fill=\"" << fill << "\"/>";
  }
  void Text(double x, double y, const std::string& t, const std::string& extra = "") {
    o_ << "<text x=\"" << Num(x, 1) << "\" y=\"" << Num(y, 1) << "\" " << extra << ">" << Esc(t) << "</text>";
  }
  void Polyline(const std::vector<std::pair<double, double>>& p, const std::string& stroke, double width = 1.5) {
    o_ << "<polyline fill=\"none\" stroke=\"" << stroke << "\" stroke-width=\"" << width << "\" points=\"";
    for (const auto& [x, y] : p) o_ << Num(x, 1) << "," << Num(y, 1) << " ";
    o_ << "\"/>";
  }
  void Raw(const std::string& s) { o_ << s; }
  std::string Str() { return o_.str() + "</svg>"; }
  double w() const { return w_; }
  double h() const { return h_; }

 private:
  double w_, h_;
  std::ostringstream o_;
};

// A "nice" tick step for a range.
double TickStep(double range, int ticks) {
  if (range <= 0) return 1;
  const double raw = range / ticks, p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (raw <= m * p) return m * p;
  return 10 * p;
}

// Axes of a chart area [x0,x1]x[y0,y1] for data [a,b]x[c,d].
struct Axes {
  double x0, y0, x1, y1, a, b, c, d;
  double X(double v) const { return x0 + (b > a ? (v - a) / (b - a) : 0) * (x1 - x0); }
  double Y(double v) const { return y1 - (d > c ? (v - c) / (d - c) : 0) * (y1 - y0); }
  void Draw(Svg* s, const std::string& xlabel, const std::string& ylabel) const {
    s->Line(x0, y1, x1, y1, "#555");
    s->Line(x0, y0, x0, y1, "#555");
    const double xs = TickStep(b - a, 8), ys = TickStep(d - c, 5);
    for (double v = std::ceil(a / xs) * xs; v <= b + 1e-9; v += xs) {
      s->Line(X(v), y1, X(v), y1 + 4, "#555");
      s->Text(X(v), y1 + 16, Num(v, xs < 1 ? 1 : 0), "text-anchor=\"middle\" class=\"tick\"");
    }
    for (double v = std::ceil(c / ys) * ys; v <= d + 1e-9; v += ys) {
      s->Line(x0 - 4, Y(v), x1, Y(v), "#ddd", 1);
      s->Text(x0 - 7, Y(v) + 4, Num(v, ys < 1 ? (ys < 0.1 ? 2 : 1) : 0), "text-anchor=\"end\" class=\"tick\"");
    }
    s->Text((x0 + x1) / 2, y1 + 34, xlabel, "text-anchor=\"middle\" class=\"axis\"");
    s->Text(14, (y0 + y1) / 2, ylabel,
            "text-anchor=\"middle\" class=\"axis\" transform=\"rotate(-90 14 " + Num((y0 + y1) / 2, 1) + ")\"");
  }
};

// Histogram of `v` over [0, max] in `bins` bins, with an optional marked value.
std::string Histogram(const std::vector<double>& v, double lo, double hi, int bins, const std::string& xlabel,
                      const std::string& label, double mark = NAN, const std::string& mark_text = "") {
  std::vector<int> h(bins, 0);
  int over = 0;
  for (double x : v) {
    if (!std::isfinite(x)) continue;
    int b = static_cast<int>(std::floor((x - lo) / (hi - lo) * bins));
    if (b >= bins) ++over, b = bins - 1;
    h[std::clamp(b, 0, bins - 1)]++;
  }
  const int top = std::max(1, *std::max_element(h.begin(), h.end()));
  Svg s(720, 260, label);
  Axes ax{60, 12, 700, 210, lo, hi, 0, static_cast<double>(top) * 1.08};
  ax.Draw(&s, xlabel, "samples");
  const double bw = (ax.x1 - ax.x0) / bins;
  for (int b = 0; b < bins; ++b)
    s.Rect(ax.x0 + b * bw + 0.5, ax.Y(h[b]), bw - 1, ax.y1 - ax.Y(h[b]), "#4e79a7");
  if (std::isfinite(mark)) {
    s.Line(ax.X(mark), ax.y0, ax.X(mark), ax.y1, "#e15759", 2, "stroke-dasharray=\"5 3\"");
    s.Text(ax.X(mark) + 4, ax.y0 + 12, mark_text, "class=\"note\" fill=\"#e15759\"");
  }
  if (over > 0) s.Text(ax.x1, ax.y0 + 12, std::to_string(over) + " beyond the last bin", "text-anchor=\"end\" class=\"note\"");
  return s.Str();
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

const char* kStyle = R"(<style>
body{font:14px/1.45 system-ui,sans-serif;color:#222;max-width:1100px;margin:1.5em auto;padding:0 1em}
h1{font-size:1.5em;margin-bottom:0.1em}h2{font-size:1.15em;margin-top:1.8em;border-bottom:1px solid #ddd}
.sub{color:#666;margin-top:0}svg{width:100%;height:auto;display:block;margin:0.4em 0}
svg text{font:12px system-ui,sans-serif;fill:#333}svg .tick{font-size:11px;fill:#555}svg .axis{font-size:12px}
svg .note{font-size:11px}table{border-collapse:collapse;margin:0.5em 0;font-variant-numeric:tabular-nums}
th,td{padding:0.2em 0.7em;border-bottom:1px solid #eee;text-align:right}th:first-child,td:first-child{text-align:left}
th{background:#f6f6f6}.bad{color:#c0392b;font-weight:600}.ok{color:#1e8449}
.cards{display:flex;flex-wrap:wrap;gap:0.8em}.card{border:1px solid #ddd;border-radius:4px;padding:0.5em 0.9em;min-width:9em}
.card b{display:block;font-size:1.3em}.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(330px,1fr));gap:1em}
.legend span{display:inline-block;width:0.9em;height:0.9em;margin:0 0.3em 0 1em;vertical-align:-0.1em}
.warn{background:#fff4e5;border-left:4px solid #e67e22;padding:0.4em 0.8em}
</style>)";

std::string Page(const std::string& title, const std::string& source, const std::string& body) {
  return "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + Esc(title) + "</title>" +
         kStyle + "</head><body><h1>" + Esc(title) + "</h1>" +
         (source.empty() ? "" : "<p class=\"sub\">" + Esc(source) + "</p>") + body + "</body></html>\n";
}

std::string Card(const std::string& name, const std::string& value, const std::string& cls = "") {
  return "<div class=\"card\">" + Esc(name) + "<b class=\"" + cls + "\">" + Esc(value) + "</b></div>";
}

std::string FiguresTable(const Report* r) {
  if (!r || r->figures().empty()) return "";
  std::string t = "<h2>Figures</h2><table><tr><th>stage</th><th>figure</th><th>value</th><th>unit</th></tr>";
  for (const Figure& f : r->figures())
    t += "<tr><td>" + Esc(f.stage) + "</td><td style=\"text-align:left\">" + Esc(f.name) + "</td><td>" +
         Num(f.value, std::abs(f.value) >= 100 ? 1 : 3) + "</td><td>" + Esc(f.unit) + "</td></tr>";
  return t + "</table>";
}

}  // namespace

// ---------------------------------------------------------------------------
// Reconstruction

std::vector<double> LabelConfidence(const MarkerTrajectories& m, const LabelConfidenceOptions& o,
                                    std::vector<int>* first_bad) {
  const int M = m.num_markers(), F = m.num_frames;
  std::vector<double> conf(M, NAN);
  if (first_bad) first_bad->assign(M, -1);
  std::vector<double> d;
  for (int i = 0; i < M; ++i) {
    if (!m.labels[i].empty() && m.labels[i][0] == '*') continue;
    int seen_i = 0;
    for (int f = 0; f < F; ++f) seen_i += m.valid(f, i);
    if (seen_i == 0) continue;
    // Partners: the labelled markers whose distance to this one varies least.
    std::vector<std::pair<double, int>> cand;  // (MAD of the distance, marker)
    std::vector<double> medians(M, NAN);
    for (int j = 0; j < M; ++j) {
      if (j == i || (!m.labels[j].empty() && m.labels[j][0] == '*')) continue;
      d.clear();
      for (int f = 0; f < F; ++f)
        if (m.valid(f, i) && m.valid(f, j)) d.push_back((m.at(f, i) - m.at(f, j)).norm());
      if (d.size() < std::max<size_t>(3, size_t(o.min_shared * seen_i))) continue;
      const double med = Quantile(d, 0.5);
      for (double& x : d) x = std::abs(x - med);
      cand.push_back({Quantile(d, 0.5), j});
      medians[j] = med;
    }
    // Only partners that are rigid for most of the take: a marker on the next segment
    // moves with the joint angle and would raise false alarms.
    std::sort(cand.begin(), cand.end());
    while (!cand.empty() && cand.back().first > o.rigid_mad_m) cand.pop_back();
    if (cand.empty()) continue;
    cand.resize(std::min<size_t>(cand.size(), size_t(o.partners)));
    int good = 0, total = 0;
    for (int f = 0; f < F; ++f) {
      if (!m.valid(f, i)) continue;
      // Doubtful when most partners disagree: a wrong label moves the marker away from
      // nearly all of them, one partner that is less rigid than it looked does not.
      int n = 0, off = 0;
      for (const auto& [mad, j] : cand) {
        if (!m.valid(f, j)) continue;
        ++n;
        off += std::abs((m.at(f, i) - m.at(f, j)).norm() - medians[j]) > o.tolerance_m;
      }
      if (n == 0) continue;
      const bool ok = 2 * off < n || (n == 1 && off == 0);
      ++total;
      good += ok;
      if (!ok && first_bad && (*first_bad)[i] < 0) (*first_bad)[i] = f;
    }
    if (total > 0) conf[i] = double(good) / total;
  }
  return conf;
}

void WriteReconstructionReportHtml(const std::string& path, const MarkerTrajectories& m, const Report* figures,
                                   const std::string& source) {
  const int M = m.num_markers(), F = m.num_frames;
  int labelled = 0;
  for (const auto& l : m.labels) labelled += !(l.size() && l[0] == '*');
  std::vector<int> seen(F, 0), filled(F, 0);
  std::vector<double> residuals;
  std::vector<int> cams_hist(33, 0);
  bool any_cams = false;
  struct Row {
    int present = 0, filled = 0, gaps = 0, longest = 0;
    double res_sum = 0, res_max = 0;
    int res_n = 0;
  };
  std::vector<Row> rows(M);
  long present_labelled = 0, filled_all = 0;
  for (int k = 0; k < M; ++k) {
    Row& r = rows[k];
    int run = 0;
    for (int f = 0; f < F; ++f) {
      const size_t i = m.index(f, k);
      if (!m.valid(f, k)) {
        if (f > 0 && m.valid(f - 1, k)) run = 0;
        ++run;
        if (run == 1) ++r.gaps;
        r.longest = std::max(r.longest, run);
        continue;
      }
      run = 0;
      ++r.present;
      ++seen[f];
      const float res = i < m.residual.size() ? m.residual[i] : -1;
      if (res == 0) ++r.filled, ++filled[f], ++filled_all;
      if (res > 0) {
        residuals.push_back(res);
        r.res_sum += res, ++r.res_n, r.res_max = std::max<double>(r.res_max, res);
      }
      if (i < m.cameras.size() && m.cameras[i]) {
        any_cams = true;
        cams_hist[std::min(32, std::popcount(m.cameras[i]))]++;
      }
    }
    // A gap that covers the whole take is not a gap but a marker never seen.
    if (r.present == 0) r.gaps = 0;
    if (!(m.labels[k].size() && m.labels[k][0] == '*')) present_labelled += r.present;
  }
  // Gaps at the very start or end of the take count as gaps too (the marker is missing).
  std::vector<int> first_bad;
  const std::vector<double> conf = LabelConfidence(m, {}, &first_bad);

  std::string b;
  const double complete = labelled && F ? 100.0 * present_labelled / (double(labelled) * F) : 0;
  const double res_rms = residuals.empty() ? NAN
      : std::sqrt(std::accumulate(residuals.begin(), residuals.end(), 0.0,
                                  [](double a, double x) { return a + x * x; }) / residuals.size());
  double conf_min = NAN;
  int low_conf = 0;
  for (double c : conf)
    if (std::isfinite(c)) conf_min = std::isfinite(conf_min) ? std::min(conf_min, c) : c, low_conf += c < 0.95;
  b += "<div class=\"cards\">" + Card("frames", std::to_string(F) + " @ " + Num(m.fps, 0) + " Hz") +
       Card("duration", Num(m.fps > 0 ? F / m.fps : 0, 2) + " s") +
       Card("labelled markers", std::to_string(labelled)) +
       Card("unlabelled trajectories", std::to_string(M - labelled), M - labelled ? "bad" : "ok") +
       Card("labelled samples present", Num(complete, 1) + " %", complete < 95 ? "bad" : "ok") +
       Card("gap-filled samples", std::to_string(filled_all)) +
       Card("residual RMS", residuals.empty() ? "no residuals" : Num(res_rms, 2) + " px") +
       Card("markers with label confidence < 95 %", std::to_string(low_conf), low_conf ? "bad" : "ok") + "</div>";
  b += FiguresTable(figures);

  // Markers per frame.
  {
    b += "<h2>Markers per frame</h2><p>Markers present in each frame (blue) and how many of them are "
         "gap-filled (orange); the dashed line is the number of labelled markers.</p>";
    Svg s(1000, 260, "markers per frame");
    const int top = std::max(M, *std::max_element(seen.begin(), seen.end()));
    Axes ax{60, 12, 980, 210, 0, double(std::max(1, F - 1)), 0, top * 1.08};
    ax.Draw(&s, "frame", "markers");
    std::vector<std::pair<double, double>> ps, pf;
    const int step = std::max(1, F / 1000);
    for (int f = 0; f < F; f += step) ps.push_back({ax.X(f), ax.Y(seen[f])}), pf.push_back({ax.X(f), ax.Y(filled[f])});
    s.Line(ax.x0, ax.Y(labelled), ax.x1, ax.Y(labelled), "#888", 1, "stroke-dasharray=\"6 4\"");
    s.Polyline(ps, "#4e79a7");
    s.Polyline(pf, "#f28e2b");
    b += s.Str();
  }

  // Gaps and fills per marker.
  {
    b += "<h2>Gaps and fills per marker</h2><p class=\"legend\"><span style=\"background:#4e79a7\"></span>measured"
         "<span style=\"background:#f28e2b\"></span>gap-filled<span style=\"background:#e8e8e8\"></span>missing</p>";
    const double rowh = 13, top = 6, left = 70, W = 1000;
    Svg s(W, top + rowh * M + 30, "gaps and fills per marker");
    const double fw = (W - left - 10) / std::max(1, F);
    for (int k = 0; k < M; ++k) {
      const double y = top + k * rowh;
      s.Text(left - 6, y + rowh - 3, m.labels[k], "text-anchor=\"end\" class=\"tick\"");
      s.Rect(left, y + 1, fw * F, rowh - 2, "#e8e8e8");
      // Runs of one state as one rectangle each.
      int f = 0;
      while (f < F) {
        const size_t i = m.index(f, k);
        const int state = !m.valid(f, k) ? 0 : (i < m.residual.size() && m.residual[i] == 0 ? 2 : 1);
        int e = f + 1;
        while (e < F) {
          const size_t j = m.index(e, k);
          const int st = !m.valid(e, k) ? 0 : (j < m.residual.size() && m.residual[j] == 0 ? 2 : 1);
          if (st != state) break;
          ++e;
        }
        if (state) s.Rect(left + f * fw, y + 1, (e - f) * fw, rowh - 2, state == 1 ? "#4e79a7" : "#f28e2b");
        f = e;
      }
    }
    Axes ax{left, top, W - 10, top + rowh * M, 0, double(std::max(1, F - 1)), 0, 1};
    const double xs = TickStep(F, 10);
    for (double v = 0; v < F; v += xs) s.Text(ax.X(v), top + rowh * M + 16, Num(v, 0), "text-anchor=\"middle\" class=\"tick\"");
    b += s.Str();
  }

  // Residuals.
  b += "<h2>Residuals</h2>";
  if (residuals.empty()) {
    b += "<p>The trajectories carry no residuals (a TRC file stores none).</p>";
  } else {
    const double p99 = Quantile(residuals, 0.99);
    const double hi = std::max(0.5, std::ceil(p99 * 1.2 * 10) / 10);
    b += "<p>Reprojection residual of every measured sample: median " + Num(Quantile(residuals, 0.5)) + " px, 95th percentile " +
         Num(Quantile(residuals, 0.95)) + " px, largest " + Num(*std::max_element(residuals.begin(), residuals.end())) + " px.</p>";
    b += Histogram(residuals, 0, hi, 40, "residual (px)", "residual histogram");
  }
  if (any_cams) {
    std::vector<double> c;
    for (int n = 0; n <= 32; ++n)
      for (int k = 0; k < cams_hist[n]; ++k) c.push_back(n);
    const int maxc = static_cast<int>(*std::max_element(c.begin(), c.end()));
    b += "<h2>Cameras per sample</h2><p>How many cameras saw each measured sample (more is steadier).</p>";
    b += Histogram(c, -0.5, maxc + 0.5, maxc + 1, "cameras", "cameras per sample");
  }

  // Per marker table with label confidence.
  b += "<h2>Per marker</h2><p>Label confidence: the fraction of a marker's frames in which its distances to the "
       "(up to three) markers rigidly attached to it stay within 15 mm of their usual values (a frame is "
       "doubtful when most of them do not). A swapped or jumping label breaks them; the first such frame is given. A marker with no rigid partner is not "
       "rated (–).</p>";
  b += "<table><tr><th>marker</th><th>present</th><th>gaps</th><th>longest gap (frames)</th><th>filled</th>"
       "<th>residual mean (px)</th><th>residual max (px)</th><th>label confidence</th><th>first doubtful frame</th></tr>";
  for (int k = 0; k < M; ++k) {
    const Row& r = rows[k];
    const double pc = F ? 100.0 * r.present / F : 0;
    const bool lowc = std::isfinite(conf[k]) && conf[k] < 0.95;
    b += "<tr><td>" + Esc(m.labels[k]) + "</td><td class=\"" + (pc < 95 ? "bad" : "") + "\">" + Num(pc, 1) +
         " %</td><td>" + std::to_string(r.gaps) + "</td><td>" + std::to_string(r.longest) + "</td><td>" +
         std::to_string(r.filled) + "</td><td>" + (r.res_n ? Num(r.res_sum / r.res_n, 3) : "–") + "</td><td>" +
         (r.res_n ? Num(r.res_max, 3) : "–") + "</td><td class=\"" + (lowc ? "bad" : "") + "\">" +
         (std::isfinite(conf[k]) ? Num(100 * conf[k], 1) + " %" : "–") + "</td><td>" +
         (first_bad[k] >= 0 ? std::to_string(first_bad[k]) : "–") + "</td></tr>";
  }
  b += "</table>";
  WriteFileAtomic(path, Page("Reconstruction report", source, b));
}

// ---------------------------------------------------------------------------
// Calibration

CalibrationReportData MakeCalibrationReportData(const Rig& rig, const Detections& det,
                                                const calib::WandSummary& s, const calib::WandSpec& wand,
                                                int threads) {
  CalibrationReportData d;
  d.rig = rig;
  d.residuals = s.residuals;
  d.cameras = s.cameras;
  d.warnings = s.warnings;
  d.wand_length_nominal_mm = 1000 * wand.Length();
  CorrespondOptions co;
  co.max_reprojection = 3.0;  // a report shows the rough samples too
  const auto frames = TriangulateFrames(rig, det, co, threads);
  const int n = wand.NumMarkers();
  for (const auto& pts : frames) {
    for (const Point3D& p : pts) {
      d.points_in_world.push_back(p.position);
      d.points_cameras.push_back(std::popcount(p.cameras));
    }
    // Only frames that show exactly the wand: then the end-to-end length is the widest pair.
    if (n >= 2 && static_cast<int>(pts.size()) == n) {
      double L = 0;
      for (size_t i = 0; i < pts.size(); ++i)
        for (size_t j = i + 1; j < pts.size(); ++j) L = std::max(L, (pts[i].position - pts[j].position).norm());
      d.wand_lengths_mm.push_back(1000 * L);
    }
  }
  return d;
}

namespace {

// Residuals of one camera over its image: dots coloured by error, and each cell's mean
// error vector drawn magnified, cells never reached shaded.
std::string ResidualMap(const Camera& cam, int index, const std::vector<calib::Residual>& res, double* rms,
                        int* count, double* coverage) {
  const int W = std::max(1, cam.intrinsics.width), H = std::max(1, cam.intrinsics.height);
  const double scale = 320.0 / W;
  Svg s(W * scale, H * scale + 18, cam.name + " residuals");
  const int G = 8;
  std::vector<Eigen::Vector2d> cell_sum(G * G, Eigen::Vector2d::Zero());
  std::vector<int> cell_n(G * G, 0);
  double sq = 0;
  int n = 0;
  std::string dots;
  for (const auto& r : res) {
    if (r.camera != index) continue;
    ++n;
    sq += r.error.squaredNorm();
    const int cx = std::clamp(int(r.px.x() / W * G), 0, G - 1), cy = std::clamp(int(r.px.y() / H * G), 0, G - 1);
    cell_sum[cy * G + cx] += r.error;
    cell_n[cy * G + cx]++;
  }
  s.Rect(0, 0, W * scale, H * scale, "#fafafa", "stroke=\"#999\"");
  int reached = 0;
  for (int c = 0; c < G * G; ++c) {
    if (cell_n[c] == 0) {
      s.Rect((c % G) * W * scale / G, (c / G) * H * scale / G, W * scale / G, H * scale / G, "#f3d6d2");
    } else {
      ++reached;
    }
  }
  // At most a few thousand dots per camera keep the file small; evenly thinned.
  const int stride = std::max(1, n / 3000);
  int k = 0;
  for (const auto& r : res) {
    if (r.camera != index || (k++ % stride)) continue;
    s.Circle(r.px.x() * scale, r.px.y() * scale, 1.2, Ramp(r.error.norm(), 1.0));
  }
  const double mag = 40;  // error vectors drawn 40 times their length (in image pixels)
  for (int c = 0; c < G * G; ++c) {
    if (cell_n[c] < 3) continue;
    const Eigen::Vector2d mean = cell_sum[c] / cell_n[c];
    const double x = ((c % G) + 0.5) * W / G, y = ((c / G) + 0.5) * H / G;
    s.Line(x * scale, y * scale, (x + mean.x() * mag) * scale, (y + mean.y() * mag) * scale, "#222", 1.5);
    s.Circle(x * scale, y * scale, 1.5, "#222");
  }
  *rms = n ? std::sqrt(sq / n) : NAN;
  *count = n;
  *coverage = double(reached) / (G * G);
  s.Text(4, H * scale + 14, cam.name + ": " + std::to_string(n) + " points, RMS " + Num(*rms, 3) + " px", "class=\"tick\"");
  return s.Str();
}

// Top (X-Y) or side (X-Z) view of the volume: wand points coloured by the cameras that
// saw them, the cameras as dots with names.
std::string VolumeView(const CalibrationReportData& d, int ax1, int ax2, const std::string& label) {
  Eigen::AlignedBox3d box;
  for (const Camera& c : d.rig.cameras)
    if (c.has_pose) box.extend(c.pose.CentreInWorld());
  for (const auto& p : d.points_in_world) box.extend(p);
  if (box.isEmpty()) box.extend(Eigen::Vector3d(-1, -1, 0)), box.extend(Eigen::Vector3d(1, 1, 2));
  const Eigen::Vector3d lo = box.min() - Eigen::Vector3d::Constant(0.3), hi = box.max() + Eigen::Vector3d::Constant(0.3);
  const double w = hi[ax1] - lo[ax1], h = hi[ax2] - lo[ax2];
  const double S = 440.0 / std::max(w, h);
  Svg s(w * S + 70, h * S + 50, label);
  Axes ax{55, 10, 55 + w * S, 10 + h * S, lo[ax1], hi[ax1], lo[ax2], hi[ax2]};
  ax.Draw(&s, std::string(1, "XYZ"[ax1]) + " (m)", std::string(1, "XYZ"[ax2]) + " (m)");
  const size_t stride = std::max<size_t>(1, d.points_in_world.size() / 6000);
  for (size_t i = 0; i < d.points_in_world.size(); i += stride) {
    const auto& p = d.points_in_world[i];
    const int nc = i < d.points_cameras.size() ? d.points_cameras[i] : 2;
    // 2 cameras red, 4 yellow, 6 or more green: the more the steadier.
    s.Circle(ax.X(p[ax1]), ax.Y(p[ax2]), 1.3, Ramp(std::max(0, 6 - nc), 4));
  }
  for (const Camera& c : d.rig.cameras) {
    if (!c.has_pose) continue;
    const Eigen::Vector3d C = c.pose.CentreInWorld();
    s.Circle(ax.X(C[ax1]), ax.Y(C[ax2]), 4, "#222");
    s.Text(ax.X(C[ax1]) + 6, ax.Y(C[ax2]) - 6, c.name, "class=\"tick\"");
  }
  return s.Str();
}

}  // namespace

void WriteCalibrationReportHtml(const std::string& path, const CalibrationReportData& d, const Report* figures) {
  std::string b;
  double sq = 0;
  for (const auto& r : d.residuals) sq += r.error.squaredNorm();
  const double rms = d.residuals.empty() ? NAN : std::sqrt(sq / d.residuals.size());
  double lmean = NAN, lstd = NAN;
  if (!d.wand_lengths_mm.empty()) {
    lmean = std::accumulate(d.wand_lengths_mm.begin(), d.wand_lengths_mm.end(), 0.0) / d.wand_lengths_mm.size();
    double v = 0;
    for (double x : d.wand_lengths_mm) v += (x - lmean) * (x - lmean);
    lstd = std::sqrt(v / d.wand_lengths_mm.size());
  }
  b += "<div class=\"cards\">" + Card("cameras", std::to_string(d.rig.size())) +
       Card("observations", std::to_string(d.residuals.size())) +
       Card("reprojection RMS", Num(rms, 3) + " px", rms > 0.5 ? "bad" : "ok") +
       Card("wand length", std::isfinite(lmean) ? Num(lmean, 2) + " ± " + Num(lstd, 2) + " mm" : "–") +
       (d.wand_length_nominal_mm > 0 ? Card("nominal", Num(d.wand_length_nominal_mm, 1) + " mm") : "") +
       Card("triangulated points", std::to_string(d.points_in_world.size())) + "</div>";
  for (const auto& w : d.warnings) b += "<p class=\"warn\">" + Esc(w) + "</p>";
  b += FiguresTable(figures);

  b += "<h2>Residuals over each camera's image</h2><p>Each observation is a dot coloured by its reprojection "
       "error (green 0, red 1 px or more); black lines are each cell's mean error vector, 40 times magnified "
       "(a pattern that sweeps across the image means the lens model does not fit); pink cells were never "
       "reached by the wand.</p><div class=\"grid\">";
  std::string table = "<table><tr><th>camera</th><th>points</th><th>RMS (px)</th><th>image coverage</th>"
                      "<th>views</th><th>outliers</th><th>ray residual (mm)</th><th>note</th></tr>";
  for (int c = 0; c < d.rig.size(); ++c) {
    double r = 0, cov = 0;
    int n = 0;
    b += "<figure style=\"margin:0\">" + ResidualMap(d.rig.cameras[c], c, d.residuals, &r, &n, &cov) + "</figure>";
    const calib::CameraQuality* q = nullptr;
    for (const auto& cq : d.cameras)
      if (cq.name == d.rig.cameras[c].name) q = &cq;
    table += "<tr><td>" + Esc(d.rig.cameras[c].name) + "</td><td>" + std::to_string(n) + "</td><td class=\"" +
             (r > 0.5 ? "bad" : "") + "\">" + Num(r, 3) + "</td><td class=\"" + (cov < 0.5 ? "bad" : "") + "\">" +
             Num(100 * cov, 0) + " %</td><td>" + (q ? std::to_string(q->views) : "–") + "</td><td>" +
             (q ? std::to_string(q->outliers) : "–") + "</td><td>" + (q ? Num(q->ray_residual_mm, 2) : "–") +
             "</td><td style=\"text-align:left\">" + (q ? Esc(q->warning) : "") + "</td></tr>";
  }
  b += "</div><h2>Per camera</h2>" + table + "</table>";

  b += "<h2>Wand length</h2>";
  if (d.wand_lengths_mm.empty()) {
    b += "<p>No frame showed exactly the wand's markers (or the wand is a single LED).</p>";
  } else {
    const double c = d.wand_length_nominal_mm > 0 ? d.wand_length_nominal_mm : lmean;
    const double half = std::max(2.0, 4 * lstd);
    b += "<p>End-to-end length of the wand triangulated freely in every frame that shows it (" +
         std::to_string(d.wand_lengths_mm.size()) + " frames): the spread is the rig's 3D accuracy along the "
         "wand.</p>";
    b += Histogram(d.wand_lengths_mm, c - half, c + half, 40, "wand length (mm)", "wand length histogram",
                   d.wand_length_nominal_mm > 0 ? d.wand_length_nominal_mm : NAN, "nominal");
  }

  b += "<h2>Coverage of the volume</h2><p>Every triangulated wand marker, seen from above and from the side, "
       "coloured by the number of cameras that saw it (red 2, yellow 4, green 6 or more); black dots are the "
       "cameras. Empty regions were not calibrated.</p><div class=\"grid\">" +
       VolumeView(d, 0, 1, "top view") + VolumeView(d, 0, 2, "side view") + "</div>";
  WriteFileAtomic(path, Page("Calibration report", d.source, b));
}

}  // namespace mocap
