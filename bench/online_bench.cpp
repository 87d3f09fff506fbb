// Online-loop benchmark (timed harness runs, not a unit test). It prints
// every online figure of the project's speed table, each the median and
// range of --repeats runs (interleaved, so a slow spell of the machine hits
// every part alike):
//   overhead  the loop without predictors (sensor, windows every 1 s,
//             scoring, predictions.h5 frames, NGSIM trajectories) against
//             `iaknn simulate` of the same scenario (target <= 1.2);
//   online    IaKNN + CV predicting every eligible host every 1 s: real-time
//             factor overall (target >= 10) and after the warm-up (>= 4);
//   long      the same with --duration-long s recorded (more hosts as the
//             queue grows; target >= 10 overall);
//   fast      IaKNN + CV every 0.1 s, --duration-fast s recorded: real-time
//             factor after the warm-up (target >= 1, the sensor rate);
//   versus    `simulate` against the online run with IaKNN + CV every 1 s,
//             --duration-long s recorded, same scenario and seed: the
//             ratio of wall times (target <= 1.2) and SUMO's stepping
//             inside the run;
//   main      the main job (scripts/main.sh: us101-moderate, IaKNN, CS-LSTM
//             and CV every 1 s, 180 s, predictions.h5 and trajectories
//             written): real-time factor (target >= 10) and file size.
// Usage: online_bench [--scenario NAME] [--duration S] [--duration-long S]
//                     [--duration-fast S] [--model CKPT] [--threads N]
//                     [--repeats N] [--parts overhead,online,long,fast,main]
//                     [--parallel-models 0|1]  (1: models in parts, the SUMO
//                     thread helping while it would wait, as `iaknn run` does;
//                     0: every model whole on the model thread)
#include <malloc.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>

#include "bench/spread.h"
#include "core/build_config.h"
#include "eval/online_run.h"
#include "predictor/predictor.h"
#include "predictor/runtime.h"
#include "sim/scenario.h"

using namespace iaknn;
using bench::Spread;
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

double realTime(const eval::OnlineRunResult& r) { return r.simulated_s / r.times.total_s; }
double afterWarmup(const sim::Scenario& s, const eval::OnlineRunResult& r) {
  const double t = r.times.total_s - r.times.warmup_done_s;
  return t > 0 ? s.duration_s / t : 0.0;
}

