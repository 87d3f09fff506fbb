#include "sim/calibration_params.h"

#include <algorithm>
#include <functional>

#include "core/error.h"

namespace iaknn::sim {
namespace {

struct Entry {
  CalibrationParameter info;
  std::function<double&(Scenario&)> field;
  // Set for a distribution's mean, which moves min and max with it.
  std::function<Distribution&(Scenario&)> distribution;
};

const std::vector<Entry>& entries() {
  static const std::vector<Entry> e = [] {
    std::vector<Entry> v;
    const auto dist = [&v](const std::string& key, const std::string& what, double lo, double hi,
                           Distribution DriverParams::*d) {
      v.push_back({{"drivers." + key, what + " (mean; min and max move with it)", lo, hi},
                   [d](Scenario& s) -> double& { return (s.drivers.*d).mean; },
                   [d](Scenario& s) -> Distribution& { return s.drivers.*d; }});
      v.push_back({{"drivers." + key + ".std", what + " (spread across driver types)", 0.0,
                    hi - lo},
                   [d](Scenario& s) -> double& { return (s.drivers.*d).std; },
                   {}});
    };
    dist("speed_factor", "desired speed / limit", 0.2, 2.0, &DriverParams::speed_factor);
    dist("accel_mps2", "maximum acceleration", 0.1, 6.0, &DriverParams::accel_mps2);
    dist("decel_mps2", "comfortable deceleration", 0.5, 9.0, &DriverParams::decel_mps2);
    dist("headway_s", "desired time headway (tau)", 0.3, 4.0, &DriverParams::headway_s);
    dist("min_gap_m", "standstill gap", 0.5, 10.0, &DriverParams::min_gap_m);
    dist("action_step_s", "reaction time (actionStepLength)", 0.0, 2.0,
         &DriverParams::action_step_s);
    dist("lane_change_duration_s", "lane-change duration (LC2013)", 0.0, 10.0,
         &DriverParams::lane_change_duration_s);
    const auto scalar = [&v](const std::string& key, const std::string& what, double lo, double hi,
                             double DriverParams::*f) {
      v.push_back({{"drivers." + key, what, lo, hi},
                   [f](Scenario& s) -> double& { return s.drivers.*f; },
                   {}});
    };
    scalar("idm_delta", "IDM/EIDM acceleration exponent", 1.0, 10.0, &DriverParams::idm_delta);
    scalar("krauss_sigma", "Krauss imperfection", 0.0, 1.0, &DriverParams::krauss_sigma);
    scalar("eidm_sigma", "EIDM estimation and driving errors", 0.0, 1.0, &DriverParams::eidm_sigma);
    scalar("lc_keep_right", "LC2013 lcKeepRight", 0.0, 10.0, &DriverParams::lc_keep_right);
    scalar("lc_assertive", "LC2013 lcAssertive", 0.1, 10.0, &DriverParams::lc_assertive);
    scalar("lc_cooperative", "LC2013 lcCooperative", 0.0, 1.0, &DriverParams::lc_cooperative);
    scalar("lc_speed_gain", "LC2013 lcSpeedGain", 0.0, 100.0, &DriverParams::lc_speed_gain);
    scalar("lc_strategic", "LC2013 lcStrategic", 0.0, 100.0, &DriverParams::lc_strategic);
    scalar("lc_overtake_right", "LC2013 lcOvertakeRight", 0.0, 1.0,
           &DriverParams::lc_overtake_right);
    v.push_back({{"demand.mainline_vph", "mainline demand [veh/h]", 0.0, 18000.0},
                 [](Scenario& s) -> double& { return s.demand.mainline_vph; },
                 {}});
    v.push_back({{"demand.onramp_vph", "on-ramp demand [veh/h]", 0.0, 3000.0},
                 [](Scenario& s) -> double& { return s.demand.onramp_vph; },
                 {}});
    v.push_back({{"bottleneck_speed_mps", "the bottleneck edge's speed [m/s]", 0.0, 40.0},
                 [](Scenario& s) -> double& { return s.bottleneck_speed_mps; },
                 {}});
    return v;
  }();
  return e;
}

const Entry& entry(const std::string& name) {
  for (const auto& e : entries()) {
    if (e.info.name == name) return e;
  }
  std::string allowed;
  for (const auto& e : entries()) allowed += (allowed.empty() ? "" : ", ") + e.info.name;
  throw InputError("calibration parameter '" + name + "' is unknown; allowed: " + allowed);
}

}  // namespace

const std::vector<CalibrationParameter>& calibrationParameters() {
  static const std::vector<CalibrationParameter> p = [] {
    std::vector<CalibrationParameter> out;
    for (const auto& e : entries()) out.push_back(e.info);
    return out;
  }();
  return p;
}

const CalibrationParameter& calibrationParameter(const std::string& name) {
  return entry(name).info;
}

double getParameter(const Scenario& s, const std::string& name) {
  return entry(name).field(const_cast<Scenario&>(s));
}

void setParameter(Scenario& s, const std::string& name, double value) {
  const Entry& e = entry(name);
  if (e.distribution) {
    // min and max keep their offsets from the mean.
    Distribution& d = e.distribution(s);
    const double below = d.mean - d.min, above = d.max - d.mean;
    d.mean = value;
    d.min = std::clamp(value - below, e.info.lo, value);
    d.max = std::clamp(value + above, value, e.info.hi);
    return;
  }
  e.field(s) = value;
}

}  // namespace iaknn::sim
