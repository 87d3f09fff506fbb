#pragma once
// The objective `iaknn calibrate` minimises: the realism distances of a
// simulated file against the real one, averaged within groups of related
// statistics and weighted across the groups.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "eval/realism.h"

namespace iaknn::eval {

// Groups and their default weights. A statistic outside every group (the
// sensor's noise signature, raw v_Vel/v_Acc) is not scored: calibration is
// about driving.
std::map<std::string, double> defaultCalibrationWeights();

// The group of a report statistic ("" = not scored).
std::string calibrationGroup(const std::string& statistic);

struct ScoredStatistic {
  std::string name, group;
  double distance = 0.0;  // KS for distributions, min(|relative difference|, 2) for scalars
  bool missing = false;   // simulated value undefined where the real one is defined: scored 1
};

struct CalibrationScore {
  double total = 0.0;  // Σ weight · mean distance of the group, over Σ weight
  std::map<std::string, double> by_group;
  std::vector<ScoredStatistic> statistics;
};

// A distribution or quantile with fewer real samples than this is not
// scored (a speed band the real traffic hardly visits); one with fewer
// simulated samples scores 1, as a missing one does.
inline constexpr std::int64_t kMinCalibrationSamples = 200;

// Throws InputError for a weight of an unknown group or a negative one.
CalibrationScore scoreCalibration(const RealismReport& report,
                                  const std::map<std::string, double>& weights);

}  // namespace iaknn::eval
