#pragma once
// IaKNN's three layers as Options + Impl + TORCH_MODULE. Included only by
// predictor/*.cpp (torch headers are expensive to compile).
#include <torch/torch.h>

namespace iaknn::predictor {

// ---- Interaction layer: O_{t0:t} -> A^S_t for every filter step t --------
struct InteractionLayerOptions {
  InteractionLayerOptions(int agents, int features, int horizon)
      : agents_(agents), features_(features), horizon_(horizon) {}
  TORCH_ARG(int, agents);
  TORCH_ARG(int, features);  // per agent, without the mask channel
  TORCH_ARG(int, horizon);
  TORCH_ARG(int, conv_channels) = 32;
  TORCH_ARG(int, mixer_size) = 64;
  TORCH_ARG(int, encoder_hidden) = 32;
  TORCH_ARG(int, decoder_hidden) = 32;
  TORCH_ARG(double, dropout) = 0.5;
  // Also emit, per filter step and agent, a correction (δp, δv) of the
  // measured state the motion layer starts from (see ModelConfig).
  TORCH_ARG(bool, state_correction) = false;
  // Decode from the last K history frames only (0: every frame).
  TORCH_ARG(int, decode_steps) = 0;
};

// An LSTM decoder fed the same input x [rows, in] at each of L steps from
// the state (h0, c0) [rows, hidden] (undefined: zeros); returns [rows, L,
// hidden], batch first. With autograd off on the CPU the input projection
// is computed once instead of L times (nn::LSTM projects every step's
// copy), and the cell is ATen's, operation for operation: gates = W_hh h +
// b_hh + (W_ih x + b_ih), in i, f, g, o order; for float, with the gate
// functions and the state update in one vectorised pass
// (kernels::lstmCellStep). Otherwise nn::LSTM runs.
torch::Tensor decodeRepeated(torch::nn::LSTM& lstm, const torch::Tensor& x, const torch::Tensor& h0,
                             const torch::Tensor& c0, int64_t L);

// How many of H history frames are filter steps when K are asked for
// (0: all of them; more than H: all H).
inline int64_t filterStepCount(int64_t k, int64_t H) { return k > 0 ? std::min(k, H) : H; }

struct InteractionOutput {
  torch::Tensor acc;  // [B, H, L, N, 2]
  torch::Tensor dp;   // [B, H, N, 2] position correction (undefined without state_correction)
  torch::Tensor dv;   // [B, H, N, 2] velocity correction
};

class InteractionLayerImpl : public torch::nn::Module {
 public:
  explicit InteractionLayerImpl(const InteractionLayerOptions& o);
  // x: normalised observations [B, H, N, F]; mask [B, H, N] (float).
  // Returns accelerations [B, K, L, N, 2]: at each of the last K history
  // frames t (K = decode_steps, or H) the decoder is unrolled L steps from
  // the encoder state after frame t.
  InteractionOutput forward(const torch::Tensor& x, const torch::Tensor& mask);
  InteractionLayerOptions options;

 private:
  torch::nn::Conv1d conv1_{nullptr}, conv2_{nullptr};
  torch::nn::Linear mixer_{nullptr};
  torch::nn::BatchNorm1d mixer_bn_{nullptr};
  torch::nn::Dropout dropout_{nullptr};
  torch::nn::LSTMCell encoder_{nullptr};
  torch::nn::LSTM decoder_{nullptr};
  torch::nn::BatchNorm1d decoder_bn_{nullptr};
  torch::nn::Linear head_{nullptr};
  torch::nn::Linear correction_{nullptr};
};
TORCH_MODULE(InteractionLayer);

// ---- Motion layer: A^S_t -> T_t (no parameters) --------------------------
// Exact integration of piecewise-constant accelerations:
// v_{k+1} = v_k + a_k dt, p_{k+1} = p_k + v_k dt + ½ a_k dt².
// p0, v0: [..., N, 2]; a: [..., L, N, 2] -> (p, v) each [..., L, N, 2]
// holding frames 1..L.
std::pair<torch::Tensor, torch::Tensor> integrateMotion(const torch::Tensor& p0,
                                                        const torch::Tensor& v0,
                                                        const torch::Tensor& a, double dt);

// Inference only (float CPU tensors, no autograd): integrateMotion for
// p0, v0 [B, K, N, 2] and a [B, K, L, N, 2] in one pass per trajectory set,
// equal to it up to float rounding (tested). The returned p, v are
// [B, K, L, N, 2] views of [B, K, N, L, 2] memory, the filter layer's
// layout, so the filter reads them without a copy.
std::pair<torch::Tensor, torch::Tensor> integrateMotionFused(const torch::Tensor& p0,
                                                             const torch::Tensor& v0,
                                                             const torch::Tensor& a, double dt);

// The motion layer as a module (no parameters), so the model reads as its
// three layers. Without autograd on float CPU input it takes
// integrateMotionFused.
struct MotionLayerOptions {
  explicit MotionLayerOptions(double dt_s) : dt_s_(dt_s) {}
  TORCH_ARG(double, dt_s);
};

class MotionLayerImpl : public torch::nn::Module {
 public:
  explicit MotionLayerImpl(const MotionLayerOptions& o) : options(o) {}
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& p0, const torch::Tensor& v0,
                                                  const torch::Tensor& a) {
    if (!torch::GradMode::is_enabled() && a.dim() == 5 && a.is_cpu() &&
        a.scalar_type() == torch::kFloat) {
      return integrateMotionFused(p0, v0, a, options.dt_s());
    }
    return integrateMotion(p0, v0, a, options.dt_s());
  }
  MotionLayerOptions options;
};
TORCH_MODULE(MotionLayer);

