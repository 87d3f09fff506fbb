#include "sim/window_export.h"

#include <cmath>

#include "sim/trajectory_recorder.h"
#include "sim/window_builder.h"

namespace iaknn::sim {

std::uint64_t sensorSeed(const Scenario& s) { return s.seed * 0x2545F4914F6CDD1DULL + 0x51ED; }

WindowSpec windowSpecOf(const Scenario& s) {
  WindowSpec spec;
  spec.dt_s = s.step_length_s;
  spec.history_frames = static_cast<int>(std::lround(s.hosts.history_s / s.step_length_s));
  spec.horizon_frames = static_cast<int>(std::lround(s.hosts.horizon_s / s.step_length_s));
  return spec;
}

Sensor makeRunSensor(const Scenario& scenario, const SensorSpec& spec) {
  Sensor sensor(spec.params(), scenario.step_length_s, sensorSeed(scenario));
  sensor.restrictTo(scenario.study_area.start_m - kSensorReachM,
                    scenario.study_area.end_m + kSensorReachM);
  return sensor;
}

std::vector<SceneWindow> collectWindows(const Scenario& scenario,
                                        const SimulationOptions& sim_options,
                                        const ExportOptions& o,
                                        const std::function<void(double)>& on_step) {
  std::vector<SceneWindow> windows;
  collectWindows(
      scenario, sim_options, o, [&](SceneWindow&& w) { windows.push_back(std::move(w)); }, on_step);
  return windows;
}

void collectWindows(const Scenario& scenario, const SimulationOptions& sim_options,
                    const ExportOptions& o, const std::function<void(SceneWindow&&)>& sink,
                    const std::function<void(double)>& on_step) {
  auto simulation = makeSimulation(sim_options);
  simulation->start(scenario);
  Sensor sensor = makeRunSensor(scenario, {o.sensor_profile, o.noise_scale, o.sensor_overrides});
  WindowBuilder builder(o.spec);
  const auto cadence_steps =
      static_cast<std::int64_t>(std::llround(o.cadence_s / scenario.step_length_s));
  const auto warmup_steps =
      static_cast<std::int64_t>(std::llround(scenario.warmup_s / scenario.step_length_s));
  const bool csv = !o.ngsim_truth_csv.empty() || !o.ngsim_observed_csv.empty();
  const Network& net = network(scenario.network);
  TrajectoryRecorder truth_rec(net, simulation->laneGeometry(), scenario.study_area.start_m);
  TrajectoryRecorder obs_rec(net, simulation->laneGeometry(), scenario.study_area.start_m);
  obs_rec.setNgsimKinematics(sensor.params().derive_kinematics);
  while (simulation->step()) {
    const WorldSnapshot& truth = simulation->snapshot();
    WorldSnapshot observed = sensor.observe(truth);
    if (csv && truth.step > warmup_steps) {
      truth_rec.record(truth);
      obs_rec.record(observed);
    }
    builder.push(truth, observed);
    if (on_step) on_step(truth.time_s);
    // Export: cut the windows whose last observed frame is horizon steps
    // back, now that their future is buffered.
    const std::int64_t step = truth.step - o.spec.horizon_frames;
    if (step <= warmup_steps || step % cadence_steps != 0) continue;
    for (std::int64_t host : builder.eligibleHosts(step)) {
      auto w = builder.build(host, step);
      if (!w) continue;
      bool host_future = true;
      for (int k = 0; k < o.spec.horizon_frames; ++k)
        host_future &= w->target_mask[k * o.spec.agents] != 0;
      if (!host_future) continue;  // host left the network before its horizon
      w->scenario = scenario.name;
      w->seed = scenario.seed;
      w->sensor_profile = o.sensor_profile;
      w->noise_scale = o.noise_scale;
      sink(std::move(*w));
    }
  }
  simulation->close();
  if (!o.ngsim_truth_csv.empty()) truth_rec.writeCsv(o.ngsim_truth_csv);
  if (!o.ngsim_observed_csv.empty()) obs_rec.writeCsv(o.ngsim_observed_csv);
}

}  // namespace iaknn::sim
