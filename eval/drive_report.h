#pragma once
// What `iaknn drive` and a suite's drive: cells write: drive.json, drive.md
// and drive.png for one run (an episode per model), and the suite's merged
// closed-loop tables and stress plots.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "eval/drive.h"
#include "sim/scenario.h"

namespace iaknn::eval {

// One episode as drive.json holds it: the report's figures over all egos,
// the exact sums they come from (so suites merge cells exactly), and each
// ego's own.
nlohmann::json episodeJson(const DriveEpisode& ep);

// Writes DIR/drive.png, drive.md, then drive.json (atomically; drive.json
// last, so that it marks a finished run); returns the Markdown.
std::string writeDriveReport(const std::filesystem::path& dir, const sim::Scenario& scenario,
                             const std::string& sensor_profile, double noise_scale,
                             const std::string& sensor_label,
                             const std::vector<std::string>& model_specs,
                             const std::vector<DriveEpisode>& episodes);

// One suite cell run in several suite directories (CELLS: their cells/KEY),
// merged into DEST: drive.json with every model's episode (a model in
// several is taken from the first, with a warning), drive.md and drive.png
// redrawn, cell.json copied. Cells that are not the same run of the cell
// (scenario, seed, sensor or noise differ) are refused with InputError.
void mergeDriveCell(const std::vector<std::filesystem::path>& cells,
                    const std::filesystem::path& dest);

// A suite of drive cells (DIR/cells/*/drive.json): per model × condition ×
// noise scale (× sweep axis and level), summed over seeds:
//   drive_results.md / .json / .csv
//   drive_collisions_noise.png  egos that collided (%) against noise scale
//   drive_ttc_noise.png         driven time below TTC 1.5 s (%) against noise scale
//   drive_collisions_sweep_<axis>.png, drive_ttc_sweep_<axis>.png
// one line per model (and condition). Returns the Markdown.
std::string writeDriveSuiteReport(const std::filesystem::path& dir, const std::string& suite_name);

}  // namespace iaknn::eval
