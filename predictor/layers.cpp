#include "predictor/layers.h"

#include <array>

#include "predictor/kernels.h"

namespace iaknn::predictor {

using torch::Tensor;
namespace F = torch::nn::functional;

// ---------------------------------------------------------------- interaction
InteractionLayerImpl::InteractionLayerImpl(const InteractionLayerOptions& o) : options(o) {
  const int in_ch = o.features() + 1;  // + mask channel
  conv1_ = register_module(
      "conv1", torch::nn::Conv1d(torch::nn::Conv1dOptions(in_ch, o.conv_channels(), 3).padding(1)));
  conv2_ = register_module(
      "conv2", torch::nn::Conv1d(
                   torch::nn::Conv1dOptions(o.conv_channels(), o.conv_channels(), 3).padding(1)));
  mixer_ =
      register_module("mixer", torch::nn::Linear(o.conv_channels() * o.agents(), o.mixer_size()));
  mixer_bn_ = register_module("mixer_bn", torch::nn::BatchNorm1d(o.mixer_size()));
  dropout_ = register_module("dropout", torch::nn::Dropout(o.dropout()));
  encoder_ = register_module("encoder", torch::nn::LSTMCell(o.mixer_size(), o.encoder_hidden()));
  // The decoder runs as one fused LSTM over the L steps (input: the encoder
  // state as context at every step), far cheaper than L LSTMCell calls.
  decoder_ = register_module(
      "decoder",
      torch::nn::LSTM(
          torch::nn::LSTMOptions(o.encoder_hidden(), o.decoder_hidden()).batch_first(true)));
  decoder_bn_ = register_module("decoder_bn", torch::nn::BatchNorm1d(o.decoder_hidden()));
  head_ = register_module("head", torch::nn::Linear(o.decoder_hidden(), o.agents() * 2));
  if (o.state_correction()) {
    correction_ =
        register_module("correction", torch::nn::Linear(o.encoder_hidden(), o.agents() * 4));
  }
}

namespace {

// Runs f(begin, end) over [0, n) split across torch's intra-op threads
// (one chunk when there is one thread or little work). Every scene or row
// is computed alone, so the result does not depend on the split.
template <class F>
void forScenes(int64_t n, const F& f) {
  constexpr int64_t kGrain = 16;
  at::parallel_for(0, n, kGrain, f);
}

Tensor decodeConstantInput(torch::nn::LSTM& lstm, const Tensor& x, const Tensor& h0,
                           const Tensor& c0, int64_t L) {
  TORCH_CHECK(lstm->options.num_layers() == 1 && !lstm->options.bidirectional() &&
                  lstm->options.bias() && lstm->options.proj_size() == 0,
              "decodeConstantInput: a one-layer unidirectional LSTM with biases");
  auto p = lstm->named_parameters(false);
  const Tensor& w_hh = p["weight_hh_l0"];
  const Tensor& b_hh = p["bias_hh_l0"];
  const int64_t rows = x.size(0), hid = w_hh.size(1);
  if (x.scalar_type() != torch::kFloat) {
    // ATen's cell, operation for operation.
    const Tensor gx = torch::linear(x, p["weight_ih_l0"], p["bias_ih_l0"]);
    Tensor h = h0, c = c0;
    std::vector<Tensor> out;
    out.reserve(L);
    for (int64_t t = 0; t < L; ++t) {
      const Tensor gates = torch::linear(h, w_hh, b_hh).add_(gx);
      auto g = gates.unsafe_chunk(4, 1);
      const Tensor i = g[0].sigmoid_(), f = g[1].sigmoid_(), cell = g[2].tanh_(),
                   o = g[3].sigmoid_();
      c = (f * c).add_(i * cell);
      h = o * c.tanh();
      out.push_back(h);
    }
    return torch::stack(out, 1);
  }
  // Float: the gate nonlinearities and the state update in one pass per step
  // (fastmath), and each step's h written straight into the output, which
  // the next step's product reads as a strided view.
  const Tensor gx = torch::linear(x, p["weight_ih_l0"], p["bias_ih_l0"]).contiguous();
  Tensor out = torch::empty({rows, L, hid}, x.options());
  Tensor c = c0.contiguous().clone();
  Tensor gates = torch::empty({rows, 4 * hid}, x.options());
  const Tensor w_hh_t = w_hh.t();
  Tensor h = h0;
  for (int64_t t = 0; t < L; ++t) {
    torch::addmm_out(gates, b_hh, h, w_hh_t);
    const Tensor h_next = out.select(1, t);
    float *g = gates.data_ptr<float>(), *x_ = gx.data_ptr<float>(), *c_ = c.data_ptr<float>(),
          *h_ = h_next.data_ptr<float>();
    forScenes(rows, [&](int64_t r0, int64_t r1) {
      kernels::lstmCellStep(g + r0 * 4 * hid, x_ + r0 * 4 * hid, c_ + r0 * hid, h_ + r0 * L * hid,
                            r1 - r0, hid, L * hid);
    });
    h = h_next;
  }
  return out;
}

}  // namespace

Tensor decodeRepeated(torch::nn::LSTM& lstm, const Tensor& x, const Tensor& h0, const Tensor& c0,
                      int64_t L) {
  const auto rows = x.size(0), hidden = lstm->options.hidden_size();
  const Tensor h = h0.defined() ? h0 : torch::zeros({rows, hidden}, x.options());
  const Tensor c = c0.defined() ? c0 : torch::zeros({rows, hidden}, x.options());
  if (!torch::GradMode::is_enabled() && x.is_cpu()) return decodeConstantInput(lstm, x, h, c, L);
  const Tensor context = x.unsqueeze(1).expand({rows, L, x.size(1)});
  return std::get<0>(lstm(context, std::make_tuple(h.unsqueeze(0), c.unsqueeze(0))));
}

InteractionOutput InteractionLayerImpl::forward(const Tensor& x, const Tensor& mask) {
  const auto B = x.size(0), H = x.size(1), N = x.size(2), Fe = x.size(3);
  const auto L = options.horizon();
  TORCH_CHECK(N == options.agents() && Fe == options.features(),
              "interaction layer: bad input shape");
  // Social tensor per frame: agents along the convolution axis, features
  // (plus the mask) as channels. All frames at once.
  Tensor s = torch::cat({x, mask.unsqueeze(-1)}, -1).reshape({B * H, N, Fe + 1}).transpose(1, 2);
  s = torch::relu(conv1_(s));
  s = torch::relu(conv2_(s));
  s = mixer_(s.flatten(1));
  s = dropout_(torch::relu(mixer_bn_(s)));  // BN on the vertical connection
  s = s.reshape({B, H, -1});
  // Encoder: one frame at a time; keep every state for the decoders.
  // unbind, not select per frame: select's backward writes a zero tensor
  // of the whole input per frame and autograd adds them all up (measured:
  // half of IaKNN's training step); unbind's backward is one stack.
  std::vector<Tensor> hs, cs;
  c10::optional<std::tuple<Tensor, Tensor>> state;
  const std::vector<Tensor> frames = s.unbind(1);
  for (int64_t t = 0; t < H; ++t) {
    auto [h, c] = encoder_(frames[t], state);
    hs.push_back(h);
    cs.push_back(c);
    state = std::make_tuple(h, c);
  }
  // Decoders for all filter steps in one batch [B*K, hidden], unrolled L steps.
  const int64_t K = filterStepCount(options.decode_steps(), H);
  const auto last_k = [&](const std::vector<Tensor>& v) {
    return torch::stack(std::vector<Tensor>(v.end() - K, v.end()), 1).reshape({B * K, -1});
  };
  Tensor h = last_k(hs);
  Tensor c = last_k(cs);
  TORCH_CHECK(options.encoder_hidden() == options.decoder_hidden(),
              "decoder starts from the encoder state");
  const Tensor d = decodeRepeated(decoder_, h, h, c, L).reshape({B * K * L, -1});
  InteractionOutput out;
  if (!is_training() && !torch::GradMode::is_enabled()) {
    // Inference: the decoder's batch norm (running statistics) folded into
    // the head, one product instead of a pass of ATen's 2-D batch norm over
    // B·K·L rows, which took a third of IaKNN's time (measured).
    const auto& bn = decoder_bn_;
    const Tensor scale = bn->weight / torch::sqrt(bn->running_var + bn->options.eps());
    const Tensor w = head_->weight * scale.unsqueeze(0);
    const Tensor b = head_->bias + torch::mv(head_->weight, bn->bias - bn->running_mean * scale);
    out.acc = torch::addmm(b, d, w.t()).reshape({B, K, L, N, 2});
  } else {
    out.acc = head_(decoder_bn_(d)).reshape({B, K, L, N, 2});
  }
  if (!correction_.is_empty()) {
    const Tensor corr = correction_(h).reshape({B, K, N, 4});
    out.dp = corr.narrow(-1, 0, 2);
    out.dv = corr.narrow(-1, 2, 2);
  }
  return out;
}

// ---------------------------------------------------------------- motion
std::pair<Tensor, Tensor> integrateMotion(const Tensor& p0, const Tensor& v0, const Tensor& a,
                                          double dt) {
  // a: [..., L, N, 2]; p0, v0: [..., N, 2].
  const int64_t ldim = a.dim() - 3;
  const Tensor v = v0.unsqueeze(ldim) + dt * torch::cumsum(a, ldim);  // v_1..v_L
  const Tensor v_before =
      torch::cat({v0.unsqueeze(ldim), v.narrow(ldim, 0, a.size(ldim) - 1)}, ldim);
  const Tensor p = p0.unsqueeze(ldim) + torch::cumsum(v_before * dt + 0.5 * dt * dt * a, ldim);
  return {p, v};
}

std::pair<Tensor, Tensor> integrateMotionFused(const Tensor& p0, const Tensor& v0, const Tensor& a,
                                               double dt) {
  TORCH_CHECK(a.dim() == 5 && a.scalar_type() == torch::kFloat && !a.requires_grad(),
              "integrateMotionFused: float [B, K, L, N, 2], no grad");
  const int64_t B = a.size(0), K = a.size(1), L = a.size(2), N = a.size(3);
  TORCH_CHECK(
      a.size(4) == 2 && p0.sizes() == torch::IntArrayRef({B, K, N, 2}) && v0.sizes() == p0.sizes(),
      "integrateMotionFused: p0, v0 must be [B, K, N, 2]");
  const Tensor A = a.contiguous(), P0 = p0.contiguous(), V0 = v0.contiguous();
  Tensor p = torch::empty({B, K, N, L, 2}, a.options());
  Tensor v = torch::empty_like(p);
  const float dt_f = static_cast<float>(dt), half_dt2 = static_cast<float>(0.5 * dt * dt);
  forScenes(B * K, [&](int64_t s0, int64_t s1) {
    for (int64_t s = s0; s < s1; ++s) {
      kernels::integrateMotionScene(
          A.data_ptr<float>() + s * L * N * 2, P0.data_ptr<float>() + s * N * 2,
          V0.data_ptr<float>() + s * N * 2, p.data_ptr<float>() + s * N * L * 2,
          v.data_ptr<float>() + s * N * L * 2, N, L, dt_f, half_dt2);
    }
  });
  return {p.permute({0, 1, 3, 2, 4}), v.permute({0, 1, 3, 2, 4})};
}

std::pair<Tensor, Tensor> bicycleVelocity(const Tensor& v_long, const Tensor& v_lat,
                                          const Tensor& theta) {
  const Tensor c = torch::cos(theta), s = torch::sin(theta);
  return {v_long * c - v_lat * s, v_long * s + v_lat * c};
}

// ---------------------------------------------------------------- filter
FilterState kalmanPredict(const FilterState& s, const Tensor& u, const Tensor& q11,
                          const Tensor& q12, const Tensor& q22, double dt) {
  FilterState o;
  o.p = s.p + dt * s.v + 0.5 * dt * dt * u;
  o.v = s.v + dt * u;
  // F P Fᵀ with F = [1 dt; 0 1].
  o.Ppp = s.Ppp + 2.0 * dt * s.Ppv + dt * dt * s.Pvv + q11;
  o.Ppv = s.Ppv + dt * s.Pvv + q12;
  o.Pvv = s.Pvv + q22;
  return o;
}

FilterState kalmanUpdate(const FilterState& pr, const Tensor& tp, const Tensor& tv,
                         const Tensor& r11, const Tensor& r12, const Tensor& r22) {
  // Innovation covariance S = P⁻ + R (H = I) and its inverse.
  const Tensor s11 = pr.Ppp + r11, s12 = pr.Ppv + r12, s22 = pr.Pvv + r22;
  const Tensor det = s11 * s22 - s12 * s12;
  const Tensor i11 = s22 / det, i12 = -s12 / det, i22 = s11 / det;
  // K = P⁻ S⁻¹ (not symmetric).
  const Tensor k11 = pr.Ppp * i11 + pr.Ppv * i12;
  const Tensor k12 = pr.Ppp * i12 + pr.Ppv * i22;
  const Tensor k21 = pr.Ppv * i11 + pr.Pvv * i12;
  const Tensor k22 = pr.Ppv * i12 + pr.Pvv * i22;
  const Tensor yp = tp - pr.p, yv = tv - pr.v;
  FilterState o;
  o.p = pr.p + k11 * yp + k12 * yv;
  o.v = pr.v + k21 * yp + k22 * yv;
  // Joseph form: (I-K) P⁻ (I-K)ᵀ + K R Kᵀ.
  const Tensor a11 = 1.0 - k11, a12 = -k12, a21 = -k21, a22 = 1.0 - k22;
  // M = (I-K) P⁻
  const Tensor m11 = a11 * pr.Ppp + a12 * pr.Ppv, m12 = a11 * pr.Ppv + a12 * pr.Pvv;
  const Tensor m21 = a21 * pr.Ppp + a22 * pr.Ppv, m22 = a21 * pr.Ppv + a22 * pr.Pvv;
  // N = K R
  const Tensor n11 = k11 * r11 + k12 * r12, n12 = k11 * r12 + k12 * r22;
  const Tensor n21 = k21 * r11 + k22 * r12, n22 = k21 * r12 + k22 * r22;
  const Tensor pp = m11 * a11 + m12 * a12 + n11 * k11 + n12 * k12;
  const Tensor pv1 = m11 * a21 + m12 * a22 + n11 * k21 + n12 * k22;
  const Tensor pv2 = m21 * a11 + m22 * a12 + n21 * k11 + n22 * k12;
  const Tensor vv = m21 * a21 + m22 * a22 + n21 * k21 + n22 * k22;
  o.Ppp = pp;
  o.Ppv = 0.5 * (pv1 + pv2);  // symmetrised
  o.Pvv = vv;
  return o;
}

std::pair<Tensor, Tensor> denseKalmanStep(const Tensor& s, const Tensor& P, const Tensor& u,
                                          const Tensor& Q, const Tensor& R, const Tensor& t,
                                          double dt) {
  const int64_t n = s.size(0);  // 4 N L, order (agent, k, axis, [p, v])
  const auto opts = s.options();
  Tensor Fm = torch::eye(n, opts);
  Tensor Bm = torch::zeros({n, n / 2}, opts);  // control per (agent, k, axis)
  for (int64_t i = 0; i < n / 2; ++i) {
    Fm.index_put_({2 * i, 2 * i + 1}, dt);
    Bm.index_put_({2 * i, i}, 0.5 * dt * dt);
    Bm.index_put_({2 * i + 1, i}, dt);
  }
  const Tensor s_prior = Fm.matmul(s) + Bm.matmul(u.reshape({-1}));
  const Tensor P_prior = Fm.matmul(P).matmul(Fm.t()) + Q;
  const Tensor K = P_prior.matmul(torch::inverse(P_prior + R));
  const Tensor s_post = s_prior + K.matmul(t - s_prior);
  const Tensor I = torch::eye(n, opts);
  Tensor P_post = (I - K).matmul(P_prior).matmul((I - K).t()) + K.matmul(R).matmul(K.t());
  P_post = 0.5 * (P_post + P_post.t());
  return {s_post, P_post};
}

std::tuple<Tensor, Tensor, Tensor> choleskyToCov(const Tensor& l11_raw, const Tensor& l21,
                                                 const Tensor& l22_raw, double eps) {
  const Tensor l11 = F::softplus(l11_raw) + eps;
  const Tensor l22 = F::softplus(l22_raw) + eps;
  // [l11 0; l21 l22] [l11 l21; 0 l22]
  return {l11 * l11, l11 * l21, l21 * l21 + l22 * l22};
}

NoiseLstmImpl::NoiseLstmImpl(const NoiseLstmOptions& o) : options(o) {
  cell_ = register_module("cell", torch::nn::LSTMCell(o.input(), o.hidden()));
  head_ = register_module("head", torch::nn::Linear(o.hidden(), o.agents() * o.horizon() * 2 * 3));
}

Tensor NoiseLstmImpl::forwardRaw(const Tensor& x) {
  state_ = cell_(x, state_);
  // Component-major so each factor is a contiguous [N, L, 2] block per scene.
  return head_(std::get<0>(*state_))
      .reshape({x.size(0), 3, options.agents(), options.horizon(), 2});
}

std::tuple<Tensor, Tensor, Tensor> NoiseLstmImpl::forward(const Tensor& x) {
  const std::vector<Tensor> raw = forwardRaw(x).unbind(1);  // one backward (see the encoder)
  return choleskyToCov(raw[0], raw[1], raw[2], options.eps());
}

namespace {

FilterState emptyStateLike(const Tensor& p) {
  FilterState o;
  o.p = torch::empty_like(p, torch::MemoryFormat::Contiguous);
  o.v = torch::empty_like(o.p);
  o.Ppp = torch::empty_like(o.p);
  o.Ppv = torch::empty_like(o.p);
  o.Pvv = torch::empty_like(o.p);
  return o;
}

}  // namespace

FilterState fusedKalmanStep(const FilterState& s, const Tensor& u, const Tensor& q11,
                            const Tensor& q12, const Tensor& q22, const Tensor& r11,
                            const Tensor& r12, const Tensor& r22, const Tensor& tp,
                            const Tensor& tv, double dt_d) {
  TORCH_CHECK(s.p.scalar_type() == torch::kFloat && !s.p.requires_grad(),
              "fusedKalmanStep: float, no grad");
  const auto shape = s.p.sizes();
  // Flat, contiguous views of equal length.
  auto flat = [&](const Tensor& t) { return t.expand(shape).contiguous(); };
  const Tensor P = flat(s.p), V = flat(s.v), A = flat(s.Ppp), Bc = flat(s.Ppv), C = flat(s.Pvv),
               U = flat(u), Q11 = flat(q11), Q12 = flat(q12), Q22 = flat(q22), R11 = flat(r11),
               R12 = flat(r12), R22 = flat(r22), TP = flat(tp), TV = flat(tv);
  FilterState o = emptyStateLike(P);
  const float dt = static_cast<float>(dt_d);
  const float *p = P.data_ptr<float>(), *v = V.data_ptr<float>(), *pa = A.data_ptr<float>(),
              *pb = Bc.data_ptr<float>(), *pc = C.data_ptr<float>(), *uu = U.data_ptr<float>(),
              *qa = Q11.data_ptr<float>(), *qb = Q12.data_ptr<float>(), *qc = Q22.data_ptr<float>(),
              *ra = R11.data_ptr<float>(), *rb = R12.data_ptr<float>(), *rc = R22.data_ptr<float>(),
              *tpp = TP.data_ptr<float>(), *tvv = TV.data_ptr<float>();
  float *op = o.p.data_ptr<float>(), *ov = o.v.data_ptr<float>(), *oa = o.Ppp.data_ptr<float>(),
        *ob = o.Ppv.data_ptr<float>(), *oc = o.Pvv.data_ptr<float>();
  const int64_t n = P.numel();
  for (int64_t e = 0; e < n; ++e) {
    const kernels::KalmanElement k =
        kernels::kalmanElement(p[e], v[e], pa[e], pb[e], pc[e], uu[e], qa[e], qb[e], qc[e], ra[e],
                               rb[e], rc[e], tpp[e], tvv[e], dt);
    op[e] = k.p;
    ov[e] = k.v;
    oa[e] = k.ppp;
    ob[e] = k.ppv;
    oc[e] = k.pvv;
  }
  return o;
}

namespace {

// The inputs of one scene's filter step, the scene `off` elements into the
// [B, N, L, 2] state tensors (p, v, Ppp, Ppv, Pvv, u) and 3·off into the raw
// Cholesky factors [B, 3, N, L, 2]; tp and tv point at the scene's T_t.
kernels::FilterScene sceneInputs(const std::array<Tensor, 6>& state, const float* q_raw,
                                 const float* r_raw, const float* tp, const float* tv,
                                 int64_t off) {
  kernels::FilterScene f{};
  f.p = state[0].data_ptr<float>() + off;
  f.v = state[1].data_ptr<float>() + off;
  f.ppp = state[2].data_ptr<float>() + off;
  f.ppv = state[3].data_ptr<float>() + off;
  f.pvv = state[4].data_ptr<float>() + off;
  f.u = state[5].data_ptr<float>() + off;
  f.q_raw = q_raw + 3 * off;
  f.r_raw = r_raw + 3 * off;
  f.tp = tp;
  f.tv = tv;
  return f;
}

}  // namespace

FilterState fusedFilterStep(const FilterState& s, const Tensor& u, const Tensor& q_raw,
                            const Tensor& r_raw, const Tensor& tp, const Tensor& tv, double dt_d,
                            double eps_q_d, double eps_r_d) {
  TORCH_CHECK(s.p.scalar_type() == torch::kFloat && !s.p.requires_grad() && s.p.dim() == 4,
              "fusedFilterStep: float [B, N, L, 2], no grad");
  const int64_t B = s.p.size(0), N = s.p.size(1), L = s.p.size(2);
  const int64_t E = N * L * 2;  // elements of one scene
  auto contiguous = [](const Tensor& t) { return t.is_contiguous() ? t : t.contiguous(); };
  const Tensor P = contiguous(s.p), V = contiguous(s.v), A = contiguous(s.Ppp),
               Bc = contiguous(s.Ppv), C = contiguous(s.Pvv), Q = contiguous(q_raw),
               R = contiguous(r_raw);
  const Tensor U = u.expand({B, N, L, 2}).contiguous();
  // T_t: one contiguous [N, L, 2] block per scene, scenes a stride apart.
  TORCH_CHECK(tp.sizes() == s.p.sizes() && tv.sizes() == s.p.sizes() && tp.stride(3) == 1 &&
                  tp.stride(2) == 2 && tp.stride(1) == 2 * L && tv.strides() == tp.strides(),
              "fusedFilterStep: T_t must be [B, N, L, 2] with contiguous scenes");
  TORCH_CHECK(Q.sizes() == torch::IntArrayRef({B, 3, N, L, 2}) && R.sizes() == Q.sizes(),
              "fusedFilterStep: raw factors must be [B, 3, N, L, 2]");
  FilterState o = emptyStateLike(P);
  const float dt = static_cast<float>(dt_d), eps_q = static_cast<float>(eps_q_d),
              eps_r = static_cast<float>(eps_r_d);
  const int64_t t_stride = tp.stride(0);
  const float* q = Q.data_ptr<float>();
  const float* r = R.data_ptr<float>();
  forScenes(B, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) {
      const int64_t off = b * E;
      kernels::FilterScene f =
          sceneInputs({P, V, A, Bc, C, U}, q, r, tp.data_ptr<float>() + b * t_stride,
                      tv.data_ptr<float>() + b * t_stride, off);
      f.out_p = o.p.data_ptr<float>() + off;
      f.out_v = o.v.data_ptr<float>() + off;
      f.out_ppp = o.Ppp.data_ptr<float>() + off;
      f.out_ppv = o.Ppv.data_ptr<float>() + off;
      f.out_pvv = o.Pvv.data_ptr<float>() + off;
      kernels::filterStepScene(f, E, dt, eps_q, eps_r);
    }
  });
  return o;
}

namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

struct FilterStepFunction : torch::autograd::Function<FilterStepFunction> {
  static variable_list forward(AutogradContext* ctx, const Tensor& p, const Tensor& v,
                               const Tensor& ppp, const Tensor& ppv, const Tensor& pvv,
                               const Tensor& u, const Tensor& q_raw, const Tensor& r_raw,
                               const Tensor& tp, const Tensor& tv, double dt, double eps_q,
                               double eps_r) {
    ctx->save_for_backward({p, v, ppp, ppv, pvv, u, q_raw, r_raw, tp, tv});
    ctx->saved_data["dt"] = dt;
    ctx->saved_data["eps_q"] = eps_q;
    ctx->saved_data["eps_r"] = eps_r;
    const FilterState s{p.detach(), v.detach(), ppp.detach(), ppv.detach(), pvv.detach()};
    const FilterState o = fusedFilterStep(s, u.detach(), q_raw.detach(), r_raw.detach(),
                                          tp.detach(), tv.detach(), dt, eps_q, eps_r);
    return {o.p, o.v, o.Ppp, o.Ppv, o.Pvv};
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    // The kernel's gradients are not themselves differentiable.
    TORCH_CHECK(!torch::GradMode::is_enabled(),
                "filterStepWithGrad: no double backward (create_graph) through the fused step");
    const variable_list in = ctx->get_saved_variables();
    const double dt_d = ctx->saved_data["dt"].toDouble();
    const float dt = static_cast<float>(dt_d),
                eps_q = static_cast<float>(ctx->saved_data["eps_q"].toDouble()),
                eps_r = static_cast<float>(ctx->saved_data["eps_r"].toDouble());
    const Tensor& p0 = in[0];
    const int64_t B = p0.size(0), N = p0.size(1), L = p0.size(2), E = N * L * 2;
    // Full [B, N, L, 2] contiguous copies (u broadcasts over L); an output
    // that got no gradient counts as zeros.
    const auto contiguous = [&](const Tensor& t) {
      return t.defined() ? t.expand({B, N, L, 2}).contiguous()
                         : torch::zeros({B, N, L, 2}, p0.options());
    };
    const Tensor P = contiguous(in[0]), V = contiguous(in[1]), A = contiguous(in[2]),
                 Bc = contiguous(in[3]), C = contiguous(in[4]), U = contiguous(in[5]),
                 Q = in[6].contiguous(), R = in[7].contiguous(), TP = contiguous(in[8]),
                 TV = contiguous(in[9]);
    std::vector<Tensor> g(5);
    for (int i = 0; i < 5; ++i) g[i] = contiguous(grads[i]);
    const auto blank = [&] { return torch::empty({B, N, L, 2}, p0.options()); };
    Tensor d_p = blank(), d_v = blank(), d_a = blank(), d_b = blank(), d_c = blank(), d_u = blank(),
           d_tp = blank(), d_tv = blank();
    Tensor d_q = torch::empty_like(Q), d_r = torch::empty_like(R);
    forScenes(B, [&](int64_t b0, int64_t b1) {
      for (int64_t b = b0; b < b1; ++b) {
        const int64_t off = b * E;
        const auto at = [&](const Tensor& t, int64_t o) { return t.data_ptr<float>() + o; };
        const kernels::FilterScene f =
            sceneInputs({P, V, A, Bc, C, U}, Q.data_ptr<float>(), R.data_ptr<float>(), at(TP, off),
                        at(TV, off), off);
        kernels::FilterSceneGrad d;
        d.g_p = at(g[0], off);
        d.g_v = at(g[1], off);
        d.g_ppp = at(g[2], off);
        d.g_ppv = at(g[3], off);
        d.g_pvv = at(g[4], off);
        d.d_p = at(d_p, off);
        d.d_v = at(d_v, off);
        d.d_ppp = at(d_a, off);
        d.d_ppv = at(d_b, off);
        d.d_pvv = at(d_c, off);
        d.d_u = at(d_u, off);
        d.d_q_raw = at(d_q, 3 * off);
        d.d_r_raw = at(d_r, 3 * off);
        d.d_tp = at(d_tp, off);
        d.d_tv = at(d_tv, off);
        kernels::filterStepSceneBackward(f, d, E, dt, eps_q, eps_r);
      }
    });
    // Inputs that broadcast (u, held over the horizon) get their gradient summed.
    const auto shaped = [](const Tensor& d, const Tensor& x) {
      return x.sizes() == d.sizes() ? d : at::sum_to(d, x.sizes());
    };
    return {shaped(d_p, in[0]),
            shaped(d_v, in[1]),
            shaped(d_a, in[2]),
            shaped(d_b, in[3]),
            shaped(d_c, in[4]),
            shaped(d_u, in[5]),
            d_q,
            d_r,
            d_tp,
            d_tv,
            Tensor(),
            Tensor(),
            Tensor()};
  }
};

}  // namespace

