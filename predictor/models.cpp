#include "predictor/models.h"

#include <cmath>

#include "core/error.h"

namespace iaknn::predictor {

using torch::Tensor;
namespace F = torch::nn::functional;
using torch::indexing::Slice;

BatchTensors toTensors(const std::vector<const SceneWindow*>& batch, const ModelConfig& cfg) {
  const int64_t B = static_cast<int64_t>(batch.size()), H = cfg.history, L = cfg.horizon,
                N = cfg.agents, Fe = cfg.features;
  std::vector<float> x(B * H * N * Fe), m(B * H * N), ht(B * H * N * 2), t(B * L * N * 2),
      tm(B * L * N);
  for (int64_t b = 0; b < B; ++b) {
    const SceneWindow& w = *batch[b];
    if (w.history != H || w.horizon != L || w.agents != N || w.features != Fe) {
      throw InputError("window shape (history " + std::to_string(w.history) + ", horizon " +
                       std::to_string(w.horizon) + ", agents " + std::to_string(w.agents) +
                       ") does not match the model's (" + std::to_string(H) + ", " +
                       std::to_string(L) + ", " + std::to_string(N) + ")");
    }
    std::copy(w.inputs.begin(), w.inputs.end(), x.begin() + b * H * N * Fe);
    std::copy(w.input_mask.begin(), w.input_mask.end(), m.begin() + b * H * N);
    std::copy(w.history_truth.begin(), w.history_truth.end(), ht.begin() + b * H * N * 2);
    std::copy(w.targets.begin(), w.targets.end(), t.begin() + b * L * N * 2);
    std::copy(w.target_mask.begin(), w.target_mask.end(), tm.begin() + b * L * N);
  }
  BatchTensors out;
  out.x_raw = torch::from_blob(x.data(), {B, H, N, Fe}).clone();
  out.in_mask = torch::from_blob(m.data(), {B, H, N}).clone();
  out.hist_truth = torch::from_blob(ht.data(), {B, H, N, 2}).clone();
  out.targets = torch::from_blob(t.data(), {B, L, N, 2}).clone();
  out.t_mask = torch::from_blob(tm.data(), {B, L, N}).clone();
  const Tensor mean = torch::tensor(cfg.feature_mean).reshape({1, 1, 1, Fe});
  const Tensor stdv = torch::tensor(cfg.feature_std).reshape({1, 1, 1, Fe});
  out.x_norm = (out.x_raw - mean) / stdv * out.in_mask.unsqueeze(-1);
  return out;
}

namespace {

// Masked mean squared displacement.
Tensor maskedMse(const Tensor& pred, const Tensor& gt, const Tensor& mask) {
  const Tensor d2 = (pred - gt).pow(2).sum(-1);
  return (d2 * mask).sum() / mask.sum().clamp_min(1.0);
}

// Masked Gaussian NLL of independent per-axis variances var (same shape as pred).
Tensor maskedNll(const Tensor& pred, const Tensor& var, const Tensor& gt, const Tensor& mask) {
  const Tensor nll = 0.5 * (torch::log(2 * M_PI * var) + (pred - gt).pow(2) / var).sum(-1);
  return (nll * mask).sum() / mask.sum().clamp_min(1.0);
}

// Last observed position of every agent: [B, N, 2].
Tensor lastObservedPosition(const BatchTensors& b) {
  const auto H = b.x_raw.size(1);
  Tensor pos = torch::zeros({b.x_raw.size(0), b.x_raw.size(2), 2});
  for (int64_t h = 0; h < H; ++h) {
    const Tensor m = b.in_mask.select(1, h).unsqueeze(-1) > 0.5;
    pos = torch::where(m, b.x_raw.select(1, h).narrow(-1, kPx, 2), pos);
  }
  return pos;
}

// Ground truth aligned with the filter steps, history frames first..H-1:
// frame h+1..h+L for step h.
std::pair<Tensor, Tensor> stepTargets(const BatchTensors& b, int64_t first) {
  const auto H = b.x_raw.size(1), L = b.targets.size(1);
  const Tensor g = torch::cat({b.hist_truth, b.targets}, 1);
  const Tensor gm = torch::cat({b.in_mask, b.t_mask}, 1);
  std::vector<Tensor> gs, ms;
  for (int64_t h = first; h < H; ++h) {
    gs.push_back(g.narrow(1, h + 1, L));
    ms.push_back(gm.narrow(1, h + 1, L));
  }
  return {torch::stack(gs, 1),
          torch::stack(ms, 1)};  // [B, H - first, L, N, 2], [B, H - first, L, N]
}

}  // namespace

// ------------------------------------------------------------------ IaKNN
IaknnModel::IaknnModel(const ModelConfig& cfg, bool use_filter)
    : cfg_(cfg), use_filter_(use_filter) {
  InteractionLayerOptions io(cfg.agents, cfg.features, cfg.horizon);
  io.conv_channels(cfg.conv_channels)
      .mixer_size(cfg.mixer_size)
      .encoder_hidden(cfg.encoder_hidden)
      .decoder_hidden(cfg.decoder_hidden)
      .dropout(cfg.dropout)
      .state_correction(cfg.state_correction == "learned")
      .decode_steps(cfg.filter_steps);
  interaction_ = register_module("interaction", InteractionLayer(io));
  motion_ = register_module("motion", MotionLayer(MotionLayerOptions(cfg.dt_s)));
  if (use_filter_) {
    filter_ =
        register_module("filter", FilterLayer(FilterLayerOptions(cfg.agents, cfg.horizon, cfg.dt_s)
                                                  .noise_hidden(cfg.noise_hidden)
                                                  .use_control(cfg.control == "measured")
                                                  .r_innovation(cfg.noise_input == "innovation")));
  }
  initIaknnWeights(*this);
  // The correction head starts at zero: training begins from the paper's
  // model (integrate from the measured state).
  for (auto& p : named_parameters()) {
    if (p.key().find("interaction.correction.") == 0) {
      torch::NoGradGuard g;
      p.value().zero_();
    }
  }
}

IaknnModel::Run IaknnModel::run(const BatchTensors& b, bool last_only) {
  const InteractionOutput io = interaction_(b.x_norm, b.in_mask);  // A^S: [B, K, L, N, 2]
  // The measured states of the K filter steps: the last K history frames.
  const Tensor x_k = lastFilterFrames(b.x_raw);
  const Tensor p_meas = x_k.narrow(-1, kPx, 2);  // [B, K, N, 2]
  const Tensor v_meas = x_k.narrow(-1, kVx, 2);
  const Tensor a_meas = x_k.narrow(-1, kAx, 2);
  const Tensor p_start = io.dp.defined() ? p_meas + io.dp : p_meas;
  const Tensor v_start = io.dv.defined() ? v_meas + io.dv : v_meas;
  auto [tp, tv] = motion_(p_start, v_start, io.acc);  // T: [B, K, L, N, 2]
  Run r;
  r.traj_p = tp;
  if (!use_filter_) return r;
  const FilterOutput f = filter_(tp, tv, p_meas, v_meas, a_meas, last_only);
  r.filt_p = f.p;
  r.filt_var = f.var;
  r.r_pos_last = f.r_pos_last;
  return r;
}

torch::Tensor IaknnModel::lastFilterFrames(const Tensor& x) const {
  const int64_t H = x.size(1);
  const int64_t K = filterStepCount(cfg_.filter_steps, H);
  return K == H ? x : x.narrow(1, H - K, K);
}

torch::Tensor IaknnModel::measurementNoise(const BatchTensors& b) {
  if (!use_filter_) return {};
  filter_->options.record_noise(true);
  const Run r = run(b);
  filter_->options.record_noise(false);
  return r.r_pos_last;
}

ModelOutput IaknnModel::predict(const BatchTensors& b) {
  const Run r = run(b, /*last_only=*/true);
  ModelOutput o;
  if (!use_filter_) {
    o.mean = r.traj_p.select(1, r.traj_p.size(1) - 1);
    return o;
  }
  const auto H = r.filt_p.size(1);
  o.mean = r.filt_p.select(1, H - 1);
  const Tensor var = r.filt_var.select(1, H - 1);
  o.cov = torch::stack({var.select(-1, 0), torch::zeros_like(var.select(-1, 0)), var.select(-1, 1)},
                       -1);
  return o;
}

Tensor IaknnModel::loss(const BatchTensors& b, int) {
  const Run r = run(b);
  const int64_t H_all = b.x_raw.size(1);
  auto [g, m] = stepTargets(b, H_all - filterStepCount(cfg_.filter_steps, H_all));
  const int64_t H = g.size(1);
  const double w_last = cfg_.last_step_weight;
  const Tensor p = use_filter_ ? r.filt_p : r.traj_p;
  auto last = [&](const Tensor& t) { return t.select(1, H - 1); };
  // Mean over all filter steps, plus optionally the last step again.
  Tensor loss = maskedMse(p, g, m);
  if (w_last > 0) loss = loss + w_last * maskedMse(last(p), last(g), last(m));
  if (use_filter_ && cfg_.nll_weight > 0) {
    const Tensor var = r.filt_var.clamp_min(1e-4);
    Tensor nll = maskedNll(p, var, g, m);
    if (w_last > 0) nll = nll + w_last * maskedNll(last(p), last(var), last(g), last(m));
    loss = loss + cfg_.nll_weight * nll;
  }
  return loss;
}

// ------------------------------------------------------------------ V-LSTM
namespace {

// Deterministic models that output positions only: predict and loss follow
// from positions().
class PointModel : public LearnedModel {
 public:
  ModelOutput predict(const BatchTensors& b) override {
    ModelOutput o;
    o.mean = positions(b);
    return o;
  }
  Tensor loss(const BatchTensors& b, int) override {
    return maskedMse(positions(b), b.targets, b.t_mask);
  }

