#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace iaknn::sim {

// One cell of a suite: a scenario run with one seed through one sensor
// setting.
struct SuiteCell {
  std::filesystem::path scenario_path;
  std::string scenario;  // name
  std::uint64_t seed = 0;
  std::string sensor_profile;
  double noise_scale = 1.0;
  std::string split;  // train | val | test
  // The suite's sensor_overrides, then the sweep point's fields.
  std::vector<std::pair<std::string, double>> sensor_overrides;
  std::string sweep_axis;    // empty: not a sweep cell
  double sweep_level = 0.0;  // SweepAxis::level at this point
  std::string key() const;   // file-name safe, unique within a suite
};

// One axis of a suite's sweep: one or more SensorParams fields stepped
// together through parallel lists of levels.
struct SweepAxis {
  std::string name;                         // a field name, or a stage name
  std::vector<std::string> fields;          // fields set at each level
  std::vector<std::vector<double>> values;  // [field][level]
  std::vector<double> level;                // what the cells and plots call each level
  std::size_t levels() const { return level.size(); }
};

struct Suite {
  std::filesystem::path source;
  std::string name;
  std::string description;
  std::vector<std::filesystem::path> scenarios;
  std::vector<std::uint64_t> seeds;
  std::vector<std::string> sensor_profiles = {"ngsim-like"};
  std::vector<double> noise_scales = {1.0};
  // Set on every cell's sensor after its profile's scaling.
  std::vector<std::pair<std::string, double>> sensor_overrides;
  // One-at-a-time axes: every profile × noise scale cell is run once per
  // level of every axis (the other axes at the profile's values).
  std::vector<SweepAxis> sweep;
  double duration_s = 0.0;  // 0 = each scenario's own
  double warmup_s = -1.0;   // < 0 = each scenario's own
  double cadence_s = 1.0;
  // Models every cell of `iaknn suite` runs (names or checkpoint paths,
  // resolved against the suite file's directory first); unused by generate.
  std::vector<std::string> models;
  double train_share = 0.7, val_share = 0.15, test_share = 0.15;
  // drive: every cell is an `iaknn drive` closed-loop episode per model
  // (models may include `sumo`, the reference) instead of an `iaknn run`.
  struct Drive {
    bool enabled = false;
    int egos = 0;         // 0 = each scenario's ego.count (or drive's default)
    std::string planner;  // empty = each scenario's ego.planner
    double interval_s = -1.0, first_depart_s = -1.0;  // < 0 = each scenario's
  } drive;

  // Cells in a fixed order (scenario, seed, profile, scale, sweep axis,
  // level). Splits are by
  // simulation run (scenario + seed): every profile and noise scale of one
  // run lands in the same split, so no traffic is seen by two splits.
  std::vector<SuiteCell> cells() const;
};

// Parses and validates; InputError names the file, field and allowed values.
// Scenarios are preset names or paths relative to the suite file.
Suite loadSuite(const std::filesystem::path& path);

}  // namespace iaknn::sim
