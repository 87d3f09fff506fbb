// iaknn realism: how close simulated NGSIM output (observed through a
// sensor, and the ground truth behind it) is to a real NGSIM file.
#include <algorithm>
#include <cstdio>
#include <optional>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/error.h"
#include "core/ngsim.h"
#include "eval/realism.h"

namespace iaknn::apps {
namespace {

struct RealismArgs {
  std::string real;
  std::vector<std::string> observed;
  std::vector<std::string> truth;
  std::string run;
  std::string out;
  bool repair = false;  // --real: drop exact repeated rows
  // all: every simulated vehicle (the sensor's signature wants them all);
  // like-real: those cut the way the real file's vehicles were.
  std::string sample = "all";
};

void requireFile(const std::string& flag, const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) {
    throw InputError(flag + ": NGSIM file '" + path + "' does not exist (or is not a file)");
  }
}

// Files named *SUFFIX directly in dir, sorted so that pooling is reproducible.
std::vector<std::string> filesEndingWith(const std::filesystem::path& dir,
                                         const std::string& suffix) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return out;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file(ec) && name.size() > suffix.size() &&
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
      out.push_back(e.path().string());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

// What `iaknn generate --ngsim-csv` writes: DIR/runs/KEY.{observed,truth}.csv
// (or the same files directly in DIR).
void findRunFiles(const std::string& run, std::vector<std::string>* observed,
                  std::vector<std::string>* truth) {
  const std::filesystem::path dir(run);
  if (!std::filesystem::is_directory(dir))
    throw InputError("--run: directory '" + run + "' does not exist");
  for (const auto& d : {dir, dir / "runs"}) {
    for (auto& f : filesEndingWith(d, ".observed.csv")) observed->push_back(f);
    for (auto& f : filesEndingWith(d, ".truth.csv")) truth->push_back(f);
  }
  if (observed->empty()) {
    throw InputError(
        "--run: directory '" + run +
        "' holds no *.observed.csv (looked in it and in its runs/); allowed: the output of "
        "`iaknn generate --ngsim-csv`, or pass files with --observed [--truth]");
  }
}

std::vector<ngsim::Row> readPooled(const std::vector<std::string>& paths,
                                   const eval::RealSampling* sampling, double lane_width_ft,
                                   const std::string& flag) {
  std::vector<std::vector<ngsim::Row>> files;
  for (const auto& p : paths) files.push_back(ngsim::read(p));
  std::vector<ngsim::Row> rows = eval::poolFiles(files);
  if (!sampling) return rows;
  rows = eval::sampleLikeReal(rows, *sampling, lane_width_ft);
  if (rows.empty()) {
    throw InputError(flag + ": no vehicle of these files is cut like the real file's (" +
                     eval::describe(*sampling) + "); allowed: --sample all");
  }
  return rows;
}

int runRealism(RealismArgs a) {
  requireFile("--real", a.real);
  if (!a.run.empty()) {
    findRunFiles(a.run, &a.observed, &a.truth);
  } else if (a.observed.empty()) {
    throw InputError(
        "realism: give the simulated files with --observed OBS.csv [--truth TRUTH.csv] or --run "
        "DIR");
  }
  for (const auto& f : a.observed) requireFile("--observed", f);
  for (const auto& f : a.truth) requireFile("--truth", f);
  const std::filesystem::path out = makeOutputDir(a.out);  // fail before the reading

  const eval::RealismOptions options;
  const std::vector<ngsim::Row> real_rows = readNgsimFile(a.real, a.repair);
  if (real_rows.empty()) throw InputError("--real: NGSIM file '" + a.real + "' holds no rows");
  const eval::RealismStats real =
      eval::measureRealism(real_rows, options.real_lane_width_ft, options);
  std::optional<eval::RealSampling> sampling;
  if (a.sample == "like-real") {
    sampling = eval::realSampling(real_rows, options.real_lane_width_ft);
    std::printf("simulated vehicles cut like the real ones: %s\n\n",
                eval::describe(*sampling).c_str());
  }
  const eval::RealSampling* cut = sampling ? &*sampling : nullptr;
  const double w = options.sim_lane_width_ft;
  const eval::RealismStats observed =
      eval::measureRealism(readPooled(a.observed, cut, w, "--observed"), w, options);
  eval::RealismStats truth;
  if (!a.truth.empty())
    truth = eval::measureRealism(readPooled(a.truth, cut, w, "--truth"), w, options);
  const eval::RealismStats* truth_ptr = a.truth.empty() ? nullptr : &truth;

  const eval::RealismReport report = eval::compareRealism(real, observed, truth_ptr, options);
  const std::string md = eval::writeRealismReport(out, report, real, observed, truth_ptr,
                                                  {a.real, a.observed, a.truth}, options);
  std::fputs(md.c_str(), stdout);
  std::printf("\nwrote %s/realism.json, realism.md and the plots (*.png)\n", out.c_str());
  return kExitOk;
}

}  // namespace

Command addRealismCommand(CLI::App& app) {
  auto a = std::make_shared<RealismArgs>();
  CLI::App* cmd = app.add_subcommand("realism",
                                     "Compare simulated NGSIM trajectories with a real NGSIM file "
                                     "(noise, distributions, lane changes)");
  cmd->add_option("--real", a->real, "Real NGSIM trajectories (.csv/.txt)")->required();
  auto* observed = cmd->add_option(
      "--observed", a->observed,
      "Simulated trajectories as observed through the sensor (NGSIM CSV); repeatable, "
      "pooled");
  auto* truth = cmd->add_option("--truth", a->truth,
                                "Simulated ground truth (NGSIM CSV); repeatable, pooled");
  truth->needs(observed);
  cmd->add_option(
         "--run", a->run,
         "Output of `iaknn generate --ngsim-csv`: pools DIR[/runs]/*.observed.csv and *.truth.csv")
      ->excludes(observed)
      ->excludes(truth);
  cmd->add_option("--out", a->out, "Output directory (realism.json, realism.md, *.png)")
      ->required();
  addRepairOption(cmd, a->repair);
  cmd->add_option("--sample", a->sample,
                  "Simulated vehicles to measure: all, or like-real (those cut the way the real "
                  "file's were: its lanes, the stretch each of its vehicles covers)")
      ->check(CLI::IsMember({"all", "like-real"}));
  return {cmd, [a] { return runRealism(*a); }};
}

}  // namespace iaknn::apps
