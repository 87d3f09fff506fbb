// iaknn generate: a suite of runs -> train/val/test HDF5 windows + a card.
// Each run is a separate process (libsumo is one simulation per process),
// --jobs at a time; finished runs are files under DIR/runs/ and are reused
// when the command is run again.
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "apps/commands.h"
#include "apps/common.h"
#include "apps/process_pool.h"
#include "apps/slurm.h"
#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/dataset.h"
#include "core/error.h"
#include "core/progress.h"
#include "core/yaml_reader.h"
#include "sim/sensor.h"
#include "sim/suite.h"
#include "sim/window_export.h"

namespace iaknn::apps {
namespace {

struct CellArgs {
  std::string scenario;
  std::uint64_t seed = 0;
  std::string profile = "ngsim-like";
  double noise_scale = 1.0;
  std::vector<std::string> sensor_set;  // FIELD=VALUE
  double duration_s = 0.0;
  double warmup_s = -1.0;
  double cadence_s = 1.0;
  std::string out;
  bool ngsim_csv = false;
};

int runCell(const CellArgs& a) {
  sim::Scenario s = sim::loadScenario(sim::resolveScenarioPath(a.scenario));
  s.seed = a.seed;
  if (a.duration_s > 0) s.duration_s = a.duration_s;
  if (a.warmup_s >= 0) s.warmup_s = a.warmup_s;
  sim::ExportOptions o;
  o.sensor_profile = a.profile;
  o.noise_scale = a.noise_scale;
  for (const auto& s : a.sensor_set)
    o.sensor_overrides.push_back(sim::parseSensorSetting(s, "--sensor-set"));
  o.cadence_s = a.cadence_s;
  o.spec = sim::windowSpecOf(s);
  sim::SimulationOptions so;
  const std::filesystem::path out(a.out);
  so.work_dir = out.parent_path() / (out.stem().string() + ".work");
  if (a.ngsim_csv) {
    const std::string base = (out.parent_path() / out.stem()).string();
    o.ngsim_truth_csv = base + ".truth.csv";
    o.ngsim_observed_csv = base + ".observed.csv";
  }
  // Streamed: chunks are deflated on a second thread while SUMO steps, and
  // the run never holds all its windows.
  DatasetWriter writer(out, o.spec,
                       {{"software_version", kVersion},
                        {"scenario_config", sim::toYaml(s)},
                        {"sensor_profile", a.profile}});
  sim::collectWindows(s, so, o, [&](SceneWindow&& w) { writer.add(w); });
  writer.finish();
  std::filesystem::remove_all(so.work_dir);
  return kExitOk;
}

struct GenerateArgs {
  std::string suite;
  std::string out;
  int jobs = 2;
  bool ngsim_csv = false;
  bool yes = false;
  std::string shard;  // K/N: only these runs, no merge
  SlurmOptions slurm;
};

bool runDone(const std::filesystem::path& out, const sim::SuiteCell& c, bool ngsim_csv) {
  // The .h5 is written last, so its presence marks a finished run.
  const auto base = out / "runs" / c.key();
  return std::filesystem::exists(base.string() + ".h5") &&
         (!ngsim_csv || std::filesystem::exists(base.string() + ".truth.csv"));
}

// --slurm: shard K of N generates its runs into OUT/runs; the merge job is
// a plain `generate`, which finds every run done and writes the splits.
int submitGenerate(const GenerateArgs& a, const sim::Suite& suite) {
  const auto cells = suite.cells();
  const std::filesystem::path out = std::filesystem::absolute(a.out).lexically_normal();
  SlurmPlan p =
      planShards("iaknn-generate-" + suite.name, out, cells.size(), "runs", a.slurm, a.shard,
                 [&](std::size_t i, int) { return runDone(out, cells[i], a.ngsim_csv); });
  const int n = p.shards;
  const std::string self = selfExecutable();
  p.task_argv = {self,      "generate",
                 "--suite", absoluteIfFile(a.suite),
                 "--out",   out.string(),
                 "--shard", kSlurmTaskId + "/" + std::to_string(n),
                 "--jobs",  std::to_string(a.jobs),
                 "--yes"};
  p.merge_argv = {self,    "generate",   "--suite", absoluteIfFile(a.suite),
                  "--out", out.string(), "--yes"};
  if (a.ngsim_csv) {
    p.task_argv.push_back("--ngsim-csv");
    p.merge_argv.push_back("--ngsim-csv");
  }
  return submitSlurm(p, a.slurm);
}

// The child process that generates one cell's windows file.
Job cellJob(const std::string& self, const sim::Suite& suite, const sim::SuiteCell& c,
            const std::filesystem::path& out, bool ngsim_csv) {
  // The suite confirmed its cost above.
  std::vector<std::string> args =
      cellArgs(self, "generate-cell", suite, c, out / "runs" / (c.key() + ".h5"));
  if (ngsim_csv) args.push_back("--ngsim-csv");
  return {args, {}, c.key()};
}

// Merges every cell's windows into the splits and writes them with the
// card (dataset.json). The cells' files stream through one writer per split
// a chunk at a time, so that memory holds a chunk, not the split (10 M
// windows are about 140 GB unpacked), and each file is read (and its
// checksum checked) once; the card, which counts them, is set last.
void mergeSplits(const sim::Suite& suite, const std::vector<sim::SuiteCell>& cells,
                 const std::filesystem::path& out, double gen_s) {
  nlohmann::json card;
  card["suite"] = suite.name;
  card["suite_file"] = suite.source.string();
  card["software_version"] = kVersion;
  card["generated_s"] = gen_s;
  nlohmann::json counts = nlohmann::json::object();
  std::map<std::string, std::unique_ptr<DatasetWriter>> writers;
  std::map<std::string, std::int64_t> totals;
  WindowSpec spec;
  const auto openWriters = [&] {
    for (const char* name : {"train", "val", "test"}) {
      writers[name] = std::make_unique<DatasetWriter>(
          out / (std::string(name) + ".h5"), spec,
          std::map<std::string, std::string>{{"software_version", kVersion}, {"suite", suite.name}});
      totals[name] = 0;
    }
  };
  constexpr std::int64_t kReadWindows = 16 * kDatasetChunkWindows;
  for (const auto& c : cells) {
    DatasetReader reader(out / "runs" / (c.key() + ".h5"));
    const DatasetInfo& info = reader.info();
    if (writers.empty()) {
      spec.dt_s = info.dt_s;
      spec.history_frames = info.history;
      spec.horizon_frames = info.horizon;
      spec.agents = info.agents;
      openWriters();
    } else if (info.history != spec.history_frames || info.horizon != spec.horizon_frames ||
               info.agents != spec.agents) {
      throw InputError("run " + c.key() + " has a different window shape from the first run");
    }
    nlohmann::json& e =
        counts[c.split][c.scenario][c.sensor_profile][YamlReader::fmt(c.noise_scale)];
    const std::int64_t before = e.contains("windows") ? e["windows"].get<std::int64_t>() : 0;
    e["windows"] = before + reader.windows();
    e["seeds"].push_back(c.seed);
    totals.at(c.split) += reader.windows();
    DatasetWriter& writer = *writers.at(c.split);
    for (std::int64_t first = 0; first < reader.windows(); first += kReadWindows) {
      for (const SceneWindow& w : reader.read(first, kReadWindows)) writer.add(w);
    }
  }
  if (writers.empty()) openWriters();  // no cells: empty splits
  card["counts"] = counts;
  for (const auto& [name, n] : totals) card["windows"][name] = n;
  card["window"] = {{"dt_s", spec.dt_s},
                    {"history_frames", spec.history_frames},
                    {"horizon_frames", spec.horizon_frames},
                    {"agents", spec.agents},
                    {"features", featureNames(spec.agents)}};
  const std::string card_text = card.dump(2);
  for (auto& [name, writer] : writers) {
    writer->setAttribute("card", card_text);
    writer->finish();
  }
  writeFileAtomically(out / "dataset.json", card_text + "\n");
  std::printf("wrote %s: train %lld, val %lld, test %lld windows (%.1f s)\n", out.c_str(),
              static_cast<long long>(totals["train"]), static_cast<long long>(totals["val"]),
              static_cast<long long>(totals["test"]), gen_s);
}

int runGenerate(const GenerateArgs& a) {
  const sim::Suite suite = sim::loadSuite(a.suite);
  confirmCost("suite '" + suite.name + "'", suiteCost(suite), a.yes);
  if (a.slurm.enabled) return submitGenerate(a, suite);
  int shard_k = 1, shard_n = 1;
  if (!a.shard.empty()) std::tie(shard_k, shard_n) = parseShard(a.shard);
  const std::filesystem::path out(a.out);
  std::filesystem::create_directories(out / "runs");
  const auto cells = suite.cells();
  const std::string self = selfExecutable();

  std::vector<std::size_t> todo;
  std::size_t mine = 0;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    if (static_cast<int>(i % shard_n) != shard_k - 1) continue;
    ++mine;
    if (!runDone(out, cells[i], a.ngsim_csv)) todo.push_back(i);
  }
  spdlog::info(
      "suite {}: {} runs{}, {} already done, {} to run with {} jobs", suite.name, mine,
      shard_n > 1 ? " in shard " + a.shard + " of " + std::to_string(cells.size()) : std::string(),
      mine - todo.size(), todo.size(), a.jobs);
  const auto t0 = std::chrono::steady_clock::now();
  Progress progress("generate " + suite.name, static_cast<double>(todo.size()), "runs");
  std::vector<Job> jobs;
  for (std::size_t i : todo) {
    jobs.push_back(cellJob(self, suite, cells[i], out, a.ngsim_csv));
  }
  std::size_t done = 0;
  std::vector<std::string> failures;
  for (const auto& f : runJobs(jobs, a.jobs, [&](std::size_t, bool) {
         progress.update(static_cast<double>(++done));
       })) {
    failures.push_back(f.label);
    spdlog::error("run {} failed (exit {})", f.label, f.exit_code);
  }
  progress.finish();
  if (!failures.empty()) {
    throw RuntimeFailure(std::to_string(failures.size()) + " of " + std::to_string(todo.size()) +
                         " runs failed (first: " + failures.front() +
                         "); finished runs are kept in " + (out / "runs").string() +
                         " and are reused on the next call");
  }
  const double gen_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (shard_n > 1) {
    std::printf(
        "shard %s: %zu runs done in %s/runs (%.1f s); `iaknn generate` without --shard merges them "
        "into "
        "splits once every shard is done\n",
        a.shard.c_str(), mine, out.c_str(), gen_s);
    return kExitOk;
  }

