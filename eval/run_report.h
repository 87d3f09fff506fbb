#pragma once
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "eval/online_run.h"
#include "eval/plot.h"

namespace iaknn::eval {

// Per-model metrics in the one schema shared by `evaluate`, `run` and
// `suite`: {name: MetricsAccumulator::toJson() + model_spec + accumulator
// (the exact sums, for merging)}. Duplicate names get "#2", "#3"...
nlohmann::ordered_json perModelJson(const std::vector<std::string>& names,
                                    const std::vector<std::string>& specs,
                                    const std::vector<MetricsAccumulator>& metrics);
// Host 1σ (solid) and 2σ (dashed) coverage per horizon frame of one model
// from MetricsAccumulator::raw(), appended to `out`; nothing when the model
// has no covariance.
void appendCalibrationSeries(const std::string& name, const nlohmann::json& raw, int colour,
                             std::vector<Series>* out);
// The two calibrated reference lines (39.3 % and 86.5 %).
void appendCalibratedReference(std::vector<Series>* out);

// Writes DIR/metrics.json ({meta..., "models": per_model}), DIR/metrics.md
// (host and all-agent tables under `title`), DIR/rmse.png (host RMSE against
// horizon) and, when a model has a covariance, DIR/calibration.png (share of
// host ground truth inside the 1σ and 2σ ellipses per horizon frame, with the
// 39.3 % / 86.5 % a calibrated Gaussian gives). Everything atomically.
// Returns the Markdown text.
std::string writeMetricsReport(const std::filesystem::path& dir, const std::string& title,
                               const std::string& intro, nlohmann::ordered_json meta,
                               const nlohmann::ordered_json& per_model);

// How an online run was started, for its report.
struct OnlineRunInfo {
  std::vector<std::string> model_specs;  // as given (--model)
  std::string backend;
  int threads = 1;
};

// The report of an online run in DIR: metrics.json / .md and the plots
// (writeMetricsReport), run.json (software version, seed, models, sensor,
// the resolved configuration, steps, real-time factor, stage times, counts,
// the video) and scenario.resolved.yaml. Returns the metrics Markdown.
std::string writeOnlineRunReport(const std::filesystem::path& dir, const sim::Scenario& scenario,
                                 const OnlineRunOptions& o, const OnlineRunResult& r,
                                 const OnlineRunInfo& info);

}  // namespace iaknn::eval
