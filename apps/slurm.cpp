// Slurm submission: the sharded command becomes an array job (one task per
// shard) and the merge a job that runs after every task succeeded.
#include "apps/slurm.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "apps/common.h"
#include "core/atomic_file.h"
#include "core/error.h"

namespace iaknn::apps {
namespace {

std::string shellQuote(const std::string& s) {
  if (!s.empty() &&
      s.find_first_not_of(
          "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./=:,+@%") ==
          std::string::npos) {
    return s;
  }
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string commandLine(const std::vector<std::string>& argv) {
  std::string line;
  for (const auto& a : argv) {
    // The task id, alone or inside an argument (--shard ID/N), is the only
    // expansion: it stands in double quotes between single-quoted parts, so
    // nothing else in the argument ($, `, quotes) reaches the shell.
    const auto at = a.find(kSlurmTaskId);
    std::string q;
    if (at == std::string::npos) {
      q = shellQuote(a);
    } else {
      const std::string head = a.substr(0, at), tail = a.substr(at + kSlurmTaskId.size());
      q = (head.empty() ? "" : shellQuote(head)) + "\"$SLURM_ARRAY_TASK_ID\"" +
          (tail.empty() ? "" : shellQuote(tail));
    }
    line += (line.empty() ? "" : " ") + q;
  }
  return line;
}

// Refuses a value that no generated script can hold: a control character
// (a newline would end a comment or an #SBATCH line and start a command).
void refuseControlCharacters(const std::string& what, const std::string& value) {
  for (unsigned char c : value) {
    if (c < 0x20 || c == 0x7f) {
      throw InputError("--slurm: " + what + " '" + value +
                       "' holds a control character (a newline, a tab, ...), which the scripts "
                       "that --slurm writes cannot hold; choose one without");
    }
  }
}

// An #SBATCH option's value as sbatch reads it from a script: in double
// quotes, '"' and '\' escaped with a backslash (unquoted, a space would end
// the value and a '#' start a comment).
std::string sbatchQuote(const std::string& value) {
  std::string q = "\"";
  for (char c : value) {
    if (c == '"' || c == '\\') q += '\\';
    q += c;
  }
  return q + "\"";
}

// A log file for --output in `dir`: '%' is Slurm's pattern character, so a
// literal one is written '%%'; a backslash turns Slurm's patterns off, so a
// directory holding one is refused.
std::string slurmOutputPattern(const std::filesystem::path& dir, const std::string& file) {
  const std::string d = dir.string();
  if (d.find('\\') != std::string::npos) {
    throw InputError("--slurm: the output directory '" + d +
                     "' holds a backslash, which Slurm's --output file patterns cannot hold; "
                     "choose an --out without one");
  }
  std::string escaped;
  for (char c : d) escaped += c == '%' ? std::string("%%") : std::string(1, c);
  return escaped + "/" + file;
}

std::string script(const SlurmPlan& p, const std::string& what,
                   const std::vector<std::string>& argv, const std::string& extra_directives) {
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# " << what
    << " (written by iaknn --slurm; resubmit unfinished shards by running the same\n"
    << "# iaknn command again, or one shard alone with: sbatch --array=K "
    << shellQuote((p.dir / "task.sh").string()) << ")\n"
    << "#SBATCH --job-name=" << sbatchQuote(p.job_name) << "\n"
    << extra_directives
    << "set -euo pipefail\n"
    // The working directory with the shell's quoting, rather than --chdir,
    // whose value sbatch would parse again.
    << "cd -- " << shellQuote(p.work_dir.string()) << "\n"
    << "exec " << commandLine(argv) << "\n";
  return s.str();
}

bool onPath(const std::string& exe) {
  const char* path = std::getenv("PATH");
  std::stringstream ss(path ? path : "");
  for (std::string d; std::getline(ss, d, ':');) {
    if (!d.empty() && ::access((std::filesystem::path(d) / exe).c_str(), X_OK) == 0) return true;
  }
  return false;
}

// Runs sbatch --parsable ...; returns the job id.
std::string sbatch(const std::vector<std::string>& args) {
  const std::string cmd = commandLine(args) + " 2>&1";
  FILE* f = ::popen(cmd.c_str(), "r");
  if (!f) throw RuntimeFailure("--slurm: cannot start sbatch");
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, f)) out += buf;
  const int status = ::pclose(f);
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  const std::string last =
      out.substr(out.rfind('\n') == std::string::npos ? 0 : out.rfind('\n') + 1);
  const std::string id = last.substr(0, last.find(';'));  // --parsable: ID or ID;CLUSTER
  if (status != 0 || id.empty() || id.find_first_not_of("0123456789") != std::string::npos) {
    throw RuntimeFailure("--slurm: `" + commandLine(args) + "` failed (exit " +
                         std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                         "): " + out);
  }
  return id;
}

std::string ranges(const std::vector<int>& ids) {
  std::string s;
  for (std::size_t i = 0; i < ids.size();) {
    std::size_t j = i;
    while (j + 1 < ids.size() && ids[j + 1] == ids[j] + 1) ++j;
    s += (s.empty() ? "" : ",") + std::to_string(ids[i]) +
         (j > i ? "-" + std::to_string(ids[j]) : "");
    i = j + 1;
  }
  return s;
}

}  // namespace

std::string absoluteIfFile(const std::string& spec) {
  std::error_code ec;
  if (std::filesystem::is_regular_file(spec, ec))
    return std::filesystem::absolute(spec).lexically_normal().string();
  return spec;
}