 protected:
  virtual Tensor positions(const BatchTensors& b) = 0;
};

// Decoder shared by V-LSTM and S-LSTM: unrolled L steps from the encoder
// state (h, c) [B*N, hidden] with h as context; per-step displacements are
// summed onto each agent's last observed position. Returns [B, L, N, 2].
Tensor decodeDisplacements(torch::nn::LSTM& decoder, torch::nn::Linear& head, const Tensor& h,
                           const Tensor& c, const BatchTensors& b, int64_t horizon) {
  const auto B = b.x_norm.size(0), N = b.x_norm.size(2);
  const Tensor dec = decodeRepeated(decoder, h, h, c, horizon);
  const Tensor disp = torch::cumsum(head(dec), 1).reshape({B, N, horizon, 2});
  return lastObservedPosition(b).unsqueeze(2).add(disp).permute({0, 2, 1, 3});
}

class VLstm : public PointModel {
 public:
  explicit VLstm(const ModelConfig& cfg) : cfg_(cfg) {
    embed_ = register_module("embed", torch::nn::Linear(7, 32));
    encoder_ = register_module("encoder",
                               torch::nn::LSTM(torch::nn::LSTMOptions(32, 64).batch_first(true)));
    decoder_ = register_module("decoder",
                               torch::nn::LSTM(torch::nn::LSTMOptions(64, 64).batch_first(true)));
    head_ = register_module("head", torch::nn::Linear(64, 2));
  }

