// iaknn simulate: step a scenario and write its ground truth in NGSIM
// format plus a traffic summary.
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/error.h"
#include "core/progress.h"
#include "eval/traffic_stats.h"
#include "sim/scenario.h"
#include "sim/simulation.h"
#include "sim/trajectory_recorder.h"

namespace iaknn::apps {
namespace {

struct SimulateArgs {
  std::string scenario;
  std::string out;
  double duration_s = -1.0;
  std::string backend = "libsumo";
  long long seed = -1;
  std::string traci = "";  // host:port of a running server
  bool yes = false;
};

int runSimulate(const SimulateArgs& a) {
  sim::Scenario scenario = sim::loadScenario(sim::resolveScenarioPath(a.scenario));
  if (a.duration_s > 0) scenario.duration_s = a.duration_s;
  if (a.seed >= 0) scenario.seed = static_cast<std::uint64_t>(a.seed);
  confirmCost("scenario '" + scenario.name + "'", sim::runCost(scenario), a.yes);

  sim::SimulationOptions opts = simulationOptions(a.backend, a.traci);
  const std::filesystem::path out = makeOutputDir(a.out);
  opts.work_dir = out;

  const sim::Network& net = sim::network(scenario.network);
  auto simulation = sim::makeSimulation(opts);
  spdlog::info("simulating {} ({} s warm-up + {} s, seed {}, {} backend)", scenario.name,
               scenario.warmup_s, scenario.duration_s, scenario.seed, a.backend);
  const auto t0 = std::chrono::steady_clock::now();
  simulation->start(scenario);
  sim::TrajectoryRecorder recorder(net, simulation->laneGeometry(), scenario.study_area.start_m);
  eval::TrafficStats stats(scenario.study_area.end_m - scenario.study_area.start_m,
                           net.mainline_lanes, scenario.step_length_s);
  const double end_s = scenario.warmup_s + scenario.duration_s;
  Progress progress("simulate " + scenario.name, end_s, "sim-s");
  std::int64_t steps = 0;
  while (simulation->step()) {
    ++steps;
    const WorldSnapshot& snap = simulation->snapshot();
    if (snap.time_s > scenario.warmup_s + 1e-9) {
      recorder.record(snap);
      stats.add(snap);
    }
    progress.update(snap.time_s);
  }
  simulation->close();
  progress.finish();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  recorder.writeCsv(out / "trajectories.csv");
  writeFileAtomically(out / "scenario.resolved.yaml", sim::toYaml(scenario));
  nlohmann::json summary = stats.toJson();
  summary["scenario"] = scenario.name;
  summary["network"] = scenario.network;
  summary["seed"] = scenario.seed;
  summary["backend"] = a.backend;
  summary["software_version"] = kVersion;
  summary["configuration"] = sim::toYaml(scenario);
  summary["study_area_m"] = {scenario.study_area.start_m, scenario.study_area.end_m};
  summary["steps"] = steps;
  summary["wall_s"] = wall_s;
  summary["steps_per_s"] = wall_s > 0 ? steps / wall_s : 0.0;
  summary["real_time_factor"] = wall_s > 0 ? steps * scenario.step_length_s / wall_s : 0.0;
  writeFileAtomically(out / "summary.json", summary.dump(2) + "\n");

  std::printf("%s: %lld vehicles, mean speed %.1f m/s, flow %.0f veh/h/lane, density %.1f veh/km/lane, "
              "%.2f lane changes/veh-km, %lld collisions, %lld teleports\n",
              scenario.name.c_str(), static_cast<long long>(stats.vehicles()), stats.meanSpeedMps(),
              stats.flowPerLaneVph(), stats.densityPerLaneVpkm(),
              summary["lane_changes_per_vehicle_km"].get<double>(),
              summary["collisions"].get<long long>(), summary["teleports"].get<long long>());
  std::printf("%lld steps in %.1f s (%.0f steps/s, %.1fx real time); wrote %s\n",
              static_cast<long long>(steps), wall_s, summary["steps_per_s"].get<double>(),
              summary["real_time_factor"].get<double>(), (out / "trajectories.csv").c_str());
  return kExitOk;
}

}  // namespace

Command addSimulateCommand(CLI::App& app) {
  auto args = std::make_shared<SimulateArgs>();
  CLI::App* cmd = app.add_subcommand("simulate", "Run a scenario; write NGSIM-format ground truth and a summary");
  cmd->add_option("--scenario", args->scenario, "Scenario YAML file or preset name (us101-moderate)")->required();
  cmd->add_option("--out", args->out, "Output directory")->required();
  cmd->add_option("--duration", args->duration_s, "Recorded seconds after warm-up (overrides the file)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--backend", args->backend, "libsumo (in-process) or traci")
      ->check(CLI::IsMember({"libsumo", "traci"}));
  cmd->add_option("--seed", args->seed, "Seed (overrides the file)")->check(CLI::Range(0LL, 4294967295LL));
  cmd->add_flag("--yes", args->yes, "Run even when the scenario simulates more than 3 h (its cost is stated first)");
  cmd->add_option("--traci-connect", args->traci,
                  "HOST:PORT of a SUMO server already running this scenario (with --backend traci)");
  return {cmd, [args] { return runSimulate(*args); }};
}

}  // namespace iaknn::apps