// Where one run's time went (the last repeat's, as an example).
void breakdown(const char* label, const eval::OnlineRunResult& r) {
  const auto& t = r.times;
  std::printf(
      "  %s: %lld windows at %lld prediction times (batch up to %zu); wall %.1f s for %.0f "
      "simulated s\n",
      label, static_cast<long long>(r.counts.windows), static_cast<long long>(r.prediction_times),
      r.max_batch, t.total_s, r.simulated_s);
  std::printf(
      "    thread 1: SUMO %.1f s, NGSIM file %.1f s, predicting %.1f s, waiting on thread 2 %.1f "
      "s\n",
      t.sumo_s, t.trajectories_s, t.sumo_thread_models_s, t.producer_wait_s);
  std::printf(
      "    thread 2: sensor + windows %.1f s, scoring %.1f s, predictions.h5 %.1f s, video %.1f s",
      t.sensor_windows_s, t.scoring_s, t.recording_s, t.video_s);
  // Busy time summed over the threads a model ran on; scenes/s per thread.
  for (std::size_t m = 0; m < r.models.size(); ++m) {
    std::printf(", %s%s %.1f s (%.0f scenes/s)", r.models[m].c_str(),
                eval::OnlineRunResult::laneLabel(r.lanes[m]), t.model_s[m],
                t.model_s[m] > 0 ? r.counts.windows / t.model_s[m] : 0.0);
  }
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);  // as the iaknn binary does (apps/main.cpp)
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 64 << 20);
  std::string name = "us101-congested", model = "iaknn", parts = "overhead,online,long,fast,main";
  double duration = 120.0, duration_long = 300.0, duration_fast = 20.0;
  int repeats = 3, threads = 1, parallel_models = 1;
  std::string iaknn_bin =
      (fs::path(argv[0]).parent_path().parent_path() / "apps" / "iaknn").string();
  for (int i = 1; i < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "-h" || k == "--help") {
      std::printf(
          "Usage: online_bench [--scenario NAME] [--duration S] [--duration-long S]\n"
          "                    [--duration-fast S] [--model CKPT] [--threads N] [--repeats N]\n"
          "                    [--parts overhead,versus,online,long,fast,main] [--parallel-models "
          "0|1]\n");
      return 0;
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "online_bench: option '%s' needs a value\n", k.c_str());
      return 2;
    }
    if (k == "--scenario")
      name = argv[i + 1];
    else if (k == "--duration")
      duration = std::atof(argv[i + 1]);
    else if (k == "--duration-long")
      duration_long = std::atof(argv[i + 1]);
    else if (k == "--duration-fast")
      duration_fast = std::atof(argv[i + 1]);
    else if (k == "--model")
      model = argv[i + 1];
    else if (k == "--threads")
      threads = std::atoi(argv[i + 1]);
    else if (k == "--parallel-models")
      parallel_models = std::atoi(argv[i + 1]);
    else if (k == "--repeats")
      repeats = std::max(1, std::atoi(argv[i + 1]));
    else if (k == "--parts")
      parts = argv[i + 1];
    else {
      std::fprintf(stderr, "online_bench: unknown option '%s'\n", k.c_str());
      return 2;
    }
  }
  auto part = [&](const char* p) {
    return ("," + parts + ",").find("," + std::string(p) + ",") != std::string::npos;
  };
  predictor::setThreads(threads);
  const sim::Scenario base = sim::loadScenario(sim::resolveScenarioPath(name));
  const sim::Scenario main_job = sim::loadScenario(sim::resolveScenarioPath("us101-moderate"));
  const fs::path dir =
      fs::temp_directory_path() / ("iaknn-online-bench-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::printf(
      "%s %s; scenario %s (%.0f s warm-up); torch threads %d per model thread; models %s; "
      "medians of %d runs (range)\n\n",
      "online_bench", kVersion, base.name.c_str(), base.warmup_s, threads,
      parallel_models ? "shared with the SUMO thread when it waits" : "on the model thread alone",
      repeats);

  auto iaknn = predictor::makePredictor(model);
  auto cv = predictor::makePredictor("cv");
  auto cs_lstm = predictor::makePredictor("cs-lstm");
  std::map<std::string, Spread> fig;
  std::map<std::string, eval::OnlineRunResult> last;
  eval::OnlineRunOptions o;
  o.sensor_profile = "ngsim-like";
  o.progress = false;
  o.parallel_models = parallel_models != 0;
  for (int rep = 0; rep < repeats; ++rep) {
    std::fprintf(stderr, "repeat %d of %d\n", rep + 1, repeats);
    if (part("overhead")) {
      sim::Scenario s = base;
      s.duration_s = duration;
      fig["simulate_s"].v.push_back(timeCommand(
          iaknn_bin + " simulate --scenario " + s.source.string() + " --duration " +
          std::to_string(duration) + " --out " + (dir / "sim").string() + " > /dev/null 2>&1"));
      o.cadence_s = 1.0;
      o.sim.work_dir = dir / "bare";
      o.predictions_path = dir / "bare.h5";
      o.trajectories_path = dir / "bare.csv";
      last["overhead"] = eval::runOnline(s, {}, {}, o);
      fig["bare_s"].v.push_back(last["overhead"].times.total_s);
    }
    o.predictions_path.clear();
    o.trajectories_path.clear();
    if (part("versus")) {
      // The loop against SUMO alone: `simulate` and the online run with
      // IaKNN + CV on the same scenario, seed and --duration-long.
      sim::Scenario s = base;
      s.duration_s = duration_long;
      fig["versus_sim_s"].v.push_back(timeCommand(iaknn_bin + " simulate --scenario " +
                                                  s.source.string() + " --duration " +
                                                  std::to_string(duration_long) + " --out " +
                                                  (dir / "vsim").string() + " > /dev/null 2>&1"));
      o.cadence_s = 1.0;
      o.sim.work_dir = dir / "versus";
      last["versus"] = eval::runOnline(s, {iaknn.get(), cv.get()}, {model, "cv"}, o);
      fig["versus_run_s"].v.push_back(last["versus"].times.total_s);
      fig["versus_sumo_s"].v.push_back(last["versus"].times.sumo_s);
    }
    for (const auto& [key, secs, cadence] :
         {std::tuple<std::string, double, double>{"online", duration, 1.0},
          {"long", duration_long, 1.0},
          {"fast", duration_fast, 0.1}}) {
      if (!part(key.c_str())) continue;
      sim::Scenario s = base;
      s.duration_s = secs;
      o.cadence_s = cadence;
      o.sim.work_dir = dir / key;
      last[key] = eval::runOnline(s, {iaknn.get(), cv.get()}, {model, "cv"}, o);
      fig[key + "_rt"].v.push_back(realTime(last[key]));
      fig[key + "_after"].v.push_back(afterWarmup(s, last[key]));
    }
    if (part("main")) {
      sim::Scenario s = main_job;
      s.duration_s = 180.0;
      o.cadence_s = 1.0;
      o.sim.work_dir = dir / "main";
      o.predictions_path = dir / "main.h5";
      o.trajectories_path = dir / "main.csv";
      last["main"] =
          eval::runOnline(s, {iaknn.get(), cs_lstm.get(), cv.get()}, {model, "cs-lstm", "cv"}, o);
      fig["main_rt"].v.push_back(realTime(last["main"]));
      fig["main_mb"].v.push_back(static_cast<double>(fs::file_size(o.predictions_path)) / 1e6);
      o.predictions_path.clear();
      o.trajectories_path.clear();
    }
  }

  std::printf("%-66s %s\n", "figure", "median  (range)");
  auto row = [&](const std::string& label, const Spread& v, const char* target) {
    if (!v.v.empty()) std::printf("%-66s %s  %s\n", label.c_str(), v.text().c_str(), target);
  };
  row("iaknn simulate, s", fig["simulate_s"], "");
  row("online loop without predictors, s", fig["bare_s"], "");
  row("  ratio loop without predictors / simulate",
      bench::ratios(fig["bare_s"].v, fig["simulate_s"].v), "target <= 1.2");
  char b[160];
  std::snprintf(b, sizeof b, "IaKNN + CV every 1 s, %.0f s recorded: real-time factor", duration);
  row(b, fig["online_rt"], "target >= 10");
  row("  after the warm-up alone", fig["online_after"], "target >= 4");
  std::snprintf(b, sizeof b, "IaKNN + CV every 1 s, %.0f s recorded: real-time factor",
                duration_long);
  row(b, fig["long_rt"], "target >= 10");
  row("  after the warm-up alone", fig["long_after"], "");
  std::snprintf(b, sizeof b, "IaKNN + CV every 0.1 s, %.0f s recorded: real-time factor",
                duration_fast);
  row(b, fig["fast_rt"], "");
  row("  after the warm-up alone", fig["fast_after"], "target >= 1");
  std::snprintf(b, sizeof b, "simulate, %.0f s recorded, s", duration_long);
  row(b, fig["versus_sim_s"], "");
  row("  the online run, IaKNN + CV every 1 s, s", fig["versus_run_s"], "");
  row("    SUMO's stepping inside it, s", fig["versus_sumo_s"], "");
  row("  ratio online run / simulate", bench::ratios(fig["versus_run_s"].v, fig["versus_sim_s"].v),
      "target <= 1.2");
  row("main job (us101-moderate, 3 models, 180 s): real-time factor", fig["main_rt"],
      "target >= 10");
  row("  predictions.h5, MB", fig["main_mb"], "target <= 50, lossless");
  std::printf("\nwhere the time went (last repeat):\n");
  for (const char* k : {"overhead", "versus", "online", "long", "fast", "main"}) {
    if (last.count(k)) breakdown(k, last[k]);
  }
  fs::remove_all(dir);
  return 0;
}
