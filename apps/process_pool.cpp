#include "apps/process_pool.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <map>

#include "core/error.h"

namespace iaknn::apps {

std::string selfExecutable() { return std::filesystem::read_symlink("/proc/self/exe").string(); }

std::vector<JobFailure> runJobs(const std::vector<Job>& jobs, int parallel,
                                const std::function<void(std::size_t, bool)>& on_done) {
  std::vector<JobFailure> failures;
  std::map<pid_t, std::size_t> running;
  std::size_t next = 0;
  while (next < jobs.size() || !running.empty()) {
    while (next < jobs.size() && static_cast<int>(running.size()) < std::max(1, parallel)) {
      const Job& j = jobs[next];
      std::vector<std::string> args = j.argv;
      std::vector<char*> argv;
      for (auto& s : args) argv.push_back(s.data());
      argv.push_back(nullptr);
      const pid_t pid = ::fork();
      if (pid < 0) throw RuntimeFailure("fork failed");
      if (pid == 0) {
        if (!j.log.empty()) {
          const int fd = ::open(j.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
          if (fd >= 0) {
            ::dup2(fd, 1);
            ::dup2(fd, 2);
            ::close(fd);
          }
        }
        ::execv(argv[0], argv.data());
        ::_exit(127);
      }
      running[pid] = next++;
    }
    int status = 0;
    const pid_t pid = ::wait(&status);
    if (pid < 0) break;
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    if (!ok) failures.push_back({jobs[it->second].label, WIFEXITED(status) ? WEXITSTATUS(status) : -1, jobs[it->second].log});
    if (on_done) on_done(it->second, ok);
    running.erase(it);
  }
  return failures;
}

}  // namespace iaknn::apps
