#include "eval/run_report.h"

#include <cmath>

#include "core/atomic_file.h"
#include "core/build_config.h"
#include "eval/plot.h"

namespace iaknn::eval {

void appendCalibrationSeries(const std::string& name, const nlohmann::json& raw, int colour,
                             std::vector<Series>* out) {
  const auto in1 = raw["host"]["in1"].get<std::vector<double>>();
  const auto in2 = raw["host"]["in2"].get<std::vector<double>>();
  const auto n = raw["host"]["nll_n"].get<std::vector<double>>();
  const double dt = raw["dt_s"].get<double>();
  Series a{name + " 1s", {}, {}, false, colour}, b{name + " 2s", {}, {}, true, colour};
  bool any = false;
  for (std::size_t k = 0; k < n.size(); ++k) {
    a.x.push_back((k + 1) * dt);
    b.x.push_back((k + 1) * dt);
    a.y.push_back(n[k] > 0 ? in1[k] / n[k] : NAN);
    b.y.push_back(n[k] > 0 ? in2[k] / n[k] : NAN);
    any |= n[k] > 0;
  }
  if (!any) return;
  out->push_back(a);
  out->push_back(b);
}

void appendCalibratedReference(std::vector<Series>* out) {
  // Many points, so that the dashed style shows.
  Series a{"calibrated 1s", {}, {}, true, 7}, b{"calibrated 2s", {}, {}, true, 7};
  for (int k = 1; k <= 50; ++k) {
    a.x.push_back(0.1 * k);
    b.x.push_back(0.1 * k);
    a.y.push_back(0.393);
    b.y.push_back(0.865);
  }
  out->push_back(a);
  out->push_back(b);
}

nlohmann::ordered_json perModelJson(const std::vector<std::string>& names, const std::vector<std::string>& specs,
                                    const std::vector<MetricsAccumulator>& metrics) {
  nlohmann::ordered_json out = nlohmann::ordered_json::object();
  for (std::size_t i = 0; i < names.size(); ++i) {
    std::string key = names[i];
    for (int k = 2; out.contains(key); ++k) key = names[i] + "#" + std::to_string(k);
    nlohmann::ordered_json m = metrics[i].toJson();
    m["model_spec"] = i < specs.size() ? specs[i] : names[i];
    m["accumulator"] = metrics[i].raw();
    out[key] = m;
  }
  return out;
}

std::string writeMetricsReport(const std::filesystem::path& dir, const std::string& title, const std::string& intro,
                               nlohmann::ordered_json meta, const nlohmann::ordered_json& per_model) {
  meta["software_version"] = kVersion;
  meta["models"] = per_model;
  std::string md = "# " + title + "\n\n" + intro +
                   "RMSE, ADE, FDE in metres; miss = FDE > 2 m; NLL in nats; coverage: share of ground truth "
                   "inside the 1σ / 2σ ellipses (a calibrated Gaussian gives 39 % / 86 %).\n\n## Host\n\n" +
                   metricsMarkdown(per_model, "host") + "\n## All agents\n\n" + metricsMarkdown(per_model, "all") +
                   "\nsoftware " + kVersion + "\n";

  std::vector<Series> rmse, calib;
  int index = 0;
  for (const auto& [name, m] : per_model.items()) {
    Series s{name, {}, {}};
    for (int t = 1; t <= 5; ++t) {
      const auto& v = m["host"]["rmse_m"].value(std::to_string(t), nlohmann::ordered_json(nullptr));
      s.x.push_back(t);
      s.y.push_back(v.is_number() ? v.get<double>() : NAN);
    }
    s.colour = index;
    rmse.push_back(s);
    if (m.contains("accumulator")) appendCalibrationSeries(name, m["accumulator"], index, &calib);
    ++index;
  }
  writeFileAtomically(dir / "metrics.json", meta.dump(2) + "\n");
  writeFileAtomically(dir / "metrics.md", md);
  writeLinePlot(dir / "rmse.png", "Host RMSE vs horizon: " + title, "horizon [s]", "RMSE [m]", rmse);
  if (!calib.empty()) {
    appendCalibratedReference(&calib);
    writeLinePlot(dir / "calibration.png",
                  "Share of host truth inside the 1s (solid) / 2s (dashed) ellipse; calibrated = grey", "horizon [s]",
                  "coverage", calib);
  }
  return md;
}

}  // namespace iaknn::eval
