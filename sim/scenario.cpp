#include "sim/scenario.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

#include "core/build_config.h"
#include "core/error.h"
#include "core/names.h"
#include "core/yaml_reader.h"
#include "sim/network.h"
#include "sim/sensor.h"

namespace iaknn::sim {

const std::vector<DriverField>& driverFields() {
  using D = DriverParams;
  static const std::vector<DriverField> f = {
      {"speed_factor", "desired speed / limit", 0.2, 2.0, &D::speed_factor},
      {"accel_mps2", "maximum acceleration", 0.1, 6.0, &D::accel_mps2},
      {"decel_mps2", "comfortable deceleration", 0.5, 9.0, &D::decel_mps2},
      {"headway_s", "desired time headway (tau)", 0.3, 4.0, &D::headway_s},
      {"min_gap_m", "standstill gap", 0.5, 10.0, &D::min_gap_m},
      {"action_step_s", "reaction time (actionStepLength)", 0.0, 2.0, &D::action_step_s},
      {"lane_change_duration_s", "lane-change duration (LC2013)", 0.0, 10.0,
       &D::lane_change_duration_s},
      {"idm_delta", "IDM/EIDM acceleration exponent", 1.0, 10.0, nullptr, &D::idm_delta},
      {"krauss_sigma", "Krauss imperfection", 0.0, 1.0, nullptr, &D::krauss_sigma},
      {"eidm_sigma", "EIDM estimation and driving errors", 0.0, 1.0, nullptr, &D::eidm_sigma},
      {"lc_keep_right", "LC2013 lcKeepRight", 0.0, 10.0, nullptr, &D::lc_keep_right},
      {"lc_assertive", "LC2013 lcAssertive", 0.1, 10.0, nullptr, &D::lc_assertive},
      {"lc_cooperative", "LC2013 lcCooperative", 0.0, 1.0, nullptr, &D::lc_cooperative},
      {"lc_speed_gain", "LC2013 lcSpeedGain", 0.0, 100.0, nullptr, &D::lc_speed_gain},
      {"lc_strategic", "LC2013 lcStrategic", 0.0, 100.0, nullptr, &D::lc_strategic},
      {"lc_overtake_right", "LC2013 lcOvertakeRight", 0.0, 1.0, nullptr, &D::lc_overtake_right},
  };
  return f;
}

const DriverField& driverField(const std::string& key) {
  for (const auto& f : driverFields()) {
    if (f.key == key) return f;
  }
  throw std::logic_error("no driver field '" + key + "'");
}

namespace {

Distribution distribution(const YamlReader& r, const YAML::Node& parent, const std::string& field,
                          const std::string& key, Distribution def, double lo, double hi) {
  const YAML::Node n = parent[key];
  if (!n.IsDefined()) return def;
  const std::string f = YamlReader::sub(field, key);
  r.checkKeys(n, f, {"mean", "std", "min", "max"});
  Distribution d = def;
  d.mean = r.optNumber(n, f, "mean", def.mean, lo, hi);
  d.std = r.optNumber(n, f, "std", def.std, 0.0, hi - lo);
  d.min = r.optNumber(n, f, "min", std::min(def.min, d.mean), lo, hi);
  d.max = r.optNumber(n, f, "max", std::max(def.max, d.mean), lo, hi);
  if (!(d.min <= d.mean && d.mean <= d.max)) {
    r.fail(f, "needs min <= mean <= max, got min " + YamlReader::fmt(d.min) + ", mean " +
                  YamlReader::fmt(d.mean) + ", max " + YamlReader::fmt(d.max));
  }
  return d;
}

// A number (every driver the same) or a distribution across driver types.
void readLaneChangeDuration(const YamlReader& r, const YAML::Node& n, const std::string& f,
                            DriverParams& d) {
  const DriverField& x = driverField("lane_change_duration_s");
  const std::string& key = x.key;
  if (!n[key].IsDefined()) return;
  if (!n[key].IsMap()) {
    const double v = r.optNumber(n, f, key, d.lane_change_duration_s.mean, x.lo, x.hi);
    d.lane_change_duration_s = {v, 0.0, v, v};
    return;
  }
  d.lane_change_duration_s = distribution(r, n, f, key, d.lane_change_duration_s, x.lo, x.hi);
  // Each type's lateral speed is lane width / its draw.
  if (d.lane_change_duration_s.std > 0.0 && d.lane_change_duration_s.min <= 0.0) {
    r.fail(YamlReader::sub(f, key) + ".min",
           "must be above 0 with a spread (a type's lateral speed is lane width / its "
           "duration); allowed: (0, 10]");
  }
}

VehicleClassMix defaultMix(VehicleClass c) {
  // NGSIM-like sizes (US-101/I-80 v_length, v_Width distributions).
  switch (c) {
    case VehicleClass::kMotorcycle:
      return {c, 0.01, {2.2, 0.2, 1.8, 2.7}, {0.8, 0.1, 0.6, 1.0}, 40.0};
    case VehicleClass::kTruck:
      return {c, 0.04, {13.0, 3.0, 7.0, 22.0}, {2.5, 0.1, 2.3, 2.6}, 29.0};
    case VehicleClass::kCar:
      break;
  }
  return {c, 0.95, {4.6, 0.5, 3.6, 6.2}, {1.85, 0.12, 1.5, 2.2}, 45.0};
}

}  // namespace

namespace {

// The sections of a scenario file, each read by one function of
// loadScenario (the network's bounds come first: they bound the others).

void readDemand(const YamlReader& r, const YAML::Node& root, const Network& net, Scenario& s) {
  const YAML::Node d = root["demand"];
  r.checkKeys(d, "demand", {"mainline_vph", "onramp_vph", "offramp_share"});
  if (!d["mainline_vph"].IsDefined()) r.fail("demand.mainline_vph", "is required");
  const double max_vph = kMaxLaneDemandVph * std::max(1, net.mainline_lanes);
  // Above the bound the message gives the reason; below 0 it is the usual range error.
  const double asked_vph = r.number(d["mainline_vph"], "demand.mainline_vph", -1e300, 1e300);
  if (asked_vph > max_vph) {
    r.fail("demand.mainline_vph", "value " + YamlReader::fmt(asked_vph) +
                                      " is more than network '" + s.network + "'s " +
                                      std::to_string(net.mainline_lanes) + " lanes can take (" +
                                      YamlReader::fmt(kMaxLaneDemandVph) +
                                      " veh/h per lane, above any freeway's capacity; SUMO would "
                                      "queue the excess without bound); "
                                      "allowed: 0 to " +
                                      YamlReader::fmt(max_vph));
  }
  s.demand.mainline_vph = r.number(d["mainline_vph"], "demand.mainline_vph", 0.0, max_vph);
  s.demand.onramp_vph = r.optNumber(d, "demand", "onramp_vph", 0.0, 0.0, 3000.0);
  if (s.demand.onramp_vph > 0 && !net.has_onramp) {
    r.fail("demand.onramp_vph", "network '" + s.network + "' has no on-ramp; allowed: 0");
  }
  s.demand.offramp_share = r.optNumber(d, "demand", "offramp_share", 0.0, 0.0, 1.0);
  if (s.demand.offramp_share > 0 && !net.has_offramp) {
    r.fail("demand.offramp_share", "network '" + s.network + "' has no off-ramp; allowed: 0");
  }
}

// Vehicle mix: a mapping class -> {share, length_m, width_m, max_speed_mps}.
void readVehicleMix(const YamlReader& r, const YAML::Node& root, Scenario& s) {
  const std::vector<std::pair<std::string, VehicleClass>> classes = {
      {"car", VehicleClass::kCar},
      {"truck", VehicleClass::kTruck},
      {"motorcycle", VehicleClass::kMotorcycle}};
  if (root["vehicle_mix"].IsDefined()) {
    const YAML::Node mix = root["vehicle_mix"];
    r.checkKeys(mix, "vehicle_mix", {"car", "truck", "motorcycle"});
    for (const auto& [key, cls] : classes) {
      const YAML::Node n = mix[key];
      if (!n.IsDefined()) continue;
      const std::string f = "vehicle_mix." + key;
      r.checkKeys(n, f, {"share", "length_m", "width_m", "max_speed_mps"});
      VehicleClassMix m = defaultMix(cls);
      if (!n["share"].IsDefined()) r.fail(f + ".share", "is required");
      m.share = r.number(n["share"], f + ".share", 0.0, 1.0);
      m.length_m = distribution(r, n, f, "length_m", m.length_m, 1.0, 30.0);
      m.width_m = distribution(r, n, f, "width_m", m.width_m, 0.5, 3.5);
      m.max_speed_mps = r.optNumber(n, f, "max_speed_mps", m.max_speed_mps, 5.0, 70.0);
      if (m.share > 0) s.vehicle_mix.push_back(m);
    }
  } else {
    for (const auto& kv : classes) s.vehicle_mix.push_back(defaultMix(kv.second));
  }
  double total_share = 0.0;
  for (const auto& m : s.vehicle_mix) total_share += m.share;
  if (std::abs(total_share - 1.0) > 1e-6) {
    r.fail("vehicle_mix",
           "shares add up to " + YamlReader::fmt(total_share) + "; they must add up to 1");
  }
}

void readDrivers(const YamlReader& r, const YAML::Node& root, Scenario& s) {
  if (root["drivers"].IsDefined()) {
    const YAML::Node n = root["drivers"];
    const std::string f = "drivers";
    r.checkKeys(n, f, {"types_per_class",   "speed_factor",        "accel_mps2",
                       "decel_mps2",        "headway_s",           "min_gap_m",
                       "car_follow_model",  "idm_delta",           "krauss_sigma",
                       "eidm_sigma",        "action_step_s",       "lc_keep_right",
                       "lc_assertive",      "lc_cooperative",      "lc_speed_gain",
                       "lc_strategic",      "lc_overtake_right",   "lane_change_duration_s",
                       "lane_change_model", "lateral_resolution_m"});
    DriverParams& d = s.drivers;
    const double types = r.optNumber(n, f, "types_per_class", d.types_per_class, 1, 64);
    if (std::floor(types) != types)
      r.fail("drivers.types_per_class", "must be a whole number in [1, 64]");
    d.types_per_class = static_cast<int>(types);
    for (const DriverField& x : driverFields()) {
      if (x.key == "lane_change_duration_s") continue;  // a number or a distribution: below
      if (x.distribution) {
        d.*x.distribution = distribution(r, n, f, x.key, d.*x.distribution, x.lo, x.hi);
      } else {
        d.*x.scalar = r.optNumber(n, f, x.key, d.*x.scalar, x.lo, x.hi);
      }
    }
    if (n["car_follow_model"].IsDefined()) {
      d.car_follow_model =
          r.choice(n["car_follow_model"], f + ".car_follow_model", {"IDM", "EIDM", "Krauss"});
    }
    // Measured: SUMO 1.15 aborts (an assertion in MSCFModel::applyStartupDelay)
    // as soon as an EIDM driver has an action step longer than the step.
    if (d.car_follow_model == "EIDM" && d.action_step_s.max >= 1.5 * s.step_length_s) {
      r.fail("drivers.action_step_s",
             "max " + YamlReader::fmt(d.action_step_s.max) +
                 " s is not allowed with car_follow_model EIDM (SUMO 1.15 aborts on EIDM with an "
                 "action step); allowed: 0 (every step) with EIDM, or IDM/Krauss");
    }
    readLaneChangeDuration(r, n, f, d);
    if (n["lane_change_model"].IsDefined()) {
      d.lane_change_model =
          r.choice(n["lane_change_model"], f + ".lane_change_model", {"LC2013", "SL2015"});
    }
    if (d.lane_change_model == "SL2015" && d.lane_change_duration_s.std > 0.0) {
      r.fail("drivers.lane_change_duration_s.std",
             "is not used with lane_change_model SL2015 (vehicles change at their maxSpeedLat); "
             "allowed: 0, or lane_change_model LC2013");
    }
    d.lateral_resolution_m =
        r.optNumber(n, f, "lateral_resolution_m", d.lateral_resolution_m, 0.1, 3.7);
  }
}

void readStudyArea(const YamlReader& r, const YAML::Node& root, const Network& net, Scenario& s) {
  s.study_area = {net.study_start_m, net.study_end_m};
  if (root["study_area"].IsDefined()) {
    const YAML::Node n = root["study_area"];
    r.checkKeys(n, "study_area", {"start_m", "end_m"});
    s.study_area.start_m =
        r.optNumber(n, "study_area", "start_m", s.study_area.start_m, net.min_x_m, net.max_x_m);
    s.study_area.end_m =
        r.optNumber(n, "study_area", "end_m", s.study_area.end_m, net.min_x_m, net.max_x_m);
    if (s.study_area.end_m - s.study_area.start_m < 50.0) {
      r.fail("study_area", "end_m must be at least 50 m past start_m (got " +
                               YamlReader::fmt(s.study_area.start_m) + " .. " +
                               YamlReader::fmt(s.study_area.end_m) + ")");
    }
  }
}

void readSensor(const YamlReader& r, const YAML::Node& root, Scenario& s) {
  if (root["sensor"].IsDefined()) {
    const YAML::Node n = root["sensor"];
    r.checkKeys(n, "sensor", {"profile", "noise_scale", "overrides", "params"});
    if (n["params"].IsDefined()) {
      // A full parameter set: every field not given is the "none" profile's.
      if (n["profile"].IsDefined() || n["overrides"].IsDefined()) {
        r.fail("sensor.params",
               "give either params (a full parameter set) or profile with overrides, not both");
      }
      s.sensor.profile = "none";
      s.sensor.overrides = readSensorOverrides(r, n["params"], "sensor.params");
    } else {
      if (n["profile"].IsDefined())
        s.sensor.profile = r.choice(n["profile"], "sensor.profile", sensorProfiles());
      if (n["overrides"].IsDefined())
        s.sensor.overrides = readSensorOverrides(r, n["overrides"], "sensor.overrides");
    }
    s.sensor.noise_scale = r.optNumber(n, "sensor", "noise_scale", 1.0, 0.0, 100.0);
  }
}

// hosts, prediction and sumo.
void readRunSections(const YamlReader& r, const YAML::Node& root, Scenario& s) {
  if (root["hosts"].IsDefined()) {
    const YAML::Node n = root["hosts"];
    r.checkKeys(n, "hosts", {"history_s", "horizon_s"});
    s.hosts.history_s = r.optNumber(n, "hosts", "history_s", s.hosts.history_s, 0.1, 30.0);
    s.hosts.horizon_s = r.optNumber(n, "hosts", "horizon_s", s.hosts.horizon_s, 0.1, 30.0);
  }
  if (root["prediction"].IsDefined()) {
    const YAML::Node n = root["prediction"];
    r.checkKeys(n, "prediction", {"cadence_s"});
    s.prediction.cadence_s =
        r.optNumber(n, "prediction", "cadence_s", s.prediction.cadence_s, s.step_length_s, 60.0);
  }
  if (root["sumo"].IsDefined()) {
    const YAML::Node n = root["sumo"];
    r.checkKeys(n, "sumo", {"collision_action", "time_to_teleport_s"});
    if (n["collision_action"].IsDefined()) {
      s.sumo.collision_action = r.choice(n["collision_action"], "sumo.collision_action",
                                         {"none", "warn", "teleport", "remove"});
    }
    s.sumo.time_to_teleport_s =
        r.optNumber(n, "sumo", "time_to_teleport_s", s.sumo.time_to_teleport_s, -1.0, 3600.0);
  }
}

// ego: the closed loop's vehicles (drive).
void readEgo(const YamlReader& r, const YAML::Node& root, const Network& net, Scenario& s) {
  if (!root["ego"].IsDefined()) return;
  const YAML::Node n = root["ego"];
  r.checkKeys(n, "ego", {"count", "first_depart_s", "interval_s", "route", "planner", "replan_s",
                         "length_m", "width_m", "params"});
  EgoConfig& e = s.ego;
  const double count = r.optNumber(n, "ego", "count", 1.0, 1.0, 1000.0);
  if (std::floor(count) != count) r.fail("ego.count", "value must be a whole number in [1, 1000]");
  e.count = static_cast<int>(count);
  e.first_depart_s = r.optNumber(n, "ego", "first_depart_s", e.first_depart_s, 0.0, 86400.0);
  e.interval_s = r.optNumber(n, "ego", "interval_s", e.interval_s, s.step_length_s, 3600.0);
  std::vector<std::string> routes;
  for (const RouteSpec& rs : net.routes) routes.push_back(rs.id);
  e.route = n["route"].IsDefined() ? r.choice(n["route"], "ego.route", routes) : routes.at(0);
  if (n["planner"].IsDefined()) e.planner = r.choice(n["planner"], "ego.planner", plannerNames());
  e.replan_s = r.optNumber(n, "ego", "replan_s", e.replan_s, s.step_length_s, 5.0);
  e.length_m = r.optNumber(n, "ego", "length_m", e.length_m, 2.0, 20.0);
  e.width_m = r.optNumber(n, "ego", "width_m", e.width_m, 1.0, 3.0);
  if (n["params"].IsDefined()) {
    const YAML::Node p = n["params"];
    PlannerParams& q = e.params;
    r.checkKeys(p, "ego.params",
                {"time_gap_s", "margin_m", "k_sigma", "accel_max_mps2", "decel_comfort_mps2",
                 "decel_max_mps2", "speed_gain_s", "jerk_max_mps3", "desired_speed_factor",
                 "plan_horizon_s",
                 "lc_gain_mps2", "lc_politeness", "lc_duration_s", "lc_cooldown_s"});
    const std::string f = "ego.params";
    q.time_gap_s = r.optNumber(p, f, "time_gap_s", q.time_gap_s, 0.0, 10.0);
    q.margin_m = r.optNumber(p, f, "margin_m", q.margin_m, 0.0, 50.0);
    q.k_sigma = r.optNumber(p, f, "k_sigma", q.k_sigma, 0.0, 10.0);
    q.accel_max_mps2 = r.optNumber(p, f, "accel_max_mps2", q.accel_max_mps2, 0.1, 10.0);
    q.decel_comfort_mps2 = r.optNumber(p, f, "decel_comfort_mps2", q.decel_comfort_mps2, 0.1, 10.0);
    q.decel_max_mps2 = r.optNumber(p, f, "decel_max_mps2", q.decel_max_mps2, q.decel_comfort_mps2, 15.0);
    q.speed_gain_s = r.optNumber(p, f, "speed_gain_s", q.speed_gain_s, 0.1, 30.0);
    q.jerk_max_mps3 = r.optNumber(p, f, "jerk_max_mps3", q.jerk_max_mps3, 0.1, 1000.0);
    q.desired_speed_factor =
        r.optNumber(p, f, "desired_speed_factor", q.desired_speed_factor, 0.1, 2.0);
    q.plan_horizon_s = r.optNumber(p, f, "plan_horizon_s", q.plan_horizon_s, 0.1, s.hosts.horizon_s);
    q.lc_gain_mps2 = r.optNumber(p, f, "lc_gain_mps2", q.lc_gain_mps2, 0.0, 10.0);
    q.lc_politeness = r.optNumber(p, f, "lc_politeness", q.lc_politeness, 0.0, 2.0);
    q.lc_duration_s = r.optNumber(p, f, "lc_duration_s", q.lc_duration_s, 0.1, s.hosts.horizon_s);
    q.lc_cooldown_s = r.optNumber(p, f, "lc_cooldown_s", q.lc_cooldown_s, 0.0, 600.0);
  }
  const double steps = e.replan_s / s.step_length_s;
  if (std::abs(steps - std::round(steps)) > 1e-6) {
    r.fail("ego.replan_s", "value " + YamlReader::fmt(e.replan_s) +
                               " must be a whole multiple of step_length_s (" +
                               YamlReader::fmt(s.step_length_s) + ")");
  }
}

}  // namespace

namespace {

Scenario parseScenario(const YAML::Node& root, const std::filesystem::path& path) {
  const YamlReader r(path);
  if (!root.IsMap()) r.fail("(top level)", "a scenario file must be a YAML mapping");
  r.checkKeys(root, "",
              {"name", "description", "network", "seed", "duration_s", "warmup_s", "step_length_s",
               "demand", "bottleneck_speed_mps", "hov_share", "vehicle_mix", "drivers",
               "study_area", "sensor", "hosts", "prediction", "sumo", "ego"});

  Scenario s;
  s.source = path;
  for (const char* key : {"name", "network", "seed", "demand"}) {
    if (!root[key].IsDefined()) r.fail(key, "is required");
  }
  s.name = r.string(root["name"], "name");
  if (s.name.size() > 40 || !isPlainName(s.name)) {
    r.fail("name", "value '" + s.name + "' must be 1 to 40 " + kPlainNameRule +
                       " (it names cells' folders and files; datasets store it in a fixed-width "
                       "field)");
  }
  if (root["description"].IsDefined()) s.description = r.string(root["description"], "description");
  // A catalogue name, or a network folder relative to this file.
  const std::string net_ref = r.string(root["network"], "network");
  const Network* net_ptr = nullptr;
  try {
    net_ptr = &network(net_ref, path.parent_path());
  } catch (const InputError& e) {
    r.fail("network", e.what());
  }
  const Network& net = *net_ptr;
  s.network = net.ref();
  const double seed = r.number(root["seed"], "seed", 0, 4294967295.0);
  if (std::floor(seed) != seed) {
    r.fail("seed",
           "value " + r.render(root["seed"]) + " must be a whole number in [0, 4294967295]");
  }
  s.seed = static_cast<std::uint64_t>(seed);
  s.step_length_s = r.optNumber(root, "", "step_length_s", 0.1, 0.01, 1.0);
  s.duration_s = r.optNumber(root, "", "duration_s", 600.0, 0.0, 86400.0, true);
  s.warmup_s = r.optNumber(root, "", "warmup_s", 180.0, 0.0, 3600.0);

  readDemand(r, root, net, s);
  s.bottleneck_speed_mps = r.optNumber(root, "", "bottleneck_speed_mps", 0.0, 0.0, 50.0);
  s.hov_share = r.optNumber(root, "", "hov_share", 0.0, 0.0, 1.0);
  if (s.hov_share > 0 && !net.has_hov_lane) {
    r.fail("hov_share", "network '" + s.network + "' has no HOV lane; allowed: 0");
  }

  readVehicleMix(r, root, s);
  readDrivers(r, root, s);
  readStudyArea(r, root, net, s);
  readSensor(r, root, s);
  readRunSections(r, root, s);
  readEgo(r, root, net, s);
  checkEgoTimes(s);
  // Cross-field checks.
  const double steps = s.prediction.cadence_s / s.step_length_s;
  if (std::abs(steps - std::round(steps)) > 1e-6) {
    r.fail("prediction.cadence_s", "value " + YamlReader::fmt(s.prediction.cadence_s) +
                                       " must be a whole multiple of step_length_s (" +
                                       YamlReader::fmt(s.step_length_s) + ")");
  }
  return s;
}

}  // namespace

Scenario loadScenario(const std::filesystem::path& path) {
  return parseScenario(YamlReader::load(path, "scenario"), path);
}

Scenario scenarioFromYaml(const std::string& text, const std::filesystem::path& source) {
  return parseScenario(YamlReader::loadText(text, source), source);
}

void checkEgoTimes(const Scenario& s) {
  const EgoConfig& e = s.ego;
  if (e.count <= 0) return;
  // Every ego must enter while there is still a whole horizon to drive.
  const double last_s = e.first_depart_s + (e.count - 1) * e.interval_s;
  const double latest_s = s.duration_s - s.hosts.history_s - s.hosts.horizon_s;
  if (last_s > latest_s) {
    YamlReader(s.source).fail(
        "ego", "the last of " + std::to_string(e.count) + " egos would depart " +
                   YamlReader::fmt(last_s) + " s after the warm-up, later than " +
                   YamlReader::fmt(latest_s) + " s (duration_s " + YamlReader::fmt(s.duration_s) +
                   " minus a history and a horizon); allowed: fewer egos, an earlier "
                   "first_depart_s, a shorter interval_s or a longer duration");
  }
}

std::filesystem::path resolveScenarioPath(const std::string& name_or_path) {
  const std::filesystem::path p(name_or_path);
  if (std::filesystem::exists(p)) return p;
  const std::filesystem::path preset =
      std::filesystem::path(kScenarioDir) / (name_or_path + ".yaml");
  if (p.extension().empty() && std::filesystem::exists(preset)) return preset;
  std::string names;
  if (std::filesystem::is_directory(kScenarioDir)) {
    std::set<std::string> found;
    for (const auto& e : std::filesystem::directory_iterator(kScenarioDir)) {
      if (e.path().extension() == ".yaml") found.insert(e.path().stem().string());
    }
    for (const auto& n : found) names += (names.empty() ? "" : ", ") + n;
  }
  throw InputError("scenario '" + name_or_path +
                   "' is neither a file nor a preset; presets: " + names);
}

namespace {
void writeEgoYaml(YAML::Emitter& e, const EgoConfig& g) {
  const PlannerParams& p = g.params;
  e << YAML::Key << "ego" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "count" << YAML::Value << g.count << YAML::Key << "first_depart_s"
    << YAML::Value << g.first_depart_s << YAML::Key << "interval_s" << YAML::Value << g.interval_s
    << YAML::Key << "route" << YAML::Value << g.route << YAML::Key << "planner" << YAML::Value
    << g.planner << YAML::Key << "replan_s" << YAML::Value << g.replan_s << YAML::Key
    << "length_m" << YAML::Value << g.length_m << YAML::Key << "width_m" << YAML::Value
    << g.width_m;
  e << YAML::Key << "params" << YAML::Value << YAML::Flow << YAML::BeginMap;
  const std::pair<const char*, double> fields[] = {
      {"time_gap_s", p.time_gap_s},         {"margin_m", p.margin_m},
      {"k_sigma", p.k_sigma},               {"accel_max_mps2", p.accel_max_mps2},
      {"decel_comfort_mps2", p.decel_comfort_mps2}, {"decel_max_mps2", p.decel_max_mps2},
      {"speed_gain_s", p.speed_gain_s},     {"jerk_max_mps3", p.jerk_max_mps3},
      {"desired_speed_factor", p.desired_speed_factor},
      {"plan_horizon_s", p.plan_horizon_s}, {"lc_gain_mps2", p.lc_gain_mps2},
      {"lc_politeness", p.lc_politeness},   {"lc_duration_s", p.lc_duration_s},
      {"lc_cooldown_s", p.lc_cooldown_s}};
  for (const auto& [k, v] : fields) e << YAML::Key << k << YAML::Value << v;
  e << YAML::EndMap << YAML::EndMap;
}
}  // namespace

std::string toYaml(const Scenario& s) {
  YAML::Emitter e;
  auto dist = [&e](const char* key, const Distribution& d) {
    e << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "mean"
      << YAML::Value << d.mean << YAML::Key << "std" << YAML::Value << d.std << YAML::Key << "min"
      << YAML::Value << d.min << YAML::Key << "max" << YAML::Value << d.max << YAML::EndMap;
  };
  e << YAML::BeginMap;
  e << YAML::Key << "name" << YAML::Value << s.name;
  if (!s.description.empty()) e << YAML::Key << "description" << YAML::Value << s.description;
  e << YAML::Key << "network" << YAML::Value << s.network;
  e << YAML::Key << "seed" << YAML::Value << s.seed;
  e << YAML::Key << "duration_s" << YAML::Value << s.duration_s;
  e << YAML::Key << "warmup_s" << YAML::Value << s.warmup_s;
  e << YAML::Key << "step_length_s" << YAML::Value << s.step_length_s;
  e << YAML::Key << "demand" << YAML::Value << YAML::BeginMap << YAML::Key << "mainline_vph"
    << YAML::Value << s.demand.mainline_vph << YAML::Key << "onramp_vph" << YAML::Value
    << s.demand.onramp_vph << YAML::Key << "offramp_share" << YAML::Value << s.demand.offramp_share
    << YAML::EndMap;
  e << YAML::Key << "bottleneck_speed_mps" << YAML::Value << s.bottleneck_speed_mps;
  e << YAML::Key << "hov_share" << YAML::Value << s.hov_share;
  e << YAML::Key << "vehicle_mix" << YAML::Value << YAML::BeginMap;
  for (const auto& m : s.vehicle_mix) {
    e << YAML::Key << toString(m.vclass) << YAML::Value << YAML::BeginMap << YAML::Key << "share"
      << YAML::Value << m.share;
    dist("length_m", m.length_m);
    dist("width_m", m.width_m);
    e << YAML::Key << "max_speed_mps" << YAML::Value << m.max_speed_mps << YAML::EndMap;
  }
  e << YAML::EndMap;
  const DriverParams& d = s.drivers;
  e << YAML::Key << "drivers" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "types_per_class" << YAML::Value << d.types_per_class;
  dist("speed_factor", d.speed_factor);
  dist("accel_mps2", d.accel_mps2);
  dist("decel_mps2", d.decel_mps2);
  dist("headway_s", d.headway_s);
  dist("min_gap_m", d.min_gap_m);
  e << YAML::Key << "car_follow_model" << YAML::Value << d.car_follow_model;
  e << YAML::Key << "idm_delta" << YAML::Value << d.idm_delta;
  e << YAML::Key << "krauss_sigma" << YAML::Value << d.krauss_sigma;
  e << YAML::Key << "eidm_sigma" << YAML::Value << d.eidm_sigma;
  dist("action_step_s", d.action_step_s);
  e << YAML::Key << "lc_keep_right" << YAML::Value << d.lc_keep_right;
  e << YAML::Key << "lc_assertive" << YAML::Value << d.lc_assertive;
  e << YAML::Key << "lc_cooperative" << YAML::Value << d.lc_cooperative;
  e << YAML::Key << "lc_speed_gain" << YAML::Value << d.lc_speed_gain;
  e << YAML::Key << "lc_strategic" << YAML::Value << d.lc_strategic;
  e << YAML::Key << "lc_overtake_right" << YAML::Value << d.lc_overtake_right;
  if (d.lane_change_duration_s.std > 0.0) {
    dist("lane_change_duration_s", d.lane_change_duration_s);
  } else {
    e << YAML::Key << "lane_change_duration_s" << YAML::Value << d.lane_change_duration_s.mean;
  }
  e << YAML::Key << "lane_change_model" << YAML::Value << d.lane_change_model;
  e << YAML::Key << "lateral_resolution_m" << YAML::Value << d.lateral_resolution_m;
  e << YAML::EndMap;
  e << YAML::Key << "study_area" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key
    << "start_m" << YAML::Value << s.study_area.start_m << YAML::Key << "end_m" << YAML::Value
    << s.study_area.end_m << YAML::EndMap;
  e << YAML::Key << "sensor" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key
    << "profile" << YAML::Value << s.sensor.profile << YAML::Key << "noise_scale" << YAML::Value
    << s.sensor.noise_scale;
  if (!s.sensor.overrides.empty()) {
    e << YAML::Key << "overrides" << YAML::Value << YAML::Flow << YAML::BeginMap;
    for (const auto& [k, v] : s.sensor.overrides) e << YAML::Key << k << YAML::Value << v;
    e << YAML::EndMap;
  }
  e << YAML::EndMap;
  e << YAML::Key << "hosts" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key
    << "history_s" << YAML::Value << s.hosts.history_s << YAML::Key << "horizon_s" << YAML::Value
    << s.hosts.horizon_s << YAML::EndMap;
  e << YAML::Key << "prediction" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key
    << "cadence_s" << YAML::Value << s.prediction.cadence_s << YAML::EndMap;
  e << YAML::Key << "sumo" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key
    << "collision_action" << YAML::Value << s.sumo.collision_action << YAML::Key
    << "time_to_teleport_s" << YAML::Value << s.sumo.time_to_teleport_s << YAML::EndMap;
  if (s.ego.count > 0) writeEgoYaml(e, s.ego);
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

RunCost runCost(const Scenario& s) {
  RunCost c;
  c.simulated_s = s.warmup_s + s.duration_s;
  c.vehicles = (s.demand.mainline_vph + s.demand.onramp_vph) * c.simulated_s / 3600.0;
  c.longest_run_s = c.simulated_s;
  return c;
}

std::vector<std::pair<std::string, double>> readSensorOverrides(const YamlReader& r,
                                                                const YAML::Node& n,
                                                                const std::string& field) {
  r.requireMap(n, field);
  std::vector<std::pair<std::string, double>> out;
  for (const auto& kv : n) {
    if (!kv.first.IsScalar())
      r.fail(field, "key " + YamlReader::render(kv.first) + " is not a sensor parameter name");
    const std::string name = kv.first.Scalar();
    const std::string sub = YamlReader::sub(field, name);
    if (!isSensorField(name)) r.fail(sub, sensorFieldError(name, 0.0));
    const double v = r.number(kv.second, sub, -1e300, 1e300);
    const std::string error = sensorFieldError(name, v);
    if (!error.empty()) r.fail(sub, error);
    out.emplace_back(name, v);
  }
  return out;
}

}  // namespace iaknn::sim
