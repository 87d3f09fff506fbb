#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace iaknn::eval {

// Accumulates prediction errors for one model, for the host and for all
// agents. Scoring is per point (agent, future frame) so that the online
// scorer can add points as ground truth arrives; a prediction's ADE/FDE are
// added when it is complete (or cut short: ADE over what was reached).
//
// rmse at 1..5 s: sqrt of the mean squared displacement at that horizon
// (CS-LSTM convention). ADE: mean displacement over the frames. FDE:
// displacement at the last frame; miss: FDE > 2 m. NLL: ½ log|2πΣ| +
// ½ dᵀΣ⁻¹d. Coverage: share of points with dᵀΣ⁻¹d <= 1 (1σ ellipse) and
// <= 4 (2σ); a calibrated Gaussian gives 39.3 % and 86.5 %.
class MetricsAccumulator {
 public:
  explicit MetricsAccumulator(int horizon_frames = 50, double dt_s = 0.1);

  // One scored point at future frame k (0-based); cov = (σxx, σxy, σyy) or nullptr.
  void addPoint(int k, bool host, double dx, double dy, const float* cov);
  // One prediction's trajectory summary: mean displacement over `frames`
  // reached frames, and the final displacement if the last frame was reached.
  void addTrajectory(bool host, double mean_displacement, bool complete, double final_displacement);
  void addWindow() { ++windows_; }
  void addDropped() { ++dropped_; }

  nlohmann::json toJson() const;
  // RMSE [m] at horizon_s (1..5) for host or all; NaN when no points.
  double rmse(bool host, int horizon_s) const;
  // RMSE over every scored frame of every horizon (the video HUD's running
  // figure); NaN when no points.
  double rmseOverall(bool host) const;

  // The exact sums behind toJson(), so that results of separate runs (suite
  // cells, shards) merge without rounding: merge(fromRaw(a.raw())) adds a.
  nlohmann::json raw() const;
  static MetricsAccumulator fromRaw(const nlohmann::json& raw);  // InputError on a malformed object
  void merge(const MetricsAccumulator& other);  // same horizon and dt
  int horizon() const { return horizon_; }
  std::int64_t windows() const { return windows_; }

  static constexpr double kMissThresholdM = 2.0;

 private:
  struct Group {
    std::vector<double> sq;  // per frame: sum of d²
    std::vector<std::int64_t> n;
    std::vector<double> nll;
    std::vector<std::int64_t> nll_n, in1, in2;
    double ade_sum = 0, fde_sum = 0;
    std::int64_t trajectories = 0, complete = 0, misses = 0;
  };
  nlohmann::json groupJson(const Group& g) const;
  int horizon_;
  double dt_;
  Group host_, all_;
  std::int64_t windows_ = 0, dropped_ = 0;
};

// Markdown table of rmse / ADE / FDE / miss / NLL / coverage, one row per
// model, from {model name: toJson()} for "host" or "all".
std::string metricsMarkdown(const nlohmann::ordered_json& per_model, const std::string& group);

}  // namespace iaknn::eval
