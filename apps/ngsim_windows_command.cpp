// iaknn ngsim-windows: real NGSIM trajectories -> windows .h5, through the
// same window builder as generate and run; with --split, a dataset
// directory split by vehicle that `iaknn train` reads.
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <vector>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/checksum.h"
#include "core/dataset.h"
#include "core/error.h"
#include "core/ngsim.h"
#include "sim/ngsim_replay.h"

namespace iaknn::apps {
namespace {

struct NgsimWindowsArgs {
  std::string input, out, split, neighbours = "own";
  std::vector<std::string> hide;  // parts only their own hosts see (--neighbours all)
  std::uint64_t seed = 1;
  int cadence_frames = 10;
  int history = 20, horizon = 50;
  bool repair = false;
};

double meanAgents(const std::vector<SceneWindow>& windows) {
  double agents = 0.0;
  for (const SceneWindow& w : windows) {
    for (std::uint8_t m : w.agent_mask) agents += m;
  }
  return windows.empty() ? 0.0 : agents / static_cast<double>(windows.size());
}

std::string fileSha256(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  return Sha256().update(bytes.str()).hex();
}

// --split: the rows partitioned by vehicle. With --neighbours own, each
// part's windows are cut from its own rows only, so that no vehicle is in
// two splits, not even as another host's neighbour; with all, a part's
// hosts see every vehicle, as a sensor would, and the others' futures are
// masked; --hide takes some parts' vehicles out of the other parts' view
// (training hosts that see every vehicle but the held-out ones). The card
// (dataset.json) is written last: a directory without one is unfinished.
int writeSplits(const NgsimWindowsArgs& a, const std::vector<ngsim::Row>& rows,
                const WindowSpec& spec, const std::map<std::string, std::string>& attributes) {
  const auto shares = ngsim::parseShares(a.split, "--split");
  for (const auto& h : a.hide) {
    if (a.neighbours != "all") {
      throw InputError("--hide " + h + ": needs --neighbours all (with own, no part sees another)");
    }
    if (std::none_of(shares.begin(), shares.end(), [&](const auto& s) { return s.first == h; })) {
      std::string names;
      for (const auto& s : shares) names += (names.empty() ? "" : ", ") + s.first;
      throw InputError("--hide: '" + h + "' is not a part of --split '" + a.split +
                       "'; allowed: " + names);
    }
  }
  const auto parts = ngsim::partitionVehicles(rows, shares, a.seed);
  std::set<std::int64_t> hidden_ids;
  for (const auto& p : parts) {
    if (std::find(a.hide.begin(), a.hide.end(), p.name) != a.hide.end())
      hidden_ids.insert(p.ids.begin(), p.ids.end());
  }
  std::vector<ngsim::Row> unhidden;  // what the other parts' hosts see
  for (const auto& r : rows)
    if (!hidden_ids.empty() && !hidden_ids.count(r.vehicle_id)) unhidden.push_back(r);
  const std::filesystem::path dir(a.out);
  if (std::filesystem::exists(dir) && !std::filesystem::is_directory(dir)) {
    throw InputError("--out '" + a.out + "' is a file; --split writes a directory");
  }
  std::filesystem::create_directories(dir);
  std::filesystem::remove(dir / "dataset.json");
  const std::string name = std::filesystem::path(a.input).stem().string();
  nlohmann::json card = {{"source", a.input},
                         {"source_sha256", fileSha256(a.input)},
                         {"split", a.split},
                         {"seed", a.seed},
                         {"neighbours", a.neighbours},
                         {"hidden", a.hide},
                         {"cadence_frames", a.cadence_frames},
                         {"software_version", kVersion},
                         {"window",
                          {{"history_frames", spec.history_frames},
                           {"horizon_frames", spec.horizon_frames},
                           {"agents", spec.agents},
                           {"dt_s", spec.dt_s}}}};
  for (const auto& p : parts) {
    const bool sees_hidden =
        hidden_ids.empty() || std::find(a.hide.begin(), a.hide.end(), p.name) != a.hide.end();
    const auto windows = a.neighbours == "own"
                             ? sim::windowsFromNgsim(p.rows, spec, a.cadence_frames, name)
                             : sim::windowsFromNgsim(sees_hidden ? rows : unhidden, spec,
                                                     a.cadence_frames, name, false, &p.ids);
    auto attrs = attributes;
    attrs["split"] = p.name;
    attrs["split_seed"] = std::to_string(a.seed);
    writeDataset(dir / (p.name + ".h5"), windows, spec, attrs);
    card["windows"][p.name] = windows.size();
    card["vehicles"][p.name] = p.ids;
    card["mean_agents"][p.name] = meanAgents(windows);
    std::printf("%s: %zu vehicles, %zu rows -> %zu windows (%.2f agents of %d) in %s\n",
                p.name.c_str(), p.ids.size(), p.rows.size(), windows.size(), meanAgents(windows),
                spec.agents, (dir / (p.name + ".h5")).c_str());
  }
  writeFileAtomically(dir / "dataset.json", card.dump(2) + "\n");
  return 0;
}

}  // namespace

Command addNgsimWindowsCommand(CLI::App& app) {
  auto a = std::make_shared<NgsimWindowsArgs>();
  CLI::App* cmd = app.add_subcommand("ngsim-windows", "Cut windows from a real NGSIM file into .h5");
  cmd->add_option("--input", a->input, "NGSIM trajectory file (.txt or .csv)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out, "Output .h5; with --split, a dataset directory")->required();
  CLI::Option* split =
      cmd->add_option("--split", a->split,
                      "Split by vehicle into NAME=SHARE parts, e.g. train=0.8,val=0.2: --out becomes a "
                      "directory of NAME.h5 and dataset.json that `iaknn train` reads. No vehicle is in "
                      "two parts; the vehicles are a seeded shuffle cut in the order listed");
  cmd->add_option("--seed", a->seed, "With --split: seed of the vehicles' shuffle")->needs(split);
  cmd->add_option("--neighbours", a->neighbours,
                  "With --split: own (a part's windows hold only its vehicles) or all (its hosts "
                  "see every vehicle; the others' futures are masked: for a held-out part to "
                  "score on full neighbourhoods)")
      ->check(CLI::IsMember({"own", "all"}))
      ->needs(split);
  cmd->add_option("--hide", a->hide,
                  "With --neighbours all: parts whose vehicles only their own hosts see, e.g. "
                  "test (the other parts' windows hold every vehicle but the held-out ones)")
      ->delimiter(',')
      ->needs(split);
  cmd->add_option("--cadence-frames", a->cadence_frames, "One window per host every K frames")->check(CLI::Range(1, 1000));
  cmd->add_option("--history-frames", a->history, "History length (frames)")->check(CLI::Range(1, 300));
  cmd->add_option("--horizon-frames", a->horizon, "Horizon length (frames)")->check(CLI::Range(1, 300));
  addRepairOption(cmd, a->repair);
  return {cmd, [a] {
            WindowSpec spec;
            spec.history_frames = a->history;
            spec.horizon_frames = a->horizon;
            ngsim::ReadInfo info;
            const auto rows = readNgsimFile(a->input, a->repair, &info);
            std::map<std::string, std::string> attributes = {{"software_version", kVersion},
                                                             {"source", a->input}};
            if (!info.repaired.empty()) attributes["source_repair"] = info.repaired.front();
            if (!a->split.empty()) return writeSplits(*a, rows, spec, attributes);
            const auto windows = sim::windowsFromNgsim(rows, spec, a->cadence_frames,
                                                       std::filesystem::path(a->input).stem().string());
            writeDataset(a->out, windows, spec, attributes);
            std::printf("%s: %zu rows -> %zu windows in %s\n", a->input.c_str(), rows.size(), windows.size(),
                        a->out.c_str());
            return 0;
          }};
}

}  // namespace iaknn::apps
