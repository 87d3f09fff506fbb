// iaknn run: one scenario in the online loop; every eligible host is
// predicted by each model at the cadence and scored against SUMO's future.
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/error.h"
#include "core/yaml_reader.h"
#include "eval/online_run.h"
#include "eval/run_report.h"
#include "predictor/predictor.h"
#include "predictor/runtime.h"
#include "sim/scenario.h"
#include "sim/sensor.h"

namespace iaknn::apps {
namespace {

int runRun(const RunArgs& a) {
  sim::Scenario scenario = sim::loadScenario(sim::resolveScenarioPath(a.scenario));
  if (a.duration_s > 0) scenario.duration_s = a.duration_s;
  if (a.warmup_s >= 0) scenario.warmup_s = a.warmup_s;
  if (a.seed >= 0) scenario.seed = static_cast<std::uint64_t>(a.seed);
  confirmCost("scenario '" + scenario.name + "'", sim::runCost(scenario), a.yes);
  eval::OnlineRunOptions o;
  o.sensor_profile = a.sensor.empty() ? scenario.sensor.profile : a.sensor;
  o.noise_scale = a.noise_scale >= 0 ? a.noise_scale : scenario.sensor.noise_scale;
  // --sensor replaces the scenario's whole sensor (its overrides too), as a
  // suite cell's sensor does; --sensor-set then sets single fields.
  if (a.sensor.empty()) o.sensor_overrides = scenario.sensor.overrides;
  for (const auto& s : a.sensor_set)
    o.sensor_overrides.push_back(sim::parseSensorSetting(s, "--sensor-set"));
  const sim::SensorSpec sensor_spec{o.sensor_profile, o.noise_scale, o.sensor_overrides};
  sensor_spec.params();  // an invalid combination fails now, not after the warm-up
  o.cadence_s = a.cadence_s > 0 ? a.cadence_s : scenario.prediction.cadence_s;
  if (std::abs(o.cadence_s / scenario.step_length_s -
               std::round(o.cadence_s / scenario.step_length_s)) > 1e-6) {
    throw InputError("--cadence: " + std::to_string(o.cadence_s) + " s is not a whole number of " +
                     std::to_string(scenario.step_length_s) + " s steps");
  }
  o.sim = simulationOptions(a.backend, a.traci);
  predictor::setThreads(a.threads);

  // Load every model before any simulation: a bad path fails in a second.
  std::vector<std::unique_ptr<predictor::Predictor>> owned = loadModels(a.models);
  std::vector<predictor::Predictor*> models;
  for (const auto& m : owned) models.push_back(m.get());
  const std::filesystem::path out = makeOutputDir(a.out);
  o.sim.work_dir = out;  // SUMO inputs and log in DIR/sumo/
  if (!a.metrics_only) o.predictions_path = out / "predictions.h5";
  if (!a.metrics_only) o.trajectories_path = out / "trajectories.csv";
  o.progress = !a.quiet;
  if (a.video || !a.video_out.empty() || a.snapshot_s >= 0) {
    o.video.render.width_px = a.width_px;
    o.video.render.height_px = a.height_px;
    o.video.render.fps = a.fps;
    o.video.render.view = a.view == "follow" ? eval::RenderView::kFollow : eval::RenderView::kFixed;
    o.video.follow_id = a.follow_id;
    o.video.from_s = a.from_s;
    o.video.to_s = a.to_s;
    if (a.video || !a.video_out.empty()) {
      o.video.path = a.video_out.empty() ? out / "video.mp4" : std::filesystem::path(a.video_out);
    }
    if (a.snapshot_s >= 0) {
      o.video.snapshot_s = a.snapshot_s;
      o.video.snapshot_path = out / "snapshot.png";
    }
  }

  auto file_sink =
      std::make_shared<spdlog::sinks::basic_file_sink_mt>((out / "run.log").string(), true);
  spdlog::default_logger()->sinks().push_back(file_sink);
  spdlog::info(
      "run {} (seed {}, {} s warm-up + {} s), sensor {}, cadence {} s, backend {}, {} model(s), "
      "software {}",
      scenario.name, scenario.seed, scenario.warmup_s, scenario.duration_s, sensor_spec.label(),
      o.cadence_s, a.backend, models.size(), kVersion);
  const eval::OnlineRunResult r = eval::runOnline(scenario, models, a.models, o);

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
                                 {"backend", a.backend},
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
  const std::string md =
      eval::writeMetricsReport(out, "Online run: " + scenario.name, intro, meta,
                               eval::perModelJson(r.models, a.models, r.metrics));
  nlohmann::ordered_json run = {{"software_version", kVersion},
                                {"scenario", scenario.name},
                                {"scenario_file", scenario.source.string()},
                                {"seed", scenario.seed},
                                {"models", a.models},
                                {"sensor_profile", o.sensor_profile},
                                {"noise_scale", o.noise_scale},
                                {"cadence_s", o.cadence_s},
                                {"backend", a.backend},
                                {"threads", a.threads},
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
  writeFileAtomically(out / "scenario.resolved.yaml", sim::toYaml(scenario));
  writeFileAtomically(out / "run.json", run.dump(2) + "\n");
  if (!a.quiet) std::fputs(md.c_str(), stdout);
  std::printf(
      "\n%lld steps in %.1f s (%.1fx real time). Thread 1: SUMO %.1f s, predicting %.1f s, "
      "waiting %.1f s; thread 2: sensor+windows %.1f s, scoring %.1f s",
      static_cast<long long>(r.steps), r.times.total_s, rtf, r.times.sumo_s,
      r.times.sumo_thread_models_s, r.times.producer_wait_s, r.times.sensor_windows_s,
      r.times.scoring_s);
  for (std::size_t m = 0; m < r.models.size(); ++m) {
    std::printf(", %s %.1f s%s", r.models[m].c_str(), r.times.model_s[m],
                eval::OnlineRunResult::laneLabel(r.lanes[m]));
  }
  std::printf("\nreport: %s (metrics.json, %srmse.png, calibration.png)\n",
              (out / "metrics.md").c_str(), a.metrics_only ? "" : "predictions.h5, ");
  if (!r.video_path.empty()) {
    std::printf("video: %s (%lld frames, %s)\n", r.video_path.c_str(),
                static_cast<long long>(r.video_frames),
                r.video_fallback ? "MJPG fallback: H.264 unavailable" : "H.264");
  }
  if (!r.video_error.empty()) throw InputError(r.video_error + " (the metrics were written)");
  return kExitOk;
}

}  // namespace

Command addRunCommand(CLI::App& app) {
  auto a = std::make_shared<RunArgs>();
  CLI::App* cmd = app.add_subcommand(
      "run", "Online loop: predict every eligible host in SUMO, score against the future");
  addRunOptions(cmd, *a);
  return {cmd, [a] { return runRun(*a); }};
}

}  // namespace iaknn::apps
