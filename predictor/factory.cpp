// makePredictor: baseline names or checkpoints, behind one interface.
#include <cctype>
#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include "core/build_config.h"
#include "core/error.h"
#include "predictor/baselines.h"
#include "predictor/checkpoint.h"
#include "predictor/models.h"
#include "predictor/predictor.h"

namespace iaknn::predictor {
namespace {

// A learned model from a checkpoint, run in eval mode without gradients.
class LearnedPredictor : public Predictor {
 public:
  LearnedPredictor(Checkpoint c, std::string name) : c_(std::move(c)), name_(std::move(name)) {}
  std::string name() const override { return name_; }
  // Windows go through the model kSliceWindows at a time: a forward pass's
  // working memory grows with its batch, and past a few hundred windows its
  // speed per window falls (model_bench: 0.85x at 2,400). evaluate's
  // batches (256) are one slice, so its outputs do not change.
  static constexpr std::size_t kSliceWindows = 256;

  Predictions predict(const std::vector<const SceneWindow*>& batch) override {
    Predictions p;
    p.batch = static_cast<int>(batch.size());
    p.horizon = c_.config.horizon;
    p.agents = c_.config.agents;
    if (batch.empty()) return p;
    torch::NoGradGuard no_grad;
    c_.model->eval();
    for (std::size_t i = 0; i < batch.size(); i += kSliceWindows) {
      const std::vector<const SceneWindow*> slice(
          batch.begin() + static_cast<std::ptrdiff_t>(i),
          batch.begin() + static_cast<std::ptrdiff_t>(std::min(batch.size(), i + kSliceWindows)));
      const ModelOutput o = c_.model->predict(toTensors(slice, c_.config));
      const torch::Tensor mean = o.mean.contiguous();
      p.mean.insert(p.mean.end(), mean.data_ptr<float>(), mean.data_ptr<float>() + mean.numel());
      if (o.cov.defined()) {
        const torch::Tensor cov = o.cov.contiguous();
        p.cov.insert(p.cov.end(), cov.data_ptr<float>(), cov.data_ptr<float>() + cov.numel());
      }
    }
    return p;
  }
  // A fresh model of the same configuration with this one's parameters and
  // buffers copied in: equal outputs, no state shared.
  std::unique_ptr<Predictor> clone() const override {
    Checkpoint c = c_;
    c.model = makeLearnedModel(c_.config);
    {
      torch::NoGradGuard no_grad;
      auto params = c.model->named_parameters();
      for (const auto& p : c_.model->named_parameters()) params[p.key()].copy_(p.value());
      auto buffers = c.model->named_buffers();
      for (const auto& b : c_.model->named_buffers()) buffers[b.key()].copy_(b.value());
    }
    c.model->eval();
    return std::make_unique<LearnedPredictor>(std::move(c), name_);
  }

