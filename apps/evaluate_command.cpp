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
  std::int64_t read_windows = 16 * kDatasetChunkWindows;  // windows read from the file at a time
};

// The windows to score, a slice at a time: an HDF5 split is streamed, so
// its size does not bound memory; a real NGSIM file is small and windowed
// whole.
class WindowSource {
 public:
  explicit WindowSource(const EvaluateArgs& a) : profile_(a.profile), slice_(a.read_windows) {
    const std::filesystem::path data(a.data);
    if (data.extension() == ".h5") {
      reader_ = std::make_unique<DatasetReader>(data);
      total_ = reader_->windows();
    } else {
      // Real trajectories: every window scored over its full 5 s, so a host
      // needs 7 s of consecutive frames.
      whole_ = sim::windowsFromNgsim(readNgsimFile(a.data, a.repair), WindowSpec{}, 10,
                                     data.stem().string(), true);
      total_ = static_cast<std::int64_t>(whole_.size());
    }
  }
  std::int64_t total() const { return total_; }  // before the profile filter
  // Appends the next slice's windows of the profile to `out`; false at the end.
  bool next(std::vector<SceneWindow>& out) {
    if (next_ >= total_) return false;
    std::vector<SceneWindow> slice;
    if (reader_) {
      slice = reader_->read(next_, slice_);
    } else {
      slice = std::move(whole_);
    }
    next_ += static_cast<std::int64_t>(slice.size());
    for (auto& w : slice) {
      if (profile_.empty() || w.sensor_profile == profile_) out.push_back(std::move(w));
    }
    return true;
  }

 private:
  std::string profile_;
  std::unique_ptr<DatasetReader> reader_;
  std::vector<SceneWindow> whole_;
  std::int64_t slice_, total_ = 0, next_ = 0;
};

// One model's scores and timing over the whole pass.
struct ModelPass {
  eval::MetricsAccumulator metrics{50, 0.1};
  double wall_s = 0.0, infer_s = 0.0, score_s = 0.0;
};

// Scores `windows` in batches of `batch`: scoring batch i runs on a second
// thread while the model predicts batch i+1, so the model sets the pace.
void scoreSlice(predictor::Predictor& model, const std::vector<const SceneWindow*>& ptrs,
                std::size_t batch, ModelPass& pass, Progress& progress, double& done) {
  std::future<double> scoring;
  const auto t0 = Clock::now();
  for (std::size_t i = 0; i < ptrs.size(); i += batch) {
    const std::size_t end = std::min(ptrs.size(), i + batch);
    std::vector<const SceneWindow*> b(ptrs.begin() + i, ptrs.begin() + end);
    const auto ti = Clock::now();
    predictor::Predictions p = model.predict(b);
    pass.infer_s += seconds(ti, Clock::now());
    if (scoring.valid()) pass.score_s += scoring.get();
    scoring =
        std::async(std::launch::async, [m = &pass.metrics, p = std::move(p), b = std::move(b)] {
          const auto ts = Clock::now();
          eval::scoreWindows(p, b, m);
          return seconds(ts, Clock::now());
        });
    done += static_cast<double>(end - i);
    progress.update(done);
  }
  if (scoring.valid()) pass.score_s += scoring.get();
  pass.wall_s += seconds(t0, Clock::now());
}