// Scene-frame velocity from speed along the heading plus yaw (the kinematic
// bicycle transform ẋ = v_x cosθ − v_y sinθ, ẏ = v_x sinθ + v_y cosθ).
std::pair<torch::Tensor, torch::Tensor> bicycleVelocity(const torch::Tensor& v_long,
                                                        const torch::Tensor& v_lat,
                                                        const torch::Tensor& theta);

// ---- Filter layer --------------------------------------------------------
// The state of all N·L·2 independent 2x2 (position, velocity) filters:
// every tensor is [B, N, L, 2(axis)].
struct FilterState {
  torch::Tensor p, v;           // mean
  torch::Tensor Ppp, Ppv, Pvv;  // covariance
};

// One structured Kalman step (closed-form 2x2 algebra), batched.
// Predict: S⁻ = F Ŝ + B U, P⁻ = F P̂ Fᵀ + Q  with F = [1 dt; 0 1], B = [dt²/2; dt].
// Update:  K = P⁻ (P⁻ + R)⁻¹, Ŝ = S⁻ + K (T − S⁻),
//          P̂ = (I − K) P⁻ (I − K)ᵀ + K R Kᵀ (Joseph form), symmetrised.
// Q, R: (q11, q12, q22) each [B, N, L, 2]; u: [B, N, 1 or L, 2].
FilterState kalmanPredict(const FilterState& s, const torch::Tensor& u, const torch::Tensor& q11,
                          const torch::Tensor& q12, const torch::Tensor& q22, double dt);
FilterState kalmanUpdate(const FilterState& prior, const torch::Tensor& tp, const torch::Tensor& tv,
                         const torch::Tensor& r11, const torch::Tensor& r12,
                         const torch::Tensor& r22);

// Reference: the same step on the dense (4·N·L)-dimensional state of one
// scene, with explicit matrices (tests and the benchmark). State order
// (n, k, axis, [p, v]). s: [4NL], P: [4NL, 4NL], Q, R: [4NL, 4NL], u:
// [N, L, 2], t: [4NL].
std::pair<torch::Tensor, torch::Tensor> denseKalmanStep(
    const torch::Tensor& s, const torch::Tensor& P, const torch::Tensor& u, const torch::Tensor& Q,
    const torch::Tensor& R, const torch::Tensor& t, double dt);

// LSTM that emits, per agent, future index and axis, a PSD 2x2 covariance
// from a lower-triangular Cholesky factor with softplus diagonal (+eps).
struct NoiseLstmOptions {
  NoiseLstmOptions(int input, int agents, int horizon)
      : input_(input), agents_(agents), horizon_(horizon) {}
  TORCH_ARG(int, input);
  TORCH_ARG(int, agents);
  TORCH_ARG(int, horizon);
  TORCH_ARG(int, hidden) = 32;
  TORCH_ARG(double, eps) = 1e-4;
};

class NoiseLstmImpl : public torch::nn::Module {
 public:
  explicit NoiseLstmImpl(const NoiseLstmOptions& o);
  // One step: x [B, input] -> (c11, c12, c22) each [B, N, L, 2]; carries
  // its own (h, c) between calls; reset() before each sequence.
  std::tuple<torch::Tensor, torch::Tensor, torch::Tensor> forward(const torch::Tensor& x);
  // The same step before choleskyToCov: the raw factors [B, 3, N, L, 2]
  // (l11_raw, l21, l22_raw), for fusedFilterStep.
  torch::Tensor forwardRaw(const torch::Tensor& x);
  void reset() { state_.reset(); }
  NoiseLstmOptions options;

 private:
  torch::nn::LSTMCell cell_{nullptr};
  torch::nn::Linear head_{nullptr};
  c10::optional<std::tuple<torch::Tensor, torch::Tensor>> state_;
};
TORCH_MODULE(NoiseLstm);

// Symmetric PSD 2x2 from the three raw numbers of a Cholesky factor.
std::tuple<torch::Tensor, torch::Tensor, torch::Tensor> choleskyToCov(const torch::Tensor& l11_raw,
                                                                      const torch::Tensor& l21,
                                                                      const torch::Tensor& l22_raw,
                                                                      double eps);

