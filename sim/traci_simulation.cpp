// TraCI backend: SUMO as a separate server process, either launched here on
// a free local port or already running at host:port.
#include <libsumo/libtraci.h>
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <thread>

#include "core/build_config.h"

#define IAKNN_SUMO_NS libtraci
#define IAKNN_BACKEND_CLASS TraciSimulation
#include "sim/sumo_backend.inc"

namespace iaknn::sim {
namespace {

int freeLocalPort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw RuntimeFailure("cannot create a socket to find a free port");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    throw RuntimeFailure("cannot bind a local socket to find a free port");
  }
  socklen_t len = sizeof addr;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ::close(fd);
  return ntohs(addr.sin_port);
}

// True once some process listens on the local TCP port. Read from
// /proc/net/tcp{,6} rather than by connecting: SUMO serves exactly one
// client, so a probing connection would be taken as the client.
bool portListening(int port) {
  char hex[8];
  std::snprintf(hex, sizeof hex, "%04X", port);
  for (const char* table : {"/proc/net/tcp", "/proc/net/tcp6"}) {
    std::ifstream in(table);
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) {
      std::istringstream fields(line);
      std::string slot, local, remote, state;
      fields >> slot >> local >> remote >> state;
      const auto colon = local.rfind(':');
      if (colon != std::string::npos && local.substr(colon + 1) == hex && state == "0A") return true;
    }
  }
  return false;
}

}  // namespace

Backend TraciSimulation::backend() const { return Backend::kTraci; }

void TraciSimulation::connect(const std::vector<std::string>& args,
                              const std::filesystem::path& dir) {
  if (!options_.traci_host.empty()) {
    // A server the user started, e.g. `sumo -c DIR/sumo/scenario.sumocfg --remote-port P`.
    libtraci::Simulation::init(options_.traci_port, 5, options_.traci_host);
    return;
  }
  const int port = freeLocalPort();
  std::vector<std::string> argv_s = {kSumoBinary};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  argv_s.push_back("--remote-port");
  argv_s.push_back(std::to_string(port));
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string log = (dir / "sumo-server.log").string();
  const pid_t pid = ::fork();
  if (pid < 0) throw RuntimeFailure("cannot fork to launch sumo");
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, STDOUT_FILENO);
      ::dup2(fd, STDERR_FILENO);
    }
    ::setenv("SUMO_HOME", kSumoHome, 0);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  server_pid_ = pid;
  // Poll the port ourselves: libtraci's own retry sleeps a whole second.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!portListening(port)) {
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      server_pid_ = -1;
      throw RuntimeFailure("sumo exited before accepting connections (status " +
                           std::to_string(WEXITSTATUS(status)) + "); see " + log);
    }
    if (std::chrono::steady_clock::now() > deadline) {
      throw RuntimeFailure("sumo did not open port " + std::to_string(port) + " within 60 s; see " + log);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  libtraci::Simulation::init(port, 5, "localhost");
}

void TraciSimulation::afterClose() {
  if (server_pid_ <= 0) return;
  // SUMO exits after the close command; reap it, and stop it if it lingers.
  for (int i = 0; i < 200; ++i) {
    int status = 0;
    if (::waitpid(server_pid_, &status, WNOHANG) == server_pid_) {
      server_pid_ = -1;
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ::kill(server_pid_, SIGKILL);
  ::waitpid(server_pid_, nullptr, 0);
  server_pid_ = -1;
}

std::unique_ptr<Simulation> makeTraciSimulation(const SimulationOptions& options) {
  return std::make_unique<TraciSimulation>(options);
}

}  // namespace iaknn::sim
