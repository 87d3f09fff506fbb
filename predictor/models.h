#pragma once
// Learned models (torch). Included only by predictor/*.cpp.
#include <torch/torch.h>

#include <memory>
#include <vector>

#include "core/scene_window.h"
#include "predictor/layers.h"
#include "predictor/model_config.h"

namespace iaknn::predictor {

// A batch of windows as tensors (float32).
struct BatchTensors {
  torch::Tensor x_raw;       // [B, H, N, F] scene-frame features
  torch::Tensor x_norm;      // [B, H, N, F] normalised
  torch::Tensor in_mask;     // [B, H, N]
  torch::Tensor hist_truth;  // [B, H, N, 2]
  torch::Tensor targets;     // [B, L, N, 2]
  torch::Tensor t_mask;      // [B, L, N]
};
BatchTensors toTensors(const std::vector<const SceneWindow*>& batch, const ModelConfig& cfg);

struct ModelOutput {
  torch::Tensor mean;  // [B, L, N, 2]
  torch::Tensor cov;   // [B, L, N, 3] (σxx, σxy, σyy) or undefined
};

// What the trainer and the predictor need of any learned model.
class LearnedModel : public torch::nn::Module {
 public:
  virtual ModelOutput predict(const BatchTensors& b) = 0;
  virtual torch::Tensor loss(const BatchTensors& b, int epoch) = 0;
};

// IaKNN (use_filter) and IaKNN-NoFL (!use_filter).
class IaknnModel : public LearnedModel {
 public:
  IaknnModel(const ModelConfig& cfg, bool use_filter);
  ModelOutput predict(const BatchTensors& b) override;
  torch::Tensor loss(const BatchTensors& b, int epoch) override;

  // K filter steps: the last ModelConfig::filter_steps history frames, or all H.
  struct Run {
    torch::Tensor traj_p;      // T: [B, K, L, N, 2] interaction-aware positions per filter step
    torch::Tensor filt_p;      // Ŝ: [B, K, L, N, 2] (filter only)
    torch::Tensor filt_var;    // [B, K, L, N, 2] position variance per axis (filter only)
    torch::Tensor r_pos_last;  // FilterOutput::r_pos_last (record_noise only)
  };
  // last_only: the filter's last step alone (filt_p, filt_var with K = 1),
  // as predict needs; T keeps every step.
  Run run(const BatchTensors& b, bool last_only = false);
  // With the filter layer: the learned R at the last filter step
  // (FilterOutput::r_pos_last) [B, N, L], m²; undefined without it.
  torch::Tensor measurementNoise(const BatchTensors& b);

 private:
  // x [B, H, ...] -> its last K frames along dim 1 (the filter steps).
  torch::Tensor lastFilterFrames(const torch::Tensor& x) const;
  ModelConfig cfg_;
  bool use_filter_;
  InteractionLayer interaction_{nullptr};
  MotionLayer motion_{nullptr};
  FilterLayer filter_{nullptr};
};

// V-LSTM: per-agent sequence-to-sequence LSTM, no interaction.
// S-LSTM: per-agent LSTMs with social pooling of neighbours' hidden states on
// a grid at every step. CS-LSTM: per-agent LSTM encoders, convolutional social
// pooling on a 13x3 grid, LSTM decoder 128 with a bivariate Gaussian output.
std::shared_ptr<LearnedModel> makeLearnedModel(const ModelConfig& cfg);

}  // namespace iaknn::predictor
