// iaknn evaluate: score models on an HDF5 split or a real NGSIM file.
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "apps/commands.h"
#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/dataset.h"
#include "core/error.h"
#include "core/ngsim.h"
#include "core/progress.h"
#include "eval/metrics.h"
#include "eval/plot.h"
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
  const std::filesystem::path data(a.data);
  std::vector<SceneWindow> windows;
  if (data.extension() == ".h5") {
    windows = readDataset(data);
  } else {
    windows = sim::windowsFromNgsim(ngsim::read(data), WindowSpec{}, 10, data.stem().string());
  }
  if (!a.profile.empty()) {
    std::vector<SceneWindow> kept;
    for (auto& w : windows) {
      if (w.sensor_profile == a.profile) kept.push_back(std::move(w));
    }
    windows = std::move(kept);
  }
  if (windows.empty()) {
    throw InputError("'" + a.data + "' holds no windows to evaluate" +
                     (a.profile.empty() ? std::string() : " with sensor profile '" + a.profile + "'"));
  }
  std::vector<std::unique_ptr<predictor::Predictor>> models;
  for (const auto& m : a.models) models.push_back(predictor::makePredictor(m));  // fail before any work

  const std::filesystem::path out(a.out);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (!std::filesystem::is_directory(out)) throw InputError("--out: cannot create directory '" + a.out + "'");

  nlohmann::ordered_json per_model = nlohmann::ordered_json::object();
  std::vector<const SceneWindow*> ptrs;
  for (const auto& w : windows) ptrs.push_back(&w);
  for (std::size_t mi = 0; mi < models.size(); ++mi) {
    auto& model = *models[mi];
    eval::MetricsAccumulator metrics(windows[0].horizon, 0.1);
    Progress progress("evaluate " + model.name(), static_cast<double>(ptrs.size()), "windows");
    for (std::size_t i = 0; i < ptrs.size(); i += a.batch) {
      const std::vector<const SceneWindow*> b(ptrs.begin() + i, ptrs.begin() + std::min(ptrs.size(), i + a.batch));
      eval::scoreWindows(model.predict(b), b, &metrics);
      progress.update(static_cast<double>(i + b.size()));
    }
    progress.finish();
    std::string key = model.name();
    if (per_model.contains(key)) key += "#" + std::to_string(mi + 1);
    per_model[key] = metrics.toJson();
    per_model[key]["model_spec"] = a.models[mi];
  }
  nlohmann::ordered_json report = {{"data", a.data}, {"windows", windows.size()}, {"software_version", kVersion},
                           {"sensor_profile", a.profile.empty() ? "all" : a.profile}, {"models", per_model}};
  writeFileAtomically(out / "metrics.json", report.dump(2) + "\n");
  const std::string md = "# Evaluation on `" + a.data + "`\n\n" + std::to_string(windows.size()) +
                         " windows. RMSE, ADE, FDE in metres; miss = FDE > 2 m; NLL in nats; coverage: share of "
                         "ground truth inside the 1σ / 2σ ellipses (calibrated: 39 % / 86 %).\n\n## Host\n\n" +
                         eval::metricsMarkdown(per_model, "host") + "\n## All agents\n\n" +
                         eval::metricsMarkdown(per_model, "all") + "\nsoftware " + kVersion + "\n";
  writeFileAtomically(out / "metrics.md", md);
  std::vector<eval::Series> series;
  for (const auto& [name, m] : per_model.items()) {
    eval::Series s{name, {}, {}};
    for (int t = 1; t <= 5; ++t) {
      const auto& v = m["host"]["rmse_m"][std::to_string(t)];
      s.x.push_back(t);
      s.y.push_back(v.is_number() ? v.get<double>() : NAN);
    }
    series.push_back(s);
  }
  eval::writeLinePlot(out / "rmse.png", "Host RMSE vs horizon (" + data.filename().string() + ")", "horizon [s]",
                      "RMSE [m]", series);
  std::fputs(md.c_str(), stdout);
  std::printf("\nwrote %s/metrics.json, metrics.md, rmse.png\n", out.c_str());
  return kExitOk;
}

}  // namespace

Command addEvaluateCommand(CLI::App& app) {
  auto a = std::make_shared<EvaluateArgs>();
  CLI::App* cmd = app.add_subcommand("evaluate", "Score models on an HDF5 split or an NGSIM file");
  cmd->add_option("--data", a->data, "Split .h5 from generate, or an NGSIM .csv/.txt")->required()->check(CLI::ExistingFile);
  cmd->add_option("--model", a->models, "Baseline name (cv, cv-ls, cv-kf) or checkpoint; repeatable")->required();
  cmd->add_option("--out", a->out, "Output directory")->required();
  cmd->add_option("--batch-size", a->batch, "Windows per forward pass")->check(CLI::Range(1, 65536));
  cmd->add_option("--threads", a->threads, "Torch threads (0 = all cores)")->check(CLI::Range(0, 256));
  cmd->add_option("--sensor-profile", a->profile, "Score only windows seen through this sensor profile")
      ->check(CLI::IsMember({"none", "gps", "ngsim-like", "ngsim"}));
  return {cmd, [a] { return runEvaluate(*a); }};
}

}  // namespace iaknn::apps
