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
    // The drivers' ranges are the scenario file's (sim/scenario.cpp).
    for (const DriverField& x : driverFields()) {
      if (x.distribution) {
        const auto d = x.distribution;
        v.push_back({{"drivers." + x.key, x.what + " (mean; min and max move with it)", x.lo, x.hi},
                     [d](Scenario& s) -> double& { return (s.drivers.*d).mean; },
                     [d](Scenario& s) -> Distribution& { return s.drivers.*d; }});
        v.push_back({{"drivers." + x.key + ".std", x.what + " (spread across driver types)", 0.0,
                      x.hi - x.lo},
                     [d](Scenario& s) -> double& { return (s.drivers.*d).std; },
                     {}});
      } else {
        const auto f = x.scalar;
        v.push_back({{"drivers." + x.key, x.what, x.lo, x.hi},
                     [f](Scenario& s) -> double& { return s.drivers.*f; },
                     {}});
      }
    }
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
