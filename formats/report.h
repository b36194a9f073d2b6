// Quality figures of a command: printed as a short table and written as JSON with
// --report FILE.json. Each figure has a stage, a name, a value, a unit and optionally
// the goal it is held to.
#pragma once
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace mocap {

struct Figure {
  std::string stage;
  std::string name;
  double value = 0;
  std::string unit;
  std::string goal;  // e.g. "< 1", empty when none
};

class Report {
 public:
  void Add(const std::string& stage, const std::string& name, double value,
           const std::string& unit, const std::string& goal = "");
  // Extra structured data (per camera figures, counts) kept in the JSON only.
  nlohmann::json& extra() { return extra_; }
  const std::vector<Figure>& figures() const { return figures_; }
  std::optional<double> Get(const std::string& stage, const std::string& name) const;

  std::string Table() const;   // human summary
  nlohmann::json Json() const;
  void WriteJson(const std::string& path) const;  // atomic

 private:
  std::vector<Figure> figures_;
  nlohmann::json extra_ = nlohmann::json::object();
};

}  // namespace mocap
