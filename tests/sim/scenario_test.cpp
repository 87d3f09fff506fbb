#include "sim/scenario.h"

#include <gtest/gtest.h>

#include <set>

#include "core/build_config.h"
#include "core/error.h"
#include "sim/network.h"
#include "sim/sensor.h"
#include "tests/common/temp_dir.h"

namespace iaknn::sim {
namespace {

using test::inputErrorOf;
using test::TempDir;
using ::testing::AllOf;
using ::testing::HasSubstr;

const std::string kMinimal =
    "name: t\n"
    "network: us101\n"
    "seed: 1\n"
    "demand: {mainline_vph: 1000}\n";

std::vector<std::filesystem::path> presets() {
  std::vector<std::filesystem::path> out;
  for (const auto& e : std::filesystem::directory_iterator(kScenarioDir)) {
    if (e.is_regular_file() && e.path().extension() == ".yaml") out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

void expectSameDistribution(const Distribution& a, const Distribution& b, const std::string& what) {
  EXPECT_EQ(a.mean, b.mean) << what;
  EXPECT_EQ(a.std, b.std) << what;
  EXPECT_EQ(a.min, b.min) << what;
  EXPECT_EQ(a.max, b.max) << what;
}

// Every field but `source`.
void expectSameScenario(const Scenario& a, const Scenario& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.description, b.description);
  EXPECT_EQ(a.network, b.network);
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(a.duration_s, b.duration_s);
  EXPECT_EQ(a.warmup_s, b.warmup_s);
  EXPECT_EQ(a.step_length_s, b.step_length_s);
  EXPECT_EQ(a.demand.mainline_vph, b.demand.mainline_vph);
  EXPECT_EQ(a.demand.onramp_vph, b.demand.onramp_vph);
  EXPECT_EQ(a.demand.offramp_share, b.demand.offramp_share);
  EXPECT_EQ(a.bottleneck_speed_mps, b.bottleneck_speed_mps);
  EXPECT_EQ(a.hov_share, b.hov_share);
  ASSERT_EQ(a.vehicle_mix.size(), b.vehicle_mix.size());
  for (std::size_t i = 0; i < a.vehicle_mix.size(); ++i) {
    const auto& x = a.vehicle_mix[i];
    const auto& y = b.vehicle_mix[i];
    const std::string what = std::string("vehicle_mix.") + toString(x.vclass);
    EXPECT_EQ(x.vclass, y.vclass) << what;
    EXPECT_EQ(x.share, y.share) << what;
    expectSameDistribution(x.length_m, y.length_m, what + ".length_m");
    expectSameDistribution(x.width_m, y.width_m, what + ".width_m");
    EXPECT_EQ(x.max_speed_mps, y.max_speed_mps) << what;
  }
  const DriverParams& d = a.drivers;
  const DriverParams& e = b.drivers;
  EXPECT_EQ(d.types_per_class, e.types_per_class);
  expectSameDistribution(d.speed_factor, e.speed_factor, "speed_factor");
  expectSameDistribution(d.accel_mps2, e.accel_mps2, "accel_mps2");
  expectSameDistribution(d.decel_mps2, e.decel_mps2, "decel_mps2");
  expectSameDistribution(d.headway_s, e.headway_s, "headway_s");
  expectSameDistribution(d.min_gap_m, e.min_gap_m, "min_gap_m");
  EXPECT_EQ(d.idm_delta, e.idm_delta);
  EXPECT_EQ(d.car_follow_model, e.car_follow_model);
  EXPECT_EQ(d.krauss_sigma, e.krauss_sigma);
  EXPECT_EQ(d.eidm_sigma, e.eidm_sigma);
  expectSameDistribution(d.action_step_s, e.action_step_s, "action_step_s");
  EXPECT_EQ(d.lc_keep_right, e.lc_keep_right);
  EXPECT_EQ(d.lc_assertive, e.lc_assertive);
  EXPECT_EQ(d.lc_cooperative, e.lc_cooperative);
  EXPECT_EQ(d.lc_speed_gain, e.lc_speed_gain);
  EXPECT_EQ(d.lc_strategic, e.lc_strategic);
  expectSameDistribution(d.lane_change_duration_s, e.lane_change_duration_s,
                         "lane_change_duration_s");
  EXPECT_EQ(d.lane_change_model, e.lane_change_model);
  EXPECT_EQ(d.lateral_resolution_m, e.lateral_resolution_m);
  EXPECT_EQ(a.study_area.start_m, b.study_area.start_m);
  EXPECT_EQ(a.study_area.end_m, b.study_area.end_m);
  EXPECT_EQ(a.sensor.profile, b.sensor.profile);
  EXPECT_EQ(a.sensor.noise_scale, b.sensor.noise_scale);
  EXPECT_EQ(a.hosts.history_s, b.hosts.history_s);
  EXPECT_EQ(a.hosts.horizon_s, b.hosts.horizon_s);
  EXPECT_EQ(a.prediction.cadence_s, b.prediction.cadence_s);
  EXPECT_EQ(a.sumo.collision_action, b.sumo.collision_action);
  EXPECT_EQ(a.sumo.time_to_teleport_s, b.sumo.time_to_teleport_s);
  EXPECT_EQ(a.ego.count, b.ego.count);
  EXPECT_EQ(a.ego.first_depart_s, b.ego.first_depart_s);
  EXPECT_EQ(a.ego.interval_s, b.ego.interval_s);
  EXPECT_EQ(a.ego.route, b.ego.route);
  EXPECT_EQ(a.ego.planner, b.ego.planner);
  EXPECT_EQ(a.ego.replan_s, b.ego.replan_s);
  EXPECT_EQ(a.ego.length_m, b.ego.length_m);
  EXPECT_EQ(a.ego.params.time_gap_s, b.ego.params.time_gap_s);
  EXPECT_EQ(a.ego.params.k_sigma, b.ego.params.k_sigma);
  EXPECT_EQ(a.ego.params.decel_max_mps2, b.ego.params.decel_max_mps2);
  EXPECT_EQ(a.ego.params.lc_politeness, b.ego.params.lc_politeness);
  EXPECT_EQ(a.ego.params.lc_cooldown_s, b.ego.params.lc_cooldown_s);
}

// ---- presets ----

TEST(ScenarioPresets, AllShippedPresetsLoad) {
  const auto files = presets();
  ASSERT_FALSE(files.empty()) << "no presets in " << kScenarioDir;
  std::set<std::string> names;
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    Scenario s;
    ASSERT_NO_THROW(s = loadScenario(f));
    EXPECT_EQ(s.source, f);
    EXPECT_FALSE(s.name.empty());
    EXPECT_TRUE(names.insert(s.name).second) << "duplicate preset name " << s.name;
    const auto& nets = networkNames();
    EXPECT_NE(std::find(nets.begin(), nets.end(), s.network), nets.end());
    EXPECT_GT(s.duration_s, 0.0);
    double share = 0;
    for (const auto& m : s.vehicle_mix) share += m.share;
    EXPECT_NEAR(share, 1.0, 1e-6);
    EXPECT_LT(s.study_area.start_m, s.study_area.end_m);
    // Preset names resolve to the preset file.
    EXPECT_EQ(resolveScenarioPath(f.stem().string()), f);
  }
}

TEST(ScenarioPresets, Us101ModerateHasTheDocumentedValues) {
  const auto path = std::filesystem::path(kScenarioDir) / "us101-moderate.yaml";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "preset us101-moderate not shipped";
  const Scenario s = loadScenario(path);
  EXPECT_EQ(s.name, "us101-moderate");
  EXPECT_EQ(s.network, "us101");
  EXPECT_EQ(s.seed, 102u);
  EXPECT_EQ(s.duration_s, 300.0);
  EXPECT_EQ(s.warmup_s, 180.0);
  EXPECT_EQ(s.step_length_s, 0.1);
  EXPECT_EQ(s.demand.mainline_vph, 9500.0);
  EXPECT_EQ(s.demand.onramp_vph, 950.0);
  EXPECT_EQ(s.demand.offramp_share, 0.10);
  EXPECT_EQ(s.bottleneck_speed_mps, 0.0);  // moderate: no bottleneck slowdown
  ASSERT_EQ(s.vehicle_mix.size(), 3u);
  EXPECT_EQ(s.vehicle_mix[0].vclass, VehicleClass::kCar);
  EXPECT_EQ(s.vehicle_mix[1].vclass, VehicleClass::kTruck);
  EXPECT_EQ(s.vehicle_mix[1].max_speed_mps, 25.0);
  EXPECT_EQ(s.vehicle_mix[1].length_m.max, 18.0);
  EXPECT_EQ(s.vehicle_mix[2].vclass, VehicleClass::kMotorcycle);
  EXPECT_EQ(s.drivers.lc_overtake_right, 1.0);
  EXPECT_EQ(s.drivers.lane_change_duration_s.mean, 3.0);
  EXPECT_EQ(s.sensor.profile, "ngsim-like");
  // Study area defaults to the network's.
  EXPECT_EQ(s.study_area.start_m, network("us101").study_start_m);
  EXPECT_EQ(s.study_area.end_m, network("us101").study_end_m);
}

TEST(ScenarioDefaults, MinimalFileGetsDocumentedDefaults) {
  TempDir dir;
  const Scenario s = loadScenario(dir.write("min.yaml", kMinimal));
  EXPECT_EQ(s.duration_s, 600.0);
  EXPECT_EQ(s.warmup_s, 180.0);
  EXPECT_EQ(s.step_length_s, 0.1);
  EXPECT_EQ(s.demand.onramp_vph, 0.0);
  EXPECT_EQ(s.sensor.profile, "none");
  EXPECT_EQ(s.sumo.collision_action, "warn");
  // Default mix: cars, trucks, motorcycles adding to 1.
  ASSERT_EQ(s.vehicle_mix.size(), 3u);
  EXPECT_NEAR(s.vehicle_mix[0].share + s.vehicle_mix[1].share + s.vehicle_mix[2].share, 1.0, 1e-12);
  EXPECT_EQ(s.study_area.end_m, 640.0);
}

TEST(ScenarioErrors, KeyGivenTwiceNamesBothLines) {
  // yaml-cpp keeps both and lookups see the first: a second seed would be
  // ignored silently.
  TempDir dir;
  const auto file = dir.write("twice.yaml", kMinimal + "duration_s: 60\nseed: 8\n");
  const std::string msg = inputErrorOf([&] { loadScenario(file); });
  EXPECT_THAT(msg, HasSubstr(file.string()));
  EXPECT_THAT(msg, HasSubstr("'seed'"));
  EXPECT_THAT(msg, HasSubstr("key given twice"));
  EXPECT_THAT(msg, HasSubstr("lines 3 and 6"));  // kMinimal's seed, then the second
}

// ---- round trip ----

TEST(ScenarioRoundTrip, PresetsSurviveToYamlAndReload) {
  TempDir dir;
  for (const auto& f : presets()) {
    SCOPED_TRACE(f.string());
    const Scenario a = loadScenario(f);
    const std::string yaml = toYaml(a);
    const auto copy = dir.write(f.filename().string(), yaml);
    const Scenario b = loadScenario(copy);
    expectSameScenario(a, b);
    EXPECT_EQ(toYaml(b), yaml);  // a fixed point
  }
}

TEST(ScenarioRoundTrip, NonDefaultValuesInEverySectionSurvive) {
  TempDir dir;
  const auto f =
      dir.write("full.yaml",
                "name: full-test\n"
                "description: \"every section: set, with: colons\"\n"
                "network: i80\n"
                "seed: 4294967295\n"
                "duration_s: 12.3\n"
                "warmup_s: 0\n"
                "step_length_s: 0.05\n"
                "demand: {mainline_vph: 1234.5, onramp_vph: 321}\n"
                "bottleneck_speed_mps: 11.1\n"
                "hov_share: 0.15\n"
                "vehicle_mix:\n"
                "  car: {share: 0.7, length_m: {mean: 4.4, std: 0.3, min: 3.9, max: 5.1}}\n"
                "  truck: {share: 0.3, width_m: {mean: 2.4}, max_speed_mps: 25}\n"
                "  motorcycle: {share: 0}\n"
                "drivers:\n"
                "  types_per_class: 3\n"
                "  speed_factor: {mean: 1.1, std: 0.05, min: 0.9, max: 1.25}\n"
                "  accel_mps2: {mean: 1.7}\n"
                "  decel_mps2: {mean: 3.0, std: 0.1, min: 2.0, max: 4.0}\n"
                "  headway_s: {mean: 1.1, std: 0.2, min: 0.6, max: 1.8}\n"
                "  min_gap_m: {mean: 2.5, std: 0.2, min: 1.5, max: 3.5}\n"
                "  idm_delta: 3.5\n"
                "  lc_keep_right: 0.25\n"
                "  lc_assertive: 2.0\n"
                "  lc_cooperative: 0.5\n"
                "  lc_speed_gain: 25\n"
                "  lane_change_duration_s: 2.5\n"
                "study_area: {start_m: 10, end_m: 400}\n"
                "sensor: {profile: gps, noise_scale: 2.5}\n"
                "hosts: {history_s: 3, horizon_s: 4}\n"
                "prediction: {cadence_s: 0.5}\n"
                "sumo: {collision_action: teleport, time_to_teleport_s: -1}\n");
  const Scenario a = loadScenario(f);
  // Spot-check that the file's values were taken (not the defaults).
  EXPECT_EQ(a.seed, 4294967295u);
  EXPECT_EQ(a.description, "every section: set, with: colons");
  EXPECT_EQ(a.vehicle_mix.size(), 2u);  // share-0 classes are dropped
  EXPECT_EQ(a.vehicle_mix[1].width_m.mean, 2.4);
  EXPECT_EQ(a.drivers.accel_mps2.mean, 1.7);
  EXPECT_EQ(a.drivers.accel_mps2.max, 2.0);  // default max still above the new mean
  EXPECT_EQ(a.sumo.time_to_teleport_s, -1.0);
  const Scenario b = loadScenario(dir.write("copy.yaml", toYaml(a)));
  expectSameScenario(a, b);
}

TEST(ScenarioRoundTrip, TheEgoSectionSurvivesWithItsDefaults) {
  TempDir dir;
  const auto f = dir.write("ego.yaml", kMinimal +
                                           "ego: {count: 20, first_depart_s: 5, interval_s: 3, "
                                           "route: main_exit, planner: predictive-lc, replan_s: 0.5,\n"
                                           "      params: {time_gap_s: 1.6, k_sigma: 2, "
                                           "decel_max_mps2: 9, lc_cooldown_s: 8}}\n");
  const Scenario a = loadScenario(f);
  EXPECT_EQ(a.ego.count, 20);
  EXPECT_EQ(a.ego.route, "main_exit");
  EXPECT_EQ(a.ego.params.k_sigma, 2.0);
  EXPECT_EQ(a.ego.params.margin_m, PlannerParams{}.margin_m);  // unset: the default
  expectSameScenario(a, loadScenario(dir.write("copy.yaml", toYaml(a))));
  // No section: no egos, and none written back.
  const Scenario none = loadScenario(dir.write("none.yaml", kMinimal));
  EXPECT_EQ(none.ego.count, 0);
  EXPECT_EQ(toYaml(none).find("ego"), std::string::npos);
  // A section without a route takes the network's first.
  EXPECT_EQ(loadScenario(dir.write("first.yaml", kMinimal + "ego: {count: 1}\n")).ego.route, "main");
}

TEST(ScenarioSensor, OverridesAndFullParameterSetsParseAndSurviveToYaml) {
  TempDir dir;
  const Scenario a = loadScenario(
      dir.write("over.yaml", kMinimal + "sensor: {profile: ngsim-like, noise_scale: 2, overrides: "
                                        "{dropout_prob: 0.05, gm_order: 1}}\n"));
  EXPECT_EQ(a.sensor.profile, "ngsim-like");
  ASSERT_EQ(a.sensor.overrides.size(), 2u);
  EXPECT_EQ(a.sensor.overrides[0], (std::pair<std::string, double>{"dropout_prob", 0.05}));
  EXPECT_EQ(a.sensor.overrides[1], (std::pair<std::string, double>{"gm_order", 1.0}));
  const SensorParams p =
      SensorSpec{a.sensor.profile, a.sensor.noise_scale, a.sensor.overrides}.params();
  EXPECT_EQ(p.dropout_prob, 0.05);  // overridden, not scaled
  EXPECT_EQ(p.gm_order, 1);
  EXPECT_EQ(p.gm_long_sigma_m, sensorPreset("ngsim-like", 2.0).gm_long_sigma_m);  // the rest scaled
  const Scenario b = loadScenario(dir.write("copy.yaml", toYaml(a)));
  EXPECT_EQ(b.sensor.overrides, a.sensor.overrides);
  // A full parameter set: the "none" profile (all zero) plus the fields given.
  const Scenario c = loadScenario(dir.write(
      "full.yaml", kMinimal + "sensor: {params: {white_long_sigma_m: 0.3, dropout_prob: 0.01}}\n"));
  EXPECT_EQ(c.sensor.profile, "none");
  const SensorParams q =
      SensorSpec{c.sensor.profile, c.sensor.noise_scale, c.sensor.overrides}.params();
  EXPECT_EQ(q.white_long_sigma_m, 0.3);
  EXPECT_EQ(q.dropout_prob, 0.01);
  EXPECT_EQ(q.gm_long_sigma_m, 0.0);
  // A file without overrides writes the same YAML as before they existed.
  EXPECT_EQ(toYaml(loadScenario(dir.write("plain.yaml", kMinimal + "sensor: {profile: gps}\n")))
                .find("overrides"),
            std::string::npos);
}

TEST(ScenarioDistribution, MeanAboveDefaultMaxWidensTheRange) {
  TempDir dir;
  // Only mean given, above the default max (2.0): max follows the mean so the
  // distribution stays valid.
  const Scenario s =
      loadScenario(dir.write("widen.yaml", kMinimal + "drivers: {accel_mps2: {mean: 3.0}}\n"));
  EXPECT_EQ(s.drivers.accel_mps2.mean, 3.0);
  EXPECT_EQ(s.drivers.accel_mps2.max, 3.0);
  EXPECT_EQ(s.drivers.accel_mps2.min, 0.8);
}

TEST(ScenarioDistribution, LaneChangeDurationIsANumberOrASpreadAcrossTypes) {
  TempDir dir;
  const Scenario one =
      loadScenario(dir.write("one.yaml", kMinimal + "drivers: {lane_change_duration_s: 2.5}\n"));
  EXPECT_EQ(one.drivers.lane_change_duration_s.mean, 2.5);
  EXPECT_EQ(one.drivers.lane_change_duration_s.std, 0.0);
  // A number stays a number in the resolved YAML, as before the spread existed.
  EXPECT_NE(toYaml(one).find("lane_change_duration_s: 2.5"), std::string::npos);
  const Scenario spread = loadScenario(
      dir.write("spread.yaml", kMinimal + "drivers: {lane_change_duration_s: {mean: 2.2, std: 1.2, "
                                          "min: 0.8, max: 6}}\n"));
  EXPECT_EQ(spread.drivers.lane_change_duration_s.std, 1.2);
  EXPECT_EQ(spread.drivers.lane_change_duration_s.min, 0.8);
  const Scenario back = loadScenario(dir.write("back.yaml", toYaml(spread)));
  EXPECT_EQ(back.drivers.lane_change_duration_s.mean, 2.2);
  EXPECT_EQ(back.drivers.lane_change_duration_s.std, 1.2);
  EXPECT_EQ(back.drivers.lane_change_duration_s.max, 6.0);
}

// ---- errors: each kind names the file, the dotted field and what is allowed ----

struct BadCase {
  std::string label;
  std::string yaml;
  std::vector<std::string> expected;  // substrings of the message besides the file name
};

void PrintTo(const BadCase& c, std::ostream* os) { *os << c.label; }

class ScenarioBadField : public ::testing::TestWithParam<BadCase> {};

TEST_P(ScenarioBadField, InputErrorNamesFileFieldAndAllowed) {
  const BadCase& c = GetParam();
  TempDir dir;
  const auto file = dir.write(c.label + ".yaml", c.yaml);
  const std::string msg = inputErrorOf([&] { loadScenario(file); });
  EXPECT_THAT(msg, HasSubstr(file.string()));
  for (const auto& e : c.expected) EXPECT_THAT(msg, HasSubstr(e));
}

const std::string kTopKeys =
    "name, description, network, seed, duration_s, warmup_s, step_length_s, demand, "
    "bottleneck_speed_mps, hov_share, vehicle_mix, drivers, study_area, sensor, hosts, "
    "prediction, sumo, ego";

INSTANTIATE_TEST_SUITE_P(
    Scenario, ScenarioBadField,
    ::testing::Values(
        BadCase{"unknown_top_level_key",
                kMinimal + "durations: 5\n",
                {"'durations'", "unknown key", kTopKeys}},
        BadCase{"unknown_nested_key",
                "name: t\nnetwork: us101\nseed: 1\ndemand: {mainline_vph: 1000, foo: 2}\n",
                {"'demand.foo'", "unknown key", "mainline_vph, onramp_vph, offramp_share"}},
        BadCase{"unknown_deep_key",
                kMinimal + "vehicle_mix: {car: {share: 1, length_m: {mean: 4, mode: 4}}}\n",
                {"'vehicle_mix.car.length_m.mode'", "mean, std, min, max"}},
        BadCase{"string_for_number",
                kMinimal + "step_length_s: fast\n",
                {"'step_length_s'", "'fast'", "not a number", "[0.01, 1]"}},
        BadCase{"list_for_number",
                kMinimal + "warmup_s: [1, 2]\n",
                {"'warmup_s'", "not a number", "[0, 3600]"}},
        BadCase{"out_of_range",
                kMinimal + "step_length_s: 5\n",
                {"'step_length_s'", "'5'", "out of range", "[0.01, 1]"}},
        BadCase{"zero_duration_open_interval",
                kMinimal + "duration_s: 0\n",
                {"'duration_s'", "out of range", "(0, 86400]"}},
        BadCase{"nested_out_of_range",
                kMinimal + "vehicle_mix: {car: {share: 1, width_m: {max: 9}}}\n",
                {"'vehicle_mix.car.width_m.max'", "'9'", "[0.5, 3.5]"}},
        BadCase{"lc_speed_gain_out_of_range",  // SUMO takes any value; 5x the largest preset's
                kMinimal + "drivers: {lc_speed_gain: 150}\n",
                {"'drivers.lc_speed_gain'", "'150'", "[0, 100]"}},
        BadCase{"negative_seed",
                "name: t\nnetwork: us101\nseed: -1\ndemand: {mainline_vph: 1}\n",
                {"'seed'", "[0, 4294967295]"}},
        BadCase{"fractional_seed",
                "name: t\nnetwork: us101\nseed: 1.5\ndemand: {mainline_vph: 1}\n",
                {"'seed'", "whole number"}},
        BadCase{"bad_network",
                "name: t\nnetwork: i405\nseed: 1\ndemand: {mainline_vph: 1000}\n",
                {"'network'", "'i405'", "curve, i80, lane1, lane2, us101, us101-weave"}},
        BadCase{"bad_sensor_profile",
                kMinimal + "sensor: {profile: lidar}\n",
                {"'sensor.profile'", "'lidar'", "none, gps, ngsim-like"}},
        BadCase{"unknown_sensor_override",
                kMinimal + "sensor: {profile: gps, overrides: {drop_prob: 0.1}}\n",
                {"'sensor.overrides.drop_prob'", "not a sensor parameter",
                 "dropout_prob, outlier_prob"}},
        BadCase{"sensor_override_out_of_range",
                kMinimal + "sensor: {profile: gps, overrides: {dropout_prob: 2}}\n",
                {"'sensor.overrides.dropout_prob'", "out of range", "[0, 1]"}},
        BadCase{"sensor_override_not_integer",
                kMinimal + "sensor: {overrides: {gm_order: 1.5}}\n",
                {"'sensor.overrides.gm_order'", "whole number in [1, 2]"}},
        BadCase{"sensor_params_and_profile",
                kMinimal + "sensor: {profile: gps, params: {white_long_sigma_m: 1}}\n",
                {"'sensor.params'", "not both"}},
        BadCase{"bad_collision_action",
                kMinimal + "sumo: {collision_action: explode}\n",
                {"'sumo.collision_action'", "none, warn, teleport, remove"}},
        BadCase{"ego_on_a_route_the_network_lacks",
                kMinimal + "ego: {count: 2, route: express}\n",
                {"'ego.route'", "'express'", "allowed values: main"}},
        BadCase{"ego_planner_that_does_not_exist",
                kMinimal + "ego: {planner: autopilot}\n",
                {"'ego.planner'", "'autopilot'", "predictive-acc, predictive-lc, sumo"}},
        BadCase{"more_egos_than_the_run_has_time_for",
                kMinimal + "duration_s: 60\nego: {count: 10, interval_s: 10}\n",
                {"'ego'", "the last of 10 egos would depart 100 s", "fewer egos"}},
        BadCase{"ego_unknown_planner_parameter",
                kMinimal + "ego: {params: {time_headway_s: 1}}\n",
                {"'ego.params.time_headway_s'", "unknown key", "time_gap_s"}},
        BadCase{"ego_replan_not_multiple",
                kMinimal + "ego: {replan_s: 0.25}\n",
                {"'ego.replan_s'", "multiple of step_length_s"}},
        BadCase{"missing_network",
                "name: t\nseed: 1\ndemand: {mainline_vph: 1000}\n",
                {"'network'", "is required"}},
        BadCase{"missing_nested_required",
                "name: t\nnetwork: us101\nseed: 1\ndemand: {onramp_vph: 10}\n",
                {"'demand.mainline_vph'", "is required"}},
        BadCase{"mapping_expected",
                "name: t\nnetwork: us101\nseed: 1\ndemand: 1000\n",
                {"'demand'", "mapping"}},
        BadCase{"shares_not_one",
                kMinimal + "vehicle_mix: {car: {share: 0.5}, truck: {share: 0.4}}\n",
                {"'vehicle_mix'", "0.9", "must add up to 1"}},
        BadCase{"min_above_mean",
                kMinimal + "drivers: {accel_mps2: {mean: 1.0, min: 1.5}}\n",
                {"'drivers.accel_mps2'", "min <= mean <= max", "min 1.5", "mean 1"}},
        BadCase{"hov_share_without_hov_lane",
                kMinimal + "hov_share: 0.1\n",
                {"'hov_share'", "us101", "no HOV lane", "allowed: 0"}},
        BadCase{
            "offramp_without_offramp",
            "name: t\nnetwork: i80\nseed: 1\ndemand: {mainline_vph: 1000, offramp_share: 0.1}\n",
            {"'demand.offramp_share'", "i80", "no off-ramp", "allowed: 0"}},
        BadCase{"study_area_too_short",
                kMinimal + "study_area: {start_m: 100, end_m: 120}\n",
                {"'study_area'", "at least 50 m"}},
        BadCase{"study_area_outside_network",
                kMinimal + "study_area: {end_m: 5000}\n",
                {"'study_area.end_m'", "[-1000, 1740]"}},
        BadCase{"cadence_not_multiple",
                kMinimal + "prediction: {cadence_s: 0.25}\n",
                {"'prediction.cadence_s'", "0.25", "multiple of step_length_s (0.1)"}},
        BadCase{"cadence_below_step",
                kMinimal + "step_length_s: 0.5\nprediction: {cadence_s: 0.1}\n",
                {"'prediction.cadence_s'", "[0.5, 60]"}},
        BadCase{"lane_change_spread_down_to_zero",
                kMinimal + "drivers: {lane_change_duration_s: {mean: 2, std: 1, min: 0}}\n",
                {"'drivers.lane_change_duration_s.min'", "above 0 with a spread", "(0, 10]"}},
        BadCase{"lane_change_spread_with_the_sublane_model",
                kMinimal + "drivers: {lane_change_model: SL2015, lane_change_duration_s: {mean: 2, "
                           "std: 1, min: 1, max: 4}}\n",
                {"'drivers.lane_change_duration_s.std'", "SL2015", "allowed: 0"}},
        BadCase{"fractional_types_per_class",
                kMinimal + "drivers: {types_per_class: 2.5}\n",
                {"'drivers.types_per_class'", "whole number in [1, 64]"}},
        BadCase{"top_level_not_mapping",
                "- just\n- a list\n",
                {"a scenario file must be a YAML mapping"}},
        BadCase{"invalid_yaml",
                "name: t\nnetwork: us101\ndemand: {mainline_vph: 1000\nseed: 1\n",
                {"not valid YAML", "line "}},
        // Names become cells' folders and files: no path, quote or space.
        BadCase{"name_with_a_path",
                "name: ../../escape\nnetwork: us101\nseed: 1\ndemand: {mainline_vph: 1000}\n",
                {"'name'", "'../../escape'", "letters, digits, '_', '-' or '.'"}},
        BadCase{"name_with_a_space_and_quote",
                "name: \"a b'c\"\nnetwork: us101\nseed: 1\ndemand: {mainline_vph: 1000}\n",
                {"'name'", "not starting with '.' or '-'"}},
        BadCase{"name_starting_with_a_dot",
                "name: .hidden\nnetwork: us101\nseed: 1\ndemand: {mainline_vph: 1000}\n",
                {"'name'", "'.hidden'"}}),
    [](const ::testing::TestParamInfo<BadCase>& info) { return info.param.label; });

TEST(ScenarioErrors, InvalidYamlReportsTheLine) {
  TempDir dir;
  // An unterminated flow sequence opened on line 3.
  const auto file =
      dir.write("broken.yaml", "name: t\nseed: 1\ndescription: [never closed\nnetwork: us101\n");
  const std::string msg = inputErrorOf([&] { loadScenario(file); });
  EXPECT_THAT(msg, AllOf(HasSubstr(file.string()), HasSubstr("not valid YAML at line ")));
  // yaml-cpp reports where it noticed the problem: at or after line 3.
  const auto pos = msg.find("at line ");
  ASSERT_NE(pos, std::string::npos);
  const int line = std::stoi(msg.substr(pos + 8));
  EXPECT_GE(line, 3);
  EXPECT_LE(line, 5);
}

TEST(ScenarioErrors, InvalidYamlMappingReportsItsLine) {
  TempDir dir;
  // A key without a value separator in the middle of a block mapping.
  const auto file =
      dir.write("broken2.yaml", "name: t\nnetwork: us101\nseed: 1\n  bad indentation: 3\n");
  const std::string msg = inputErrorOf([&] { loadScenario(file); });
  EXPECT_THAT(msg, HasSubstr("not valid YAML at line 4"));
}

// Fuzz finding (fuzz_scenario): a complex key ("? a: 1" opens a mapping as
// a key) made checkKeys throw yaml-cpp's BadConversion, which no caller
// expects: the process terminated instead of naming the field.
TEST(ScenarioErrors, FuzzFindingComplexOrEmptyKeyIsAnInputError) {
  TempDir dir;
  const auto complex =
      dir.write("complex.yaml", kMinimal + "drivers:\n  lc_keep_right: 0.0\n? lc_assertive: 1.5\n");
  EXPECT_THAT(
      inputErrorOf([&] { loadScenario(complex); }),
      AllOf(HasSubstr(complex.string()), HasSubstr("is not a name; allowed keys here are:")));
  const auto nested = dir.write("nested.yaml", kMinimal + "drivers:\n  ? [a, b]\n  : 1\n");
  EXPECT_THAT(inputErrorOf([&] { loadScenario(nested); }),
              AllOf(HasSubstr("field 'drivers'"), HasSubstr("key [a, b] is not a name")));
  const auto empty = dir.write("empty-key.yaml", kMinimal + ": 3\n");
  EXPECT_THAT(inputErrorOf([&] { loadScenario(empty); }), HasSubstr(empty.string()));
}

TEST(ScenarioErrors, NonexistentFileNamesTheFile) {
  TempDir dir;
  const auto file = dir / "nope.yaml";
  const std::string msg = inputErrorOf([&] { loadScenario(file); });
  EXPECT_THAT(msg, AllOf(HasSubstr(file.string()), HasSubstr("does not exist")));
}

// ---- resolveScenarioPath ----

TEST(ResolveScenarioPath, ExistingPathIsReturnedAsIs) {
  TempDir dir;
  const auto file = dir.write("mine.yaml", kMinimal);
  EXPECT_EQ(resolveScenarioPath(file.string()), file);
}

TEST(ResolveScenarioPath, PresetNameResolvesIntoTheScenarioDirectory) {
  const auto files = presets();
  ASSERT_FALSE(files.empty());
  for (const auto& f : files) {
    const auto p = resolveScenarioPath(f.stem().string());
    EXPECT_EQ(p, std::filesystem::path(kScenarioDir) / (f.stem().string() + ".yaml"));
    EXPECT_TRUE(std::filesystem::exists(p));
  }
}

TEST(ResolveScenarioPath, UnknownNameListsThePresets) {
  const std::string msg = inputErrorOf([] { resolveScenarioPath("no-such-preset-xyz"); });
  EXPECT_THAT(msg, HasSubstr("'no-such-preset-xyz'"));
  EXPECT_THAT(msg, HasSubstr("presets: "));
  for (const auto& f : presets()) EXPECT_THAT(msg, HasSubstr(f.stem().string()));
}

TEST(ResolveScenarioPath, UnknownPathWithExtensionIsAnError) {
  TempDir dir;
  const auto missing = (dir / "missing.yaml").string();
  const std::string msg = inputErrorOf([&] { resolveScenarioPath(missing); });
  EXPECT_THAT(msg, HasSubstr(missing));
}

}  // namespace
}  // namespace iaknn::sim