 protected:
  Tensor positions(const BatchTensors& b) override {
    const auto B = b.x_norm.size(0), H = b.x_norm.size(1), N = b.x_norm.size(2);
    // Each agent is its own sequence: [B*N, H, 7] (p, v, a, mask).
    Tensor x =
        torch::cat({b.x_norm.narrow(-1, 0, 6), b.in_mask.unsqueeze(-1)}, -1).permute({0, 2, 1, 3});
    x = F::leaky_relu(embed_(x.reshape({B * N, H, 7})));
    auto [out, state] = encoder_(x);
    return decodeDisplacements(decoder_, head_, std::get<0>(state).squeeze(0),
                               std::get<1>(state).squeeze(0), b, cfg_.horizon);
  }
  ModelConfig cfg_;
  torch::nn::Linear embed_{nullptr}, head_{nullptr};
  torch::nn::LSTM encoder_{nullptr}, decoder_{nullptr};
};

// One-hot grid cell of every other agent relative to each agent, from
// positions pos [B, N, 2]; returns [B, N(i), N(j), cells].
Tensor socialGrid(const Tensor& pos, const Tensor& valid, int long_cells, double long_cell_m,
                  int lat_cells, double lat_cell_m, double long_offset_m) {
  const auto N = pos.size(1);
  const Tensor rel = pos.unsqueeze(1) - pos.unsqueeze(2);  // [B, i, j, 2]: j relative to i
  const Tensor dx = rel.select(-1, 0), dy = rel.select(-1, 1);
  const Tensor lat = torch::round(dx / lat_cell_m) + (lat_cells / 2);
  const Tensor lon = torch::floor((dy + long_offset_m) / long_cell_m);
  Tensor ok = (lat >= 0) & (lat < lat_cells) & (lon >= 0) & (lon < long_cells) &
              (valid.unsqueeze(1) > 0.5) & (valid.unsqueeze(2) > 0.5);
  ok = ok & ~torch::eye(N, torch::kBool).unsqueeze(0);
  const Tensor cell =
      (lon.clamp(0, long_cells - 1) * lat_cells + lat.clamp(0, lat_cells - 1)).to(torch::kLong);
  return F::one_hot(cell, long_cells * lat_cells).to(torch::kFloat) *
         ok.unsqueeze(-1).to(torch::kFloat);
}

class SLstm : public PointModel {
 public:
  static constexpr int kHidden = 64, kLong = 4, kLat = 3;
  explicit SLstm(const ModelConfig& cfg) : cfg_(cfg) {
    embed_ = register_module("embed", torch::nn::Linear(7, 32));
    pool_ = register_module("pool", torch::nn::Linear(kLong * kLat * kHidden, 64));
    encoder_ = register_module("encoder", torch::nn::LSTMCell(32 + 64, kHidden));
    decoder_ = register_module(
        "decoder", torch::nn::LSTM(torch::nn::LSTMOptions(kHidden, kHidden).batch_first(true)));
    head_ = register_module("head", torch::nn::Linear(kHidden, 2));
  }