  mergeSplits(suite, cells, out, gen_s);
  return kExitOk;
}

}  // namespace

Command addGenerateCommand(CLI::App& app) {
  auto a = std::make_shared<GenerateArgs>();
  CLI::App* cmd =
      app.add_subcommand("generate", "Generate train/val/test HDF5 windows from a suite");
  cmd->add_option("--suite", a->suite, "Suite YAML file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out, "Output directory")->required();
  cmd->add_option("--jobs", a->jobs, "Runs in parallel (processes)")->check(CLI::Range(1, 256));
  cmd->add_flag(
      "--yes", a->yes,
      "Run even when the suite simulates more than 48 h in all (its cost is stated first)");
  cmd->add_flag("--ngsim-csv", a->ngsim_csv,
                "Also write each run's study area as NGSIM CSV: runs/KEY.truth.csv and "
                "runs/KEY.observed.csv");
  cmd->add_option(
      "--shard", a->shard,
      "K/N: generate only the K-th of N deterministic slices of the runs (no splits; a later call "
      "without --shard merges)");
  addSlurmOptions(cmd, a->slurm);
  return {cmd, [a] { return runGenerate(*a); }};
}

Command addGenerateCellCommand(CLI::App& app) {
  auto a = std::make_shared<CellArgs>();
  CLI::App* cmd = app.add_subcommand("generate-cell", "One run of a suite (used by generate)");
  cmd->group("");  // hidden from --help
  cmd->add_option("--scenario", a->scenario)->required();
  cmd->add_option("--seed", a->seed)->required();
  cmd->add_option("--sensor", a->profile)->check(CLI::IsMember(sim::sensorProfiles()));
  cmd->add_option("--noise-scale", a->noise_scale)->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--sensor-set", a->sensor_set);
  cmd->add_option("--duration", a->duration_s);
  cmd->add_option("--warmup", a->warmup_s);
  cmd->add_option("--cadence", a->cadence_s)->check(CLI::PositiveNumber);
  cmd->add_option("--out", a->out)->required();
  cmd->add_flag("--ngsim-csv", a->ngsim_csv);
  return {cmd, [a] { return runCell(*a); }};
}

}  // namespace iaknn::apps