SlurmPlan planShards(const std::string& job_name, const std::filesystem::path& out,
                     std::size_t cells, const std::string& what, const SlurmOptions& o,
                     const std::string& shard_flag,
                     const std::function<bool(std::size_t cell, int shard)>& done) {
  if (!shard_flag.empty())
    throw InputError("--slurm shards the suite itself: drop --shard (use --shards N)");
  const int n = o.shards > 0 ? o.shards : static_cast<int>(cells);
  if (n > static_cast<int>(cells)) {
    throw InputError("--shards: " + std::to_string(n) + " is more than the suite's " +
                     std::to_string(cells) + " " + what);
  }
  SlurmPlan p;
  p.job_name = job_name;
  p.dir = out / "slurm";
  p.work_dir = std::filesystem::current_path();
  p.shards = n;
  for (int k = 1; k <= n; ++k) {
    for (std::size_t i = k - 1; i < cells; i += n) {
      if (!done(i, k)) {
        p.pending.push_back(k);
        break;
      }
    }
  }
  return p;
}

void addSlurmOptions(CLI::App* cmd, SlurmOptions& o) {
  cmd->add_flag("--slurm", o.enabled,
                "Submit to Slurm: an sbatch array job (one task per shard) and a merge job after "
                "it (afterok); "
                "run again to resubmit only unfinished shards");
  cmd->add_option("--shards", o.shards,
                  "With --slurm: number of array tasks (default: one per cell)")
      ->check(CLI::Range(1, 100000));
  cmd->add_flag("--dry-run", o.dry_run,
                "With --slurm: print the scripts and sbatch commands, submit nothing");
  cmd->add_option("--sbatch-arg", o.sbatch_args,
                  "With --slurm: an option for every sbatch call, e.g. "
                  "--sbatch-arg=--partition=cpu; repeatable");
}

int submitSlurm(const SlurmPlan& p, const SlurmOptions& o) {
  if (!o.dry_run && !onPath("sbatch")) {
    throw InputError(
        "--slurm: sbatch is not on the PATH (install Debian's slurm-client on a cluster's login "
        "node, "
        "or give --dry-run to print the scripts)");
  }
  // Every value that reaches a script, refused where a script cannot hold it.
  refuseControlCharacters("the job name", p.job_name);
  refuseControlCharacters("the working directory", p.work_dir.string());
  for (const auto* argv : {&p.task_argv, &p.merge_argv}) {
    for (const auto& a : *argv) refuseControlCharacters("the argument", a);
  }
  for (const auto& a : o.sbatch_args) refuseControlCharacters("--sbatch-arg", a);
  checkShardCount(p.dir, p.shards, o.dry_run);
  const auto task_path = p.dir / "task.sh", merge_path = p.dir / "merge.sh";
  const std::string task = script(
      p, "one shard of " + p.job_name + " per array task", p.task_argv,
      "#SBATCH --array=1-" + std::to_string(p.shards) +
          "\n#SBATCH --output=" + sbatchQuote(slurmOutputPattern(p.dir, "task-%a.log")) + "\n");
  const std::string merge =
      script(p, "merge of " + p.job_name + "'s shards", p.merge_argv,
             "#SBATCH --output=" + sbatchQuote(slurmOutputPattern(p.dir, "merge.log")) + "\n");
  std::vector<std::string> array_cmd = {"sbatch", "--parsable", "--array=" + ranges(p.pending)};
  array_cmd.insert(array_cmd.end(), o.sbatch_args.begin(), o.sbatch_args.end());
  array_cmd.push_back(task_path.string());
  std::vector<std::string> merge_cmd = {"sbatch", "--parsable", "--kill-on-invalid-dep=yes"};
  merge_cmd.insert(merge_cmd.end(), o.sbatch_args.begin(), o.sbatch_args.end());
  if (o.dry_run) {
    std::printf("# %s\n%s\n# %s\n%s\n", task_path.c_str(), task.c_str(), merge_path.c_str(),
                merge.c_str());
    if (!p.pending.empty()) std::printf("%s\n", commandLine(array_cmd).c_str());
    merge_cmd.push_back(p.pending.empty() ? "" : "--dependency=afterok:ARRAY_JOB_ID");
    if (merge_cmd.back().empty()) merge_cmd.pop_back();
    merge_cmd.push_back(merge_path.string());
    std::printf("%s\n# dry run: nothing written or submitted (%zu of %d shards pending)\n",
                commandLine(merge_cmd).c_str(), p.pending.size(), p.shards);
    return kExitOk;
  }
  std::filesystem::create_directories(p.dir);
  writeFileAtomically(task_path, task);
  writeFileAtomically(merge_path, merge);
  std::filesystem::permissions(task_path, std::filesystem::perms::owner_exec,
                               std::filesystem::perm_options::add);
  std::filesystem::permissions(merge_path, std::filesystem::perms::owner_exec,
                               std::filesystem::perm_options::add);
  std::string array_id;
  if (!p.pending.empty()) {
    array_id = sbatch(array_cmd);
    merge_cmd.push_back("--dependency=afterok:" + array_id);
  }
  merge_cmd.push_back(merge_path.string());
  const std::string merge_id = sbatch(merge_cmd);
  if (array_id.empty()) {
    std::printf("every shard of %s is finished; submitted merge job %s (log %s)\n",
                p.job_name.c_str(), merge_id.c_str(), (p.dir / "merge.log").c_str());
  } else {
    std::printf(
        "submitted array job %s (tasks %s of 1-%d; logs %s/task-K.log) and merge job %s "
        "(afterok:%s; log "
        "%s)\nif a task fails, run this command again: it resubmits only unfinished shards, which "
        "resume\n",
        array_id.c_str(), ranges(p.pending).c_str(), p.shards, p.dir.c_str(), merge_id.c_str(),
        array_id.c_str(), (p.dir / "merge.log").c_str());
  }
  return kExitOk;
}

}  // namespace iaknn::apps
