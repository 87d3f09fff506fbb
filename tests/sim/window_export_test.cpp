// The export path (collectWindows: windows cut once their future is
// buffered) and the online path (windows cut at the newest frame, no future
// yet) give bit-identical model inputs for the same run.
#include "sim/window_export.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <utility>
#include <vector>

#include "sim/scenario.h"
#include "sim/sensor.h"
#include "sim/simulation.h"
#include "sim/window_builder.h"
#include "tests/common/temp_dir.h"

namespace iaknn::sim {
namespace {

using test::TempDir;

template <class T>
bool sameBits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

struct OnlineWindow {
  std::vector<float> inputs;
  std::vector<std::uint8_t> input_mask;
  std::vector<std::int64_t> agent_ids;
  double origin_x = 0, origin_y = 0;
};

TEST(WindowExport, ExportAndOnlineWindowsAreIdentical) {
  {
    // The sensor stream is derived from the run's seed.
    Scenario a, b;
    a.seed = 1;
    b.seed = 2;
    EXPECT_NE(sensorSeed(a), sensorSeed(b));
    EXPECT_EQ(sensorSeed(a), sensorSeed(a));
    // Not the scenario seed itself (SUMO's and the sensor's streams differ).
    EXPECT_NE(sensorSeed(a), a.seed);
  }
  TempDir dir;
  Scenario s = loadScenario(resolveScenarioPath("us101-moderate"));
  s.warmup_s = 60;
  s.duration_s = 20;
  ExportOptions o;
  o.sensor_profile = "ngsim-like";
  o.noise_scale = 1.0;
  o.cadence_s = 1.0;
  o.spec.dt_s = s.step_length_s;
  o.spec.history_frames = 20;
  o.spec.horizon_frames = 50;
  const std::int64_t warmup_steps = std::llround(s.warmup_s / s.step_length_s);
  const std::int64_t cadence_steps = std::llround(o.cadence_s / s.step_length_s);

  // Online: cut at the newest frame, as `run` does.
  std::map<std::pair<std::int64_t, std::int64_t>, OnlineWindow> online;  // (host, frame)
  std::map<std::int64_t, std::set<std::int64_t>> present;                // truth ids per step
  std::int64_t last_step = -1;
  {
    SimulationOptions so;
    so.work_dir = dir / "online";
    auto sim = makeSimulation(so);
    sim->start(s);
    Sensor sensor = makeRunSensor(s, {o.sensor_profile, o.noise_scale, o.sensor_overrides});
    WindowBuilder builder(o.spec);
    while (sim->step()) {
      const WorldSnapshot& truth = sim->snapshot();
      builder.push(truth, sensor.observe(truth));
      auto& ids = present[truth.step];
      for (const auto& v : truth.vehicles) ids.insert(v.id);
      const std::int64_t step = builder.latestStep();
      ASSERT_EQ(step, truth.step);
      last_step = step;
      if (step <= warmup_steps || step % cadence_steps != 0) continue;
      for (std::int64_t host : builder.eligibleHosts(step)) {
        const auto w = builder.build(host, step);
        ASSERT_TRUE(w.has_value());
        // Online there is no future yet.
        for (auto m : w->target_mask) ASSERT_EQ(m, 0);
        online[{host, step}] = {w->inputs, w->input_mask, w->agent_ids, w->origin_x_m,
                                w->origin_y_m};
      }
    }
    sim->close();
  }
  ASSERT_FALSE(online.empty());

  // Export, same scenario, seed and profile.
  SimulationOptions so;
  so.work_dir = dir / "export";
  const auto exported = collectWindows(s, so, o);
  ASSERT_GT(exported.size(), 0u);

  std::set<std::pair<std::int64_t, std::int64_t>> seen;
  for (const SceneWindow& w : exported) {
    SCOPED_TRACE("host " + std::to_string(w.host_id) + " frame " + std::to_string(w.frame));
    EXPECT_EQ(w.scenario, s.name);
    EXPECT_EQ(w.seed, s.seed);
    EXPECT_EQ(w.sensor_profile, "ngsim-like");
    EXPECT_EQ(w.noise_scale, 1.0);
    EXPECT_GT(w.frame, warmup_steps);
    EXPECT_EQ(w.frame % cadence_steps, 0);
    EXPECT_LE(w.frame + o.spec.horizon_frames, last_step);
    const auto it = online.find({w.host_id, w.frame});
    ASSERT_NE(it, online.end()) << "exported window was never cut online";
    EXPECT_TRUE(sameBits(w.inputs, it->second.inputs));
    EXPECT_TRUE(sameBits(w.input_mask, it->second.input_mask));
    EXPECT_TRUE(sameBits(w.agent_ids, it->second.agent_ids));
    EXPECT_EQ(w.origin_x_m, it->second.origin_x);
    EXPECT_EQ(w.origin_y_m, it->second.origin_y);
    // The host's whole horizon is known in an exported window.
    for (int k = 0; k < o.spec.horizon_frames; ++k) ASSERT_EQ(w.target_mask[k * o.spec.agents], 1);
    EXPECT_TRUE(seen.insert({w.host_id, w.frame}).second) << "duplicate window";
  }
  // Every online window whose host is still in the truth over a horizon
  // that ends inside the run is exported.
  std::size_t expected = 0;
  for (const auto& [key, ow] : online) {
    const auto [host, frame] = key;
    if (frame + o.spec.horizon_frames > last_step) continue;
    bool future = true;
    for (int k = 1; k <= o.spec.horizon_frames; ++k) future &= present[frame + k].count(host) > 0;
    if (!future) continue;
    ++expected;
    EXPECT_TRUE(seen.count(key)) << "host " << host << " frame " << frame << " not exported";
  }
  EXPECT_EQ(exported.size(), expected);
  // Dense traffic: windows have neighbours (the comparison covers them).
  std::size_t with_neighbours = 0;
  for (const SceneWindow& w : exported) with_neighbours += w.agent_ids[5] >= 0;
  EXPECT_GT(with_neighbours, exported.size() / 2);
}

}  // namespace
}  // namespace iaknn::sim
