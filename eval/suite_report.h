#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "eval/metrics.h"

namespace iaknn::eval {

// One finished cell of a suite (one `iaknn run`), read from its metrics.json.
struct CellResult {
  std::string key;  // directory name, unique within a suite
  std::string scenario, condition, sensor_profile;
  std::uint64_t seed = 0;
  double noise_scale = 1.0;
  std::string sweep_axis;  // from the cell's cell.json; empty: no sweep
  double sweep_level = 0.0;
  std::vector<std::string> models;
  std::vector<MetricsAccumulator> metrics;  // per model, exact sums
};

// Traffic condition of a scenario: the last '-' part of its name when that
// is mild, moderate or congested (the presets), else the whole name.
std::string conditionOf(const std::string& scenario);

// InputError naming the file when metrics.json is missing or malformed.
CellResult readCellResult(const std::filesystem::path& cell_dir);

// The merged suite results, from the cells alone (so a sharded run merged
// later gives the same bytes as one unsharded run). Cells are combined in
// key order by exact sums. Writes atomically:
//   results.csv   one row per cell × model (host metrics)
//   results.json  cells, and aggregates by model × sensor × noise scale
//                 (× sweep axis and level) and by condition × the same
//   results.md    the aggregate tables
//   rmse_horizon.png, rmse5_noise.png, rmse5_noise_<condition>.png,
//   calibration.png (models with a covariance), rmse5_sweep_<axis>.png
//   (RMSE at 5 s against each sweep axis's level, one line per model)
// Returns the Markdown.
std::string writeSuiteReport(const std::filesystem::path& dir, const std::string& suite_name,
                             std::vector<CellResult> cells);

}  // namespace iaknn::eval
