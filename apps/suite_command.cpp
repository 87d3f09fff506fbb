// iaknn suite: scenarios × seeds × sensor profiles × noise scales, each an
// `iaknn run` in its own process, --jobs at a time; resumable, shardable,
// mergeable; one results table and the stress-test plots.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <tuple>

#include "apps/commands.h"
#include "apps/common.h"
#include "apps/process_pool.h"
#include "apps/slurm.h"
#include "core/atomic_file.h"
#include "core/error.h"
#include "core/progress.h"
#include "core/yaml_reader.h"
#include "eval/drive_report.h"
#include "eval/suite_report.h"
#include "predictor/predictor.h"
#include "sim/suite.h"

namespace iaknn::apps {
namespace {

struct SuiteArgs {
  std::string suite;
  std::string out;
  int jobs = 2;
  std::string shard;  // K/N
  std::vector<std::string> models;
  std::vector<std::string> merge;
  int threads = 1;
  std::string record = "metrics";  // each cell's `run --record`
  bool yes = false;
  SlurmOptions slurm;
};

// Finished cells of one suite output directory.
std::vector<eval::CellResult> finishedCells(const std::filesystem::path& dir) {
  std::vector<eval::CellResult> out;
  const auto cells = dir / "cells";
  if (!std::filesystem::is_directory(cells)) return out;
  for (const auto& e : std::filesystem::directory_iterator(cells)) {
    if (e.is_directory() && std::filesystem::exists(e.path() / "run.json"))
      out.push_back(eval::readCellResult(e.path()));
  }
  return out;
}

int runMerge(const SuiteArgs& a) {
  const std::filesystem::path out = makeOutputDir(a.out);
  std::map<std::string, eval::CellResult> cells;
  std::map<std::string, std::vector<std::filesystem::path>> drive_cells;  // key -> its runs
  std::string name;
  for (const auto& d : a.merge) {
    if (!std::filesystem::is_directory(d))
      throw InputError("--merge: '" + d + "' is not a directory");
    std::ifstream nf(std::filesystem::path(d) / "suite.name");
    std::string this_name;
    std::getline(nf, this_name);
    if (this_name.empty())
      throw InputError("--merge: '" + d + "' is not the output of `iaknn suite` (no suite.name)");
    if (!name.empty() && this_name != name) {
      throw InputError("--merge: '" + d + "' holds suite '" + this_name + "', not '" + name + "'");
    }
    name = this_name;
    const auto cells_dir = std::filesystem::path(d) / "cells";
    if (std::filesystem::is_directory(cells_dir)) {
      for (const auto& e : std::filesystem::directory_iterator(cells_dir)) {
        if (e.is_directory() && std::filesystem::exists(e.path() / "drive.json"))
          drive_cells[e.path().filename().string()].push_back(e.path());
      }
    }
    for (auto& c : finishedCells(d)) {
      auto it = cells.find(c.key);
      if (it == cells.end()) {
        cells.emplace(c.key, std::move(c));
        continue;
      }
      // The same cell run again, e.g. for one model retrained: its models
      // join the cell's. Only runs that scored the same windows combine.
      eval::CellResult& have = it->second;
      if (!have.metrics.empty() && !c.metrics.empty() &&
          have.metrics.front().windows() != c.metrics.front().windows()) {
        throw InputError("--merge: cell " + c.key + " in '" + d + "' scored " +
                         std::to_string(c.metrics.front().windows()) + " windows, not the " +
                         std::to_string(have.metrics.front().windows()) +
                         " of an earlier directory: not the same run of the cell, cannot merge");
      }
      for (std::size_t m = 0; m < c.models.size(); ++m) {
        if (std::find(have.models.begin(), have.models.end(), c.models[m]) != have.models.end()) {
          spdlog::warn("cell {}: model {} is in more than one directory; keeping the first", c.key,
                       c.models[m]);
          continue;
        }
        have.models.push_back(c.models[m]);
        have.metrics.push_back(std::move(c.metrics[m]));
      }
    }
  }
  if (!drive_cells.empty()) {
    // Closed-loop cells: each merged into OUT/cells/KEY, then the suite's tables.
    for (const auto& [key, runs] : drive_cells) eval::mergeDriveCell(runs, out / "cells" / key);
    std::fputs(eval::writeDriveSuiteReport(out, name).c_str(), stdout);
    std::printf("\nmerged %zu closed-loop cells into %s (drive_results.csv, .json, .md, plots)\n",
                drive_cells.size(), out.c_str());
  }
  if (!cells.empty() || drive_cells.empty()) {
    std::vector<eval::CellResult> all;
    for (auto& [k, c] : cells) all.push_back(std::move(c));
    const std::string md = eval::writeSuiteReport(out, name, std::move(all));
    std::fputs(md.c_str(), stdout);
    std::printf("\nmerged %zu cells into %s (results.csv, results.json, results.md, plots)\n",
                cells.size(), out.c_str());
  }
  writeFileAtomically(out / "suite.name", name + "\n");
  return kExitOk;
}

// Whether a cell's directory holds a finished run (its last file).
bool cellDone(const sim::Suite& suite, const std::filesystem::path& dir) {
  return std::filesystem::exists(dir / (suite.drive.enabled ? "drive.json" : "run.json"));
}

// --slurm: shard K of N runs in OUT/shards/K (resuming there); the merge job
// writes OUT's tables from every shard, as --merge does.
int submitSuite(const SuiteArgs& a, const sim::Suite& suite,
                const std::vector<std::string>& models) {
  const auto all = suite.cells();
  const std::filesystem::path out = std::filesystem::absolute(a.out).lexically_normal();
  SlurmPlan p = planShards(
      "iaknn-suite-" + suite.name, out, all.size(), "cells", a.slurm, a.shard,
      [&](std::size_t i, int k) {
        return cellDone(suite, out / "shards" / std::to_string(k) / "cells" / all[i].key());
      });
  const int n = p.shards;
  const std::string self = selfExecutable();
  p.task_argv = {self,        "suite",
                 "--suite",   absoluteIfFile(a.suite),
                 "--out",     (out / "shards" / kSlurmTaskId).string(),
                 "--shard",   kSlurmTaskId + "/" + std::to_string(n),
                 "--jobs",    std::to_string(a.jobs),
                 "--threads", std::to_string(a.threads),
                 "--record",  a.record,
                 "--yes"};
  for (const auto& m : models)
    p.task_argv.insert(p.task_argv.end(), {"--model", absoluteIfFile(m)});
  p.merge_argv = {self, "suite", "--out", out.string(), "--merge"};
  for (int k = 1; k <= n; ++k)
    p.merge_argv.push_back((out / "shards" / std::to_string(k)).string());
  return submitSlurm(p, a.slurm);
}

// The child process that runs one cell of the suite into `dir`: an
// `iaknn run`, or for a drive: suite an `iaknn drive`.
Job cellJob(const std::string& self, const SuiteArgs& a, const sim::Suite& suite,
            const sim::SuiteCell& c, const std::vector<std::string>& models,
            const std::filesystem::path& dir, const std::filesystem::path& out) {
  std::vector<std::string> args =
      cellArgs(self, suite.drive.enabled ? "drive" : "run", suite, c, dir);
  // The suite confirmed its cost.
  args.insert(args.end(), {"--threads", std::to_string(a.threads), "--quiet", "--yes"});
  if (suite.drive.enabled) {
    // The closed loop replans at the scenario's ego.replan_s, not at a cadence.
    const auto it = std::find(args.begin(), args.end(), "--cadence");
    args.erase(it, it + 2);
    if (suite.drive.egos > 0) args.insert(args.end(), {"--egos", std::to_string(suite.drive.egos)});
    if (!suite.drive.planner.empty()) args.insert(args.end(), {"--planner", suite.drive.planner});
    if (suite.drive.interval_s > 0)
      args.insert(args.end(), {"--ego-interval", YamlReader::fmt(suite.drive.interval_s)});
    if (suite.drive.first_depart_s >= 0)
      args.insert(args.end(), {"--ego-first", YamlReader::fmt(suite.drive.first_depart_s)});
  } else {
    args.insert(args.end(), {"--record", a.record});
  }
  for (const auto& m : models) args.insert(args.end(), {"--model", m});
  return {args, out / "cells" / (c.key() + ".log"), c.key()};
}

int runSuite(const SuiteArgs& a) {
  if (!a.merge.empty()) return runMerge(a);
  if (a.suite.empty()) throw InputError("suite: give --suite FILE (or --merge DIR...)");
  const sim::Suite suite = sim::loadSuite(a.suite);
  const std::vector<std::string> models = a.models.empty() ? suite.models : a.models;
  if (models.empty()) {
    throw InputError("suite '" + a.suite + "': field 'models' is missing and no --model was given");
  }
  {
    // Fail before any run (`sumo` is the drive suites' reference, not a model).
    std::vector<std::string> loadable;
    for (const auto& m : models) {
      if (!(suite.drive.enabled && m == "sumo")) loadable.push_back(m);
    }
    loadModels(loadable);
  }
  confirmCost("suite '" + suite.name + "'", suiteCost(suite), a.yes);
  if (a.slurm.enabled) return submitSuite(a, suite, models);
  int shard_k = 1, shard_n = 1;
  if (!a.shard.empty()) std::tie(shard_k, shard_n) = parseShard(a.shard);
  const std::filesystem::path out = makeOutputDir(a.out);
  std::filesystem::create_directories(out / "cells");
  writeFileAtomically(out / "suite.name", suite.name + "\n");

  const auto all = suite.cells();
  std::vector<Job> jobs;
  std::size_t mine = 0, done_before = 0;
  const std::string self = selfExecutable();
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (static_cast<int>(i % shard_n) != shard_k - 1) continue;
    ++mine;
    const sim::SuiteCell& c = all[i];
    const auto dir = out / "cells" / c.key();
    // run.json (drive.json) is written last: its presence marks a finished cell.
    if (cellDone(suite, dir)) {
      ++done_before;
      continue;
    }
    std::filesystem::create_directories(dir);
    if (!c.sweep_axis.empty()) {
      // What the report groups this cell by (run.json does not know it).
      const nlohmann::ordered_json cell = {{"sweep_axis", c.sweep_axis},
                                           {"sweep_level", c.sweep_level}};
      writeFileAtomically(dir / "cell.json", cell.dump(2) + "\n");
    }
    jobs.push_back(cellJob(self, a, suite, c, models, dir, out));
  }
  spdlog::info(
      "suite {}: {} cells{}, {} already done, {} to run with {} jobs", suite.name, mine,
      shard_n > 1 ? " in shard " + a.shard + " of " + std::to_string(all.size()) : std::string(),
      done_before, jobs.size(), a.jobs);
  const auto t0 = std::chrono::steady_clock::now();
  Progress progress("suite " + suite.name, static_cast<double>(jobs.size()), "cells");
  std::size_t finished = 0;
  const auto failures = runJobs(
      jobs, a.jobs, [&](std::size_t, bool) { progress.update(static_cast<double>(++finished)); });
  progress.finish();
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const auto& f : failures) {
    std::string tail;
    std::ifstream log(f.log);
    for (std::string line; std::getline(log, line);) {
      if (line.rfind("error:", 0) == 0) tail = line;
    }
    spdlog::error("cell {} failed (exit {}){}; log: {}", f.label, f.exit_code,
                  tail.empty() ? "" : ": " + tail, f.log.string());
  }
  if (suite.drive.enabled) {
    std::fputs(eval::writeDriveSuiteReport(out, suite.name).c_str(), stdout);
  }
  std::vector<eval::CellResult> results = finishedCells(out);
  if (!results.empty()) {
    const std::string md = eval::writeSuiteReport(out, suite.name, std::move(results));
    std::fputs(md.c_str(), stdout);
  }
  std::printf("\n%zu cells run in %.1f s; results: %s/%s\n", jobs.size() - failures.size(), wall_s,
              out.c_str(), suite.drive.enabled ? "drive_results.md" : "results.md");
  if (!failures.empty()) {
    throw RuntimeFailure(std::to_string(failures.size()) + " of " + std::to_string(jobs.size()) +
                         " cells failed (first: " + failures.front().label + ", log " +
                         failures.front().log.string() +
                         "); the finished cells are kept and the next call resumes");
  }
  return kExitOk;
}

}  // namespace