 protected:
  Tensor positions(const BatchTensors& b) override {
    const auto B = b.x_norm.size(0), H = b.x_norm.size(1), N = b.x_norm.size(2);
    Tensor h = torch::zeros({B * N, kHidden}), c = torch::zeros({B * N, kHidden});
    for (int64_t t = 0; t < H; ++t) {
      const Tensor xt = torch::cat(
          {b.x_norm.select(1, t).narrow(-1, 0, 6), b.in_mask.select(1, t).unsqueeze(-1)}, -1);
      const Tensor e = F::leaky_relu(embed_(xt.reshape({B * N, 7})));
      // Social pooling: sum of neighbours' hidden states per grid cell
      // (3 lanes x 4 cells of 10 m, from -20 m to +20 m).
      const Tensor grid = socialGrid(b.x_raw.select(1, t).narrow(-1, kPx, 2),
                                     b.in_mask.select(1, t), kLong, 10.0, kLat, 3.7, 20.0);
      const Tensor pooled = torch::einsum("bijc,bjd->bicd", {grid, h.reshape({B, N, kHidden})});
      const Tensor pe = F::leaky_relu(pool_(pooled.reshape({B * N, -1})));
      std::tie(h, c) = encoder_(torch::cat({e, pe}, -1), std::make_tuple(h, c));
    }
    return decodeDisplacements(decoder_, head_, h, c, b, cfg_.horizon);
  }
  ModelConfig cfg_;
  torch::nn::Linear embed_{nullptr}, pool_{nullptr}, head_{nullptr};
  torch::nn::LSTMCell encoder_{nullptr};
  torch::nn::LSTM decoder_{nullptr};
};

class CsLstm : public LearnedModel {
 public:
  static constexpr int kEnc = 64, kDec = 128, kLong = 13, kLat = 3;
  static constexpr double kCellLongM = 4.572;  // 15 ft, as Deo & Trivedi
  static constexpr int kPretrainEpochs = 2;    // MSE first, then NLL
  explicit CsLstm(const ModelConfig& cfg) : cfg_(cfg) {
    embed_ = register_module("embed", torch::nn::Linear(7, 32));
    encoder_ = register_module("encoder",
                               torch::nn::LSTM(torch::nn::LSTMOptions(32, kEnc).batch_first(true)));
    dyn_ = register_module("dyn", torch::nn::Linear(kEnc, 32));
    conv1_ = register_module("conv1", torch::nn::Conv2d(torch::nn::Conv2dOptions(kEnc, 64, 3)));
    conv2_ = register_module("conv2", torch::nn::Conv2d(torch::nn::Conv2dOptions(64, 16, {3, 1})));
    pool_ = register_module(
        "pool", torch::nn::MaxPool2d(torch::nn::MaxPool2dOptions({2, 1}).padding({1, 0})));
    decoder_ = register_module(
        "decoder", torch::nn::LSTM(torch::nn::LSTMOptions(16 * 5 + 32, kDec).batch_first(true)));
    head_ = register_module("head", torch::nn::Linear(kDec, 5));
  }
  ModelOutput predict(const BatchTensors& b) override {
    const Tensor o5 = forward(b);
    ModelOutput o;
    o.mean = o5.narrow(-1, 0, 2);
    const Tensor sx = o5.select(-1, 2), sy = o5.select(-1, 3), rho = o5.select(-1, 4);
    o.cov = torch::stack({sx * sx, rho * sx * sy, sy * sy}, -1);
    return o;
  }
  Tensor loss(const BatchTensors& b, int epoch) override {
    const Tensor o5 = forward(b);
    const Tensor mu = o5.narrow(-1, 0, 2);
    if (epoch < kPretrainEpochs) return maskedMse(mu, b.targets, b.t_mask);
    const Tensor sx = o5.select(-1, 2), sy = o5.select(-1, 3), rho = o5.select(-1, 4);
    const Tensor dx = b.targets.select(-1, 0) - mu.select(-1, 0),
                 dy = b.targets.select(-1, 1) - mu.select(-1, 1);
    const Tensor one_m = (1 - rho * rho).clamp_min(1e-4);
    const Tensor z = dx * dx / (sx * sx) + dy * dy / (sy * sy) - 2 * rho * dx * dy / (sx * sy);
    const Tensor nll = torch::log(2 * M_PI * sx * sy * torch::sqrt(one_m)) + z / (2 * one_m);
    return (nll * b.t_mask).sum() / b.t_mask.sum().clamp_min(1.0);
  }

