// Closed-loop benchmark (timed harness runs, not a unit test): `iaknn drive`'s
// loop with 20 egos on us101-moderate, IaKNN predicting every driven ego's
// neighbourhood every replan_s (0.2 s) through the ngsim-like sensor. Two
// settings, each the median and range of --repeats episodes:
//   spread  the drive-stress suite's egos: one every 10 s (a few driven at once);
//   dense   one every 1.5 s, so that all 20 are in the study area together.
// It prints the real-time factor of the whole episode and of the steps with
// an ego driven (target >= 5 on 2 cores, docs/benchmarks.md), the most egos
// driven at once, and the predictor's share of the wall time.
// Usage: drive_bench [--scenario NAME] [--model M] [--repeats N] [--threads N]
//                    [--duration S]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

#include "bench/spread.h"
#include "core/build_config.h"
#include "eval/drive.h"
#include "predictor/predictor.h"
#include "predictor/runtime.h"
#include "sim/network.h"
#include "sim/scenario.h"

using namespace iaknn;
using bench::Spread;

int main(int argc, char** argv) {
  std::string scenario = "us101-moderate", model = "iaknn";
  int repeats = 3, threads = 2;
  double duration_s = 300.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--scenario") scenario = argv[i + 1];
    else if (k == "--model") model = argv[i + 1];
    else if (k == "--repeats") repeats = std::atoi(argv[i + 1]);
    else if (k == "--threads") threads = std::atoi(argv[i + 1]);
    else if (k == "--duration") duration_s = std::atof(argv[i + 1]);
    else {
      std::fprintf(stderr, "unknown option %s\n", argv[i]);
      return 2;
    }
  }
  predictor::setThreads(threads);
  auto m = predictor::makePredictor(model);
  const auto work = std::filesystem::temp_directory_path() / "iaknn-drive-bench";
  std::printf("drive_bench: %s, %s, 20 egos, %d torch thread(s), %d repeats, software %s\n",
              scenario.c_str(), m->name().c_str(), threads, repeats, kVersion);
  for (const auto& [name, interval_s] : {std::pair{"spread", 10.0}, {"dense", 1.5}}) {
    sim::Scenario s = sim::loadScenario(sim::resolveScenarioPath(scenario));
    s.duration_s = duration_s;
    s.ego.count = 20;
    s.ego.interval_s = interval_s;
    if (s.ego.route.empty()) s.ego.route = sim::network(s.network).routes.at(0).id;
    sim::checkEgoTimes(s);
    Spread total, driving, share;
    int at_once = 0;
    for (int r = 0; r < repeats; ++r) {
      eval::DriveOptions o;
      o.progress = false;
      o.sim.work_dir = work / name;
      const eval::DriveEpisode ep = eval::runDriveEpisode(s, m.get(), m->name(), o);
      total.v.push_back(ep.simulated_s / ep.wall_s);
      driving.v.push_back(ep.driving_sim_s / ep.driving_wall_s);
      share.v.push_back(100.0 * ep.model_s / ep.wall_s);
      at_once = ep.max_driven_at_once;
    }
    std::printf("%-6s one ego every %4.1f s: real time x%s whole episode\n", name, interval_s,
                total.text().c_str());
    std::printf("%-6s %21s real time x%s steps with an ego driven (most at once: %d)\n", "", "",
                driving.text().c_str(), at_once);
    std::printf("%-6s %21s predictor %s %% of the wall time\n", "", "", share.text().c_str());
  }
  std::filesystem::remove_all(work);
  return 0;
}