int runEvaluate(const EvaluateArgs& a) {
  predictor::setThreads(a.threads);
  std::vector<std::unique_ptr<predictor::Predictor>> models =
      loadModels(a.models);  // fail before any work
  WindowSource source(a);
  std::vector<ModelPass> passes(models.size());
  // Every model sees the same batches as if the file were read whole (a
  // window's prediction can move at 1e-7 with its batch): a slice's windows
  // beyond its last whole batch wait for the next slice.
  const auto batch = static_cast<std::size_t>(a.batch);
  std::vector<SceneWindow> pending;
  std::int64_t scored = 0;
  Progress progress("evaluate", static_cast<double>(source.total() * models.size()), "windows");
  double done = 0.0;
  bool more = true;
  while (more) {
    more = source.next(pending);
    const std::size_t usable = more ? pending.size() / batch * batch : pending.size();
    if (usable == 0) continue;
    if (scored == 0) {
      for (auto& pass : passes) pass.metrics = eval::MetricsAccumulator(pending[0].horizon, 0.1);
    }
    std::vector<const SceneWindow*> ptrs;
    for (std::size_t i = 0; i < usable; ++i) ptrs.push_back(&pending[i]);
    for (std::size_t m = 0; m < models.size(); ++m)
      scoreSlice(*models[m], ptrs, batch, passes[m], progress, done);
    scored += static_cast<std::int64_t>(usable);
    pending.erase(pending.begin(), pending.begin() + static_cast<std::ptrdiff_t>(usable));
  }
  progress.finish();
  if (scored == 0) {
    throw InputError(
        "'" + a.data + "' holds no windows to evaluate" +
        (a.profile.empty() ? std::string() : " with sensor profile '" + a.profile + "'"));
  }

  const std::filesystem::path out(a.out);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (!std::filesystem::is_directory(out))
    throw InputError("--out: cannot create directory '" + a.out + "'");

  std::vector<std::string> names;
  std::vector<eval::MetricsAccumulator> metrics;
  std::vector<nlohmann::ordered_json> timing;
  for (std::size_t m = 0; m < models.size(); ++m) {
    const ModelPass& p = passes[m];
    const double n = static_cast<double>(scored);
    spdlog::info(
        "{}: {} windows in {:.1f} s, {:.0f} windows/s (inference {:.1f} s = {:.0f} windows/s; "
        "scoring {:.1f} s, beside it)",
        models[m]->name(), scored, p.wall_s, n / std::max(p.wall_s, 1e-9), p.infer_s,
        n / std::max(p.infer_s, 1e-9), p.score_s);
    timing.push_back({{"wall_s", p.wall_s},
                      {"windows_per_s", n / std::max(p.wall_s, 1e-9)},
                      {"inference_s", p.infer_s},
                      {"inference_windows_per_s", n / std::max(p.infer_s, 1e-9)},
                      {"scoring_s", p.score_s},
                      {"batch_size", a.batch},
                      {"threads", predictor::threads()}});
    names.push_back(models[m]->name());
    metrics.push_back(p.metrics);
  }
  const nlohmann::ordered_json meta = {{"data", a.data},
                                       {"windows", scored},
                                       {"sensor_profile", a.profile.empty() ? "all" : a.profile}};
  nlohmann::ordered_json per_model = eval::perModelJson(names, a.models, metrics);
  for (std::size_t i = 0; i < names.size(); ++i) per_model[names[i]]["timing"] = timing[i];
  const std::string md =
      eval::writeMetricsReport(out, "Evaluation on `" + a.data + "`",
                               std::to_string(scored) + " windows. ", meta, per_model);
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
                  "module (.ts); NAME=MODEL names it in the tables (ft=runs/ft/iaknn.pt); "
                  "repeatable")
      ->required();
  cmd->add_option("--out", a->out, "Output directory")->required();
  cmd->add_option("--batch-size", a->batch, "Windows per forward pass")
      ->check(CLI::Range(1, 65536));
  cmd->add_option("--threads", a->threads, "Torch threads (0 = all cores)")
      ->check(CLI::Range(0, 256));
  cmd->add_option("--sensor-profile", a->profile,
                  "Score only windows seen through this sensor profile")
      ->check(CLI::IsMember({"none", "gps", "ngsim-like", "ngsim"}));
  cmd->add_option("--read-windows", a->read_windows,
                  "Windows read from an .h5 file at a time: memory holds about this many "
                  "(default 4096; the scores do not depend on it)")
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{1} << 30));
  addRepairOption(cmd, a->repair);
  return {cmd, [a] { return runEvaluate(*a); }};
}

}  // namespace iaknn::apps
