#pragma once
// The inner loops of IaKNN's inference path on raw float arrays, without
// torch, in their own translation unit compiled with -fno-math-errno and
// -fno-trapping-math so that GCC vectorises them (neither changes a result:
// errno is never read and no floating-point trap is enabled). layers.cpp
// calls them with the tensors' pointers.
#include <cstdint>

namespace iaknn::predictor::kernels {

// One element of kalmanPredict then kalmanUpdate (Joseph form), the
// algebra of those functions operation for operation.
struct KalmanElement {
  float p, v, ppp, ppv, pvv;
};
inline KalmanElement kalmanElement(float p, float v, float pa, float pb, float pc, float u,
                                   float qa, float qb, float qc, float r11, float r12, float r22,
                                   float tp, float tv, float dt) {
  const float half_dt2 = 0.5f * dt * dt;
  // Predict (kalmanPredict).
  const float pp = p + dt * v + half_dt2 * u, pv = v + dt * u;
  const float a = pa + 2.0f * dt * pb + dt * dt * pc + qa;
  const float b = pb + dt * pc + qb;
  const float c = pc + qc;
  // Update (kalmanUpdate).
  const float s11 = a + r11, s12 = b + r12, s22 = c + r22;
  const float det = s11 * s22 - s12 * s12;
  const float i11 = s22 / det, i12 = -s12 / det, i22 = s11 / det;
  const float k11 = a * i11 + b * i12, k12 = a * i12 + b * i22;
  const float k21 = b * i11 + c * i12, k22 = b * i12 + c * i22;
  const float yp = tp - pp, yv = tv - pv;
  KalmanElement o;
  o.p = pp + k11 * yp + k12 * yv;
  o.v = pv + k21 * yp + k22 * yv;
  const float a11 = 1.0f - k11, a12 = -k12, a21 = -k21, a22 = 1.0f - k22;
  const float m11 = a11 * a + a12 * b, m12 = a11 * b + a12 * c;
  const float m21 = a21 * a + a22 * b, m22 = a21 * b + a22 * c;
  const float n11 = k11 * r11 + k12 * r12, n12 = k11 * r12 + k12 * r22;
  const float n21 = k21 * r11 + k22 * r12, n22 = k21 * r12 + k22 * r22;
  o.ppp = m11 * a11 + m12 * a12 + n11 * k11 + n12 * k12;
  o.ppv = 0.5f * ((m11 * a21 + m12 * a22 + n11 * k21 + n12 * k22) +
                  (m21 * a11 + m22 * a12 + n21 * k11 + n22 * k12));
  o.pvv = m21 * a21 + m22 * a22 + n21 * k21 + n22 * k22;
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
