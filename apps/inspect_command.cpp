// iaknn inspect: describe a data file (NGSIM trajectories for now).
#include <cstdio>
#include <map>
#include <set>

#include "apps/commands.h"
#include "core/error.h"
#include "core/ngsim.h"
#include "core/units.h"

namespace iaknn::apps {
namespace {

int runInspect(const std::string& path) {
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
  std::printf("  mean speed %.2f m/s\n  rows per Lane_ID:", rows.empty() ? 0.0 : units::feetToMetres(vsum / rows.size()));
  for (const auto& [l, n] : lanes) std::printf(" %d:%lld", l, static_cast<long long>(n));
  std::printf("\n  rows per v_Class (1 motorcycle, 2 auto, 3 truck):");
  for (const auto& [c, n] : classes) std::printf(" %d:%lld", c, static_cast<long long>(n));
  std::printf("\n");
  return kExitOk;
}

}  // namespace

Command addInspectCommand(CLI::App& app) {
  auto path = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("inspect", "Describe a data file (NGSIM .csv/.txt)");
  cmd->add_option("file", *path, "File to describe")->required();
  return {cmd, [path] { return runInspect(*path); }};
}

}  // namespace iaknn::apps