 private:
  Checkpoint c_;
  std::string name_;
};

}  // namespace

const std::vector<std::string>& baselineNames() {
  static const std::vector<std::string> k = {"cv", "cv-ls", "cv-kf"};
  return k;
}

const std::vector<std::string>& learnedModelNames() {
  static const std::vector<std::string> k = {"iaknn", "iaknn-nofl", "v-lstm", "s-lstm", "cs-lstm"};
  return k;
}

namespace {

// A learned model's name means the shipped checkpoint (models/NAME.pt;
// IAKNN_MODEL_DIR overrides the directory); anything else is a path.
std::filesystem::path learnedPath(const std::string& spec) {
  std::filesystem::path p(spec);
  const auto& learned = learnedModelNames();
  if (!std::filesystem::exists(p) &&
      std::find(learned.begin(), learned.end(), spec) != learned.end()) {
    const char* dir = std::getenv("IAKNN_MODEL_DIR");
    p = std::filesystem::path(dir && *dir ? dir : std::string(kSourceDir) + "/models") /
        (spec + ".pt");
    if (!std::filesystem::exists(p)) {
      throw InputError(
          "--model: '" + spec + "' names a shipped model, but " + p.string() +
          " does not exist (train it with scripts/train-models.sh, or give a checkpoint path)");
    }
  }
  return p;
}

}  // namespace

struct MeasurementNoiseProbe::Impl {
  Checkpoint c;
  IaknnModel* iaknn = nullptr;
};

MeasurementNoiseProbe::MeasurementNoiseProbe(const std::string& model)
    : impl_(std::make_unique<Impl>()) {
  const std::filesystem::path p = learnedPath(model);
  if (!std::filesystem::exists(p)) throw InputError("--model: '" + model + "': no such checkpoint");
  impl_->c = loadCheckpoint(p.string());
  impl_->iaknn = dynamic_cast<IaknnModel*>(impl_->c.model.get());
  if (!impl_->iaknn || impl_->c.config.model != "iaknn") {
    throw InputError(
        "--model: '" + model + "' is a " + impl_->c.config.model +
        " checkpoint; the learned measurement noise exists only in IaKNN's filter layer");
  }
  impl_->c.model->eval();
}

MeasurementNoiseProbe::~MeasurementNoiseProbe() = default;

int MeasurementNoiseProbe::agents() const { return impl_->c.config.agents; }
int MeasurementNoiseProbe::horizon() const { return impl_->c.config.horizon; }

std::vector<float> MeasurementNoiseProbe::positionR(const std::vector<const SceneWindow*>& batch) {
  if (batch.empty()) return {};
  torch::NoGradGuard no_grad;
  const BatchTensors t = toTensors(batch, impl_->c.config);
  const torch::Tensor r = impl_->iaknn->measurementNoise(t).contiguous();
  return {r.data_ptr<float>(), r.data_ptr<float>() + r.numel()};
}

namespace {

// A model under a name of the user's choosing.
class NamedPredictor : public Predictor {
 public:
  NamedPredictor(std::string name, std::unique_ptr<Predictor> inner)
      : name_(std::move(name)), inner_(std::move(inner)) {}
  std::string name() const override { return name_; }
  Predictions predict(const std::vector<const SceneWindow*>& batch) override {
    return inner_->predict(batch);
  }
  std::unique_ptr<Predictor> clone() const override {
    auto copy = inner_->clone();
    return copy ? std::make_unique<NamedPredictor>(name_, std::move(copy)) : nullptr;
  }

 private:
  std::string name_;
  std::unique_ptr<Predictor> inner_;
};

}  // namespace

std::string checkpointPath(const std::string& name_or_path) {
  return learnedPath(name_or_path).string();
}

std::pair<std::string, std::string> splitModelName(const std::string& spec) {
  const auto eq = spec.find('=');
  if (eq == std::string::npos || eq == 0 || std::filesystem::exists(spec)) return {"", spec};
  const std::string name = spec.substr(0, eq);
  for (char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) {
      return {"", spec};  // a path with '=' in it, not a name
    }
  }
  return {name, spec.substr(eq + 1)};
}

std::unique_ptr<Predictor> makePredictor(const std::string& spec) {
  if (const auto [name, inner] = splitModelName(spec); !name.empty()) {
    if (inner.empty()) throw InputError("--model: '" + spec + "' names no model after '='");
    return std::make_unique<NamedPredictor>(name, makePredictor(inner));
  }
  if (spec == "cv") return std::make_unique<ConstantVelocity>();
  if (spec == "cv-ls") return std::make_unique<LeastSquaresCv>();
  if (spec == "cv-kf") return std::make_unique<CvKalman>();
  if (isTorchScriptPath(spec)) return loadTorchScriptPredictor(spec);
  const std::filesystem::path p = learnedPath(spec);
  if (std::filesystem::exists(p)) {
    if (p.extension() == ".json") return std::make_unique<CvKalman>(loadCvKf(p.string()));
    Checkpoint c = loadCheckpoint(p.string());
    const std::string name = learnedModelName(c.config);
    return std::make_unique<LearnedPredictor>(std::move(c), name);
  }
  throw InputError(
      "--model: '" + spec +
      "' is neither a baseline (cv, cv-ls, cv-kf), a shipped model (iaknn, iaknn-nofl, v-lstm, "
      "s-lstm, cs-lstm) nor an existing checkpoint file (.pt, or .json for cv-kf, or a TorchScript "
      ".ts)");
}

}  // namespace iaknn::predictor
