#pragma once
#include <memory>
#include <string>
#include <vector>

#include "core/scene_window.h"

namespace iaknn::predictor {

// Predicted future of every agent of a batch of windows, in each window's
// scene frame. mean: [B][L][N][2] metres. cov: [B][L][N][3] = (σxx, σxy, σyy)
// in m², present where the model has a covariance.
struct Predictions {
  int batch = 0, horizon = 0, agents = 0;
  std::vector<float> mean;
  std::vector<float> cov;
  bool has_cov() const { return !cov.empty(); }
  float meanAt(int b, int k, int n, int axis) const {
    return mean[((static_cast<std::size_t>(b) * horizon + k) * agents + n) * 2 + axis];
  }
  float covAt(int b, int k, int n, int c) const {
    return cov[((static_cast<std::size_t>(b) * horizon + k) * agents + n) * 3 + c];
  }
};

// Every model, learned or not, behind one interface. Torch stays inside
// predictor/*.cpp.
class Predictor {
 public:
  virtual ~Predictor() = default;
  virtual std::string name() const = 0;
  // All windows must share one shape. Forward pass only (eval mode).
  virtual Predictions predict(const std::vector<const SceneWindow*>& batch) = 0;
  // An independent copy with the same weights, for predicting on another
  // thread at the same time (predict is not safe to call concurrently on
  // one object); nullptr where a model cannot be copied.
  virtual std::unique_ptr<Predictor> clone() const { return nullptr; }
};

// A baseline name that needs no weights (cv, cv-ls, cv-kf), a checkpoint
// path (.pt written by `iaknn train`) or a TorchScript module (.ts).
// InputError otherwise, listing names.
// NAME=SPEC gives the model NAME in tables and reports (a fine-tuned IaKNN
// beside the shipped one: ft=runs/ft/iaknn.pt), unless SPEC itself is an
// existing file whose path holds '='.
std::unique_ptr<Predictor> makePredictor(const std::string& name_or_checkpoint);
// The checkpoint file a learned model's argument means: a shipped name
// (iaknn, cs-lstm, ...) is models/NAME.pt (IAKNN_MODEL_DIR overrides the
// folder); anything else is a path, returned as given.
std::string checkpointPath(const std::string& name_or_path);
// {NAME, SPEC} of a NAME=SPEC model argument; {"", spec} for any other.
std::pair<std::string, std::string> splitModelName(const std::string& spec);

// A user's TorchScript module (.ts / .torchscript, torch.jit.save output),
// docs/torchscript.md: forward(inputs [B,H,N,F] float32, input_mask [B,H,N]
// uint8) returns {"mean": [B,L,N,2], "cov": [B,L,N,3]?} (or a tuple, or the
// mean alone). Loading checks the contract on a dummy batch of `spec`'s
// shape (or the shape the module declares) and throws InputError naming
// what is wrong; every batch's outputs are checked again.
bool isTorchScriptPath(const std::string& spec);
std::unique_ptr<Predictor> loadTorchScriptPredictor(const std::string& path,
                                                    const WindowSpec& spec = {});

// Loads a checkpoint (.pt) and checks its content checksum; InputError
// naming the file and what failed otherwise. Returns "sha256:<hex>". With
// upgrade, a checkpoint written before checksums existed is re-saved
// (atomically) with one; *upgraded says whether that happened.
// A .json path is a CV-KF parameter file, checked the same way.
std::string verifyCheckpoint(const std::string& path, bool upgrade, bool* upgraded = nullptr);

// IaKNN's filter layer seen from outside: the measurement noise R that
// LSTM_R learned to expect, at the last filter step of each window, per
// agent and future index: R's position variance summed over the two axes,
// m² [B][N][L] (padding slots included; mask them). Larger means
// the filter trusts the interaction layer's trajectory T less. InputError
// unless the model is an IaKNN checkpoint with its filter layer.
class MeasurementNoiseProbe {
 public:
  explicit MeasurementNoiseProbe(const std::string& model);  // shipped name or .pt
  ~MeasurementNoiseProbe();
  std::vector<float> positionR(const std::vector<const SceneWindow*>& batch);
  int agents() const;
  int horizon() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

const std::vector<std::string>& baselineNames();
const std::vector<std::string>& learnedModelNames();  // iaknn, iaknn-nofl, v-lstm, s-lstm, cs-lstm

}  // namespace iaknn::predictor
