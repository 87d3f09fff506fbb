// iaknn ngsim-windows: real NGSIM trajectories -> windows .h5, through the
// same window builder as generate and run.
#include <cstdio>
#include <map>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/build_config.h"
#include "core/dataset.h"
#include "core/ngsim.h"
#include "sim/ngsim_replay.h"

namespace iaknn::apps {

Command addNgsimWindowsCommand(CLI::App& app) {
  struct Args {
    std::string input, out;
    int cadence_frames = 10;
    int history = 20, horizon = 50;
    bool repair = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("ngsim-windows", "Cut windows from a real NGSIM file into .h5");
  cmd->add_option("--input", a->input, "NGSIM trajectory file (.txt or .csv)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out, "Output .h5")->required();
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
            const auto windows = sim::windowsFromNgsim(rows, spec, a->cadence_frames,
                                                       std::filesystem::path(a->input).stem().string());
            std::map<std::string, std::string> attributes = {{"software_version", kVersion},
                                                             {"source", a->input}};
            if (!info.repaired.empty()) attributes["source_repair"] = info.repaired.front();
            writeDataset(a->out, windows, spec, attributes);
            std::printf("%s: %zu rows -> %zu windows in %s\n", a->input.c_str(), rows.size(), windows.size(),
                        a->out.c_str());
            return 0;
          }};
}

}  // namespace iaknn::apps
