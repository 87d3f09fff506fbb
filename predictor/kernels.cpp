#include "predictor/kernels.h"

#include <algorithm>

#include "predictor/fast_math.h"

namespace iaknn::predictor::kernels {

// An AVX2 clone (8 floats a vector, chosen at load time on CPUs that have
// it) beside the baseline SSE2 one. Not FMA: both clones round every
// operation alike, so results do not depend on the CPU.
#define IAKNN_KERNEL __attribute__((target_clones("avx512f", "avx2", "default")))

IAKNN_KERNEL void lstmCellStep(const float* gates, const float* gx, float* c, float* h,
                               int64_t rows, int64_t hidden, int64_t h_stride) {
  const int64_t H = hidden;
  for (int64_t r = 0; r < rows; ++r) {
    const float* __restrict g = gates + r * 4 * H;
    const float* __restrict x = gx + r * 4 * H;
    float* __restrict cr = c + r * H;
    float* __restrict hr = h + r * h_stride;
#pragma GCC ivdep
    for (int64_t j = 0; j < H; ++j) {
      // gates = W_hh h + b_hh, then + (W_ih x + b_ih), as ATen adds them.
      const float i = fastmath::sigmoid(g[j] + x[j]);
      const float f = fastmath::sigmoid(g[H + j] + x[H + j]);
      const float cell = fastmath::tanh(g[2 * H + j] + x[2 * H + j]);
      const float o = fastmath::sigmoid(g[3 * H + j] + x[3 * H + j]);
      const float cn = f * cr[j] + i * cell;
      cr[j] = cn;
      hr[j] = o * fastmath::tanh(cn);
    }
  }
}

IAKNN_KERNEL void filterStepScene(const FilterScene& f, int64_t E, float dt, float eps_q,
                                  float eps_r) {
  // __restrict and ivdep: without them GCC does not vectorise a loop over
  // this many pointers (it gives up on the runtime alias checks).
  const float* __restrict p = f.p, * __restrict v = f.v, * __restrict pa = f.ppp, * __restrict pb = f.ppv, * __restrict pc = f.pvv, * __restrict uu = f.u, * __restrict q = f.q_raw, * __restrict r = f.r_raw, * __restrict tp = f.tp, * __restrict tv = f.tv;
  float* __restrict op = f.out_p, * __restrict ov = f.out_v, * __restrict oa = f.out_ppp, * __restrict ob = f.out_ppv, * __restrict oc = f.out_pvv;
#pragma GCC ivdep
  for (int64_t e = 0; e < E; ++e) {
    // choleskyToCov: [l11 0; l21 l22] times its transpose.
    const Cholesky lq = choleskyAt(q, E, e, eps_q), lr = choleskyAt(r, E, e, eps_r);
    const KalmanElement k =
        kalmanElement(p[e], v[e], pa[e], pb[e], pc[e], uu[e], lq.l11 * lq.l11, lq.l11 * lq.l21,
                      lq.l21 * lq.l21 + lq.l22 * lq.l22, lr.l11 * lr.l11, lr.l11 * lr.l21,
                      lr.l21 * lr.l21 + lr.l22 * lr.l22, tp[e], tv[e], dt);
    op[e] = k.p;
    ov[e] = k.v;
    oa[e] = k.ppp;
    ob[e] = k.ppv;
    oc[e] = k.pvv;
  }
}

IAKNN_KERNEL void filterStepSceneBackward(const FilterScene& f, const FilterSceneGrad& g, int64_t E,
                                          float dt, float eps_q, float eps_r) {
  const float* __restrict p = f.p, * __restrict v = f.v, * __restrict pa = f.ppp, * __restrict pb = f.ppv, * __restrict pc = f.pvv, * __restrict uu = f.u, * __restrict q = f.q_raw, * __restrict r = f.r_raw, * __restrict tp = f.tp, * __restrict tv = f.tv;
  const float* __restrict gp = g.g_p, * __restrict gv = g.g_v, * __restrict ga = g.g_ppp, * __restrict gb = g.g_ppv, * __restrict gc = g.g_pvv;
  float* __restrict dp = g.d_p, * __restrict dv = g.d_v, * __restrict da = g.d_ppp, * __restrict db = g.d_ppv, * __restrict dc = g.d_pvv, * __restrict du = g.d_u, * __restrict dq = g.d_q_raw, * __restrict dr = g.d_r_raw, * __restrict dtp = g.d_tp, * __restrict dtv = g.d_tv;
#pragma GCC ivdep
  for (int64_t e = 0; e < E; ++e) {
    const Cholesky lq = choleskyAt(q, E, e, eps_q), lr = choleskyAt(r, E, e, eps_r);
    const KalmanElementGrad<float> k = kalmanElementBackward<float>(
        p[e], v[e], pa[e], pb[e], pc[e], uu[e], lq.l11, lq.l21, lq.l22, lr.l11, lr.l21, lr.l22,
        tp[e], tv[e], dt, gp[e], gv[e], ga[e], gb[e], gc[e]);
    dp[e] = k.p;
    dv[e] = k.v;
    da[e] = k.pa;
    db[e] = k.pb;
    dc[e] = k.pc;
    du[e] = k.u;
    dtp[e] = k.tp;
    dtv[e] = k.tv;
    // softplus' = sigmoid.
    dq[e] = k.ql11 * fastmath::sigmoid(q[e]);
    dq[E + e] = k.ql21;
    dq[2 * E + e] = k.ql22 * fastmath::sigmoid(q[2 * E + e]);
    dr[e] = k.rl11 * fastmath::sigmoid(r[e]);
    dr[E + e] = k.rl21;
    dr[2 * E + e] = k.rl22 * fastmath::sigmoid(r[2 * E + e]);
  }
}

IAKNN_KERNEL void noiseInputScene(const NoiseInputScene& f, int64_t N, int64_t L, float dt,
                                  float half_dt2, float ps, float vs, float* scratch) {
  const int64_t E = N * L * 2;
  float* __restrict pp = scratch;  // prior mean S⁻, [N, L, 2]
  float* __restrict pv = pp + E;
  float* __restrict ip = pv + E;  // squashed innovation T − S⁻
  float* __restrict iv = ip + E;
  const float* __restrict p = f.p, * __restrict v = f.v, * __restrict t_p = f.tp, * __restrict t_v = f.tv;
  for (int64_t n = 0; n < N; ++n) {
    // The forward's s.p + dt s.v + ½dt² u and s.v + dt u, u per axis.
    const float u0 = f.u[2 * n], u1 = f.u[2 * n + 1];
    for (int64_t e = n * 2 * L; e < (n + 1) * 2 * L; e += 2) {
      pp[e] = p[e] + dt * v[e] + half_dt2 * u0;
      pp[e + 1] = p[e + 1] + dt * v[e + 1] + half_dt2 * u1;
      pv[e] = v[e] + dt * u0;
      pv[e + 1] = v[e + 1] + dt * u1;
    }
  }
  float* __restrict q = f.q_in;
  float* __restrict r = f.r_in;
  // cat({pos, vel}, -1) of [N, L, 2] blocks: [N, L, 4] rows.
  for (int64_t j = 0; j < N * L; ++j) {
    q[4 * j] = pp[2 * j] * ps;
    q[4 * j + 1] = pp[2 * j + 1] * ps;
    q[4 * j + 2] = pv[2 * j] * vs;
    q[4 * j + 3] = pv[2 * j + 1] * vs;
    r[4 * j] = t_p[2 * j] * ps;
    r[4 * j + 1] = t_p[2 * j + 1] * ps;
    r[4 * j + 2] = t_v[2 * j] * vs;
    r[4 * j + 3] = t_v[2 * j + 1] * vs;
  }
  if (f.resid == nullptr) return;
    // squash(x) = asinh(50 x) / 4 (FilterLayerImpl::forward).
#pragma GCC ivdep
  for (int64_t e = 0; e < E; ++e) {
    ip[e] = fastmath::asinh((t_p[e] - pp[e]) * 50.0f) * 0.25f;
    iv[e] = fastmath::asinh((t_v[e] - pv[e]) * 50.0f) * 0.25f;
  }
  float* __restrict ri = r + 2 * E;
  for (int64_t j = 0; j < N * L; ++j) {
    ri[4 * j] = ip[2 * j];
    ri[4 * j + 1] = ip[2 * j + 1];
    ri[4 * j + 2] = iv[2 * j];
    ri[4 * j + 3] = iv[2 * j + 1];
  }
  std::copy(f.resid, f.resid + 4 * N, r + 4 * E);
}

IAKNN_KERNEL void integrateMotionScene(const float* a, const float* p0, const float* v0, float* p,
                                       float* v, int64_t N, int64_t L, float dt, float half_dt2) {
  constexpr int64_t kMaxLanes = 64;  // 2 N (agents × axes); more falls back to chunks
  for (int64_t j0 = 0; j0 < 2 * N; j0 += kMaxLanes) {
    const int64_t lanes = std::min(kMaxLanes, 2 * N - j0);
    double sum_a[kMaxLanes], sum_s[kMaxLanes];
    float v_before[kMaxLanes];
    for (int64_t j = 0; j < lanes; ++j) {
      sum_a[j] = 0.0;
      sum_s[j] = 0.0;
      v_before[j] = v0[j0 + j];
    }
    for (int64_t l = 0; l < L; ++l) {
      const float* __restrict al = a + l * 2 * N + j0;
      for (int64_t j = 0; j < lanes; ++j) {
        const int64_t jj = j0 + j;
        // Element (n, axis) = jj of frame l, stored at (n, l, axis).
        const int64_t out = (jj >> 1) * 2 * L + l * 2 + (jj & 1);
        sum_a[j] += al[j];
        const float vl = v0[jj] + dt * static_cast<float>(sum_a[j]);
        sum_s[j] += v_before[j] * dt + half_dt2 * al[j];
        p[out] = p0[jj] + static_cast<float>(sum_s[j]);
        v[out] = vl;
        v_before[j] = vl;
      }
    }
  }
}

}  // namespace iaknn::predictor::kernels
