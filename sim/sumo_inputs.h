#pragma once
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "sim/network.h"
#include "sim/scenario.h"

namespace iaknn::sim {

// What SUMO needs to run a scenario: the generated files and the command
// line. The same options drive libsumo, a launched `sumo` (TraCI) and the
// plain `sumo --fcd-output` reference in bench/, so all three simulate
// exactly the same thing.
struct SumoInputs {
  std::filesystem::path routes_file;
  std::filesystem::path additional_file;
  std::filesystem::path config_file;  // a .sumocfg with the same options, for users
  std::vector<std::pair<std::string, std::string>> options;  // "--step-length", "0.1"
  double end_time_s = 0.0;

  // Options as argv (without the program name).
  std::vector<std::string> args() const;
};

// SUMO id of the k-th ego of a scenario's ego section.
inline std::string egoId(int k) { return "ego." + std::to_string(k); }

// Samples the vehicle types from the scenario's seed and writes
// routes.rou.xml, additional.add.xml and scenario.sumocfg into dir.
SumoInputs writeSumoInputs(const Scenario& scenario, const std::filesystem::path& dir);

}  // namespace iaknn::sim