Command addSuiteCommand(CLI::App& app) {
  auto a = std::make_shared<SuiteArgs>();
  CLI::App* cmd =
      app.add_subcommand("suite",
                         "Run a suite of online runs (scenarios x seeds x sensors x noise) and "
                         "merge the results");
  cmd->add_option("--suite", a->suite, "Suite YAML file")->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out, "Output directory (resumes when it holds finished cells)")
      ->required();
  cmd->add_option("--jobs", a->jobs, "Cells in parallel (processes)")->check(CLI::Range(1, 256));
  cmd->add_option("--shard", a->shard,
                  "K/N: run only the K-th of N deterministic slices of the cells");
  cmd->add_option("--model", a->models, "Models (replace the suite's 'models'); repeatable");
  cmd->add_flag(
      "--yes", a->yes,
      "Run even when the suite simulates more than 48 h in all (its cost is stated first)");
  cmd->add_option("--threads", a->threads, "Torch threads per cell")->check(CLI::Range(1, 256));
  cmd->add_option("--record", a->record,
                  "What each cell keeps beside its metrics (as `run --record`): full, host or "
                  "metrics")
      ->check(CLI::IsMember({"full", "host", "metrics"}));
  cmd->add_option("--merge", a->merge,
                  "Merge the cells of these suite output directories into --out (a cell in "
                  "several joins their models; a model in several is taken from the first)")
      ->check(CLI::ExistingDirectory);
  addSlurmOptions(cmd, a->slurm);
  return {cmd, [a] { return runSuite(*a); }};
}

}  // namespace iaknn::apps
