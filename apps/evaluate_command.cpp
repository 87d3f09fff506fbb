// iaknn evaluate: score models on an HDF5 split or a real NGSIM file.
#include <cmath>
#include <cstdio>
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

struct EvaluateArgs {
  std::string data;
  std::vector<std::string> models;
  std::string out;
  int batch = 256;
  int threads = 0;
  std::string profile;  // keep only windows of this sensor profile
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
    windows =
        sim::windowsFromNgsim(ngsim::read(data), WindowSpec{}, 10, data.stem().string(), true);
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
  for (auto& model : models) {
    eval::MetricsAccumulator m(windows[0].horizon, 0.1);
    Progress progress("evaluate " + model->name(), static_cast<double>(ptrs.size()), "windows");
    for (std::size_t i = 0; i < ptrs.size(); i += a.batch) {
      const std::vector<const SceneWindow*> b(ptrs.begin() + i,
                                              ptrs.begin() + std::min(ptrs.size(), i + a.batch));
      eval::scoreWindows(model->predict(b), b, &m);
      progress.update(static_cast<double>(i + b.size()));
    }
    progress.finish();
    names.push_back(model->name());
    metrics.push_back(std::move(m));
  }
  const nlohmann::ordered_json meta = {{"data", a.data},
                                       {"windows", windows.size()},
                                       {"sensor_profile", a.profile.empty() ? "all" : a.profile}};
  const std::string md = eval::writeMetricsReport(
      out, "Evaluation on `" + a.data + "`", std::to_string(windows.size()) + " windows. ", meta,
      eval::perModelJson(names, a.models, metrics));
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
  return {cmd, [a] { return runEvaluate(*a); }};
}

}  // namespace iaknn::apps
