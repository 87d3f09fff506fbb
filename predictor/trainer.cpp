#include "predictor/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>
#include <sstream>

#include "core/build_config.h"
#include "core/checksum.h"
#include "core/dataset.h"
#include "core/error.h"
#include "core/hash_mix.h"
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

// Per-feature mean and std over observed agent-frames, summed window by
// window (so a streamed split gives the in-memory sums).
struct NormalisationFit {
  explicit NormalisationFit(int features) : sum(features, 0), sq(features, 0) {}
  void add(const SceneWindow& w) {
    const int F = static_cast<int>(sum.size());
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
  void apply(ModelConfig* cfg) const {
    const int F = cfg->features;
    cfg->feature_mean.assign(F, 0.0f);
    cfg->feature_std.assign(F, 1.0f);
    for (int f = 0; f < F && n > 0; ++f) {
      const double m = sum[f] / n;
      cfg->feature_mean[f] = static_cast<float>(m);
      cfg->feature_std[f] =
          static_cast<float>(std::max(1e-3, std::sqrt(std::max(0.0, sq[f] / n - m * m))));
    }
  }
  std::vector<double> sum, sq;
  double n = 0;
};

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

// Windows read from a streamed split at a time, and the unit of its
// shuffled epoch order: whole chunks of the file.
constexpr std::int64_t kBlockWindows = 16 * kDatasetChunkWindows;

// What one decoded window of the file's shape costs in memory.
std::int64_t windowBytes(const DatasetInfo& i) {
  const std::int64_t H = i.history, L = i.horizon, N = i.agents, F = i.features;
  return static_cast<std::int64_t>(sizeof(SceneWindow)) + 4 * (H * N * F + H * N * 2 + L * N * 2) +
         H * N + L * N + 9 * N + 128;
}

// One split of o.data_dir as training reads it: in memory when its windows
// fit the budget, else streamed from the file a block at a time. A cap
// keeps the deterministic subsample i * (W / cap), i < cap.
struct Split {
  std::filesystem::path path;
  bool observed = false;                  // TrainOptions::target == "observed"
  std::unique_ptr<DatasetReader> reader;  // null: in memory
  std::vector<SceneWindow> windows;       // in memory
  std::vector<std::int64_t> picked;       // file indices used when capped; empty = all
  std::int64_t file_windows = 0, size = 0;
  bool streamed() const { return reader != nullptr; }
  std::int64_t blocks() const { return (file_windows + kBlockWindows - 1) / kBlockWindows; }

  // The used windows of file block b, in file order.
  std::vector<SceneWindow> block(std::int64_t b) const {
    std::vector<SceneWindow> all = reader->read(b * kBlockWindows, kBlockWindows);
    for (SceneWindow& w : all) useTarget(w);
    if (picked.empty()) return all;
    std::vector<SceneWindow> out;
    const auto lo = std::lower_bound(picked.begin(), picked.end(), b * kBlockWindows);
    for (auto it = lo; it != picked.end() && *it < (b + 1) * kBlockWindows; ++it)
      out.push_back(std::move(all[static_cast<std::size_t>(*it - b * kBlockWindows)]));
    return out;
  }

