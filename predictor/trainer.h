#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace iaknn {
struct SceneWindow;
}

namespace iaknn::predictor {

class LearnedModel;
struct ModelConfig;

struct TrainOptions {
  std::string model;     // iaknn | iaknn-nofl | v-lstm | s-lstm | cs-lstm | cv-kf
  std::string data_dir;  // holds train.h5, val.h5 (and dataset.json)
  std::string out;       // checkpoint path
  int epochs = 10;
  std::uint64_t seed = 1;
  // Fine-tuning: start from this checkpoint's weights, configuration and
  // normalisation, with a new optimiser at `lr` and `epochs` epochs of its
  // own (the architecture options below are the checkpoint's, not these).
  std::string init;
  // Continuing: the training state `<out>.state` that every epoch of a run
  // leaves (weights, optimiser moments, shuffling and dropout generators,
  // early-stopping record), so that an interrupted run, or a finished one
  // given more epochs, goes on exactly as one uninterrupted run would.
  std::string resume;
  int batch_size = 128;
  int patience = 3;  // early stopping: epochs without val improvement
  int threads = 0;   // 0 = all cores; 1 for bit-reproducible runs
  double lr = 1e-3;
  std::int64_t max_train_windows = 0;  // 0 = all
  // Windows held in memory at most, in MiB of their decoded size. A split
  // that fits is read whole and its windows shuffled globally every epoch
  // (the shipped models' training); a larger one is streamed: each epoch
  // visits its 4,096-window blocks in a shuffled order, as many at a time as
  // fit, shuffling the windows of those. Validation streams the same way.
  std::int64_t memory_mb = 4096;
  double nll_weight = 0.0;
  std::string control = "measured";  // IaKNN filter control: measured | none
  // IaKNN / IaKNN-NoFL architecture and loss (ModelConfig documents them).
  std::string state_correction = "none";
  std::string noise_input = "trajectory";  // IaKNN LSTM_R input (ModelConfig::noise_input)
  double last_step_weight = 0.0;
  int filter_steps = 0;  // ModelConfig::filter_steps (0 = every history frame)
  int hidden = 32;       // encoder and decoder LSTM
  double dropout = 0.5;
  // Re-estimate batch-norm statistics with dropout off before every
  // validation (see trainer.cpp); off: the running averages from training.
  bool recalibrate_bn = true;
  // IaKNN's filter step in training: "fused" (one kernel each way, with a
  // hand-written backward, 1.3x faster per step; the shipped weights) or
  // "reference" (autograd through the tensor algebra, the check on it). The
  // two agree to float rounding, not to the bit. Allowed: kFilterBackwards.
  std::string filter_backward = "fused";
  // What the loss compares predictions with: "truth" (the simulated ground
  // truth) or "observed" (the future as the sensor reported it, and the
  // observed history for IaKNN's filter steps: what a real file's targets
  // are). Allowed: kTrainTargets. Real windows hold one and the same.
  std::string target = "truth";
  // Training-window augmentation: "none", or "mirror" (each window of an
  // epoch reflected laterally, x -> -x, with probability 1/2, drawn from
  // the seed, the epoch and its place in the epoch: a resumed run draws
  // the same). Validation windows are never changed. Allowed: kAugments.
  std::string augment = "none";
};
inline const std::vector<std::string> kAugments = {"none", "mirror"};
inline const std::vector<std::string> kFilterBackwards = {"fused", "reference"};
inline const std::vector<std::string> kTrainTargets = {"truth", "observed"};

struct TrainReport {
  int epochs_run = 0;
  double best_val_loss = 0.0;
  double windows_per_s = 0.0;
  std::int64_t train_windows = 0, val_windows = 0;
};

// Adam β = (0.9, 0.99), lr 1e-3, gradient-norm clip 5 (the paper's);
// validation every epoch, early stopping, best weights kept.
TrainReport train(const TrainOptions& options);

// Re-estimates every batch-norm layer's statistics with dropout off, as the
// exact average over up to max_windows windows spread over data; leaves the
// model in eval mode. train() does this before every validation.
void recalibrateBatchNorm(LearnedModel& model, const std::vector<SceneWindow>& data,
                          const ModelConfig& cfg, int batch, std::size_t max_windows);

}  // namespace iaknn::predictor
