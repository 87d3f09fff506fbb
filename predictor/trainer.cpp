#include "predictor/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>
#include <sstream>

#include "core/build_config.h"
#include "core/dataset.h"
#include "core/error.h"
#include "core/progress.h"
#include "predictor/baselines.h"
#include "predictor/checkpoint.h"
#include "predictor/layers.h"
#include "predictor/runtime.h"

namespace iaknn::predictor {
namespace {

std::string readText(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Per-feature mean and std over observed agent-frames.
void fitNormalisation(const std::vector<SceneWindow>& train, ModelConfig* cfg) {
  const int F = cfg->features;
  std::vector<double> sum(F, 0), sq(F, 0);
  double n = 0;
  for (const auto& w : train) {
    for (int h = 0; h < w.history; ++h) {
      for (int a = 0; a < w.agents; ++a) {
        if (!w.input_mask[h * w.agents + a]) continue;
        for (int f = 0; f < F; ++f) {
          const double v = w.input(h, a, f);
          sum[f] += v;
          sq[f] += v * v;
        }
        n += 1;
      }
    }
  }
  cfg->feature_mean.assign(F, 0.0f);
  cfg->feature_std.assign(F, 1.0f);
  for (int f = 0; f < F && n > 0; ++f) {
    const double m = sum[f] / n;
    cfg->feature_mean[f] = static_cast<float>(m);
    cfg->feature_std[f] =
        static_cast<float>(std::max(1e-3, std::sqrt(std::max(0.0, sq[f] / n - m * m))));
  }
}

std::vector<const SceneWindow*> pointers(const std::vector<SceneWindow>& v) {
  std::vector<const SceneWindow*> p;
  p.reserve(v.size());
  for (const auto& w : v) p.push_back(&w);
  return p;
}

double evaluateLoss(LearnedModel& model, const std::vector<SceneWindow>& data,
                    const ModelConfig& cfg, int batch, int epoch) {
  torch::NoGradGuard no_grad;
  model.eval();
  double total = 0;
  std::int64_t count = 0;
  const auto ptrs = pointers(data);
  for (std::size_t i = 0; i < ptrs.size(); i += batch) {
    const std::vector<const SceneWindow*> b(ptrs.begin() + i,
                                            ptrs.begin() + std::min(ptrs.size(), i + batch));
    const BatchTensors t = toTensors(b, cfg);
    total += model.loss(t, epoch).item<double>() * b.size();
    count += static_cast<std::int64_t>(b.size());
  }
  return count ? total / count : 0.0;
}

}  // namespace

// Dropout in front of a batch-norm layer makes that layer's running
// statistics (gathered with dropout on) wrong for inference (dropout off):
// for IaKNN this showed as a systematic drift of up to 2 m at 5 s (measured).
// Re-estimate them with dropout off, as a cumulative average over a fixed
// subsample of the training windows. Consumes no random numbers.
void recalibrateBatchNorm(LearnedModel& model, const std::vector<SceneWindow>& data,
                          const ModelConfig& cfg, int batch, std::size_t max_windows) {
  std::vector<torch::nn::BatchNorm1dImpl*> bns;
  for (auto& m : model.modules(/*include_self=*/false)) {
    if (auto* bn = m->as<torch::nn::BatchNorm1d>()) bns.push_back(bn);
  }
  if (bns.empty() || data.empty()) return;
  torch::NoGradGuard no_grad;
  model.train();
  for (auto& m : model.modules(false)) {
    if (m->as<torch::nn::Dropout>() != nullptr) m->eval();
  }
  std::vector<c10::optional<double>> momentum;
  for (auto* bn : bns) {
    momentum.push_back(bn->options.momentum());
    bn->reset_running_stats();
    bn->options.momentum(c10::nullopt);
  }
  const std::size_t n = std::min(max_windows, data.size());
  const double stride = static_cast<double>(data.size()) / n;
  for (std::size_t i = 0; i < n; i += batch) {
    std::vector<const SceneWindow*> b;
    for (std::size_t j = i; j < std::min(n, i + batch); ++j)
      b.push_back(&data[static_cast<std::size_t>(j * stride)]);
    if (b.size() < 2) break;
    model.predict(toTensors(b, cfg));
  }
  for (std::size_t i = 0; i < bns.size(); ++i) bns[i]->options.momentum(momentum[i]);
  model.eval();
}

// The training and validation splits of o.data_dir, subsampled
// deterministically when o.max_train_windows caps them, and the data card.
struct Splits {
  DatasetInfo info;
  std::vector<SceneWindow> train_set, val_set;
  std::string card;
};

Splits readSplits(const TrainOptions& o) {
  Splits sp;
  DatasetInfo& info = sp.info;
  std::vector<SceneWindow>& train_set = sp.train_set;
  std::vector<SceneWindow>& val_set = sp.val_set;
  const std::filesystem::path dir(o.data_dir);
  const auto train_path = dir / "train.h5", val_path = dir / "val.h5";
  train_set = readDataset(train_path, &info);
  val_set = readDataset(val_path);
  if (train_set.empty()) throw InputError("dataset '" + train_path.string() + "' has no windows");
  if (o.max_train_windows > 0 &&
      static_cast<std::int64_t>(train_set.size()) > o.max_train_windows) {
    // A deterministic subsample, spread over the whole split.
    std::vector<SceneWindow> sub;
    const double stride = static_cast<double>(train_set.size()) / o.max_train_windows;
    for (std::int64_t i = 0; i < o.max_train_windows; ++i)
      sub.push_back(std::move(train_set[static_cast<std::size_t>(i * stride)]));
    train_set = std::move(sub);
  }
  // Validation every epoch on a bounded, deterministic subsample when the
  // training set is capped too (keeps an epoch's validation under a minute).
  const std::int64_t max_val =
      o.max_train_windows > 0 ? std::max<std::int64_t>(2000, o.max_train_windows / 3) : 0;
  if (max_val > 0 && static_cast<std::int64_t>(val_set.size()) > max_val) {
    std::vector<SceneWindow> sub;
    const double stride = static_cast<double>(val_set.size()) / max_val;
    for (std::int64_t i = 0; i < max_val; ++i)
      sub.push_back(std::move(val_set[static_cast<std::size_t>(i * stride)]));
    val_set = std::move(sub);
  }
  sp.card = std::filesystem::exists(dir / "dataset.json") ? readText(dir / "dataset.json")
                                                          : info.attributes["card"];
  return sp;
}

// The model to train: the checkpoint of --resume, or a new one shaped by the
// dataset and normalised on its training split.
Checkpoint startCheckpoint(const TrainOptions& o, const Splits& sp) {
  const DatasetInfo& info = sp.info;
  Checkpoint ck;
  if (!o.resume.empty()) {
    ck = loadCheckpoint(o.resume);
    if (ck.config.model != o.model) {
      throw InputError("--resume: checkpoint '" + o.resume + "' holds a " + ck.config.model +
                       ", not a " + o.model);
    }
  } else {
    ck.config.model = o.model;
    ck.config.history = info.history;
    ck.config.horizon = info.horizon;
    ck.config.agents = info.agents;
    ck.config.features = info.features;
    ck.config.dt_s = info.dt_s;
    ck.config.feature_layout_version = kFeatureLayoutVersion;
    ck.config.nll_weight = o.nll_weight;
    ck.config.control = o.control;
    ck.config.state_correction = o.state_correction;
    ck.config.last_step_weight = o.last_step_weight;
    ck.config.noise_input = o.noise_input;
    ck.config.filter_steps = o.filter_steps;
    ck.config.encoder_hidden = ck.config.decoder_hidden = o.hidden;
    ck.config.dropout = o.dropout;
    fitNormalisation(sp.train_set, &ck.config);
    validate(ck.config);
    ck.model = makeLearnedModel(ck.config);
  }
  if (ck.config.history != info.history || ck.config.horizon != info.horizon ||
      ck.config.agents != info.agents) {
    throw InputError("--resume: checkpoint window shape does not match the dataset '" +
                     (std::filesystem::path(o.data_dir) / "train.h5").string() + "'");
  }
  return ck;
}

// One epoch over the shuffled order; returns the summed loss and counts the
// windows seen.
double trainEpoch(const TrainOptions& o, LearnedModel& model, torch::optim::Adam& opt,
                  const std::vector<SceneWindow>& train_set, const std::vector<std::size_t>& order,
                  const ModelConfig& cfg, int epoch, std::int64_t* seen_out) {
  model.train();
  double loss_sum = 0;
  std::int64_t seen = 0;
  Progress progress(
      o.model + " epoch " + std::to_string(epoch + 1) + "/" + std::to_string(o.epochs),
      static_cast<double>(order.size()), "windows");
  for (std::size_t i = 0; i + 1 < order.size(); i += o.batch_size) {
    std::vector<const SceneWindow*> b;
    for (std::size_t j = i; j < std::min(order.size(), i + o.batch_size); ++j)
      b.push_back(&train_set[order[j]]);
    if (b.size() < 2) break;  // batch norm needs two
    const BatchTensors t = toTensors(b, cfg);
    opt.zero_grad();
    torch::Tensor loss = model.loss(t, epoch);
    if (!std::isfinite(loss.item<double>())) {
      throw RuntimeFailure("training diverged (loss is not finite) at epoch " +
                           std::to_string(epoch + 1));
    }
    loss.backward();
    torch::nn::utils::clip_grad_norm_(model.parameters(), 5.0);
    opt.step();
    loss_sum += loss.item<double>() * b.size();
    seen += static_cast<std::int64_t>(b.size());
    progress.update(static_cast<double>(seen));
  }
  progress.finish();
  *seen_out = seen;
  return loss_sum;
}

// What the checkpoint records of its training.
std::string trainInfo(const TrainOptions& o, const TrainReport& report,
                      const nlohmann::json& history, double best,
                      std::chrono::steady_clock::time_point t_start) {
  return nlohmann::json(
             {{"seed", o.seed},
              {"epochs_run", report.epochs_run},
              {"batch_size", o.batch_size},
              {"lr", o.lr},
              {"threads", threads()},
              {"recalibrate_bn", o.recalibrate_bn},
              {"filter_backward", o.filter_backward},
              {"history", history},
              {"best_val_loss", best},
              {"train_windows", report.train_windows},
              {"wall_s",
               std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count()},
              {"software_version", kVersion}})
      .dump();
}

TrainReport train(const TrainOptions& o) {
  if (std::find(kFilterBackwards.begin(), kFilterBackwards.end(), o.filter_backward) ==
      kFilterBackwards.end()) {
    std::string allowed;
    for (const auto& v : kFilterBackwards) allowed += (allowed.empty() ? "" : ", ") + v;
    throw InputError("filter_backward: '" + o.filter_backward + "' (allowed: " + allowed + ")");
  }
  Splits sp = readSplits(o);
  std::vector<SceneWindow>& train_set = sp.train_set;
  const std::vector<SceneWindow>& val_set = sp.val_set;
  const std::string& card = sp.card;
  TrainReport report;
  report.train_windows = static_cast<std::int64_t>(train_set.size());
  report.val_windows = static_cast<std::int64_t>(val_set.size());

  if (o.model == "cv-kf") {
    const CvKfParams p = CvKalman::fit(pointers(train_set));
    saveCvKf(o.out, p, card);
    report.epochs_run = 1;
    return report;
  }

  setThreads(o.threads);
  torch::manual_seed(o.seed);
  Checkpoint ck = startCheckpoint(o, sp);
  ck.data_card = card;
  LearnedModel& model = *ck.model;
  for (const auto& m : model.modules()) {
    if (auto* f = m->as<FilterLayerImpl>()) f->options.fused_training(o.filter_backward == "fused");
  }
  torch::optim::Adam opt(model.parameters(), torch::optim::AdamOptions(o.lr).betas({0.9, 0.99}));

  std::mt19937_64 rng(o.seed);
  std::vector<std::size_t> order(train_set.size());
  std::iota(order.begin(), order.end(), 0);
  double best = 1e300;
  int since_best = 0;
  std::stringstream best_state;
  nlohmann::json history = nlohmann::json::array();
  const auto t_start = std::chrono::steady_clock::now();
  double train_seconds = 0;
  std::int64_t trained = 0;
  for (int epoch = 0; epoch < o.epochs; ++epoch) {
    std::shuffle(order.begin(), order.end(), rng);
    std::int64_t seen = 0;
    const auto t0 = std::chrono::steady_clock::now();
    const double loss_sum = trainEpoch(o, model, opt, train_set, order, ck.config, epoch, &seen);
    train_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    trained += seen;
    if (o.recalibrate_bn) recalibrateBatchNorm(model, train_set, ck.config, 256, 4096);
    const double val = evaluateLoss(model, val_set, ck.config, 256, epoch);
    history.push_back(
        {{"epoch", epoch + 1}, {"train_loss", seen ? loss_sum / seen : 0.0}, {"val_loss", val}});
    std::fprintf(stderr, "%s epoch %d: train loss %.4f, val loss %.4f (%.0f windows/s)\n",
                 o.model.c_str(), epoch + 1, seen ? loss_sum / seen : 0.0, val,
                 trained / std::max(1e-9, train_seconds));
    report.epochs_run = epoch + 1;
    // CS-LSTM switches loss (MSE -> NLL): restart the early-stopping record.
    if (o.model == "cs-lstm" && epoch == 2) best = 1e300;
    if (val < best) {
      best = val;
      since_best = 0;
      best_state.str("");
      torch::serialize::OutputArchive a;
      model.save(a);
      a.save_to(best_state);
    } else if (++since_best >= o.patience) {
      break;
    }
  }
  if (best_state.tellp() > 0) {
    torch::serialize::InputArchive a;
    a.load_from(best_state);
    model.load(a);
  }
  report.best_val_loss = best;
  report.windows_per_s = trained / std::max(1e-9, train_seconds);
  ck.train_info = trainInfo(o, report, history, best, t_start);
  saveCheckpoint(o.out, ck);
  return report;
}

}  // namespace iaknn::predictor
