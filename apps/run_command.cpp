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

// The run's last lines: steps, real-time factor, where each thread spent
// its time, and where the report and the video are.
void printSummary(const eval::OnlineRunResult& r, const std::filesystem::path& out,
                  bool metrics_only) {
  const double rtf = r.times.total_s > 0 ? r.simulated_s / r.times.total_s : 0.0;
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
              (out / "metrics.md").c_str(), metrics_only ? "" : "predictions.h5, ");
  if (!r.video_path.empty()) {
    std::printf("video: %s (%lld frames, %s)\n", r.video_path.c_str(),
                static_cast<long long>(r.video_frames),
                r.video_fallback ? "MJPG fallback: H.264 unavailable" : "H.264");
  }
}

// The online options of `run`: the scenario's, with the command line's
// overrides, checked before anything runs.
eval::OnlineRunOptions runOptions(const RunArgs& a, const sim::Scenario& scenario) {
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
  return o;
}

// Video and snapshot options from the command line (none without --video,
// --video-out or --snapshot).
void setVideo(const RunArgs& a, const std::filesystem::path& out, eval::VideoOptions& v) {
  if (a.video || !a.video_out.empty() || a.snapshot_s >= 0) {
    v.render.width_px = a.width_px;
    v.render.height_px = a.height_px;
    v.render.fps = a.fps;
    v.render.view = a.view == "follow" ? eval::RenderView::kFollow
                    : a.view == "map"  ? eval::RenderView::kMap
                                       : eval::RenderView::kFixed;
    v.follow_id = a.follow_id;
    v.from_s = a.from_s;
    v.to_s = a.to_s;
    if (a.video || !a.video_out.empty()) {
      v.path = a.video_out.empty() ? out / "video.mp4" : std::filesystem::path(a.video_out);
    }
    if (a.snapshot_s >= 0) {
      v.snapshot_s = a.snapshot_s;
      v.snapshot_path = out / "snapshot.png";
    }
  }
}

int runRun(const RunArgs& a) {
  sim::Scenario scenario = sim::loadScenario(sim::resolveScenarioPath(a.scenario));
  if (a.duration_s > 0) scenario.duration_s = a.duration_s;
  if (a.warmup_s >= 0) scenario.warmup_s = a.warmup_s;
  if (a.seed >= 0) scenario.seed = static_cast<std::uint64_t>(a.seed);
  confirmCost("scenario '" + scenario.name + "'", sim::runCost(scenario), a.yes);
  eval::OnlineRunOptions o = runOptions(a, scenario);
  const sim::SensorSpec sensor_spec{o.sensor_profile, o.noise_scale, o.sensor_overrides};
  predictor::setThreads(a.threads);

  // Load every model before any simulation: a bad path fails in a second.
  std::vector<std::unique_ptr<predictor::Predictor>> owned = loadModels(a.models);
  std::vector<predictor::Predictor*> models;
  for (const auto& m : owned) models.push_back(m.get());
  const std::filesystem::path out = makeOutputDir(a.out);
  o.sim.work_dir = out;  // SUMO inputs and log in DIR/sumo/
  const std::string record = a.metrics_only ? "metrics" : a.record;
  if (record != "metrics") o.predictions_path = out / "predictions.h5";
  o.record_host_only = record == "host";
  // The NGSIM file holds every vehicle's whole life until the run ends, so
  // it grows with the run: only a full record keeps it.
  if (record == "full") o.trajectories_path = out / "trajectories.csv";
  o.progress = !a.quiet;
  setVideo(a, out, o.video);
  auto file_sink =
      std::make_shared<spdlog::sinks::basic_file_sink_mt>((out / "run.log").string(), true);
  spdlog::default_logger()->sinks().push_back(file_sink);
  spdlog::info(
      "run {} (seed {}, {} s warm-up + {} s), sensor {}, cadence {} s, backend {}, {} model(s), "
      "software {}",
      scenario.name, scenario.seed, scenario.warmup_s, scenario.duration_s, sensor_spec.label(),
      o.cadence_s, a.backend, models.size(), kVersion);
  const eval::OnlineRunResult r = eval::runOnline(scenario, models, a.models, o);

  const std::string md =
      eval::writeOnlineRunReport(out, scenario, o, r, {a.models, a.backend, a.threads});
  if (!a.quiet) std::fputs(md.c_str(), stdout);
  printSummary(r, out, record == "metrics");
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