FilterState filterStepWithGrad(const FilterState& s, const Tensor& u, const Tensor& q_raw,
                               const Tensor& r_raw, const Tensor& tp, const Tensor& tv, double dt,
                               double eps_q, double eps_r) {
  TORCH_CHECK(s.p.scalar_type() == torch::kFloat && s.p.is_cpu() && s.p.dim() == 4,
              "filterStepWithGrad: float CPU [B, N, L, 2]");
  const variable_list o = FilterStepFunction::apply(s.p, s.v, s.Ppp, s.Ppv, s.Pvv, u, q_raw, r_raw,
                                                    tp, tv, dt, eps_q, eps_r);
  return {o[0], o[1], o[2], o[3], o[4]};
}

namespace {

// Inference only: LSTM_Q's and LSTM_R's inputs for one filter step in one
// pass per scene, the torch expressions of FilterLayerImpl::forward's
// unfused branch in the same float order (squash by fastmath::asinh), so
// no intermediate tensor is made. s: [B, N, L, 2]; u: [B, N, 1, 2]; tp, tv:
// [B, N, L, 2] with contiguous scenes; resid: [B, 4N] with contiguous rows,
// or undefined for the paper's R input.
std::pair<Tensor, Tensor> noiseInputs(const FilterState& s, const Tensor& u, const Tensor& tp,
                                      const Tensor& tv, const Tensor& resid, double dt_d,
                                      double pos_scale_d, double vel_scale_d) {
  const int64_t B = s.p.size(0), N = s.p.size(1), L = s.p.size(2);
  const int64_t E = N * L * 2;  // floats of one [N, L, 2] block
  const Tensor P = s.p.contiguous(), V = s.v.contiguous(), U = u.contiguous();
  TORCH_CHECK(U.sizes() == torch::IntArrayRef({B, N, 1, 2}) && tp.stride(3) == 1 &&
                  tp.stride(2) == 2 && tp.stride(1) == 2 * L && tv.strides() == tp.strides(),
              "noiseInputs: bad shapes");
  const bool innovation = resid.defined();
  TORCH_CHECK(!innovation || (resid.size(1) == 4 * N && resid.stride(1) == 1),
              "noiseInputs: bad residual rows");
  const auto opts = s.p.options();
  Tensor q_in = torch::empty({B, 2 * E}, opts);
  Tensor r_in = torch::empty({B, innovation ? 4 * E + 4 * N : 2 * E}, opts);
  const float dt = static_cast<float>(dt_d), half_dt2 = static_cast<float>(0.5 * dt_d * dt_d),
              ps = static_cast<float>(pos_scale_d), vs = static_cast<float>(vel_scale_d);
  forScenes(B, [&](int64_t b0, int64_t b1) {
    std::vector<float> scratch(4 * E);
    for (int64_t b = b0; b < b1; ++b) {
      kernels::NoiseInputScene f;
      f.p = P.data_ptr<float>() + b * E;
      f.v = V.data_ptr<float>() + b * E;
      f.u = U.data_ptr<float>() + b * 2 * N;
      f.tp = tp.data_ptr<float>() + b * tp.stride(0);
      f.tv = tv.data_ptr<float>() + b * tv.stride(0);
      f.resid = innovation ? resid.data_ptr<float>() + b * resid.stride(0) : nullptr;
      f.q_in = q_in.data_ptr<float>() + b * q_in.size(1);
      f.r_in = r_in.data_ptr<float>() + b * r_in.size(1);
      kernels::noiseInputScene(f, N, L, dt, half_dt2, ps, vs, scratch.data());
    }
  });
  return {q_in, r_in};
}

}  // namespace

