// iaknn inspect: describe a data file: NGSIM trajectories (.csv/.txt) or an
// iaknn windows dataset (.h5).
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/build_config.h"
#include "core/dataset.h"
#include "core/error.h"
#include "core/ngsim.h"
#include "core/units.h"

namespace iaknn::apps {
namespace {

int inspectNgsim(const std::string& path, bool json, bool repair) {
  ngsim::ReadInfo info;
  const auto rows = readNgsimFile(path, repair, &info, /*log=*/false);  // reported below
  std::set<std::int64_t> vehicles, frames;
  std::map<int, std::int64_t> lanes, classes;
  std::int64_t fmin = 0, fmax = -1;
  double vsum = 0;
  for (const auto& r : rows) {
    vehicles.insert(r.vehicle_id);
    frames.insert(r.frame_id);
    ++lanes[r.lane_id];
    ++classes[r.vclass];
    vsum += r.vel_ftps;
  }
  if (!frames.empty()) fmin = *frames.begin(), fmax = *frames.rbegin();
  const double mean_speed = rows.empty() ? 0.0 : units::feetToMetres(vsum / static_cast<double>(rows.size()));
  if (json) {
    nlohmann::json j;
    j["file"] = path;
    j["kind"] = "ngsim";
    j["rows"] = rows.size();
    j["vehicles"] = vehicles.size();
    j["frames"] = frames.size();
    j["first_frame"] = fmin;
    j["last_frame"] = fmax;
    j["duration_s"] = (fmax - fmin + 1) / 10.0;
    j["mean_speed_mps"] = mean_speed;
    nlohmann::json l = nlohmann::json::object(), c = nlohmann::json::object();
    for (const auto& [k, n] : lanes) l[std::to_string(k)] = n;
    for (const auto& [k, n] : classes) c[std::to_string(k)] = n;
    j["rows_per_lane_id"] = l;
    j["rows_per_class"] = c;
    j["columns"] = info.present;
    j["derived"] = info.derived;
    j["defaulted"] = info.defaulted;
    j["repaired"] = info.repaired;
    j["dropped_duplicate_rows"] = info.dropped_duplicates;
    j["software_version"] = kVersion;
    std::printf("%s\n", j.dump(2).c_str());
    return kExitOk;
  }
  std::printf("%s: NGSIM trajectories\n  rows %zu, vehicles %zu, frames %zu (%lld..%lld, %.1f s at 10 Hz)\n",
              path.c_str(), rows.size(), vehicles.size(), frames.size(), static_cast<long long>(fmin),
              static_cast<long long>(fmax), (fmax - fmin + 1) / 10.0);
  std::printf("  mean speed %.2f m/s\n  rows per Lane_ID:", mean_speed);
  for (const auto& [l, n] : lanes) std::printf(" %d:%lld", l, static_cast<long long>(n));
  std::printf("\n  rows per v_Class (1 motorcycle, 2 auto, 3 truck):");
  for (const auto& [c, n] : classes) std::printf(" %d:%lld", c, static_cast<long long>(n));
  std::printf("\n");
  std::string cols;
  for (const auto& c : info.present) cols += (cols.empty() ? "" : ", ") + c;
  std::printf("  columns: %s\n", cols.c_str());
  for (const auto& d : info.derived) std::printf("  derived: %s\n", d.c_str());
  for (const auto& d : info.defaulted) std::printf("  defaulted: %s\n", d.c_str());
  for (const auto& d : info.repaired) std::printf("  repaired: %s\n", d.c_str());
  return kExitOk;
}

// What inspect reports about a windows file, in both output forms.
struct WindowStats {
  std::map<std::string, std::int64_t> by_cell;  // "scenario / sensor xscale" -> windows
  double agents = 0, observed = 0, future = 0;  // agent slots, observed and future agent-frames
};

WindowStats windowStats(const std::vector<SceneWindow>& windows) {
  WindowStats s;
  for (const auto& w : windows) {
    char key[160];
    std::snprintf(key, sizeof key, "%s / %s x%.2f", w.scenario.c_str(), w.sensor_profile.c_str(), w.noise_scale);
    ++s.by_cell[key];
    for (auto m : w.agent_mask) s.agents += m;
    for (auto m : w.input_mask) s.observed += m;
    for (auto m : w.target_mask) s.future += m;
  }
  return s;
}

int inspectDataset(const std::string& path, bool json) {
  DatasetInfo info;
  const auto windows = readDataset(path, &info);
  const WindowStats st = windowStats(windows);
  if (json) {
    nlohmann::json j;
    j["file"] = path;
    j["kind"] = "windows";
    j["feature_layout_version"] = info.feature_layout_version;
    j["windows"] = info.windows;
    j["history_frames"] = info.history;
    j["horizon_frames"] = info.horizon;
    j["dt_s"] = info.dt_s;
    j["agents"] = info.agents;
    j["features"] = info.features;
    j["feature_names"] = info.feature_names;
    const double n = std::max<double>(1.0, static_cast<double>(windows.size()));
    j["mean_agents_per_window"] = st.agents / n;
    j["observed_agent_frame_share"] = st.agents > 0 ? st.observed / (st.agents * info.history) : 0.0;
    j["future_agent_frame_share"] = st.agents > 0 ? st.future / (st.agents * info.horizon) : 0.0;
    j["windows_per_cell"] = st.by_cell;
    j["attributes"] = info.attributes;
    std::printf("%s\n", j.dump(2).c_str());
    return kExitOk;
  }
  std::printf("%s: iaknn windows (feature layout v%d)\n", path.c_str(), info.feature_layout_version);
  std::printf("  windows %lld; history %d frames, horizon %d frames at dt %.2f s; %d agents x %d features\n",
              static_cast<long long>(info.windows), info.history, info.horizon, info.dt_s, info.agents,
              info.features);
  std::string names;
  for (const auto& n : info.feature_names) names += (names.empty() ? "" : ",") + n;
  std::printf("  features: %s\n", names.c_str());
  if (!windows.empty()) {
    const double n = static_cast<double>(windows.size());
    std::printf("  mean agents per window %.2f of %d; observed agent-frames %.1f%%; future agent-frames %.1f%%\n",
                st.agents / n, info.agents, 100.0 * st.observed / (st.agents * info.history),
                100.0 * st.future / (st.agents * info.horizon));
  }
  std::printf("  windows per scenario / sensor:\n");
  for (const auto& [k, n] : st.by_cell) std::printf("    %-48s %lld\n", k.c_str(), static_cast<long long>(n));
  if (info.attributes.count("software_version")) {
    std::printf("  software version: %s\n", info.attributes.at("software_version").c_str());
  }
  return kExitOk;
}

}  // namespace

Command addInspectCommand(CLI::App& app) {
  auto path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  auto repair = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("inspect", "Describe a data file (NGSIM .csv/.txt or windows .h5)");
  cmd->add_option("file", *path, "File to describe")->required();
  cmd->add_flag("--json", *json, "Print the same facts as JSON");
  addRepairOption(cmd, *repair);
  return {cmd, [path, json, repair] {
            const std::filesystem::path p(*path);
            if (!std::filesystem::exists(p))
              throw InputError("file '" + *path + "' does not exist");
            return p.extension() == ".h5" ? inspectDataset(*path, *json)
                                          : inspectNgsim(*path, *json, *repair);
          }};
}

}  // namespace iaknn::apps
