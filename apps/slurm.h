#pragma once
#include <CLI/CLI.hpp>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace iaknn::apps {

// A sharded command as a Slurm array job plus a merge job that depends on
// it (afterok). argv entries equal to kSlurmTaskId become the array task id
// ($SLURM_ARRAY_TASK_ID, 1..shards) in the task script.
inline const std::string kSlurmTaskId = "{SLURM_ARRAY_TASK_ID}";

struct SlurmOptions {
  bool enabled = false;
  int shards = 0;  // 0: one task per cell
  bool dry_run = false;
  std::vector<std::string>
      sbatch_args;  // passed to every sbatch call (--partition=..., --time=...)
};

struct SlurmPlan {
  std::string job_name;
  std::filesystem::path dir;  // scripts and logs (OUT/slurm)
  std::filesystem::path work_dir;
  int shards = 1;
  std::vector<int> pending;  // shards (1-based) with unfinished cells; only these are submitted
  std::vector<std::string> task_argv, merge_argv;
};

// The shards of a --slurm submission of `cells` cells (called `what` in
// messages) into `out` (absolute): SlurmOptions::shards of them (default one per cell;
// InputError above `cells`, or when --shard was also given), and those
// holding a cell for which done(cell, shard) is false as pending. Cell i is
// in shard i % N + 1, as --shard K/N takes them.
SlurmPlan planShards(const std::string& job_name, const std::filesystem::path& out,
                     std::size_t cells, const std::string& what, const SlurmOptions& o,
                     const std::string& shard_flag,
                     const std::function<bool(std::size_t cell, int shard)>& done);

// Writes DIR/task.sh and DIR/merge.sh and submits them with sbatch (only the
// pending shards; the merge alone when none is). With dry_run, prints the
// scripts and the sbatch commands and writes nothing. InputError when sbatch
// is not on the PATH, RuntimeFailure when it refuses a job.
int submitSlurm(const SlurmPlan& plan, const SlurmOptions& o);

// Adds --slurm, --shards, --dry-run and --sbatch-arg to a command.
void addSlurmOptions(CLI::App* cmd, SlurmOptions& o);

// The path of an existing file made absolute (Slurm tasks may start
// elsewhere); other specs (model names) unchanged.
std::string absoluteIfFile(const std::string& spec);

}  // namespace iaknn::apps
