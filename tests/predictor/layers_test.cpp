// Motion layer exactness, structured vs dense Kalman filter, PSD invariants,
// and gradients through the filter into LSTM_Q / LSTM_R.
#include "predictor/layers.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <random>

#include "predictor/kernels.h"
#include "predictor/models.h"

namespace iaknn::predictor {
namespace {

const auto kD = torch::TensorOptions().dtype(torch::kDouble);

TEST(MotionLayer, ExactOnConstantAcceleration) {
  const double dt = 0.1;
  const int L = 50;
  const torch::Tensor p0 = torch::tensor({{1.5, -2.0}, {0.0, 10.0}}, kD);  // [N=2, 2]
  const torch::Tensor v0 = torch::tensor({{0.3, 25.0}, {-0.2, 12.0}}, kD);
  const torch::Tensor a1 = torch::tensor({{0.05, -1.5}, {0.0, 2.0}}, kD);
  const torch::Tensor a = a1.unsqueeze(0).expand({L, 2, 2});  // [L, N, 2]
  auto [p, v] = integrateMotion(p0, v0, a, dt);
  for (int k = 1; k <= L; ++k) {
    const double t = k * dt;
    const torch::Tensor p_exact = p0 + v0 * t + 0.5 * a1 * t * t;
    const torch::Tensor v_exact = v0 + a1 * t;
    EXPECT_LT((p[k - 1] - p_exact).abs().max().item<double>(), 1e-10) << "k=" << k;
    EXPECT_LT((v[k - 1] - v_exact).abs().max().item<double>(), 1e-10) << "k=" << k;
  }
}

TEST(MotionLayer, FusedInferenceEqualsTheTensorAlgebraInTheFiltersLayout) {
  torch::manual_seed(11);
  const int64_t B = 3, K = 4, L = 50, N = 6;
  const auto f = torch::TensorOptions().dtype(torch::kFloat);
  const torch::Tensor p0 = torch::randn({B, K, N, 2}, f) * 50,
                      v0 = torch::randn({B, K, N, 2}, f) * 20;
  const torch::Tensor a = torch::randn({B, K, L, N, 2}, f) * 2;
  torch::NoGradGuard g;
  auto [p, v] = integrateMotion(p0, v0, a, 0.1);
  auto [pf, vf] = MotionLayer(MotionLayerOptions(0.1))->forward(p0, v0, a);
  ASSERT_EQ(pf.sizes(), p.sizes());
  // The memory is [B, K, N, L, 2]: the filter layer's layout, read without a copy.
  EXPECT_TRUE(pf.permute({0, 1, 3, 2, 4}).is_contiguous());
  const double dp = ((pf - p).abs() / p.abs().clamp_min(1.0)).max().item<double>();
  const double dv = ((vf - v).abs() / v.abs().clamp_min(1.0)).max().item<double>();
  EXPECT_LT(dp, 1e-6) << dp;
  EXPECT_LT(dv, 1e-6) << dv;
  std::printf("fused motion against the tensor algebra: relative %.3g (p), %.3g (v)\n", dp, dv);
}

TEST(MotionLayer, BicycleTransformRotatesBodyVelocity) {
  const torch::Tensor th = torch::tensor({0.0, M_PI / 2, M_PI / 6}, kD);
  auto [vx, vy] =
      bicycleVelocity(torch::tensor({10.0, 10.0, 2.0}, kD), torch::tensor({0.0, 1.0, 0.0}, kD), th);
  EXPECT_NEAR(vx[0].item<double>(), 10.0, 1e-12);
  EXPECT_NEAR(vy[0].item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(vx[1].item<double>(), -1.0, 1e-12);  // v_x cos θ − v_y sin θ
  EXPECT_NEAR(vy[1].item<double>(), 10.0, 1e-12);
  EXPECT_NEAR(vx[2].item<double>(), 2.0 * std::cos(M_PI / 6), 1e-12);
  EXPECT_NEAR(vy[2].item<double>(), 2.0 * std::sin(M_PI / 6), 1e-12);
}

// Random symmetric PSD 2x2 blocks (a, b, c) with a c - b² > 0.
std::tuple<torch::Tensor, torch::Tensor, torch::Tensor> randomPsd(std::vector<int64_t> shape,
                                                                  double scale) {
  const torch::Tensor l11 = torch::rand(shape, kD) * scale + 0.05;
  const torch::Tensor l21 = (torch::rand(shape, kD) - 0.5) * scale;
  const torch::Tensor l22 = torch::rand(shape, kD) * scale + 0.05;
  return {l11 * l11, l11 * l21, l21 * l21 + l22 * l22};
}

// Dense index of (agent n, future k, axis) and component (0 = p, 1 = v).
int64_t idx(int64_t n, int64_t k, int64_t axis, int64_t comp, int64_t L) {
  return ((n * L + k) * 2 + axis) * 2 + comp;
}

torch::Tensor denseFromBlocks(const torch::Tensor& a, const torch::Tensor& b,
                              const torch::Tensor& c, int64_t N, int64_t L) {
  torch::Tensor M = torch::zeros({4 * N * L, 4 * N * L}, kD);
  for (int64_t n = 0; n < N; ++n)
    for (int64_t k = 0; k < L; ++k)
      for (int64_t ax = 0; ax < 2; ++ax) {
        const int64_t i = idx(n, k, ax, 0, L), j = idx(n, k, ax, 1, L);
        M.index_put_({i, i}, a[0][n][k][ax]);
        M.index_put_({i, j}, b[0][n][k][ax]);
        M.index_put_({j, i}, b[0][n][k][ax]);
        M.index_put_({j, j}, c[0][n][k][ax]);
      }
  return M;
}

torch::Tensor denseVector(const torch::Tensor& p, const torch::Tensor& v, int64_t N, int64_t L) {
  // [1, N, L, 2] x2 -> [4NL] in (n, k, axis, [p, v]) order.
  return torch::stack({p[0], v[0]}, -1).reshape({4 * N * L});
}

TEST(FilterLayer, StructuredEqualsDenseInDouble) {
  torch::manual_seed(7);
  const int64_t N = 3, L = 4;
  const double dt = 0.1;
  const std::vector<int64_t> shape = {1, N, L, 2};
  auto [p11, p12, p22] = randomPsd(shape, 1.0);
  FilterState s{torch::randn(shape, kD) * 10, torch::randn(shape, kD) * 5, p11, p12, p22};
  torch::Tensor sd = denseVector(s.p, s.v, N, L);
  torch::Tensor Pd = denseFromBlocks(p11, p12, p22, N, L);
  for (int step = 0; step < 5; ++step) {
    auto [q11, q12, q22] = randomPsd(shape, 0.3);
    auto [r11, r12, r22] = randomPsd(shape, 0.8);
    const torch::Tensor u = torch::randn({1, N, 1, 2}, kD);
    const torch::Tensor tp = torch::randn(shape, kD) * 10, tv = torch::randn(shape, kD) * 5;
    s = kalmanUpdate(kalmanPredict(s, u, q11, q12, q22, dt), tp, tv, r11, r12, r22);
    auto [sd2, Pd2] =
        denseKalmanStep(sd, Pd, u[0].expand({N, L, 2}), denseFromBlocks(q11, q12, q22, N, L),
                        denseFromBlocks(r11, r12, r22, N, L), denseVector(tp, tv, N, L), dt);
    sd = sd2;
    Pd = Pd2;
    EXPECT_LT((denseVector(s.p, s.v, N, L) - sd).abs().max().item<double>(), 1e-6)
        << "step " << step;
    EXPECT_LT((denseFromBlocks(s.Ppp, s.Ppv, s.Pvv, N, L) - Pd).abs().max().item<double>(), 1e-6)
        << "step " << step;
  }
  // The dense filter keeps the block structure (independent 2x2 filters).
  const torch::Tensor off = Pd - denseFromBlocks(s.Ppp, s.Ppv, s.Pvv, N, L);
  EXPECT_LT(off.abs().max().item<double>(), 1e-6);
}

TEST(FilterLayer, CovariancesStaySymmetricPsdForRandomInputs) {
  torch::manual_seed(11);
  const std::vector<int64_t> shape = {16, 6, 50, 2};
  for (int trial = 0; trial < 20; ++trial) {
    // Q and R straight from raw network outputs of any size.
    const double spread = 0.1 + trial;
    auto [q11, q12, q22] =
        choleskyToCov(torch::randn(shape, kD) * spread, torch::randn(shape, kD) * spread,
                      torch::randn(shape, kD) * spread, 1e-4);
    auto [r11, r12, r22] =
        choleskyToCov(torch::randn(shape, kD) * spread, torch::randn(shape, kD) * spread,
                      torch::randn(shape, kD) * spread, 1e-4);
    for (const auto& [a, b, c] : {std::make_tuple(q11, q12, q22), std::make_tuple(r11, r12, r22)}) {
      EXPECT_GT(a.min().item<double>(), 0.0);
      EXPECT_GE((a * c - b * b).min().item<double>(), 0.0);
    }
    auto [p11, p12, p22] = randomPsd(shape, spread);
    FilterState s{torch::randn(shape, kD), torch::randn(shape, kD), p11, p12, p22};
    for (int step = 0; step < 5; ++step) {
      s = kalmanUpdate(kalmanPredict(s, torch::randn({16, 6, 1, 2}, kD), q11, q12, q22, 0.1),
                       torch::randn(shape, kD), torch::randn(shape, kD), r11, r12, r22);
      EXPECT_GT(s.Ppp.min().item<double>(), 0.0) << "trial " << trial;
      EXPECT_GT(s.Pvv.min().item<double>(), 0.0) << "trial " << trial;
      const double rel = ((s.Ppp * s.Pvv - s.Ppv * s.Ppv) / (s.Ppp * s.Pvv)).min().item<double>();
      EXPECT_GE(rel, -1e-9) << "trial " << trial;  // det >= 0 (symmetric by construction)
    }
  }
}

ModelConfig tinyConfig() {
  ModelConfig c;
  c.model = "iaknn";
  c.history = 4;
  c.horizon = 3;
  c.agents = 2;
  c.features = featureCount(2);
  c.feature_mean.assign(c.features, 0.0f);
  c.feature_std.assign(c.features, 1.0f);
  c.conv_channels = 4;
  c.mixer_size = 6;
  c.encoder_hidden = 5;
  c.decoder_hidden = 5;
  c.noise_hidden = 4;
  return c;
}

BatchTensors tinyBatch(const ModelConfig& c, int64_t B) {
  BatchTensors b;
  b.x_raw = torch::randn({B, c.history, c.agents, c.features}, kD);
  b.x_norm = b.x_raw.clone();
  b.in_mask = torch::ones({B, c.history, c.agents}, kD);
  b.hist_truth = torch::randn({B, c.history, c.agents, 2}, kD);
  b.targets = torch::randn({B, c.horizon, c.agents, 2}, kD);
  b.t_mask = torch::ones({B, c.horizon, c.agents}, kD);
  return b;
}

TEST(FilterLayer, FusedInferenceStepEqualsTheTensorAlgebra) {
  torch::manual_seed(11);
  const int B = 5, H = 20, L = 50, N = 6;
  FilterLayer f(FilterLayerOptions(N, L, 0.1).noise_hidden(16));
  f->eval();
  torch::NoGradGuard g;
  for (auto& p : f->named_parameters()) p.value().normal_(0.0, 0.2);  // non-trivial Q and R
  const auto opts = torch::TensorOptions().dtype(torch::kFloat);
  const torch::Tensor p_meas = torch::randn({B, H, N, 2}, opts) * 20,
                      v_meas = torch::randn({B, H, N, 2}, opts) * 5;
  const torch::Tensor a_meas = torch::randn({B, H, N, 2}, opts);
  const torch::Tensor tp = torch::randn({B, H, L, N, 2}, opts) * 30,
                      tv = torch::randn({B, H, L, N, 2}, opts) * 5;
  const FilterOutput fused = f->forward(tp, tv, p_meas, v_meas, a_meas);
  f->options.fused_inference(false);
  const FilterOutput plain = f->forward(tp, tv, p_meas, v_meas, a_meas);
  const double scale_p = plain.p.abs().max().item<double>(),
               scale_v = plain.var.abs().max().item<double>();
  EXPECT_GT(scale_v, 0.0);
  EXPECT_LT((fused.p - plain.p).abs().max().item<double>(), 1e-5 * scale_p);
  EXPECT_LT((fused.var - plain.var).abs().max().item<double>(), 1e-5 * scale_v);
  // The fused step itself against kalmanPredict + kalmanUpdate at one step,
  // for a state with non-zero cross covariance.
  const torch::Tensor r = torch::randn({B, N, L, 2}, opts);
  FilterState s{r * 10, r * 3 + 1, r.abs() + 0.5, r * 0.1, r.abs() + 0.2};
  const torch::Tensor u = torch::randn({B, N, 1, 2}, opts),
                      q_raw = torch::randn({B, 3, N, L, 2}, opts),
                      r_raw = torch::randn({B, 3, N, L, 2}, opts), t_p = r * 11, t_v = r * 2;
  auto [q11, q12, q22] =
      choleskyToCov(q_raw.select(1, 0), q_raw.select(1, 1), q_raw.select(1, 2), 1e-4);
  auto [r11, r12, r22] =
      choleskyToCov(r_raw.select(1, 0), r_raw.select(1, 1), r_raw.select(1, 2), 1e-4);
  const FilterState a = fusedKalmanStep(s, u, q11, q12, q22, r11, r12, r22, t_p, t_v, 0.1);
  const FilterState b =
      kalmanUpdate(kalmanPredict(s, u, q11, q12, q22, 0.1), t_p, t_v, r11, r12, r22);
  for (auto [x, y] :
       {std::pair{a.p, b.p}, {a.v, b.v}, {a.Ppp, b.Ppp}, {a.Ppv, b.Ppv}, {a.Pvv, b.Pvv}}) {
    EXPECT_LT((x - y).abs().max().item<double>(), 1e-4 * (1.0 + y.abs().max().item<double>()));
  }
  // The step from the raw Cholesky factors, with T_t a strided view of a
  // [B, H, N, L, 2] tensor as the layer passes it, against choleskyToCov +
  // fusedKalmanStep on contiguous copies.
  const torch::Tensor t_all = torch::randn({B, 3, N, L, 2}, opts) * 11;
  const FilterState c =
      fusedFilterStep(s, u, q_raw, r_raw, t_all.select(1, 1), t_all.select(1, 2), 0.1, 1e-4, 1e-4);
  const FilterState d =
      fusedKalmanStep(s, u, q11, q12, q22, r11, r12, r22, t_all.select(1, 1).contiguous(),
                      t_all.select(1, 2).contiguous(), 0.1);
  for (auto [x, y] :
       {std::pair{c.p, d.p}, {c.v, d.v}, {c.Ppp, d.Ppp}, {c.Ppv, d.Ppv}, {c.Pvv, d.Pvv}}) {
    EXPECT_LT((x - y).abs().max().item<double>(), 1e-5 * (1.0 + y.abs().max().item<double>()));
  }
}

TEST(FilterLayer, InnovationInputMakesRHearTheMeasuredTrack) {
  // The paper's R_t = LSTM_R(T_{t0:t}) cannot see the measured track after
  // the first frame (it sets only the initial state and the control U);
  // with r_innovation it sees the track's residuals and T − S⁻.
  torch::manual_seed(5);
  const int B = 4, H = 20, L = 50, N = 6;
  const double dt = 0.1;
  const auto opts = torch::TensorOptions().dtype(torch::kFloat);
  // Constant-velocity measured tracks (zero residuals) and T near them.
  const torch::Tensor p0 = torch::randn({B, 1, N, 2}, opts) * 20,
                      v_meas = (torch::randn({B, 1, N, 2}, opts) * 5).expand({B, H, N, 2});
  const torch::Tensor t_s = torch::arange(H, opts).reshape({1, H, 1, 1}) * dt;
  const torch::Tensor p_meas = p0 + v_meas * t_s, a_meas = torch::zeros({B, H, N, 2}, opts);
  const torch::Tensor k_s = torch::arange(L, opts).reshape({1, 1, L, 1, 1}) * dt;
  const torch::Tensor tv = v_meas.unsqueeze(2).expand({B, H, L, N, 2}).contiguous();
  const torch::Tensor tp =
      p_meas.unsqueeze(2) + tv * k_s + torch::randn({B, H, L, N, 2}, opts) * 0.3;
  // Noise on the measured positions of the last frame only (it moves
  // neither Ŝ before that frame nor U).
  torch::Tensor noisy = p_meas.clone();
  noisy.select(1, H - 1).add_(torch::randn({B, N, 2}, opts) * 0.5);
  torch::NoGradGuard g;
  for (bool innovation : {false, true}) {
    SCOPED_TRACE(innovation ? "innovation" : "trajectory");
    FilterLayer f(
        FilterLayerOptions(N, L, dt).noise_hidden(16).record_noise(true).r_innovation(innovation));
    f->eval();
    for (auto& p : f->named_parameters()) p.value().normal_(0.0, 0.05);
    const FilterOutput clean = f->forward(tp, tv, p_meas, v_meas, a_meas);
    const FilterOutput dirty = f->forward(tp, tv, noisy, v_meas, a_meas);
    ASSERT_EQ(clean.r_pos_last.sizes(), torch::IntArrayRef({B, N, L}));  // per agent and index
    const double moved = (dirty.r_pos_last - clean.r_pos_last).abs().max().item<double>();
    if (innovation) {
      EXPECT_GT(moved,
                1e-4 * clean.r_pos_last.abs().max().item<double>());  // float rounding: ~1e-7
    } else {
      EXPECT_EQ(moved, 0.0);
    }
    // The fused inference path takes the same input.
    f->options.fused_inference(false);
    const FilterOutput plain = f->forward(tp, tv, noisy, v_meas, a_meas);
    EXPECT_LT((plain.p - dirty.p).abs().max().item<double>(),
              1e-5 * plain.p.abs().max().item<double>());
    EXPECT_LT((plain.var - dirty.var).abs().max().item<double>(),
              1e-5 * plain.var.abs().max().item<double>());
  }
}

// The training kernel's hand-written backward (kernels::kalmanElementBackward),
// in double, against autograd through choleskyToCov, kalmanPredict and
// kalmanUpdate; then the whole layer's training step in float, fused
// against the tensor algebra.
TEST(FilterLayer, FusedTrainingStepGivesAutogradsGradients) {
  torch::manual_seed(21);
  const int64_t B = 3, N = 6, L = 50;
  const double dt = 0.1, eps = 1e-4;
  const std::vector<int64_t> shape{B, N, L, 2};
  const auto leaf = [](const torch::Tensor& t) { return t.detach().requires_grad_(true); };
  auto [c11, c12, c22] = randomPsd(shape, 2.0);
  const torch::Tensor r = torch::randn(shape, kD);
  const torch::Tensor p = leaf(r * 10), v = leaf(torch::randn(shape, kD) * 3), ppp = leaf(c11),
                      ppv = leaf(c12), pvv = leaf(c22), u = leaf(torch::randn({B, N, 1, 2}, kD)),
                      q_raw = leaf(torch::randn({B, 3, N, L, 2}, kD) * 1.5),
                      r_raw = leaf(torch::randn({B, 3, N, L, 2}, kD) * 1.5),
                      tp = leaf(r * 10 + torch::randn(shape, kD) * 2),
                      tv = leaf(torch::randn(shape, kD) * 3);
  auto [q11, q12, q22] =
      choleskyToCov(q_raw.select(1, 0), q_raw.select(1, 1), q_raw.select(1, 2), eps);
  auto [r11, r12, r22] =
      choleskyToCov(r_raw.select(1, 0), r_raw.select(1, 1), r_raw.select(1, 2), eps);
  const FilterState o = kalmanUpdate(
      kalmanPredict(FilterState{p, v, ppp, ppv, pvv}, u, q11, q12, q22, dt), tp, tv, r11, r12, r22);
  // Random output weights: the incoming gradients.
  std::vector<torch::Tensor> w;
  for (int i = 0; i < 5; ++i) w.push_back(torch::randn(shape, kD));
  ((o.p * w[0]).sum() + (o.v * w[1]).sum() + (o.Ppp * w[2]).sum() + (o.Ppv * w[3]).sum() +
   (o.Pvv * w[4]).sum())
      .backward();
  const auto el = [](const torch::Tensor& t) { return t.contiguous().data_ptr<double>(); };
  const torch::Tensor u_full = u.detach().expand(shape).contiguous();
  const torch::Tensor Q = q_raw.detach().contiguous(), R = r_raw.detach().contiguous();
  const double *pp_ = el(p), *vv_ = el(v), *a_ = el(ppp), *b_ = el(ppv), *c_ = el(pvv),
               *u_ = el(u_full), *q_ = el(Q), *rr_ = el(R), *tp_ = el(tp), *tv_ = el(tv);
  std::vector<const double*> g;
  for (auto& t : w) g.push_back(el(t));
  torch::Tensor du = torch::zeros(shape, kD);
  double* du_ = du.data_ptr<double>();
  const auto softplus = [](double x) { return std::log1p(std::exp(x)); };
  const auto sigmoid = [](double x) { return 1.0 / (1.0 + std::exp(-x)); };
  double worst = 0.0;
  const auto check = [&](double got, const torch::Tensor& grad, int64_t i) {
    const double want = grad.contiguous().data_ptr<double>()[i];
    worst = std::max(worst, std::abs(got - want) / (1.0 + std::abs(want)));
  };
  const int64_t E = N * L * 2;
  for (int64_t b = 0; b < B; ++b) {
    for (int64_t e = 0; e < E; ++e) {
      const int64_t i = b * E + e, qi = b * 3 * E + e;
      const double ql11 = softplus(q_[qi]) + eps, ql21 = q_[qi + E],
                   ql22 = softplus(q_[qi + 2 * E]) + eps;
      const double rl11 = softplus(rr_[qi]) + eps, rl21 = rr_[qi + E],
                   rl22 = softplus(rr_[qi + 2 * E]) + eps;
      const auto k = kernels::kalmanElementBackward<double>(
          pp_[i], vv_[i], a_[i], b_[i], c_[i], u_[i], ql11, ql21, ql22, rl11, rl21, rl22, tp_[i],
          tv_[i], dt, g[0][i], g[1][i], g[2][i], g[3][i], g[4][i]);
      check(k.p, p.grad(), i);
      check(k.v, v.grad(), i);
      check(k.pa, ppp.grad(), i);
      check(k.pb, ppv.grad(), i);
      check(k.pc, pvv.grad(), i);
      check(k.tp, tp.grad(), i);
      check(k.tv, tv.grad(), i);
      check(k.ql11 * sigmoid(q_[qi]), q_raw.grad(), qi);
      check(k.ql21, q_raw.grad(), qi + E);
      check(k.ql22 * sigmoid(q_[qi + 2 * E]), q_raw.grad(), qi + 2 * E);
      check(k.rl11 * sigmoid(rr_[qi]), r_raw.grad(), qi);
      check(k.rl21, r_raw.grad(), qi + E);
      check(k.rl22 * sigmoid(rr_[qi + 2 * E]), r_raw.grad(), qi + 2 * E);
      du_[i] = k.u;
    }
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_LT((du.sum(2, true) - u.grad()).abs().max().item<double>(),
            1e-9 * (1.0 + u.grad().abs().max().item<double>()));

  // The layer's training step in float: the same loss and gradients with
  // the fused step as with autograd through the tensor algebra.
  const int64_t H = 20;
  FilterLayer f(FilterLayerOptions(N, L, dt).noise_hidden(16).r_innovation(true));
  {
    // Weights of 0.05: at 0.2 the innovation input (asinh of 2 cm units)
    // makes this random filter chaotic, and float rounding alone (the
    // inference kernel against the tensor algebra) grows to 0.5 m in 16 steps.
    torch::NoGradGuard ng;
    for (auto& prm : f->named_parameters()) prm.value().normal_(0.0, 0.05);
  }
  const auto opts = torch::TensorOptions().dtype(torch::kFloat);
  const torch::Tensor p_meas = torch::randn({B, H, N, 2}, opts) * 20,
                      v_meas = torch::randn({B, H, N, 2}, opts) * 5,
                      a_meas0 = torch::randn({B, H, N, 2}, opts);
  const torch::Tensor tp0 = torch::randn({B, H, L, N, 2}, opts) * 30,
                      tv0 = torch::randn({B, H, L, N, 2}, opts) * 5;
  const auto run = [&](bool fused) {
    f->options.fused_training(fused);
    f->zero_grad();
    // The measured acceleration too, held over the horizon as U: its
    // gradient is the kernel's summed over L.
    const torch::Tensor a = leaf(tp0), b = leaf(tv0), a_meas = leaf(a_meas0);
    const FilterOutput out = f->forward(a, b, p_meas, v_meas, a_meas);
    const torch::Tensor loss = (out.p - a).square().mean() + out.var.log().mean();
    loss.backward();
    std::vector<torch::Tensor> grads{a.grad(), b.grad(), a_meas.grad()};
    for (auto& prm : f->parameters()) grads.push_back(prm.grad().clone());
    return std::make_pair(loss.item<double>(), grads);
  };
  const auto [loss_fused, g_fused] = run(true);
  const auto [loss_ref, g_ref] = run(false);
  EXPECT_NEAR(loss_fused, loss_ref, 1e-5 * std::abs(loss_ref));
  ASSERT_EQ(g_fused.size(), g_ref.size());
  EXPECT_FALSE(torch::equal(g_fused[0], g_ref[0])) << "the fused step did not run";
  // Measured: within 4.5e-5 of each gradient's largest entry (float
  // rounding carried through 20 steps); 5e-4 leaves a margin.
  for (size_t i = 0; i < g_ref.size(); ++i) {
    const double scale = g_ref[i].abs().max().item<double>();
    EXPECT_GT(scale, 0.0) << "gradient " << i;
    EXPECT_LT((g_fused[i] - g_ref[i]).abs().max().item<double>(), 5e-4 * scale) << "gradient " << i;
  }
}

TEST(FilterLayer, GradientsReachLstmQAndLstmRAndMatchFiniteDifferences) {
  torch::manual_seed(3);
  const ModelConfig c = tinyConfig();
  auto model = std::make_shared<IaknnModel>(c, true);
  model->to(torch::kDouble);
  model->eval();  // dropout off, batch norm fixed: a deterministic function
  // Spread the tiny initial LSTM weights so the check is not trivially 0.
  {
    torch::NoGradGuard g;
    for (auto& p : model->named_parameters()) {
      if (p.key().find("lstm_") != std::string::npos) p.value().normal_(0.0, 0.3);
    }
  }
  const BatchTensors b = tinyBatch(c, 3);
  torch::Tensor loss = model->loss(b, 0);
  loss.backward();
  int checked = 0;
  for (auto& p : model->named_parameters()) {
    const std::string& name = p.key();
    if (name.find("lstm_q") == std::string::npos && name.find("lstm_r") == std::string::npos)
      continue;
    torch::Tensor w = p.value();
    ASSERT_TRUE(w.grad().defined()) << name;
    EXPECT_GT(w.grad().abs().sum().item<double>(), 0.0) << name << " gets no gradient";
    // Central differences on a few entries.
    torch::Tensor flat = w.view(-1);
    for (int64_t i : {int64_t{0}, flat.numel() / 2, flat.numel() - 1}) {
      const double h = 1e-6;
      double up, down;
      {
        torch::NoGradGuard g;
        const double orig = flat[i].item<double>();
        flat[i].fill_(orig + h);
        up = model->loss(b, 0).item<double>();
        flat[i].fill_(orig - h);
        down = model->loss(b, 0).item<double>();
        flat[i].fill_(orig);
      }
      const double numeric = (up - down) / (2 * h);
      const double analytic = w.grad().view(-1)[i].item<double>();
      EXPECT_NEAR(analytic, numeric, 1e-6 + 1e-4 * std::abs(numeric)) << name << "[" << i << "]";
      ++checked;
    }
  }
  EXPECT_GE(checked, 12);
}

}  // namespace
}  // namespace iaknn::predictor
