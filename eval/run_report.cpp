#include "eval/run_report.h"

#include <cmath>

#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/yaml_reader.h"
#include "eval/plot.h"
#include "sim/sensor.h"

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

nlohmann::ordered_json perModelJson(const std::vector<std::string>& names,
                                    const std::vector<std::string>& specs,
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

std::string writeMetricsReport(const std::filesystem::path& dir, const std::string& title,
                               const std::string& intro, nlohmann::ordered_json meta,
                               const nlohmann::ordered_json& per_model) {
  meta["software_version"] = kVersion;
  meta["models"] = per_model;
  std::string md =
      "# " + title + "\n\n" + intro +
      "RMSE, ADE, FDE in metres; miss = FDE > 2 m; NLL in nats; coverage: share of ground truth "
      "inside the 1σ / 2σ ellipses (a calibrated Gaussian gives 39 % / 86 %).\n\n## Host\n\n" +
      metricsMarkdown(per_model, "host") + "\n## All agents\n\n" +
      metricsMarkdown(per_model, "all") + "\nsoftware " + kVersion + "\n";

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
  writeLinePlot(dir / "rmse.png", "Host RMSE vs horizon: " + title, "horizon [s]", "RMSE [m]",
                rmse);
  if (!calib.empty()) {
    appendCalibratedReference(&calib);
    writeLinePlot(
        dir / "calibration.png",
        "Share of host truth inside the 1s (solid) / 2s (dashed) ellipse; calibrated = grey",
        "horizon [s]", "coverage", calib);
  }
  return md;
}

std::string writeOnlineRunReport(const std::filesystem::path& dir, const sim::Scenario& scenario,
                                 const OnlineRunOptions& o, const OnlineRunResult& r,
                                 const OnlineRunInfo& info) {
  const sim::SensorSpec sensor_spec{o.sensor_profile, o.noise_scale, o.sensor_overrides};
  const auto& c = r.counts;
  nlohmann::ordered_json counts = {{"windows", c.windows},
                                   {"agents_predicted", c.agents_predicted},
                                   {"host_left_early", c.host_left_early},
                                   {"agents_left_early", c.agents_left_early},
                                   {"host_never_scored", c.host_never_scored},
                                   {"prediction_times", r.prediction_times},
                                   {"max_batch", r.max_batch}};
  nlohmann::ordered_json times = {{"sumo_s", r.times.sumo_s},
                                  {"sensor_windows_s", r.times.sensor_windows_s},
                                  {"trajectories_s", r.times.trajectories_s},
                                  {"producer_wait_s", r.times.producer_wait_s},
                                  {"sumo_thread_models_s", r.times.sumo_thread_models_s},
                                  {"scoring_s", r.times.scoring_s},
                                  {"recording_s", r.times.recording_s},
                                  {"video_s", r.times.video_s},
                                  {"warmup_done_s", r.times.warmup_done_s},
                                  {"total_s", r.times.total_s}};
  for (std::size_t m = 0; m < r.models.size(); ++m)
    times["model_s"][r.models[m]] = r.times.model_s[m];
  const double rtf = r.times.total_s > 0 ? r.simulated_s / r.times.total_s : 0.0;
  nlohmann::ordered_json meta = {{"scenario", scenario.name},
                                 {"seed", scenario.seed},
                                 {"sensor_profile", o.sensor_profile},
                                 {"noise_scale", o.noise_scale},
                                 {"cadence_s", o.cadence_s},
                                 {"warmup_s", scenario.warmup_s},
                                 {"duration_s", scenario.duration_s},
                                 {"backend", info.backend},
                                 {"windows", c.windows},
                                 {"counts", counts}};
  nlohmann::ordered_json overrides = nlohmann::ordered_json::object();
  for (const auto& [k, v] : o.sensor_overrides) overrides[k] = v;
  if (!o.sensor_overrides.empty()) meta["sensor_overrides"] = overrides;
  const std::string intro =
      "Online run of `" + scenario.name + "` (seed " + std::to_string(scenario.seed) + ", sensor " +
      sensor_spec.label() + ", a prediction every " + YamlReader::fmt(o.cadence_s) +
      " s for every eligible host): " + std::to_string(c.windows) + " windows; " +
      std::to_string(c.host_left_early) +
      " hosts left the simulation before their 5 s and are scored for the horizons they "
      "reached.\n\n";
  const std::string md = writeMetricsReport(dir, "Online run: " + scenario.name, intro, meta,
                                            perModelJson(r.models, info.model_specs, r.metrics));
  nlohmann::ordered_json run = {{"software_version", kVersion},
                                {"scenario", scenario.name},
                                {"scenario_file", scenario.source.string()},
                                {"seed", scenario.seed},
                                {"models", info.model_specs},
                                {"sensor_profile", o.sensor_profile},
                                {"noise_scale", o.noise_scale},
                                {"cadence_s", o.cadence_s},
                                {"backend", info.backend},
                                {"threads", info.threads},
                                {"record", o.predictions_path.empty() ? "metrics"
                                           : o.record_host_only       ? "host"
                                                                      : "full"},
                                {"configuration", sim::toYaml(scenario)},
                                {"steps", r.steps},
                                {"simulated_s", r.simulated_s},
                                {"real_time_factor", rtf},
                                {"times", times},
                                {"counts", counts}};
  if (!o.sensor_overrides.empty()) run["sensor_overrides"] = overrides;
  if (!r.video_path.empty()) {
    run["video"] = {{"path", r.video_path},
                    {"frames", r.video_frames},
                    {"codec", r.video_fallback ? "MJPG" : "avc1"}};
  }
  writeFileAtomically(dir / "scenario.resolved.yaml", sim::toYaml(scenario));
  writeFileAtomically(dir / "run.json", run.dump(2) + "\n");
  return md;
}

}  // namespace iaknn::eval
