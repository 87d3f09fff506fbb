#pragma once
#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/vehicle_state.h"

namespace iaknn::sim {

// A truncated normal: draws outside [min, max] are redrawn.
struct Distribution {
  double mean = 0.0;
  double std = 0.0;
  double min = 0.0;
  double max = 0.0;
};

struct VehicleClassMix {
  VehicleClass vclass = VehicleClass::kCar;
  double share = 0.0;  // of all vehicles
  Distribution length_m;
  Distribution width_m;
  double max_speed_mps = 40.0;
};

struct DriverParams {
  int types_per_class = 8;  // SUMO fixes size per vType, so we sample this many per class
  Distribution speed_factor{1.0, 0.1, 0.7, 1.3};
  Distribution accel_mps2{1.3, 0.2, 0.8, 2.0};
  Distribution decel_mps2{2.5, 0.3, 1.5, 3.5};
  Distribution headway_s{1.3, 0.25, 0.8, 2.2};  // IDM tau
  Distribution min_gap_m{2.0, 0.3, 1.0, 3.0};
  // IDM for the presets; Krauss with sigma 0 drives exactly at the desired
  // speed on a free road (IDM only approaches it), which tests need.
  std::string car_follow_model = "IDM";  // IDM | EIDM | Krauss
  double idm_delta = 4.0;      // IDM and EIDM
  double krauss_sigma = 0.5;   // driver imperfection, Krauss only
  // EIDM's estimation and driving errors (its sigmaerror, sigmagap and
  // sigmaleader, all this value); 0 = none. EIDM only.
  double eidm_sigma = 0.0;
  // Reaction time: SUMO's actionStepLength, drawn per driver type and
  // rounded to a whole number of steps; 0 = every step.
  Distribution action_step_s{0.0, 0.0, 0.0, 0.0};
  double lc_keep_right = 0.0;  // US freeways: no keep-right rule
  double lc_assertive = 1.5;
  double lc_cooperative = 1.0;
  double lc_speed_gain = 1.0;
  // LC2013 lcStrategic: higher changes lanes for the route earlier (ramp
  // vehicles merge, exiting ones move right, sooner).
  double lc_strategic = 1.0;
  // Without overtaking on the right, drivers pile into the leftmost lane
  // (US practice allows it; measured: 43 % of traffic in lane 1 otherwise).
  double lc_overtake_right = 1.0;
  // NGSIM lane changes take seconds (LC2013). Its mean is SUMO's global
  // --lanechange.duration; with a spread, each driver type crosses in its own
  // draw (a vType maxSpeedLat of lane width / duration), as real drivers do.
  Distribution lane_change_duration_s{3.0, 0.0, 3.0, 3.0};
  // LC2013 moves a vehicle across in lane_change_duration_s; SL2015 is
  // SUMO's sublane model (--lateral-resolution), where vehicles keep a
  // lateral position of their own within the lane and change at their
  // maxSpeedLat (lane_change_duration_s is then not used).
  std::string lane_change_model = "LC2013";  // LC2013 | SL2015
  double lateral_resolution_m = 0.8;          // SL2015 only
};

// A numeric driver field and the values a scenario file, and `calibrate`,
// may give it: the one table both read, so their ranges cannot drift.
struct DriverField {
  std::string key;   // under drivers:
  std::string what;  // what it is, for calibrate's parameter list
  double lo = 0.0, hi = 0.0;
  Distribution DriverParams::*distribution = nullptr;  // one of the two is set
  double DriverParams::*scalar = nullptr;
};
const std::vector<DriverField>& driverFields();
const DriverField& driverField(const std::string& key);  // a key of the table

struct Demand {
  double mainline_vph = 0.0;
  double onramp_vph = 0.0;
  double offramp_share = 0.0;  // share of mainline vehicles that take the off-ramp
};

struct StudyArea {
  double start_m = 0.0;  // network x
  double end_m = 0.0;
};

struct SensorConfig {
  std::string profile = "none";  // none | gps | ngsim-like | rough-video
  double noise_scale = 1.0;
  // Single SensorParams fields set after the preset's scaling (sensor.h,
  // SensorSpec); `sensor: {params: {...}}` is profile none plus these.
  std::vector<std::pair<std::string, double>> overrides;
};

struct HostSelection {
  double history_s = 2.0;
  double horizon_s = 5.0;
};

struct PredictionConfig {
  double cadence_s = 1.0;
};

struct SumoConfig {
  std::string collision_action = "warn";  // none | warn | teleport | remove
  double time_to_teleport_s = 300.0;
};

// Closed loop (`iaknn drive`, eval/drive.h): the planners' parameters.
// docs/closed-loop.md writes each rule down.
struct PlannerParams {
  double time_gap_s = 1.2;          // desired time gap to the predicted leader
  double margin_m = 2.0;            // plus this standstill margin
  double k_sigma = 1.0;             // plus k σ of the prediction along the road
  double accel_max_mps2 = 1.5;      // comfort bounds
  double decel_comfort_mps2 = 3.0;
  double decel_max_mps2 = 8.0;      // emergency braking when no comfort action is safe
  double speed_gain_s = 2.0;        // free road: accel = (desired - v) / this
  // Acceleration rises at most this fast (comfort); braking is never held back.
  double jerk_max_mps3 = 2.0;
  double desired_speed_factor = 1.0;  // of the lane's speed limit
  double plan_horizon_s = 5.0;      // checked over this much of the prediction
  // predictive-lc only.
  double lc_gain_mps2 = 0.3;        // MOBIL threshold on the acceleration gain
  double lc_politeness = 0.3;       // MOBIL politeness (new follower's braking)
  double lc_duration_s = 3.0;       // manoeuvre time the target lane is checked over
  double lc_cooldown_s = 5.0;       // after a change or an abort
};

struct EgoConfig {
  int count = 0;                     // 0 = no ego section
  double first_depart_s = 10.0;      // after the warm-up
  double interval_s = 10.0;          // between egos
  std::string route;                 // a route of the network
  std::string planner = "predictive-acc";  // predictive-acc | predictive-lc | sumo
  double replan_s = 0.2;             // prediction and planning cadence
  double length_m = 4.5, width_m = 1.8;
  PlannerParams params;
};
inline const std::vector<std::string>& plannerNames() {
  static const std::vector<std::string> kNames = {"predictive-acc", "predictive-lc", "sumo"};
  return kNames;
}

// A parsed and validated scenario file. Build with loadScenario(); every
// field has been checked against its allowed range.
struct Scenario {
  std::filesystem::path source;  // file it came from
  std::string name;
  std::string description;
  std::string network;  // a name known to networks() (us101, i80, ...)
  std::uint64_t seed = 0;
  double duration_s = 600.0;  // recorded time, after warm-up
  double warmup_s = 180.0;
  double step_length_s = 0.1;
  Demand demand;
  double bottleneck_speed_mps = 0.0;  // 0 = leave the network's limit
  double hov_share = 0.0;             // of cars, where the network has an HOV lane
  std::vector<VehicleClassMix> vehicle_mix;
  DriverParams drivers;
  StudyArea study_area;
  SensorConfig sensor;
  HostSelection hosts;
  PredictionConfig prediction;
  SumoConfig sumo;
  EgoConfig ego;
};

// Parses and validates. Throws InputError whose message names the file, the
// field (a dotted path), the value and what is allowed. Unknown keys are
// errors.
Scenario loadScenario(const std::filesystem::path& path);
// The same from YAML text (toYaml's, recorded in a run's outputs); source
// names it in messages and anchors a network given as a relative folder.
Scenario scenarioFromYaml(const std::string& text, const std::filesystem::path& source);

// InputError (naming the file and the ego field) unless every ego departs
// while a whole history and horizon of the run remain; loadScenario calls
// it, and commands again after their overrides (--egos, --duration).
void checkEgoTimes(const Scenario& s);

// What a run of a scenario will simulate, stated before a huge one starts.
struct RunCost {
  double simulated_s = 0.0;    // warm-up + recorded
  double vehicles = 0.0;       // expected insertions (all demand over the simulated time)
  double longest_run_s = 0.0;  // of the runs summed here
  RunCost& operator+=(const RunCost& o) {
    simulated_s += o.simulated_s;
    vehicles += o.vehicles;
    longest_run_s = std::max(longest_run_s, o.longest_run_s);
    return *this;
  }
};
RunCost runCost(const Scenario& s);
// Above these (one run, or all the runs of a suite), commands state the
// cost and need --yes: a 10-hour duration
// is far more often a typo (36000 for 3600) than intended, and its trajectory
// buffers and datasets grow with it. A day (86,400 s) stays the hard bound.
inline constexpr double kConsentRunSimulatedS = 3.0 * 3600.0;
inline constexpr double kConsentSuiteSimulatedS = 48.0 * 3600.0;
// A freeway lane carries at most about 2,400 veh/h; SUMO keeps demand it
// cannot insert as pending vehicles, so memory grows without bound. Demand
// is bounded by this per lane, a quarter above any real capacity.
inline constexpr double kMaxLaneDemandVph = 3000.0;

// Resolves a scenario argument: an existing path, or a preset name looked
// up in the scenarios/ directory ("us101-moderate").
std::filesystem::path resolveScenarioPath(const std::string& name_or_path);

// The resolved scenario as YAML text (recorded in run outputs).
std::string toYaml(const Scenario& s);

}  // namespace iaknn::sim
namespace YAML {
class Node;
}
namespace iaknn {
class YamlReader;
}
namespace iaknn::sim {

// A mapping of SensorParams fields to numbers (a scenario's
// sensor.overrides, a suite's sensor_overrides), in file order; every name
// and value checked, the error naming the file and field.
std::vector<std::pair<std::string, double>> readSensorOverrides(const YamlReader& r,
                                                                const YAML::Node& n,
                                                                const std::string& field);

inline const std::vector<std::string>& sensorProfiles() {
  static const std::vector<std::string> kProfiles = {"none", "gps", "ngsim-like", "rough-video"};
  return kProfiles;
}

}  // namespace iaknn::sim