FilterLayerImpl::FilterLayerImpl(const FilterLayerOptions& o) : options(o) {
  const int state = o.agents() * o.horizon() * 4;
  // With r_innovation: T, T − S⁻ (both [N, L, 4]) and the residuals [N, 4].
  const int r_input = o.r_innovation() ? 2 * state + o.agents() * 4 : state;
  lstm_q_ = register_module(
      "lstm_q",
      NoiseLstm(NoiseLstmOptions(state, o.agents(), o.horizon()).hidden(o.noise_hidden())));
  lstm_r_ = register_module(
      "lstm_r",
      NoiseLstm(NoiseLstmOptions(r_input, o.agents(), o.horizon()).hidden(o.noise_hidden())));
  p0_raw_ = register_parameter("p0_raw", torch::zeros({2}));
}

FilterOutput FilterLayerImpl::forward(const Tensor& tp, const Tensor& tv, const Tensor& p_meas,
                                      const Tensor& v_meas, const Tensor& a_meas, bool last_only) {
  const double dt = options.dt_s();
  const auto B = p_meas.size(0), H = p_meas.size(1), N = p_meas.size(2);
  const int64_t L = options.horizon();
  const auto opts = p_meas.options();
  // Filter tensors are [B, N, L, 2]. Initial Ŝ: constant velocity from the
  // first observed state, for the frames t0-1+k.
  const Tensor k = torch::arange(L, opts).reshape({1, 1, L, 1});
  FilterState s;
  const Tensor p0 = p_meas.select(1, 0).unsqueeze(2), v0 = v_meas.select(1, 0).unsqueeze(2);
  s.p = p0 + v0 * k * dt;
  s.v = v0.expand({B, N, L, 2}).contiguous();
  const Tensor pvar = F::softplus(p0_raw_);
  const Tensor ones = torch::ones({B, N, L, 2}, opts);
  s.Ppp = ones * (pvar[0] + 1e-4);
  s.Ppv = torch::zeros({B, N, L, 2}, opts);
  s.Pvv = ones * (pvar[1] + 1e-4);
  lstm_q_->reset();
  lstm_r_->reset();
  // T in the filter's layout [B, H, N, L, 2], contiguous.
  // Unbound once: one backward for all steps (see the encoder).
  const std::vector<Tensor> tp_f = tp.permute({0, 1, 3, 2, 4}).contiguous().unbind(1);
  const std::vector<Tensor> tv_f = tv.permute({0, 1, 3, 2, 4}).contiguous().unbind(1);
  std::vector<Tensor> ps, vars;
  Tensor r_pos_last;
  // On CPU floats the filter step is one kernel: forward only in inference,
  // with its hand-written backward in training (the same numbers up to float
  // rounding, a fraction of the time). Otherwise the tensor algebra.
  const bool fused = !torch::GradMode::is_enabled() && p_meas.is_cpu() &&
                     p_meas.scalar_type() == torch::kFloat && options.fused_inference();
  const bool fused_training = torch::GradMode::is_enabled() && p_meas.is_cpu() &&
                              p_meas.scalar_type() == torch::kFloat && options.fused_training();
  const double pos_scale = 1.0 / 50.0, vel_scale = 1.0 / 30.0;  // LSTM input scaling only
  // Noise-sized quantities span millimetres to metres: asinh(x / 2 cm) / 4
  // keeps both ends distinguishable at O(1) inputs.
  const auto squash = [](const Tensor& x) { return torch::asinh(x * 50.0) * 0.25; };
  // The measured track's one-step residuals do not depend on the filter
  // state: all frames at once, squashed, [B, H, N * 4] (zero at frame 0).
  Tensor resid_all;
  if (options.r_innovation() && H > 0) {
    const auto prev = [&](const Tensor& x) { return x.narrow(1, 0, H - 1); };
    const Tensor p1 = p_meas.narrow(1, 1, H - 1), v1 = v_meas.narrow(1, 1, H - 1);
    const Tensor pm = prev(p_meas), vm = prev(v_meas), am = prev(a_meas);
    const Tensor later =
        torch::cat({p1 - pm - dt * vm - 0.5 * dt * dt * am, v1 - vm - dt * am}, -1);
    resid_all =
        squash(torch::cat({torch::zeros({B, 1, N, 4}, opts), later}, 1)).reshape({B, H, -1});
  }
  for (int64_t h = 0; h < H; ++h) {
    // U_{t-1}, held over the horizon; or none (see FilterLayerOptions).
    const Tensor u = options.use_control()
                         ? a_meas.select(1, std::max<int64_t>(h - 1, 0)).unsqueeze(2)
                         : torch::zeros({B, N, 1, 2}, opts);
    const Tensor &obs_p = tp_f[h], &obs_v = tv_f[h];  // T_t as [B, N, L, 2]
    // Q_t = LSTM_Q(S⁻_{t0:t}); the prior mean does not depend on Q.
    Tensor q_in, r_in;
    if (fused) {
      std::tie(q_in, r_in) = noiseInputs(s, u, obs_p, obs_v,
                                         options.r_innovation() ? resid_all.select(1, h) : Tensor(),
                                         dt, pos_scale, vel_scale);
    } else {
      const Tensor prior_p = s.p + dt * s.v + 0.5 * dt * dt * u;
      const Tensor prior_v = s.v + dt * u;
      q_in = torch::cat({prior_p * pos_scale, prior_v * vel_scale}, -1).reshape({B, -1});
      r_in = torch::cat({obs_p * pos_scale, obs_v * vel_scale}, -1).reshape({B, -1});
      if (options.r_innovation()) {
        const Tensor innov = torch::cat({obs_p - prior_p, obs_v - prior_v}, -1);  // [B, N, L, 4]
        r_in = torch::cat({r_in, squash(innov).reshape({B, -1}), resid_all.select(1, h)}, -1);
      }
    }
    const Tensor r_raw = lstm_r_->forwardRaw(r_in);  // [B, 3, N, L, 2] Cholesky factors of R_t
    const double eps_r = lstm_r_->options.eps();
    if (options.record_noise() && h == H - 1) {
      // r11 = l11² (position variance per axis), summed over the axes.
      r_pos_last = (F::softplus(r_raw.select(1, 0)) + eps_r).square().sum(-1);
    }
    if (fused) {
      s = fusedFilterStep(s, u, lstm_q_->forwardRaw(q_in), r_raw, obs_p, obs_v, dt,
                          lstm_q_->options.eps(), eps_r);
    } else if (fused_training) {
      s = filterStepWithGrad(s, u, lstm_q_->forwardRaw(q_in), r_raw, obs_p, obs_v, dt,
                             lstm_q_->options.eps(), eps_r);
    } else {
      auto [q11, q12, q22] = lstm_q_(q_in);
      const std::vector<Tensor> r_parts = r_raw.unbind(1);
      auto [r11, r12, r22] = choleskyToCov(r_parts[0], r_parts[1], r_parts[2], eps_r);
      s = kalmanUpdate(kalmanPredict(s, u, q11, q12, q22, dt), obs_p, obs_v, r11, r12, r22);
    }
    if (!last_only || h == H - 1) {
      ps.push_back(s.p);
      vars.push_back(s.Ppp);
    }
  }
  return {torch::stack(ps, 1).permute({0, 1, 3, 2, 4}),
          torch::stack(vars, 1).permute({0, 1, 3, 2, 4}), r_pos_last};
}

void initIaknnWeights(torch::nn::Module& root) {
  torch::NoGradGuard guard;
  for (auto& m :
       root.modules(/*include_self=*/false)) {  // called from constructors: no shared_from_this
    const bool lstm =
        m->as<torch::nn::LSTMCell>() != nullptr || m->as<torch::nn::LSTM>() != nullptr;
    for (auto& p : m->named_parameters(/*recurse=*/false)) {
      const std::string& name = p.key();
      torch::Tensor& t = p.value();
      if (name.find("bias") != std::string::npos) {
        t.zero_();
      } else if (lstm) {
        t.uniform_(-0.001, 0.001);
      } else if (t.dim() >= 2) {
        torch::nn::init::xavier_uniform_(t);
      }
    }
  }
}

}  // namespace iaknn::predictor
