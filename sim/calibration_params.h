#pragma once
// The scenario parameters `iaknn calibrate` may search, by dotted name.
#include <string>
#include <vector>

#include "sim/scenario.h"

namespace iaknn::sim {

struct CalibrationParameter {
  std::string name;         // "drivers.headway_s"
  std::string description;  // what setting it changes
  double lo = 0.0, hi = 0.0;  // what the scenario file allows
};

// Every name calibrate accepts. A driver distribution's name sets its mean
// and moves min and max with it (the spread is kept, clipped to what the
// field allows); NAME.std sets its spread.
const std::vector<CalibrationParameter>& calibrationParameters();

// Throws InputError naming the parameter and the allowed names.
const CalibrationParameter& calibrationParameter(const std::string& name);
double getParameter(const Scenario& s, const std::string& name);
void setParameter(Scenario& s, const std::string& name, double value);

}  // namespace iaknn::sim
