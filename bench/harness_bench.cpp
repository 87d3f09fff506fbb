// Harness-level benchmark (a timed run, not a unit test). On one scenario
// (default us101-congested) it measures, in one process:
//   1. `iaknn simulate` against the plain `sumo` binary writing its own full
//      trajectory dump (--fcd-output) of the same scenario;
//   2. the libsumo backend against the TraCI backend, in steps per second;
//   3. `iaknn generate` of one run against `iaknn simulate`, and windows/s.
// Usage: harness_bench [--scenario NAME] [--duration S] [--iaknn PATH] [--repeats N]
//                      [--parts simulate,backends,generate]
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench/spread.h"
#include "core/build_config.h"
#include "core/dataset.h"
#include "sim/scenario.h"
#include "sim/simulation.h"
#include "sim/sumo_inputs.h"

using namespace iaknn;
namespace fs = std::filesystem;

namespace {

double seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double timeCommand(const std::string& cmd) {
  const auto t0 = std::chrono::steady_clock::now();
  const int rc = std::system(cmd.c_str());
  if (rc != 0) {
    std::fprintf(stderr, "command failed (%d): %s\n", rc, cmd.c_str());
    std::exit(1);
  }
  return seconds(t0);
}

// Steps the backend through the whole scenario, touching every vehicle so the
// snapshot cannot be optimised away; returns steps per second.
double stepsPerSecond(sim::Backend backend, const sim::Scenario& s, const fs::path& dir,
                      double* vehicle_steps) {
  sim::SimulationOptions o;
  o.backend = backend;
  o.work_dir = dir;
  auto simulation = sim::makeSimulation(o);
  simulation->start(s);
  const auto t0 = std::chrono::steady_clock::now();
  std::int64_t steps = 0;
  double vs = 0, checksum = 0;
  while (simulation->step()) {
    ++steps;
    for (const auto& v : simulation->snapshot().vehicles) checksum += v.x_m;
    vs += static_cast<double>(simulation->snapshot().vehicles.size());
  }
  const double t = seconds(t0);
  simulation->close();
  if (vehicle_steps) *vehicle_steps = vs;
  if (checksum == 42.0) std::printf(" ");
  return steps / t;
}

}  // namespace

using bench::ratios;
using bench::Spread;

int main(int argc, char** argv) {
  std::string name = "us101-congested";
  double duration = 300.0;
  int repeats = 3;
  std::string parts = "simulate,backends,generate";
  std::string iaknn_bin =
      (fs::path(argv[0]).parent_path().parent_path() / "apps" / "iaknn").string();
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--scenario")
      name = argv[i + 1];
    else if (k == "--duration")
      duration = std::atof(argv[i + 1]);
    else if (k == "--iaknn")
      iaknn_bin = argv[i + 1];
    else if (k == "--repeats")
      repeats = std::max(1, std::atoi(argv[i + 1]));
    else if (k == "--parts")
      parts = argv[i + 1];
  }
  const bool part_sim = parts.find("simulate") != std::string::npos;
  const bool part_backends = parts.find("backends") != std::string::npos;
  const bool part_generate = parts.find("generate") != std::string::npos;
  sim::Scenario s = sim::loadScenario(sim::resolveScenarioPath(name));
  s.duration_s = duration;
  const fs::path dir = fs::temp_directory_path() / ("iaknn-bench-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::printf(
      "scenario %s: %.0f s warm-up + %.0f s at %.1f s steps; each figure the median of %d runs "
      "(range)\n",
      s.name.c_str(), s.warmup_s, s.duration_s, s.step_length_s, repeats);

  // Interleaved repeats, so that a slow spell of the machine hits both sides
  // of a ratio alike.
  const auto inputs = sim::writeSumoInputs(s, dir / "ref");
  const std::string cell = dir.string() + "/cell.h5";
  std::vector<double> t_sumo, t_sim, sps_libsumo, sps_traci, t_gen;
  double vs = 0;
  std::int64_t windows = 0;
  for (int r = 0; r < repeats; ++r) {
    // 1. simulate vs sumo --fcd-output (both write every vehicle every step;
    // ours only the study area, in NGSIM format, plus the summary).
    if (part_sim || part_generate) {
      t_sumo.push_back(timeCommand(std::string(kSumoBinary) + " -c " + inputs.config_file.string() +
                                   " --fcd-output " + (dir / "fcd.xml").string() +
                                   " > /dev/null 2>&1"));
      t_sim.push_back(timeCommand(iaknn_bin + " simulate --scenario " + s.source.string() +
                                  " --duration " + std::to_string(duration) + " --out " +
                                  (dir / "sim").string() + " > /dev/null 2>&1"));
    }
    // 2. libsumo vs TraCI stepping, same scenario and seed.
    if (part_backends) {
      sps_libsumo.push_back(stepsPerSecond(sim::Backend::kLibsumo, s, dir / "libsumo", &vs));
      sps_traci.push_back(stepsPerSecond(sim::Backend::kTraci, s, dir / "traci", nullptr));
    }
    // 3. generate (sensor + window builder + HDF5) against simulate.
    if (part_generate) {
      fs::remove(cell);
      t_gen.push_back(timeCommand(iaknn_bin + " generate-cell --scenario " + s.source.string() +
                                  " --seed " + std::to_string(s.seed) +
                                  " --sensor ngsim-like --duration " + std::to_string(duration) +
                                  " --out " + cell + " > /dev/null 2>&1"));
      windows = readDatasetInfo(cell).windows;
    }
    std::fprintf(stderr, "run %d of %d done\n", r + 1, repeats);
  }
  const double steps = (s.warmup_s + s.duration_s) / s.step_length_s;
  if (part_sim || part_generate) {
    std::printf("sumo --fcd-output         %s s\n", Spread{t_sumo}.text().c_str());
    std::printf("iaknn simulate            %s s\n", Spread{t_sim}.text().c_str());
    std::printf("ratio simulate / sumo     %s  (target <= 1.0)\n\n",
                ratios(t_sim, t_sumo).text().c_str());
  }
  if (part_backends) {
    const double lib = Spread{sps_libsumo}.median();
    std::printf(
        "libsumo (getters)         %s steps/s  (%.2f us per vehicle-step, %.0f vehicles on "
        "average)\n",
        Spread{sps_libsumo}.text().c_str(), 1e6 / (lib * vs / steps), vs / steps);
    std::printf("traci (subscriptions)     %s steps/s\n", Spread{sps_traci}.text().c_str());
    std::printf("ratio libsumo / traci     %s  (target >= 1.5)\n\n",
                ratios(sps_libsumo, sps_traci).text().c_str());
  }
  if (part_generate) {
    std::printf("iaknn generate (1 run)    %s s, %lld windows, %.0f windows/s\n",
                Spread{t_gen}.text().c_str(), static_cast<long long>(windows),
                windows / Spread{t_gen}.median());
    std::printf("ratio generate / simulate %s  (target <= 1.5)\n",
                ratios(t_gen, t_sim).text().c_str());
  }
  fs::remove_all(dir);
  return 0;
}