  // The loss reads targets and history_truth: with observed targets both
  // become what the sensor reported (the observed history is the input's
  // px, py wherever the agent was seen).
  void useTarget(SceneWindow& w) const {
    if (!observed) {
      std::vector<float>().swap(w.targets_observed);
      return;
    }
    if (w.targets_observed.empty()) {
      throw InputError("dataset '" + path.string() +
                       "' holds no targets_observed (written before they were added); "
                       "regenerate it, or train with --target truth");
    }
    w.targets = std::move(w.targets_observed);
    std::vector<float>().swap(w.targets_observed);
    for (int h = 0; h < w.history; ++h) {
      for (int n = 0; n < w.agents; ++n) {
        if (!w.input_mask[h * w.agents + n]) continue;
        w.history_truth[(h * w.agents + n) * 2] = w.input(h, n, kPx);
        w.history_truth[(h * w.agents + n) * 2 + 1] = w.input(h, n, kPy);
      }
    }
  }
};

Split openSplit(const std::filesystem::path& path, bool observed, std::int64_t cap,
                std::int64_t budget_bytes, DatasetInfo* info) {
  Split sp;
  sp.path = path;
  sp.observed = observed;
  sp.reader = std::make_unique<DatasetReader>(path);
  if (info) *info = sp.reader->info();
  sp.file_windows = sp.size = sp.reader->windows();
  if (cap > 0 && sp.file_windows > cap) {
    const double stride = static_cast<double>(sp.file_windows) / cap;
    for (std::int64_t i = 0; i < cap; ++i)
      sp.picked.push_back(static_cast<std::int64_t>(i * stride));
    sp.size = cap;
  }
  if (sp.size * windowBytes(sp.reader->info()) <= budget_bytes) {
    for (std::int64_t b = 0; b < sp.blocks(); ++b) {
      for (auto& w : sp.block(b)) sp.windows.push_back(std::move(w));
    }
    sp.reader.reset();
  }
  return sp;
}

// Up to `n` windows spread over the split (used positions j * size / n), in
// memory whichever way the split is held.
std::vector<SceneWindow> spreadSample(const Split& sp, std::size_t n) {
  n = std::min<std::size_t>(n, static_cast<std::size_t>(sp.size));
  const double stride = static_cast<double>(sp.size) / std::max<std::size_t>(n, 1);
  std::vector<SceneWindow> out;
  if (!sp.streamed()) {
    for (std::size_t j = 0; j < n; ++j)
      out.push_back(sp.windows[static_cast<std::size_t>(j * stride)]);
    return out;
  }
  std::int64_t position = 0;  // of the block's first used window
  std::size_t j = 0;
  for (std::int64_t b = 0; b < sp.blocks() && j < n; ++b) {
    std::vector<SceneWindow> block = sp.block(b);
    const auto end = position + static_cast<std::int64_t>(block.size());
    for (; j < n && static_cast<std::int64_t>(j * stride) < end; ++j)
      out.push_back(std::move(
          block[static_cast<std::size_t>(static_cast<std::int64_t>(j * stride) - position)]));
    position = end;
  }
  return out;
}

// The training and validation splits of o.data_dir and the data card.
struct Splits {
  DatasetInfo info;
  Split train, val;
  std::string card;
  std::int64_t budget_windows = 0;  // windows the memory budget holds
};

Splits readSplits(const TrainOptions& o) {
  Splits sp;
  const std::filesystem::path dir(o.data_dir);
  const auto train_path = dir / "train.h5", val_path = dir / "val.h5";
  const std::int64_t budget = o.memory_mb * (std::int64_t{1} << 20);
  // The training split gets the budget; validation what is left of it.
  const bool observed = o.target == "observed";
  sp.train = openSplit(train_path, observed, o.max_train_windows, budget, &sp.info);
  if (sp.train.size == 0) throw InputError("dataset '" + train_path.string() + "' has no windows");
  const std::int64_t per_window = windowBytes(sp.info);
  sp.budget_windows = std::max<std::int64_t>(kBlockWindows, budget / per_window);
  const std::int64_t left = sp.train.streamed() ? budget / 2 : budget - sp.train.size * per_window;
  // Validation every epoch on a bounded, deterministic subsample when the
  // training set is capped too (keeps an epoch's validation under a minute).
  const std::int64_t max_val =
      o.max_train_windows > 0 ? std::max<std::int64_t>(2000, o.max_train_windows / 3) : 0;
  sp.val = openSplit(val_path, observed, max_val, std::max<std::int64_t>(left, 0), nullptr);
  if (sp.train.streamed() || sp.val.streamed()) {
    std::fprintf(stderr,
                 "train: %s held in memory up to --memory-mb %lld: training split %s (%lld "
                 "windows), validation %s (%lld)\n",
                 dir.c_str(), static_cast<long long>(o.memory_mb),
                 sp.train.streamed() ? "streamed" : "in memory",
                 static_cast<long long>(sp.train.size),
                 sp.val.streamed() ? "streamed" : "in memory", static_cast<long long>(sp.val.size));
  }
  sp.card = std::filesystem::exists(dir / "dataset.json") ? readText(dir / "dataset.json")
                                                          : sp.info.attributes["card"];
  return sp;
}

// The model to train: the checkpoint of --init or --resume, or a new one
// shaped by the dataset and normalised on its training split.
Checkpoint startCheckpoint(const TrainOptions& o, const Splits& sp) {
  const DatasetInfo& info = sp.info;
  Checkpoint ck;
  const std::string from = !o.resume.empty() ? o.resume : o.init;
  const std::string flag = !o.resume.empty() ? "--resume" : "--init";
  if (!from.empty()) {
    ck = loadCheckpoint(from);
    if (ck.config.model != o.model) {
      throw InputError(flag + ": checkpoint '" + from + "' holds a " + ck.config.model +
                       ", not a " + o.model);
    }
    if (!o.resume.empty() && ck.train_state.empty()) {
      throw InputError("--resume: '" + from +
                       "' is a finished checkpoint, not a training state (<out>.state); to "
                       "fine-tune from its weights, use --init");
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
    NormalisationFit fit(info.features);
    if (sp.train.streamed()) {
      for (std::int64_t b = 0; b < sp.train.blocks(); ++b)
        for (const SceneWindow& w : sp.train.block(b)) fit.add(w);
    } else {
      for (const SceneWindow& w : sp.train.windows) fit.add(w);
    }
    fit.apply(&ck.config);
    validate(ck.config);
    ck.model = makeLearnedModel(ck.config);
  }
  if (ck.config.history != info.history || ck.config.horizon != info.horizon ||
      ck.config.agents != info.agents) {
    throw InputError(flag + ": checkpoint window shape does not match the dataset '" +
                     (std::filesystem::path(o.data_dir) / "train.h5").string() + "'");
  }
  return ck;
}

// One epoch's training: batches of the windows it is handed, in order.
struct EpochTrainer {
  const TrainOptions& o;
  LearnedModel& model;
  torch::optim::Adam& opt;
  const ModelConfig& cfg;
  int epoch;  // as the loss sees it (CS-LSTM's schedule goes on after --init)
  int run_epoch;  // this run's, from 0: with the seed, what mirror draws from
  Progress progress;
  double loss_sum = 0;
  std::int64_t seen = 0;

  EpochTrainer(const TrainOptions& o_, LearnedModel& m, torch::optim::Adam& a, const ModelConfig& c,
               int e, int loss_e, std::int64_t windows)
      : o(o_),
        model(m),
        opt(a),
        cfg(c),
        epoch(loss_e),
        run_epoch(e),
        progress(o_.model + " epoch " + std::to_string(e + 1) + "/" + std::to_string(o_.epochs),
                 static_cast<double>(windows), "windows") {
    model.train();
  }

  void train(const std::vector<const SceneWindow*>& windows) {
    for (std::size_t i = 0; i + 1 < windows.size(); i += o.batch_size) {
      const std::vector<const SceneWindow*> b(
          windows.begin() + i, windows.begin() + std::min(windows.size(), i + o.batch_size));
      if (b.size() < 2) break;  // batch norm needs two
      const BatchTensors t = toTensors(o.augment == "mirror" ? mirrored(b) : b, cfg);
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
  }

  // The batch with about half its windows reflected, which ones fixed by
  // (seed, epoch, place in the epoch); the reflected ones are copies.
  std::vector<const SceneWindow*> mirrored(const std::vector<const SceneWindow*>& b) {
    copies.clear();
    copies.reserve(b.size());
    std::vector<const SceneWindow*> out(b);
    for (std::size_t j = 0; j < b.size(); ++j) {
      if (!reflects(static_cast<std::uint64_t>(seen) + j)) continue;
      copies.push_back(*b[j]);
      mirrorLateral(copies.back());
      out[j] = &copies.back();
    }
    return out;
  }
  bool reflects(std::uint64_t place) const {
    constexpr std::uint64_t kGolden = 0x9e3779b97f4a7c15ULL;  // SplitMix64's increment
    const std::uint64_t key =
        mix64(((static_cast<std::uint64_t>(run_epoch) << 40) ^ place) + kGolden);
    return (mix64((o.seed ^ key) + kGolden) >> 63) != 0;
  }
  std::vector<SceneWindow> copies;
};

// A streamed epoch: the blocks in `block_order` (shuffled in place), as
// many at a time as the budget holds, the windows of those shuffled.
void trainStreamedEpoch(const Split& train, std::vector<std::int64_t>& block_order,
                        std::int64_t budget_windows, std::mt19937_64& rng, EpochTrainer& t) {
  std::shuffle(block_order.begin(), block_order.end(), rng);
  std::vector<SceneWindow> buffer;
  for (std::size_t k = 0; k < block_order.size(); ++k) {
    for (auto& w : train.block(block_order[k])) buffer.push_back(std::move(w));
    const bool last = k + 1 == block_order.size();
    if (!last && static_cast<std::int64_t>(buffer.size()) + kBlockWindows <= budget_windows)
      continue;
    std::vector<const SceneWindow*> ptrs;
    for (const auto& w : buffer) ptrs.push_back(&w);
    std::shuffle(ptrs.begin(), ptrs.end(), rng);
    t.train(ptrs);
    buffer.clear();
  }
}

// An epoch in memory: every window, `order` shuffled again.
void trainInMemoryEpoch(const Split& train, std::vector<std::size_t>& order, std::mt19937_64& rng,
                        EpochTrainer& t) {
  std::shuffle(order.begin(), order.end(), rng);
  std::vector<const SceneWindow*> ptrs;
  for (std::size_t i : order) ptrs.push_back(&train.windows[i]);
  t.train(ptrs);
}

// Mean validation loss, a block at a time when the split is streamed.
double validationLoss(LearnedModel& model, const Split& val, const ModelConfig& cfg, int epoch) {
  if (!val.streamed()) return evaluateLoss(model, val.windows, cfg, 256, epoch);
  double total = 0;
  std::int64_t count = 0;
  for (std::int64_t b = 0; b < val.blocks(); ++b) {
    const std::vector<SceneWindow> block = val.block(b);
    const double loss = evaluateLoss(model, block, cfg, 256, epoch);
    total += loss * static_cast<double>(block.size());
    count += static_cast<std::int64_t>(block.size());
  }
  return count ? total / count : 0.0;
}

// What `<out>.state` holds besides the weights: the optimiser, both random
// generators, the shuffled orders and the early-stopping record, with the
// options that must not change between a run and its continuation.
struct RunState {
  RunState(const TrainOptions& o, const Splits& sp)
      : rng(o.seed),
        fingerprint({{"model", o.model},
                     {"seed", o.seed},
                     {"batch_size", o.batch_size},
                     {"lr", o.lr},
                     {"max_train_windows", o.max_train_windows},
                     {"memory_mb", o.memory_mb},
                     {"recalibrate_bn", o.recalibrate_bn},
                     {"filter_backward", o.filter_backward},
                     {"target", o.target},
                     {"augment", o.augment},
                     {"train_windows", sp.train.size},
                     {"val_windows", sp.val.size},
                     {"data_card_sha256", Sha256().update(sp.card).hex()}}) {}

  std::mt19937_64 rng;
  std::vector<std::size_t> order;
  std::vector<std::int64_t> block_order;
  nlohmann::json fingerprint;
  int epochs_done = 0;
  int loss_epoch_offset = 0;
  double best = 1e300;
  int since_best = 0;
  bool stopped = false;
  std::string best_weights;  // a torch archive of the best weights so far
  nlohmann::json history = nlohmann::json::array();
  double train_seconds = 0;
  std::int64_t trained = 0;
  nlohmann::json start = nlohmann::json::object();  // how the run began (--init)

  std::string save(torch::optim::Adam& opt) const {
    torch::serialize::OutputArchive a, optimiser;
    opt.save(optimiser);
    a.write("optimiser", optimiser);
    std::stringstream rng_text;
    rng_text << rng;
    a.write("rng", c10::IValue(rng_text.str()));
    a.write("torch_rng", at::detail::getDefaultCPUGenerator().get_state());
    std::vector<std::int64_t> o64(order.begin(), order.end());
    a.write("order", torch::tensor(o64, torch::kInt64));
    a.write("block_order", torch::tensor(block_order, torch::kInt64));
    a.write("best_weights", bytesTensor(best_weights));
    const nlohmann::json record = {{"fingerprint", fingerprint},   {"epochs_done", epochs_done},
                                   {"loss_epoch_offset", loss_epoch_offset},
                                   {"best", best},                 {"since_best", since_best},
                                   {"stopped", stopped},           {"history", history},
                                   {"train_seconds", train_seconds}, {"trained", trained},
                                   {"start", start}};
    a.write("record", c10::IValue(record.dump()));
    std::stringstream out;
    a.save_to(out);
    return out.str();
  }

  // InputError naming the file for a state that cannot be read, lacks a
  // field, or was trained with other options.
  void restore(const std::string& bytes, torch::optim::Adam& opt, const std::string& path) {
    try {
      restoreFrom(bytes, opt, path);
    } catch (const c10::Error& e) {
      throw InputError("--resume: training state in '" + path +
                       "' cannot be read: " + e.what_without_backtrace());
    } catch (const nlohmann::json::exception& e) {
      throw InputError("--resume: training state in '" + path + "' is incomplete: " + e.what());
    }
  }

  void restoreFrom(const std::string& bytes, torch::optim::Adam& opt, const std::string& path) {
    torch::serialize::InputArchive a, optimiser;
    std::stringstream in(bytes);
    a.load_from(in);
    c10::IValue v;
    a.read("record", v);
    const nlohmann::json record = nlohmann::json::parse(v.toStringRef());
    const nlohmann::json& recorded = record.at("fingerprint");
    for (const auto& [key, value] : fingerprint.items()) {
      // States written before --augment existed trained without it.
      const nlohmann::json was =
          key == "augment" && !recorded.contains(key) ? nlohmann::json("none") : recorded.at(key);
      if (was != value) {
        throw InputError("--resume: '" + path + "' was trained with " + key + " " + was.dump() +
                         "; this run has " + value.dump() + " (continue with the same options and data)");
      }
    }
    a.read("optimiser", optimiser);
    opt.load(optimiser);
    a.read("rng", v);
    std::stringstream rng_text(v.toStringRef());
    rng_text >> rng;
    // A fresh tensor per read: read() into a defined tensor keeps its dtype.
    torch::Tensor t;
    a.read("torch_rng", t);
    at::Generator generator = at::detail::getDefaultCPUGenerator();  // a handle to the default
    std::lock_guard<std::mutex> lock(generator.mutex());
    generator.set_state(t);
    t = torch::Tensor();
    a.read("order", t);
    order.assign(t.data_ptr<std::int64_t>(), t.data_ptr<std::int64_t>() + t.numel());
    t = torch::Tensor();
    a.read("block_order", t);
    block_order.assign(t.data_ptr<std::int64_t>(), t.data_ptr<std::int64_t>() + t.numel());
    t = torch::Tensor();
    a.read("best_weights", t);
    best_weights = tensorBytes(t);
    epochs_done = record.at("epochs_done");
    loss_epoch_offset = record.at("loss_epoch_offset");
    best = record.at("best");
    since_best = record.at("since_best");
    stopped = record.at("stopped");
    history = record.at("history");
    train_seconds = record.at("train_seconds");
    trained = record.at("trained");
    start = record.at("start");
  }
};

// What the checkpoint records of its training.
std::string trainInfo(const TrainOptions& o, const TrainReport& report,
                      const nlohmann::json& history, double best,
                      std::chrono::steady_clock::time_point t_start, const nlohmann::json& start) {
  return nlohmann::json(
             {{"seed", o.seed},
              {"start", start},
              {"epochs_run", report.epochs_run},
              {"batch_size", o.batch_size},
              {"lr", o.lr},
              {"threads", threads()},
              {"recalibrate_bn", o.recalibrate_bn},
              {"filter_backward", o.filter_backward},
              {"target", o.target},
              {"augment", o.augment},
              {"history", history},
              {"best_val_loss", best},
              {"train_windows", report.train_windows},
              {"wall_s",
               std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count()},
              {"software_version", kVersion}})
      .dump();
}

// The epochs from st.epochs_done up to o.epochs, or until early stopping,
// each ending by writing `<out>.state`.
void runEpochs(const TrainOptions& o, const Splits& sp, const Checkpoint& ck,
               torch::optim::Adam& opt, RunState& st, const std::vector<SceneWindow>& bn_sample) {
  LearnedModel& model = *ck.model;
  for (int epoch = st.epochs_done; epoch < o.epochs && !st.stopped; ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    const int loss_epoch = epoch + st.loss_epoch_offset;
    EpochTrainer t(o, model, opt, ck.config, epoch, loss_epoch, sp.train.size);
    if (sp.train.streamed()) {
      trainStreamedEpoch(sp.train, st.block_order, sp.budget_windows, st.rng, t);
    } else {
      trainInMemoryEpoch(sp.train, st.order, st.rng, t);
    }
    t.progress.finish();
    const double loss_sum = t.loss_sum;
    const std::int64_t seen = t.seen;
    st.train_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    st.trained += seen;
    if (o.recalibrate_bn) {
      recalibrateBatchNorm(model, sp.train.streamed() ? bn_sample : sp.train.windows, ck.config,
                           256, 4096);
    }
    const double val = validationLoss(model, sp.val, ck.config, loss_epoch);
    st.history.push_back(
        {{"epoch", epoch + 1}, {"train_loss", seen ? loss_sum / seen : 0.0}, {"val_loss", val}});
    std::fprintf(stderr, "%s epoch %d: train loss %.4f, val loss %.4f (%.0f windows/s)\n",
                 o.model.c_str(), epoch + 1, seen ? loss_sum / seen : 0.0, val,
                 st.trained / std::max(1e-9, st.train_seconds));
    st.epochs_done = epoch + 1;
    // CS-LSTM switches loss (MSE -> NLL): restart the early-stopping record.
    if (o.model == "cs-lstm" && loss_epoch == 2) st.best = 1e300;
    if (val < st.best) {
      st.best = val;
      st.since_best = 0;
      std::stringstream best_state;
      torch::serialize::OutputArchive a;
      model.save(a);
      a.save_to(best_state);
      st.best_weights = best_state.str();
    } else if (++st.since_best >= o.patience) {
      st.stopped = true;
    }
    // The state after every epoch: what --resume continues from.
    Checkpoint state = ck;
    state.train_state = st.save(opt);
    saveCheckpoint(o.out + ".state", state);
  }
}

namespace {
void requireOneOf(const char* field, const std::string& value,
                  const std::vector<std::string>& allowed) {
  if (std::find(allowed.begin(), allowed.end(), value) != allowed.end()) return;
  std::string list;
  for (const auto& v : allowed) list += (list.empty() ? "" : ", ") + v;
  throw InputError(std::string(field) + ": '" + value + "' (allowed: " + list + ")");
}
}  // namespace

TrainReport train(const TrainOptions& o) {
  requireOneOf("filter_backward", o.filter_backward, kFilterBackwards);
  requireOneOf("target", o.target, kTrainTargets);
  requireOneOf("augment", o.augment, kAugments);
  Splits sp = readSplits(o);
  const std::string& card = sp.card;
  TrainReport report;
  report.train_windows = sp.train.size;
  report.val_windows = sp.val.size;

  if (o.model == "cv-kf") {
    // Fitted in memory: on a streamed split, the spread subsample the budget holds.
    const std::vector<SceneWindow> fit_set =
        sp.train.streamed() ? spreadSample(sp.train, static_cast<std::size_t>(sp.budget_windows))
                            : std::vector<SceneWindow>{};
    const CvKfParams p = CvKalman::fit(pointers(sp.train.streamed() ? fit_set : sp.train.windows));
    saveCvKf(o.out, p, card);
    report.epochs_run = 1;
    return report;
  }

  setThreads(o.threads);
  torch::manual_seed(o.seed);
  Checkpoint ck = startCheckpoint(o, sp);
  ck.data_card = card;
  const std::string state_text = ck.train_state;
  ck.train_state.clear();
  LearnedModel& model = *ck.model;
  for (const auto& m : model.modules()) {
    if (auto* f = m->as<FilterLayerImpl>()) f->options.fused_training(o.filter_backward == "fused");
  }
  torch::optim::Adam opt(model.parameters(), torch::optim::AdamOptions(o.lr).betas({0.9, 0.99}));

  RunState st(o, sp);
  // In memory: one order of every window, shuffled again each epoch.
  // Streamed: an order of the blocks, and a fixed sample for batch norm.
  st.order.resize(sp.train.windows.size());
  std::iota(st.order.begin(), st.order.end(), 0);
  st.block_order.resize(static_cast<std::size_t>(sp.train.blocks()));
  std::iota(st.block_order.begin(), st.block_order.end(), 0);
  if (!o.resume.empty()) {
    st.restore(state_text, opt, o.resume);
  } else if (!o.init.empty()) {
    // CS-LSTM's loss schedule (MSE, then NLL) goes on where its run left it.
    const auto info = nlohmann::json::parse(ck.train_info.empty() ? "{}" : ck.train_info);
    const int before = info.contains("start") ? info["start"].value("loss_epoch_offset", 0) : 0;
    st.loss_epoch_offset = before + info.value("epochs_run", 0);
    st.start = {{"init", o.init},
                {"init_checksum", ck.checksum},
                {"init_epochs_run", info.value("epochs_run", 0)},
                {"init_seed", info.value("seed", nlohmann::json())}};
  }
  const std::vector<SceneWindow> bn_sample = sp.train.streamed() && o.recalibrate_bn
                                                 ? spreadSample(sp.train, 4096)
                                                 : std::vector<SceneWindow>{};
  const auto t_start = std::chrono::steady_clock::now();
  if (st.stopped || st.epochs_done >= o.epochs) {
    std::fprintf(stderr, "%s: the run in '%s' ended at epoch %d (%s); nothing to train\n",
                 o.model.c_str(), o.resume.c_str(), st.epochs_done,
                 st.stopped ? "early stopping" : "its last epoch");
  }
  if (!o.init.empty()) {
    // A fine-tune's early stopping starts from the initial weights: a run
    // that never beats them on validation gives them back (epoch 0).
    if (o.recalibrate_bn) {
      recalibrateBatchNorm(model, sp.train.streamed() ? bn_sample : sp.train.windows, ck.config,
                           256, 4096);
    }
    st.best = validationLoss(model, sp.val, ck.config, st.loss_epoch_offset);
    st.history.push_back({{"epoch", 0}, {"val_loss", st.best}});
    std::fprintf(stderr, "%s epoch 0 (--init): val loss %.4f\n", o.model.c_str(), st.best);
    std::stringstream initial;
    torch::serialize::OutputArchive a;
    model.save(a);
    a.save_to(initial);
    st.best_weights = initial.str();
  }
  runEpochs(o, sp, ck, opt, st, bn_sample);
  report.epochs_run = st.epochs_done;
  const double best = st.best;
  const nlohmann::json& history = st.history;
  if (!st.best_weights.empty()) {
    torch::serialize::InputArchive a;
    std::stringstream best_state(st.best_weights);
    a.load_from(best_state);
    model.load(a);
  }
  report.best_val_loss = best;
  report.windows_per_s = st.trained / std::max(1e-9, st.train_seconds);
  nlohmann::json start = st.start;
  start["loss_epoch_offset"] = st.loss_epoch_offset;
  if (!o.resume.empty()) start["resumed_from"] = o.resume;
  ck.train_info = trainInfo(o, report, history, best, t_start, start);
  saveCheckpoint(o.out, ck);
  return report;
}

}  // namespace iaknn::predictor
