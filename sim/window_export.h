#pragma once
#include <filesystem>
#include <functional>
#include <vector>

#include "core/scene_window.h"
#include "sim/scenario.h"
#include "sim/sensor.h"
#include "sim/simulation.h"

namespace iaknn::sim {

struct ExportOptions {
  std::string sensor_profile = "ngsim-like";
  double noise_scale = 1.0;
  std::vector<std::pair<std::string, double>> sensor_overrides;  // SensorSpec::overrides
  double cadence_s = 1.0;  // one window per eligible host every cadence_s
  WindowSpec spec;
  // When set, the recorded (post-warm-up) study area is also written in
  // NGSIM format: ground truth and the sensor's observations.
  std::filesystem::path ngsim_truth_csv;
  std::filesystem::path ngsim_observed_csv;
};

// Runs one scenario through the sensor and the window builder and returns
// every window whose history and full-horizon ground truth lie inside the
// run. The online loop uses the same Sensor and WindowBuilder calls.
// on_step(time_s) is called after every step (progress).
std::vector<SceneWindow> collectWindows(const Scenario& scenario,
                                        const SimulationOptions& sim_options,
                                        const ExportOptions& options,
                                        const std::function<void(double)>& on_step = {});
// The same windows, in the same order, handed to `sink` as they are cut
// instead of held (generate streams them into a DatasetWriter).
void collectWindows(const Scenario& scenario, const SimulationOptions& sim_options,
                    const ExportOptions& options, const std::function<void(SceneWindow&&)>& sink,
                    const std::function<void(double)>& on_step = {});

// The window shape of a scenario: its step, hosts.history_s and
// hosts.horizon_s in frames.
WindowSpec windowSpecOf(const Scenario& scenario);

// Seed of the sensor's random stream for a run: derived from the scenario
// seed, so that noise differs between runs but repeats for a run.
std::uint64_t sensorSeed(const Scenario& scenario);

// The sensor of a run (export and online alike): the spec's parameters,
// seeded by sensorSeed, observing the study area ± kSensorReachM.
Sensor makeRunSensor(const Scenario& scenario, const SensorSpec& spec);

}  // namespace iaknn::sim
