// iaknn evaluate: score models on an HDF5 split or a real NGSIM file.
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <future>
#include <nlohmann/json.hpp>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/dataset.h"
#include "core/error.h"
#include "core/ngsim.h"
#include "core/progress.h"
#include "eval/metrics.h"
#include "eval/run_report.h"
#include "eval/window_scoring.h"
#include "predictor/predictor.h"
#include "predictor/runtime.h"
#include "sim/ngsim_replay.h"

namespace iaknn::apps {
namespace {

using Clock = std::chrono::steady_clock;
double seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

struct EvaluateArgs {
  std::string data;
  std::vector<std::string> models;
  std::string out;
  int batch = 256;
  int threads = 0;
  std::string profile;  // keep only windows of this sensor profile
  bool repair = false;  // a real NGSIM --data: drop exact repeated rows
};

int runEvaluate(const EvaluateArgs& a) {
  predictor::setThreads(a.threads);
  std::vector<std::unique_ptr<predictor::Predictor>> models =
      loadModels(a.models);  // fail before any work
  const std::filesystem::path data(a.data);
  std::vector<SceneWindow> windows;
  if (data.extension() == ".h5") {
    windows = readDataset(data);
  } else {
    // Real trajectories: every window scored over its full 5 s, so a host
    // needs 7 s of consecutive frames.
    windows = sim::windowsFromNgsim(readNgsimFile(a.data, a.repair), WindowSpec{}, 10,
                                    data.stem().string(), true);
  }
  if (!a.profile.empty()) {
    std::vector<SceneWindow> kept;
    for (auto& w : windows) {
      if (w.sensor_profile == a.profile) kept.push_back(std::move(w));
    }
    windows = std::move(kept);
  }
  if (windows.empty()) {
    throw InputError(
        "'" + a.data + "' holds no windows to evaluate" +
        (a.profile.empty() ? std::string() : " with sensor profile '" + a.profile + "'"));
  }

  const std::filesystem::path out(a.out);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (!std::filesystem::is_directory(out))
    throw InputError("--out: cannot create directory '" + a.out + "'");

  std::vector<const SceneWindow*> ptrs;
  for (const auto& w : windows) ptrs.push_back(&w);
  std::vector<std::string> names;
  std::vector<eval::MetricsAccumulator> metrics;
  std::vector<nlohmann::ordered_json> timing;
  for (auto& model : models) {
    eval::MetricsAccumulator m(windows[0].horizon, 0.1);
    Progress progress("evaluate " + model->name(), static_cast<double>(ptrs.size()), "windows");
    // Scoring batch i runs on a second thread while the model predicts
    // batch i+1, so the model sets the pace.
    double infer_s = 0.0, score_s = 0.0;
    std::future<double> scoring;
    const auto t0 = Clock::now();
    for (std::size_t i = 0; i < ptrs.size(); i += a.batch) {
      const std::size_t end = std::min(ptrs.size(), i + a.batch);
      std::vector<const SceneWindow*> b(ptrs.begin() + i, ptrs.begin() + end);
      const auto ti = Clock::now();
      predictor::Predictions p = model->predict(b);
      infer_s += seconds(ti, Clock::now());
      if (scoring.valid()) score_s += scoring.get();
      scoring = std::async(std::launch::async, [&m, p = std::move(p), b = std::move(b)] {
        const auto ts = Clock::now();
        eval::scoreWindows(p, b, &m);
        return seconds(ts, Clock::now());
      });
      progress.update(static_cast<double>(end));
    }
    if (scoring.valid()) score_s += scoring.get();
    progress.finish();
    const double wall_s = seconds(t0, Clock::now());
    spdlog::info(
        "{}: {} windows in {:.1f} s, {:.0f} windows/s (inference {:.1f} s = {:.0f} windows/s; "
        "scoring {:.1f} s, beside it)",
        model->name(), ptrs.size(), wall_s, ptrs.size() / std::max(wall_s, 1e-9), infer_s,
        ptrs.size() / std::max(infer_s, 1e-9), score_s);
    timing.push_back({{"wall_s", wall_s},
                      {"windows_per_s", ptrs.size() / std::max(wall_s, 1e-9)},
                      {"inference_s", infer_s},
                      {"inference_windows_per_s", ptrs.size() / std::max(infer_s, 1e-9)},
                      {"scoring_s", score_s},
                      {"batch_size", a.batch},
                      {"threads", predictor::threads()}});
    names.push_back(model->name());
    metrics.push_back(std::move(m));
  }
  const nlohmann::ordered_json meta = {{"data", a.data},
                                       {"windows", windows.size()},
                                       {"sensor_profile", a.profile.empty() ? "all" : a.profile}};
  nlohmann::ordered_json per_model = eval::perModelJson(names, a.models, metrics);
  for (std::size_t i = 0; i < names.size(); ++i) per_model[names[i]]["timing"] = timing[i];
  const std::string md =
      eval::writeMetricsReport(out, "Evaluation on `" + a.data + "`",
                               std::to_string(windows.size()) + " windows. ", meta, per_model);
  std::fputs(md.c_str(), stdout);
  std::printf("\nwrote %s/metrics.json, metrics.md, rmse.png\n", out.c_str());
  return kExitOk;
}

}  // namespace

Command addEvaluateCommand(CLI::App& app) {
  auto a = std::make_shared<EvaluateArgs>();
  CLI::App* cmd = app.add_subcommand("evaluate", "Score models on an HDF5 split or an NGSIM file");
  cmd->add_option("--data", a->data, "Split .h5 from generate, or an NGSIM .csv/.txt")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--model", a->models,
                  "Baseline name (cv, cv-ls, cv-kf), shipped model, checkpoint or TorchScript "
                  "module (.ts); repeatable")
      ->required();
  cmd->add_option("--out", a->out, "Output directory")->required();
  cmd->add_option("--batch-size", a->batch, "Windows per forward pass")
      ->check(CLI::Range(1, 65536));
  cmd->add_option("--threads", a->threads, "Torch threads (0 = all cores)")
      ->check(CLI::Range(0, 256));
  cmd->add_option("--sensor-profile", a->profile,
                  "Score only windows seen through this sensor profile")
      ->check(CLI::IsMember({"none", "gps", "ngsim-like", "ngsim"}));
  addRepairOption(cmd, a->repair);
  return {cmd, [a] { return runEvaluate(*a); }};
}

}  // namespace iaknn::apps
