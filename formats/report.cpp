// Report printing and JSON.
#include "formats/report.h"

#include <cmath>
#include <cstdio>

#include "core/fileio.h"

namespace mocap {

void Report::Add(const std::string& stage, const std::string& name, double value,
                 const std::string& unit, const std::string& goal) {
  figures_.push_back({stage, name, value, unit, goal});
}

std::optional<double> Report::Get(const std::string& stage, const std::string& name) const {
  for (const Figure& f : figures_)
    if (f.stage == stage && f.name == name) return f.value;
  return std::nullopt;
}

std::string Report::Table() const {
  size_t ws = 5, wn = 6;
  for (const Figure& f : figures_) {
    ws = std::max(ws, f.stage.size());
    wn = std::max(wn, f.name.size());
  }
  std::string out;
  char buf[512];
  std::snprintf(buf, sizeof(buf), "%-*s  %-*s  %12s  %-6s %s\n", int(ws), "stage", int(wn), "figure",
                "value", "unit", "goal");
  out += buf;
  out += std::string(ws + wn + 34, '-') + "\n";
  for (const Figure& f : figures_) {
    char val[64];
    if (std::isnan(f.value)) std::snprintf(val, sizeof(val), "n/a");
    else if (std::abs(f.value) >= 1e5 || (std::abs(f.value) < 1e-3 && f.value != 0))
      std::snprintf(val, sizeof(val), "%.3e", f.value);
    else std::snprintf(val, sizeof(val), "%.4f", f.value);
    std::snprintf(buf, sizeof(buf), "%-*s  %-*s  %12s  %-6s %s\n", int(ws), f.stage.c_str(), int(wn),
                  f.name.c_str(), val, f.unit.c_str(), f.goal.c_str());
    out += buf;
  }
  return out;
}

nlohmann::json Report::Json() const {
  nlohmann::json j = nlohmann::json::object();
  nlohmann::json figs = nlohmann::json::array();
  for (const Figure& f : figures_) {
    nlohmann::json o = {{"stage", f.stage}, {"name", f.name}, {"unit", f.unit}};
    o["value"] = std::isfinite(f.value) ? nlohmann::json(f.value) : nlohmann::json(nullptr);
    o["goal"] = f.goal.empty() ? nlohmann::json(nullptr) : nlohmann::json(f.goal);
    figs.push_back(o);
  }
  j["figures"] = figs;
  for (auto it = extra_.begin(); it != extra_.end(); ++it) j[it.key()] = it.value();
  return j;
}

void Report::WriteJson(const std::string& path) const { WriteFileAtomic(path, Json().dump(2) + "\n"); }

}  // namespace mocap
