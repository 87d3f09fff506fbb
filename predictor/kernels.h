#pragma once
// The inner loops of IaKNN's inference path on raw float arrays, without
// torch, in their own translation unit compiled with -fno-math-errno and
// -fno-trapping-math so that GCC vectorises them (neither changes a result:
// errno is never read and no floating-point trap is enabled). layers.cpp
// calls them with the tensors' pointers.
#include <cstdint>

#include "predictor/fast_math.h"

namespace iaknn::predictor::kernels {

// One element of kalmanPredict then kalmanUpdate (Joseph form), the
// algebra of those functions operation for operation: the intermediates, in
// the one order that kalmanElement and its reverse mode share.
template <class T>
struct KalmanForward {
  T pp, pv, a, b, c, s11, s12, s22, det, i11, i12, i22, k11, k12, k21, k22, yp, yv;
  T a11, a12, a21, a22, m11, m12, m21, m22, n11, n12, n21, n22;
};

// always_inline: the kernel loops vectorise only with the bodies inlined.
template <class T>
__attribute__((always_inline)) inline KalmanForward<T> kalmanForward(T p, T v, T pa, T pb, T pc,
                                                                     T u, T qa, T qb, T qc, T r11,
                                                                     T r12, T r22, T tp, T tv,
                                                                     T dt) {
  KalmanForward<T> f;
  const T half_dt2 = T(0.5) * dt * dt;
  // Predict (kalmanPredict).
  f.pp = p + dt * v + half_dt2 * u;
  f.pv = v + dt * u;
  f.a = pa + T(2) * dt * pb + dt * dt * pc + qa;
  f.b = pb + dt * pc + qb;
  f.c = pc + qc;
  // Update (kalmanUpdate).
  f.s11 = f.a + r11;
  f.s12 = f.b + r12;
  f.s22 = f.c + r22;
  f.det = f.s11 * f.s22 - f.s12 * f.s12;
  f.i11 = f.s22 / f.det;
  f.i12 = -f.s12 / f.det;
  f.i22 = f.s11 / f.det;
  f.k11 = f.a * f.i11 + f.b * f.i12;
  f.k12 = f.a * f.i12 + f.b * f.i22;
  f.k21 = f.b * f.i11 + f.c * f.i12;
  f.k22 = f.b * f.i12 + f.c * f.i22;
  f.yp = tp - f.pp;
  f.yv = tv - f.pv;
  f.a11 = T(1) - f.k11;
  f.a12 = -f.k12;
  f.a21 = -f.k21;
  f.a22 = T(1) - f.k22;
  f.m11 = f.a11 * f.a + f.a12 * f.b;
  f.m12 = f.a11 * f.b + f.a12 * f.c;
  f.m21 = f.a21 * f.a + f.a22 * f.b;
  f.m22 = f.a21 * f.b + f.a22 * f.c;
  f.n11 = f.k11 * r11 + f.k12 * r12;
  f.n12 = f.k11 * r12 + f.k12 * r22;
  f.n21 = f.k21 * r11 + f.k22 * r12;
  f.n22 = f.k21 * r12 + f.k22 * r22;
  return f;
}

struct KalmanElement {
  float p, v, ppp, ppv, pvv;
};
inline KalmanElement kalmanElement(float p, float v, float pa, float pb, float pc, float u,
                                   float qa, float qb, float qc, float r11, float r12, float r22,
                                   float tp, float tv, float dt) {
  const KalmanForward<float> f =
      kalmanForward<float>(p, v, pa, pb, pc, u, qa, qb, qc, r11, r12, r22, tp, tv, dt);
  KalmanElement o;
  o.p = f.pp + f.k11 * f.yp + f.k12 * f.yv;
  o.v = f.pv + f.k21 * f.yp + f.k22 * f.yv;
  o.ppp = f.m11 * f.a11 + f.m12 * f.a12 + f.n11 * f.k11 + f.n12 * f.k12;
  o.ppv = 0.5f * ((f.m11 * f.a21 + f.m12 * f.a22 + f.n11 * f.k21 + f.n12 * f.k22) +
                  (f.m21 * f.a11 + f.m22 * f.a12 + f.n21 * f.k11 + f.n22 * f.k12));
  o.pvv = f.m21 * f.a21 + f.m22 * f.a22 + f.n21 * f.k21 + f.n22 * f.k22;
  return o;
}

// A Cholesky factor [l11 0; l21 l22] from its raw [3, E] array at element
// e, the diagonal through softplus (choleskyToCov).
struct Cholesky {
  float l11, l21, l22;
};
__attribute__((always_inline)) inline Cholesky choleskyAt(const float* raw, int64_t E, int64_t e,
                                                          float eps) {
  return {fastmath::softplus(raw[e]) + eps, raw[E + e], fastmath::softplus(raw[2 * E + e]) + eps};
}

// Reverse mode of one filter element, for training: the gradients of
// kalmanElement's inputs given those of its outputs (g_*), with Q and R
// given by their Cholesky factors (l11, l21, l22; Q = L Lᵀ as
// choleskyToCov). The forward's intermediates are recomputed, not stored.
// T is float in the kernels and double in the tests, which hold it to
// autograd through kalmanPredict, kalmanUpdate and choleskyToCov.
template <class T>
struct KalmanElementGrad {
  T p, v, pa, pb, pc, u, ql11, ql21, ql22, rl11, rl21, rl22, tp, tv;
};

template <class T>
__attribute__((always_inline)) inline KalmanElementGrad<T> kalmanElementBackward(
    T p, T v, T pa, T pb, T pc, T u, T ql11, T ql21, T ql22, T rl11, T rl21, T rl22, T tp, T tv,
    T dt, T g_op, T g_ov, T g_oa, T g_ob, T g_oc) {
  const T half_dt2 = T(0.5) * dt * dt;
  const T qa = ql11 * ql11, qb = ql11 * ql21, qc = ql21 * ql21 + ql22 * ql22;
  const T r11 = rl11 * rl11, r12 = rl11 * rl21, r22 = rl21 * rl21 + rl22 * rl22;
  // The forward's intermediates, recomputed as kalmanElement computes them.
  const KalmanForward<T> f =
      kalmanForward<T>(p, v, pa, pb, pc, u, qa, qb, qc, r11, r12, r22, tp, tv, dt);
  const T a = f.a, b = f.b, c = f.c, s11 = f.s11, s12 = f.s12, s22 = f.s22, det = f.det;
  const T i11 = f.i11, i12 = f.i12, i22 = f.i22, k11 = f.k11, k12 = f.k12, k21 = f.k21, k22 = f.k22,
          yp = f.yp, yv = f.yv;
  const T a11 = f.a11, a12 = f.a12, a21 = f.a21, a22 = f.a22, m11 = f.m11, m12 = f.m12, m21 = f.m21,
          m22 = f.m22, n11 = f.n11, n12 = f.n12, n21 = f.n21, n22 = f.n22;
  // Covariance outputs: Ppv is the mean of the two off-diagonal products.
  const T gh = T(0.5) * g_ob;
  const T g_m11 = g_oa * a11 + gh * a21, g_m12 = g_oa * a12 + gh * a22;
  const T g_m21 = gh * a11 + g_oc * a21, g_m22 = gh * a12 + g_oc * a22;
  const T g_n11 = g_oa * k11 + gh * k21, g_n12 = g_oa * k12 + gh * k22;
  const T g_n21 = gh * k11 + g_oc * k21, g_n22 = gh * k12 + g_oc * k22;
  T g_a11 = g_oa * m11 + gh * m21, g_a12 = g_oa * m12 + gh * m22;
  T g_a21 = gh * m11 + g_oc * m21, g_a22 = gh * m12 + g_oc * m22;
  T g_k11 = g_oa * n11 + gh * n21, g_k12 = g_oa * n12 + gh * n22;
  T g_k21 = gh * n11 + g_oc * n21, g_k22 = gh * n12 + g_oc * n22;
  // N = K R.
  g_k11 += g_n11 * r11 + g_n12 * r12;
  g_k12 += g_n11 * r12 + g_n12 * r22;
  g_k21 += g_n21 * r11 + g_n22 * r12;
  g_k22 += g_n21 * r12 + g_n22 * r22;
  T g_r11 = g_n11 * k11 + g_n21 * k21;
  T g_r12 = g_n11 * k12 + g_n12 * k11 + g_n21 * k22 + g_n22 * k21;
  T g_r22 = g_n12 * k12 + g_n22 * k22;
  // M = (I - K) P⁻.
  g_a11 += g_m11 * a + g_m12 * b;
  g_a12 += g_m11 * b + g_m12 * c;
  g_a21 += g_m21 * a + g_m22 * b;
  g_a22 += g_m21 * b + g_m22 * c;
  T g_a = g_m11 * a11 + g_m21 * a21;
  T g_b = g_m11 * a12 + g_m12 * a11 + g_m21 * a22 + g_m22 * a21;
  T g_c = g_m12 * a12 + g_m22 * a22;
  g_k11 -= g_a11;
  g_k12 -= g_a12;
  g_k21 -= g_a21;
  g_k22 -= g_a22;
  // Means.
  g_k11 += g_op * yp;
  g_k12 += g_op * yv;
  g_k21 += g_ov * yp;
  g_k22 += g_ov * yv;
  const T g_yp = g_op * k11 + g_ov * k21, g_yv = g_op * k12 + g_ov * k22;
  const T g_pp = g_op - g_yp, g_pv = g_ov - g_yv;
  // K = P⁻ S⁻¹.
  g_a += g_k11 * i11 + g_k12 * i12;
  g_b += g_k11 * i12 + g_k12 * i22 + g_k21 * i11 + g_k22 * i12;
  g_c += g_k21 * i12 + g_k22 * i22;
  const T g_i11 = g_k11 * a + g_k21 * b;
  const T g_i12 = g_k11 * b + g_k12 * a + g_k21 * c + g_k22 * b;
  const T g_i22 = g_k12 * b + g_k22 * c;
  // S⁻¹ through det.
  const T g_det = -(g_i11 * i11 + g_i12 * i12 + g_i22 * i22) / det;
  const T g_s11 = g_i22 / det + g_det * s22;
  const T g_s22 = g_i11 / det + g_det * s11;
  const T g_s12 = -g_i12 / det - T(2) * g_det * s12;
  g_a += g_s11;
  g_b += g_s12;
  g_c += g_s22;
  g_r11 += g_s11;
  g_r12 += g_s12;
  g_r22 += g_s22;
  // Predict.
  KalmanElementGrad<T> o;
  o.p = g_pp;
  o.v = dt * g_pp + g_pv;
  o.u = half_dt2 * g_pp + dt * g_pv;
  o.pa = g_a;
  o.pb = T(2) * dt * g_a + g_b;
  o.pc = dt * dt * g_a + dt * g_b + g_c;
  o.tp = g_yp;
  o.tv = g_yv;
  // Q = Lq Lqᵀ (g_qa = g_a, g_qb = g_b, g_qc = g_c) and R = Lr Lrᵀ.
  o.ql11 = T(2) * ql11 * g_a + ql21 * g_b;
  o.ql21 = ql11 * g_b + T(2) * ql21 * g_c;
  o.ql22 = T(2) * ql22 * g_c;
  o.rl11 = T(2) * rl11 * g_r11 + rl21 * g_r12;
  o.rl21 = rl11 * g_r12 + T(2) * rl21 * g_r22;
  o.rl22 = T(2) * rl22 * g_r22;
  return o;
}

// One LSTM step for `rows` rows after the products: gates (W_hh h + b_hh)
// and gx (W_ih x + b_ih), each [rows, 4 hidden] in i, f, g, o order;
// c [rows, hidden] updated in place, c = σ(f) c + σ(i) tanh(g); h (row r at
// h + r * h_stride) = σ(o) tanh(c). ATen's cell, with fastmath's functions.
void lstmCellStep(const float* gates, const float* gx, float* c, float* h, int64_t rows,
                  int64_t hidden, int64_t h_stride);

// One scene of fusedFilterStep: E = N·L·2 elements, every array [N, L, 2]
// except q_raw and r_raw, [3, N, L, 2] (l11_raw, l21, l22_raw).
struct FilterScene {
  const float *p, *v, *ppp, *ppv, *pvv, *u, *q_raw, *r_raw, *tp, *tv;
  float *out_p, *out_v, *out_ppp, *out_ppv, *out_pvv;
};
void filterStepScene(const FilterScene& f, int64_t E, float dt, float eps_q, float eps_r);

// Reverse mode of filterStepScene: the gradients of its outputs in
// (g_p … g_pvv, [N, L, 2]) give those of its inputs: d_p … d_pvv, d_u and
// d_tp, d_tv per element ([N, L, 2]; u's is summed over L by the caller),
// d_q_raw and d_r_raw [3, N, L, 2] (through softplus on the diagonal).
struct FilterSceneGrad {
  const float *g_p, *g_v, *g_ppp, *g_ppv, *g_pvv;
  float *d_p, *d_v, *d_ppp, *d_ppv, *d_pvv, *d_u, *d_q_raw, *d_r_raw, *d_tp, *d_tv;
};
void filterStepSceneBackward(const FilterScene& f, const FilterSceneGrad& g, int64_t E, float dt,
                             float eps_q, float eps_r);

// One scene of LSTM_Q's and LSTM_R's inputs (layers.cpp, noiseInputs):
// p, v, tp, tv [N, L, 2]; u [N, 2]; resid [4N] or null (the paper's R
// input). Writes q_in [N, L, 4] = (S⁻_p ps, S⁻_v vs) and r_in [N, L, 4] =
// (T_p ps, T_v vs), then with resid the squashed innovation [N, L, 4] and
// resid. scratch: 4 N L 2 floats.
struct NoiseInputScene {
  const float *p, *v, *u, *tp, *tv, *resid;
  float *q_in, *r_in;
};
void noiseInputScene(const NoiseInputScene& f, int64_t N, int64_t L, float dt, float half_dt2,
                     float ps, float vs, float* scratch);

// The motion layer for one set of N trajectories: a [L, N, 2], p0 and v0
// [N, 2]; p, v out in the filter's layout [N, L, 2]. integrateMotion's
// expressions, its cumulative sums accumulated in double as ATen's are:
// v_l = v0 + dt Σa, p_l = p0 + Σ(v_{l-1} dt + ½dt² a).
void integrateMotionScene(const float* a, const float* p0, const float* v0, float* p, float* v,
                          int64_t N, int64_t L, float dt, float half_dt2);

}  // namespace iaknn::predictor::kernels
