#pragma once
#include <string>
#include <vector>

namespace iaknn::predictor {

// Everything needed to rebuild a learned model from a checkpoint. Stored as
// JSON inside the checkpoint.
struct ModelConfig {
  std::string model;  // iaknn | iaknn-nofl | v-lstm | s-lstm | cs-lstm
  int history = 20, horizon = 50, agents = 6, features = 18;
  double dt_s = 0.1;
  int feature_layout_version = 1;
  // Feature normalisation (per feature, over observed agent-frames of the
  // training split).
  std::vector<float> feature_mean, feature_std;
  // Sizes (IaKNN defaults from IAKNN.md; baselines from their papers).
  int conv_channels = 32;
  int mixer_size = 64;
  int encoder_hidden = 32;
  int decoder_hidden = 32;
  int noise_hidden = 32;  // LSTM_Q, LSTM_R
  double dropout = 0.5;
  double nll_weight = 0.0;  // optional Gaussian NLL term (IaKNN)
  // IaKNN filter control U: "measured" (the paper: measured acceleration at
  // t-1 held over the horizon) or "none" (U = 0: a constant-velocity prior).
  std::string control = "measured";
  // Interaction layer also estimates the error of the measured state it
  // starts from: "none" (the paper: integrate from the measured p_t, v_t) or
  // "learned" (a linear head on the encoder state adds δp, δv per agent).
  std::string state_correction = "none";
  // Extra weight on the last filter step's loss (the step that predicts).
  double last_step_weight = 0.0;
  // IaKNN LSTM_R input: "trajectory" (the paper: R_t = LSTM_R(T_{t0:t})) or
  // "innovation" (also T_t − S⁻_t and the measured track's residuals, which
  // carry the observation noise; FilterLayerOptions::r_innovation).
  std::string noise_input = "trajectory";
  // IaKNN(-NoFL): decode and filter only the last K history frames (0: all
  // of them, the paper). The encoder still reads every frame; K < history
  // cuts the decoders and filter steps, which are most of the cost.
  int filter_steps = 0;
};

std::string toJson(const ModelConfig& c);
// Every rule a configuration obeys, in one place (InputError naming the
// field and the allowed values); modelConfigFromJson and train call it.
void validate(const ModelConfig& c);
// The name a checkpoint's model goes by in tables and logs: the model, with
// "-kK" for IaKNN(-NoFL) on K < history filter steps ("iaknn-k5"), so it can
// sit beside the full model in one evaluation.
std::string learnedModelName(const ModelConfig& c);
ModelConfig modelConfigFromJson(const std::string& json);  // InputError on bad JSON

}  // namespace iaknn::predictor
