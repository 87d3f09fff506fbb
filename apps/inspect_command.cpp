// iaknn inspect: describe a data file: NGSIM trajectories (.csv/.txt) or an
// iaknn windows dataset (.h5).
#include <cstdio>
#include <map>
#include <set>

#include "apps/commands.h"
#include "core/dataset.h"
#include "core/error.h"
#include "core/ngsim.h"
#include "core/units.h"

namespace iaknn::apps {
namespace {

int inspectNgsim(const std::string& path) {
  const auto rows = ngsim::read(path);
  std::set<std::int64_t> vehicles;
  std::map<int, std::int64_t> lanes, classes;
  std::int64_t fmin = INT64_MAX, fmax = INT64_MIN;
  double vsum = 0;
  for (const auto& r : rows) {
    vehicles.insert(r.vehicle_id);
    ++lanes[r.lane_id];
    ++classes[r.vclass];
    fmin = std::min(fmin, r.frame_id);
    fmax = std::max(fmax, r.frame_id);
    vsum += r.vel_ftps;
  }
  std::printf("%s: NGSIM trajectories\n  rows %zu, vehicles %zu, frames %lld..%lld (%.1f s at 10 Hz)\n",
              path.c_str(), rows.size(), vehicles.size(), static_cast<long long>(fmin),
              static_cast<long long>(fmax), (fmax - fmin + 1) / 10.0);
  std::printf("  mean speed %.2f m/s\n  rows per Lane_ID:",
              rows.empty() ? 0.0 : units::feetToMetres(vsum / rows.size()));
  for (const auto& [l, n] : lanes) std::printf(" %d:%lld", l, static_cast<long long>(n));
  std::printf("\n  rows per v_Class (1 motorcycle, 2 auto, 3 truck):");
  for (const auto& [c, n] : classes) std::printf(" %d:%lld", c, static_cast<long long>(n));
  std::printf("\n");
  return kExitOk;
}

int inspectDataset(const std::string& path) {
  DatasetInfo info;
  const auto windows = readDataset(path, &info);
  std::printf("%s: iaknn windows (feature layout v%d)\n", path.c_str(), info.feature_layout_version);
  std::printf("  windows %lld; history %d frames, horizon %d frames at dt %.2f s; %d agents x %d features\n",
              static_cast<long long>(info.windows), info.history, info.horizon, info.dt_s, info.agents,
              info.features);
  std::string names;
  for (const auto& n : info.feature_names) names += (names.empty() ? "" : ",") + n;
  std::printf("  features: %s\n", names.c_str());
  std::map<std::string, std::int64_t> by_cell;
  double agents = 0, observed = 0, future = 0;
  for (const auto& w : windows) {
    char key[160];
    std::snprintf(key, sizeof key, "%s / %s x%.2f", w.scenario.c_str(), w.sensor_profile.c_str(), w.noise_scale);
    ++by_cell[key];
    for (auto m : w.agent_mask) agents += m;
    for (auto m : w.input_mask) observed += m;
    for (auto m : w.target_mask) future += m;
  }
  if (!windows.empty()) {
    const double n = static_cast<double>(windows.size());
    std::printf("  mean agents per window %.2f of %d; observed agent-frames %.1f%%; future agent-frames %.1f%%\n",
                agents / n, info.agents, 100.0 * observed / (agents * info.history),
                100.0 * future / (agents * info.horizon));
  }
  std::printf("  windows per scenario / sensor:\n");
  for (const auto& [k, n] : by_cell) std::printf("    %-48s %lld\n", k.c_str(), static_cast<long long>(n));
  if (info.attributes.count("software_version")) {
    std::printf("  software version: %s\n", info.attributes.at("software_version").c_str());
  }
  return kExitOk;
}

}  // namespace

Command addInspectCommand(CLI::App& app) {
  auto path = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("inspect", "Describe a data file (NGSIM .csv/.txt or windows .h5)");
  cmd->add_option("file", *path, "File to describe")->required();
  return {cmd, [path] {
            const std::filesystem::path p(*path);
            if (!std::filesystem::exists(p)) throw InputError("file '" + *path + "' does not exist");
            return p.extension() == ".h5" ? inspectDataset(*path) : inspectNgsim(*path);
          }};
}

}  // namespace iaknn::apps
