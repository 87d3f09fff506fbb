// Online-loop benchmark (a timed harness run, not a unit test). On one
// scenario (default us101-congested) it measures:
//   1. the harness without predictors (sensor, windows every 1 s, scoring,
//      predictions.h5 frames, NGSIM trajectories) against `iaknn simulate`;
//   2. IaKNN + CV predicting every eligible host every 1 s: the real-time
//      factor and where the time goes;
//   3. the same every 0.1 s (a shorter recording).
// Usage: online_bench [--scenario NAME] [--duration S] [--duration-fast S] [--model CKPT] [--overhead-only]
#include <malloc.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/build_config.h"
#include "eval/online_run.h"
#include "predictor/predictor.h"
#include "predictor/runtime.h"
#include "sim/scenario.h"

using namespace iaknn;
namespace fs = std::filesystem;

namespace {

double timeCommand(const std::string& cmd) {
  const auto t0 = std::chrono::steady_clock::now();
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "command failed: %s\n", cmd.c_str());
    std::exit(1);
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void report(const char* label, const sim::Scenario& s, const eval::OnlineRunResult& r) {
  const auto& t = r.times;
  const double rtf = r.simulated_s / t.total_s;
  const double phase = (t.total_s - t.warmup_done_s) > 0 ? s.duration_s / (t.total_s - t.warmup_done_s) : 0;
  std::printf("%s\n", label);
  std::printf("  %lld windows at %lld prediction times (batch up to %zu)\n", static_cast<long long>(r.counts.windows),
              static_cast<long long>(r.prediction_times), r.max_batch);
  std::printf("  wall %.1f s for %.0f simulated s: real-time factor %.1fx (target >= 10x); "
              "after the warm-up alone %.1fx\n",
              t.total_s, r.simulated_s, rtf, phase);
  std::printf("  thread 1: SUMO %.1f s, sensor + windows %.1f s, NGSIM file %.1f s, waiting on thread 2 %.1f s\n",
              t.sumo_s, t.sensor_windows_s, t.trajectories_s, t.producer_wait_s);
  std::printf("  thread 2: scoring %.1f s, predictions.h5 %.1f s, video %.1f s", t.scoring_s, t.recording_s, t.video_s);
  for (std::size_t m = 0; m < r.models.size(); ++m) {
    std::printf(", %s %.1f s (%.0f scenes/s)", r.models[m].c_str(), t.model_s[m],
                t.model_s[m] > 0 ? r.counts.windows / t.model_s[m] : 0.0);
  }
  std::printf("\n\n");
}

}  // namespace

int main(int argc, char** argv) {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);  // as the iaknn binary does (apps/main.cpp)
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 64 << 20);
  std::string name = "us101-congested", model = "iaknn";
  double duration = 120.0, duration_fast = 20.0;
  bool overhead_only = false;
  std::string iaknn_bin = (fs::path(argv[0]).parent_path().parent_path() / "apps" / "iaknn").string();
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--scenario") name = argv[i + 1];
    else if (k == "--duration") duration = std::atof(argv[i + 1]);
    else if (k == "--duration-fast") duration_fast = std::atof(argv[i + 1]);
    else if (k == "--model") model = argv[i + 1];
  }
  for (int i = 1; i < argc; ++i) overhead_only |= std::string(argv[i]) == "--overhead-only";
  predictor::setThreads(1);
  sim::Scenario s = sim::loadScenario(sim::resolveScenarioPath(name));
  s.duration_s = duration;
  const fs::path dir = fs::temp_directory_path() / ("iaknn-online-bench-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::printf("scenario %s: %.0f s warm-up + %.0f s, 2 cores, torch threads 1\n\n", s.name.c_str(), s.warmup_s,
              s.duration_s);

  const double t_sim = timeCommand(iaknn_bin + " simulate --scenario " + s.source.string() + " --duration " +
                                   std::to_string(duration) + " --out " + (dir / "sim").string() + " > /dev/null 2>&1");
  eval::OnlineRunOptions o;
  o.sensor_profile = "ngsim-like";
  o.cadence_s = 1.0;
  o.progress = false;
  o.sim.work_dir = dir / "bare";
  o.predictions_path = dir / "bare.h5";
  o.trajectories_path = dir / "bare.csv";
  const auto bare = eval::runOnline(s, {}, {}, o);
  std::printf("iaknn simulate                      %7.1f s\n", t_sim);
  std::printf("online loop without predictors      %7.1f s\n", bare.times.total_s);
  std::printf("ratio (harness overhead)            %7.2f  (target <= 1.3)\n", bare.times.total_s / t_sim);
  report("  of which:", s, bare);

  if (overhead_only) {
    fs::remove_all(dir);
    return 0;
  }
  auto iaknn = predictor::makePredictor(model);
  auto cv = predictor::makePredictor("cv");
  o.sim.work_dir = dir / "one";
  o.predictions_path.clear();
  o.trajectories_path.clear();
  const auto one = eval::runOnline(s, {iaknn.get(), cv.get()}, {model, "cv"}, o);
  report("IaKNN + CV, every eligible host every 1 s:", s, one);

  s.duration_s = duration_fast;
  o.cadence_s = 0.1;
  o.sim.work_dir = dir / "fast";
  const auto fast = eval::runOnline(s, {iaknn.get(), cv.get()}, {model, "cv"}, o);
  report("IaKNN + CV, every eligible host every 0.1 s (shorter recording):", s, fast);
  fs::remove_all(dir);
  return 0;
}
