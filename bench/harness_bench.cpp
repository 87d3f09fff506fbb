// Harness-level benchmark (a timed run, not a unit test). On one scenario
// (default us101-congested) it measures, in one process:
//   1. `iaknn simulate` against the plain `sumo` binary writing its own full
//      trajectory dump (--fcd-output) of the same scenario;
//   2. the libsumo backend against the TraCI backend, in steps per second;
//   3. `iaknn generate` of one run against `iaknn simulate`, and windows/s.
// Usage: harness_bench [--scenario NAME] [--duration S] [--iaknn PATH]
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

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

int main(int argc, char** argv) {
  std::string name = "us101-congested";
  double duration = 300.0;
  std::string iaknn_bin = (fs::path(argv[0]).parent_path().parent_path() / "apps" / "iaknn").string();
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--scenario") name = argv[i + 1];
    else if (k == "--duration") duration = std::atof(argv[i + 1]);
    else if (k == "--iaknn") iaknn_bin = argv[i + 1];
  }
  sim::Scenario s = sim::loadScenario(sim::resolveScenarioPath(name));
  s.duration_s = duration;
  const fs::path dir = fs::temp_directory_path() / ("iaknn-bench-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::printf("scenario %s: %.0f s warm-up + %.0f s at %.1f s steps\n", s.name.c_str(), s.warmup_s,
              s.duration_s, s.step_length_s);

  // 1. simulate vs sumo --fcd-output (both write every vehicle every step;
  // ours only the study area, in NGSIM format, plus the summary).
  const auto inputs = sim::writeSumoInputs(s, dir / "ref");
  const double t_sumo = timeCommand(std::string(kSumoBinary) + " -c " + inputs.config_file.string() +
                                    " --fcd-output " + (dir / "fcd.xml").string() + " > /dev/null 2>&1");
  const double t_sim = timeCommand(iaknn_bin + " simulate --scenario " + s.source.string() +
                                   " --duration " + std::to_string(duration) + " --out " +
                                   (dir / "sim").string() + " > /dev/null 2>&1");
  std::printf("sumo --fcd-output      %8.2f s\n", t_sumo);
  std::printf("iaknn simulate          %8.2f s\n", t_sim);
  std::printf("ratio simulate / sumo   %8.2f  (target <= 1.0)\n\n", t_sim / t_sumo);

  // 2. libsumo vs TraCI stepping, same scenario and seed.
  double vs = 0;
  const double sps_libsumo = stepsPerSecond(sim::Backend::kLibsumo, s, dir / "libsumo", &vs);
  const double sps_traci = stepsPerSecond(sim::Backend::kTraci, s, dir / "traci", nullptr);
  const double steps = (s.warmup_s + s.duration_s) / s.step_length_s;
  std::printf("libsumo                 %8.0f steps/s  (%.2f us per vehicle-step, %.0f vehicles on average)\n",
              sps_libsumo, 1e6 / (sps_libsumo * vs / steps), vs / steps);
  std::printf("traci (subscriptions)   %8.0f steps/s\n", sps_traci);
  std::printf("ratio libsumo / traci   %8.2f\n", sps_libsumo / sps_traci);

  // 3. generate (sensor + window builder + HDF5) against simulate, same
  // scenario and seed; windows per second.
  const std::string cell = dir.string() + "/cell.h5";
  const double t_gen = timeCommand(iaknn_bin + " generate-cell --scenario " + s.source.string() +
                                   " --seed " + std::to_string(s.seed) + " --sensor ngsim-like --duration " +
                                   std::to_string(duration) + " --out " + cell + " > /dev/null 2>&1");
  const auto windows = readDatasetInfo(cell).windows;
  std::printf("\niaknn generate (1 run)  %8.2f s, %lld windows, %.0f windows/s\n", t_gen,
              static_cast<long long>(windows), windows / t_gen);
  std::printf("ratio generate / simulate %6.2f  (target <= 1.5)\n", t_gen / t_sim);
  fs::remove_all(dir);
  return 0;
}