// ---- Filter layer as a module: {Ŝ_{t-1}, T_t, U_{t-1}} -> Ŝ_t over every
// frame of the observation window, with Q_t = LSTM_Q(S⁻_{t0:t}) and
// R_t = LSTM_R(T_{t0:t}) (or, with r_innovation, LSTM_R of T, T − S⁻ and the
// measured track's residuals).
struct FilterLayerOptions {
  FilterLayerOptions(int agents, int horizon, double dt_s)
      : agents_(agents), horizon_(horizon), dt_s_(dt_s) {}
  TORCH_ARG(int, agents);
  TORCH_ARG(int, horizon);
  TORCH_ARG(double, dt_s);
  TORCH_ARG(int, noise_hidden) = 32;
  TORCH_ARG(bool, use_control) = true;  // U = measured acceleration held; false: U = 0
  // Without autograd, use noiseInputs + fusedFilterStep (off: the tensor
  // algebra, for tests).
  TORCH_ARG(bool, fused_inference) = true;
  // With autograd on float CPU tensors, use filterStepWithGrad (off: the
  // tensor algebra and autograd's graph of it, for tests).
  TORCH_ARG(bool, fused_training) = true;
  // LSTM_R's input: false, the paper's R_t = LSTM_R(T_{t0:t}); true, also
  // the innovation T_t − S⁻_t and each agent's one-step residual of the
  // measured track (p_t − p_{t-1} − v_{t-1} dt − a_{t-1} dt²/2 and
  // v_t − v_{t-1} − a_{t-1} dt), which carry the observation noise that T
  // alone hides (README, "Noise response").
  TORCH_ARG(bool, r_innovation) = false;
  // Also return the learned measurement noise of the last filter step
  // (FilterOutput::r_pos_last): diagnostics, off in training and inference.
  TORCH_ARG(bool, record_noise) = false;
};

struct FilterOutput {
  torch::Tensor p;    // Ŝ positions per filter step [B, H, L, N, 2]
  torch::Tensor var;  // position variance per axis   [B, H, L, N, 2]
  // With record_noise: the position part of LSTM_R's R at the last filter
  // step, r11 summed over the two axes, per agent and future index
  // [B, N, L], m² (how much the filter distrusts T there).
  torch::Tensor r_pos_last;
};

// Inference only (no autograd): kalmanPredict then kalmanUpdate in one
// pass over the elements of float CPU tensors, so a filter step is one sweep
// of memory instead of ~70 tensor ops. Equal to the composed functions up to
// float rounding (tested). Arguments as theirs; u broadcasts.
FilterState fusedKalmanStep(const FilterState& s, const torch::Tensor& u, const torch::Tensor& q11,
                            const torch::Tensor& q12, const torch::Tensor& q22,
                            const torch::Tensor& r11, const torch::Tensor& r12,
                            const torch::Tensor& r22, const torch::Tensor& tp,
                            const torch::Tensor& tv, double dt);

// Inference only: fusedKalmanStep fed straight from the noise LSTMs' raw
// Cholesky factors q_raw, r_raw [B, 3, N, L, 2] (choleskyToCov per element
// inside the pass) and from T_t as strided [B, N, L, 2] views (tp, tv), so
// no operand is copied or materialised first. u: [B, N, 1, 2]. Equal to
// choleskyToCov + fusedKalmanStep up to float rounding (tested).
FilterState fusedFilterStep(const FilterState& s, const torch::Tensor& u,
                            const torch::Tensor& q_raw, const torch::Tensor& r_raw,
                            const torch::Tensor& tp, const torch::Tensor& tv, double dt,
                            double eps_q, double eps_r);

// Training: fusedFilterStep with a hand-written backward
// (kernels::filterStepSceneBackward), one pass over the elements each way
// instead of ~80 tensor ops and their autograd graph per filter step (which
// took most of IaKNN's training step). Float CPU tensors, the arguments of
// fusedFilterStep; gradients flow to every tensor argument. Equal to
// autograd through choleskyToCov, kalmanPredict and kalmanUpdate up to
// float rounding (tested).
FilterState filterStepWithGrad(const FilterState& s, const torch::Tensor& u,
                               const torch::Tensor& q_raw, const torch::Tensor& r_raw,
                               const torch::Tensor& tp, const torch::Tensor& tv, double dt,
                               double eps_q, double eps_r);

class FilterLayerImpl : public torch::nn::Module {
 public:
  explicit FilterLayerImpl(const FilterLayerOptions& o);
  // tp, tv: interaction-aware trajectories T per filter step [B, H, L, N, 2];
  // p_meas, v_meas, a_meas: measured states [B, H, N, 2]. last_only: return
  // the last filter step alone (FilterOutput's H is 1), what prediction
  // needs.
  FilterOutput forward(const torch::Tensor& tp, const torch::Tensor& tv,
                       const torch::Tensor& p_meas, const torch::Tensor& v_meas,
                       const torch::Tensor& a_meas, bool last_only = false);
  FilterLayerOptions options;

 private:
  NoiseLstm lstm_q_{nullptr}, lstm_r_{nullptr};
  torch::Tensor p0_raw_;  // learned initial P̂ diagonal (position, velocity), softplus
};
TORCH_MODULE(FilterLayer);

// IaKNN initialisation: LSTM weights U[-0.001, 0.001], other weights Xavier,
// biases 0.
void initIaknnWeights(torch::nn::Module& m);

}  // namespace iaknn::predictor
