#include "eval/calibration.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace iaknn::eval {
namespace {

bool startsWith(const std::string& s, const std::string& p) { return s.rfind(p, 0) == 0; }

bool isBandQuantile(const std::string& s) {
  const auto dot = s.rfind('.');
  return dot != std::string::npos && s.compare(dot, 2, ".p") == 0 &&
         s.find(".speed_") != std::string::npos;
}

}  // namespace

std::map<std::string, double> defaultCalibrationWeights() {
  return {{"time_headway_quantiles", 1.0}, {"space_headway_quantiles", 1.0},
          {"headway_distributions", 1.0},  {"kinematics", 1.0},
          {"stop_and_go", 1.0},            {"lane_changes", 1.0}};
}

std::string calibrationGroup(const std::string& s) {
  if (isBandQuantile(s)) {
    if (startsWith(s, "time_headway_s.")) return "time_headway_quantiles";
    if (startsWith(s, "space_headway_m.")) return "space_headway_quantiles";
  }
  if (startsWith(s, "time_headway_s.speed_") || startsWith(s, "space_headway_m.speed_"))
    return "headway_distributions";
  if (startsWith(s, "traffic.")) return "kinematics";
  if (startsWith(s, "stop_and_go.")) return "stop_and_go";
  if (s == "lane_change.per_vehicle_km" || s == "lane_change.duration_s") return "lane_changes";
  return "";
}

CalibrationScore scoreCalibration(const RealismReport& report,
                                  const std::map<std::string, double>& weights) {
  const auto known = defaultCalibrationWeights();
  for (const auto& [group, w] : weights) {
    if (!known.count(group)) {
      std::string allowed;
      for (const auto& [g, d] : known) allowed += (allowed.empty() ? "" : ", ") + g;
      throw InputError("calibration weight '" + group + "' is unknown; allowed: " + allowed);
    }
    if (!(w >= 0.0) || !std::isfinite(w)) {
      throw InputError("calibration weight '" + group + "': value " + std::to_string(w) +
                       " is not allowed; allowed: a number >= 0");
    }
  }
  CalibrationScore score;
  std::map<std::string, std::pair<double, int>> sums;
  for (const auto& st : report.statistics) {
    const std::string group = calibrationGroup(st.name);
    const auto w = weights.find(group);
    if (group.empty() || w == weights.end() || w->second <= 0.0) continue;
    if (!std::isfinite(st.real)) continue;  // nothing to match
    // Quantiles and distributions need samples; counts and rates do not.
    const bool sampled = st.kind == StatisticKind::kDistribution || isBandQuantile(st.name);
    if (sampled && st.real_n < kMinCalibrationSamples) continue;
    ScoredStatistic s{st.name, group, 0.0, false};
    const double d = st.kind == StatisticKind::kDistribution
                         ? st.observed_distance.ks
                         : std::min(std::abs(st.observed_distance.relative_difference), 2.0);
    s.missing = !std::isfinite(d) || (sampled && st.observed_n < kMinCalibrationSamples);
    s.distance = s.missing ? 1.0 : d;
    sums[group].first += s.distance;
    ++sums[group].second;
    score.statistics.push_back(s);
  }
  double weight_sum = 0.0;
  for (const auto& [group, sum] : sums) {
    const double mean = sum.first / sum.second;
    score.by_group[group] = mean;
    score.total += weights.at(group) * mean;
    weight_sum += weights.at(group);
  }
  score.total = weight_sum > 0.0 ? score.total / weight_sum : 0.0;
  return score;
}

}  // namespace iaknn::eval
