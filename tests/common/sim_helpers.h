#pragma once
// Small SUMO scenarios and whole-run capture for the simulation tests.
#include <gtest/gtest.h>

#include <cctype>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "sim/scenario.h"
#include "sim/simulation.h"
#include "tests/common/temp_dir.h"

namespace iaknn::test {

struct SmallScenario {
  std::string network = "us101";
  std::uint64_t seed = 11;
  double warmup_s = 20;
  double duration_s = 10;
  double mainline_vph = 2500;
  double onramp_vph = 400;
  double offramp_share = 0.0;  // us101 only
  double hov_share = 0.0;      // i80 only
  std::string extra;           // appended verbatim

  std::string yaml() const {
    std::ostringstream o;
    // A network given by path ("./mine") names the scenario by its folder.
    std::string tag = std::filesystem::path(network).filename().string();
    for (char& c : tag) {
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '-';
    }
    o << "name: small-" << tag << "\n"
      << "network: " << network << "\n"
      << "seed: " << seed << "\n"
      << "warmup_s: " << warmup_s << "\n"
      << "duration_s: " << duration_s << "\n"
      << "demand: {mainline_vph: " << mainline_vph << ", onramp_vph: " << onramp_vph;
    if (offramp_share > 0) o << ", offramp_share: " << offramp_share;
    o << "}\n";
    if (hov_share > 0) o << "hov_share: " << hov_share << "\n";
    o << extra;
    return o.str();
  }

  std::filesystem::path write(const TempDir& dir, const std::string& file = "scenario.yaml") const {
    return dir.write(file, yaml());
  }
};

struct SimRun {
  sim::LaneGeometry geometry;
  std::vector<WorldSnapshot> snapshots;
};

// Starts, steps to the end, closes. Every snapshot is kept.
inline SimRun runToEnd(const sim::Scenario& scenario, sim::SimulationOptions options) {
  SimRun run;
  auto sim = sim::makeSimulation(options);
  sim->start(scenario);
  run.geometry = sim->laneGeometry();
  while (sim->step()) run.snapshots.push_back(sim->snapshot());
  sim->close();
  return run;
}

// Exact comparison of two runs; returns "" when identical, else the first
// difference.
inline std::string firstDifference(const std::vector<WorldSnapshot>& a,
                                   const std::vector<WorldSnapshot>& b) {
  if (a.size() != b.size()) {
    return "snapshot count " + std::to_string(a.size()) + " vs " + std::to_string(b.size());
  }
  for (std::size_t i = 0; i < a.size(); ++i) {
    const WorldSnapshot& x = a[i];
    const WorldSnapshot& y = b[i];
    const std::string at = "snapshot " + std::to_string(i) + ": ";
    if (x.step != y.step) return at + "step";
    if (x.time_s != y.time_s) return at + "time_s";
    if (x.departed != y.departed) return at + "departed";
    if (x.arrived != y.arrived) return at + "arrived";
    if (x.teleported != y.teleported) return at + "teleported";
    if (x.collided != y.collided) return at + "collided";
    if (x.vehicles.size() != y.vehicles.size()) return at + "vehicle count";
    for (std::size_t k = 0; k < x.vehicles.size(); ++k) {
      const VehicleState& u = x.vehicles[k];
      const VehicleState& v = y.vehicles[k];
      const std::string who = at + "vehicle " + u.sumo_id + ": ";
      if (u.sumo_id != v.sumo_id) return who + "sumo_id " + v.sumo_id;
      if (u.id != v.id) return who + "id";
      if (u.x_m != v.x_m) return who + "x_m";
      if (u.y_m != v.y_m) return who + "y_m";
      if (u.heading_rad != v.heading_rad) return who + "heading_rad";
      if (u.speed_mps != v.speed_mps) return who + "speed_mps";
      if (u.accel_mps2 != v.accel_mps2) return who + "accel_mps2";
      if (u.lane_id != v.lane_id) return who + "lane_id";
      if (u.lane_index != v.lane_index) return who + "lane_index";
      if (u.ngsim_lane != v.ngsim_lane) return who + "ngsim_lane";
      if (u.lateral_offset_m != v.lateral_offset_m) return who + "lateral_offset_m";
      if (u.length_m != v.length_m) return who + "length_m";
      if (u.width_m != v.width_m) return who + "width_m";
      if (u.vclass != v.vclass) return who + "vclass";
      if (u.hov != v.hov) return who + "hov";
      if (u.in_study_area != v.in_study_area) return who + "in_study_area";
    }
  }
  return "";
}

}  // namespace iaknn::test
