#pragma once
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace iaknn::apps {

// One child process: argv[0] is the executable; stdout and stderr go to
// `log` when it is set.
struct Job {
  std::vector<std::string> argv;
  std::filesystem::path log;
  std::string label;
};

struct JobFailure {
  std::string label;
  int exit_code = -1;  // -1: killed by a signal
  std::filesystem::path log;
};

// Runs the jobs, at most `parallel` at a time, in order of the list (runs
// are separate processes: libsumo is one simulation per process).
// on_done(index, ok) is called as each one ends.
std::vector<JobFailure> runJobs(const std::vector<Job>& jobs, int parallel,
                                const std::function<void(std::size_t, bool)>& on_done = {});

// The running binary (to start its own subcommands).
std::string selfExecutable();

}  // namespace iaknn::apps