 private:
  // [B, L, N, 5]: μx, μy, σx, σy, ρ for every agent as the target vehicle.
  Tensor forward(const BatchTensors& b) {
    const auto B = b.x_norm.size(0), H = b.x_norm.size(1), N = b.x_norm.size(2);
    Tensor x =
        torch::cat({b.x_norm.narrow(-1, 0, 6), b.in_mask.unsqueeze(-1)}, -1).permute({0, 2, 1, 3});
    x = F::leaky_relu(embed_(x.reshape({B * N, H, 7})),
                      F::LeakyReLUFuncOptions().negative_slope(0.1));
    auto [out, state] = encoder_(x);
    const Tensor henc = std::get<0>(state).squeeze(0).reshape({B, N, kEnc});
    // Convolutional social pooling on a 13 x 3 grid around each agent.
    const Tensor pos = lastObservedPosition(b);
    const Tensor valid = (b.in_mask.sum(1) > 0).to(torch::kFloat);
    const Tensor grid = socialGrid(pos, valid, kLong, kCellLongM, kLat, 3.7, kCellLongM * 6.5);
    Tensor social =
        torch::einsum("bijc,bjd->bidc", {grid, henc}).reshape({B * N, kEnc, kLong, kLat});
    social = F::leaky_relu(conv1_(social), F::LeakyReLUFuncOptions().negative_slope(0.1));
    social = F::leaky_relu(conv2_(social), F::LeakyReLUFuncOptions().negative_slope(0.1));
    social = pool_(social).flatten(1);
    const Tensor dyn = F::leaky_relu(dyn_(henc.reshape({B * N, kEnc})),
                                     F::LeakyReLUFuncOptions().negative_slope(0.1));
    const Tensor enc = torch::cat({social, dyn}, -1);
    const Tensor dec = decodeRepeated(decoder_, enc, {}, {}, cfg_.horizon);
    const Tensor o = head_(dec).reshape({B, N, cfg_.horizon, 5});
    const Tensor mu = pos.unsqueeze(2) + torch::cumsum(o.narrow(-1, 0, 2), 2);
    const Tensor sx = torch::exp(o.select(-1, 2).clamp(-6, 6)) + 1e-3;
    const Tensor sy = torch::exp(o.select(-1, 3).clamp(-6, 6)) + 1e-3;
    const Tensor rho = torch::tanh(o.select(-1, 4)) * 0.99;
    return torch::cat({mu, sx.unsqueeze(-1), sy.unsqueeze(-1), rho.unsqueeze(-1)}, -1)
        .permute({0, 2, 1, 3});
  }
  ModelConfig cfg_;
  torch::nn::Linear embed_{nullptr}, dyn_{nullptr}, head_{nullptr};
  torch::nn::LSTM encoder_{nullptr};
  torch::nn::Conv2d conv1_{nullptr}, conv2_{nullptr};
  torch::nn::MaxPool2d pool_{nullptr};
  torch::nn::LSTM decoder_{nullptr};
};

}  // namespace

std::shared_ptr<LearnedModel> makeLearnedModel(const ModelConfig& cfg) {
  if (cfg.model == "iaknn") return std::make_shared<IaknnModel>(cfg, true);
  if (cfg.model == "iaknn-nofl") return std::make_shared<IaknnModel>(cfg, false);
  if (cfg.model == "v-lstm") return std::make_shared<VLstm>(cfg);
  if (cfg.model == "s-lstm") return std::make_shared<SLstm>(cfg);
  if (cfg.model == "cs-lstm") return std::make_shared<CsLstm>(cfg);
  throw InputError("unknown model '" + cfg.model +
                   "'; allowed: iaknn, iaknn-nofl, v-lstm, s-lstm, cs-lstm");
}

}  // namespace iaknn::predictor
