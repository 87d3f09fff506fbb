// predictor/kernels.h: whichever clone the CPU dispatches to (AVX-512,
// AVX2 or SSE2) gives the bits of the plain scalar formulas, computed here
// one element at a time; and the motion kernel integrates exactly.
#include "predictor/kernels.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "predictor/fast_math.h"

namespace iaknn::predictor {
namespace {

namespace fm = fastmath;

std::vector<float> randomFloats(size_t n, float sigma, uint32_t seed, float mean = 0.0f) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> d(mean, sigma);
  std::vector<float> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

// Bitwise equality (EXPECT_EQ on floats would also pass -0 against +0).
int mismatches(const std::vector<float>& a, const std::vector<float>& b) {
  int n = 0;
  for (size_t i = 0; i < a.size(); ++i) n += std::memcmp(&a[i], &b[i], sizeof(float)) != 0;
  return n;
}

TEST(Kernels, LstmCellStepGivesTheScalarFormulasBits) {
  const int64_t rows = 37, H = 32, stride = 3 * H;  // h rows strided, as the decoder writes them
  const auto gates = randomFloats(rows * 4 * H, 3.0f, 1), gx = randomFloats(rows * 4 * H, 2.0f, 2);
  std::vector<float> c = randomFloats(rows * H, 1.5f, 3), c_ref = c;
  std::vector<float> h(rows * stride, -7.0f), h_ref = h;
  kernels::lstmCellStep(gates.data(), gx.data(), c.data(), h.data(), rows, H, stride);
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t j = 0; j < H; ++j) {
      const float* g = gates.data() + r * 4 * H;
      const float* x = gx.data() + r * 4 * H;
      const float i = fm::sigmoid(g[j] + x[j]), f = fm::sigmoid(g[H + j] + x[H + j]);
      const float cell = fm::tanh(g[2 * H + j] + x[2 * H + j]);
      const float o = fm::sigmoid(g[3 * H + j] + x[3 * H + j]);
      float& cr = c_ref[r * H + j];
      cr = f * cr + i * cell;
      h_ref[r * stride + j] = o * fm::tanh(cr);
    }
  }
  EXPECT_EQ(mismatches(c, c_ref), 0);
  EXPECT_EQ(mismatches(h, h_ref), 0);  // and the gaps between rows untouched
}

TEST(Kernels, FilterStepSceneGivesTheScalarFormulasBits) {
  const int64_t E = 6 * 50 * 2;
  const auto p = randomFloats(E, 30.0f, 4), v = randomFloats(E, 10.0f, 5),
             u = randomFloats(E, 1.0f, 6);
  const auto ppp = randomFloats(E, 0.5f, 7, 2.0f), pvv = randomFloats(E, 0.3f, 8, 1.0f);
  auto ppv = randomFloats(E, 0.1f, 9);
  const auto q = randomFloats(3 * E, 2.0f, 10), r = randomFloats(3 * E, 2.0f, 11);
  const auto tp = randomFloats(E, 30.0f, 12), tv = randomFloats(E, 10.0f, 13);
  std::vector<float> op(E), ov(E), oa(E), ob(E), oc(E);
  kernels::FilterScene f{p.data(),  v.data(),  ppp.data(), ppv.data(), pvv.data(),
                         u.data(),  q.data(),  r.data(),   tp.data(),  tv.data(),
                         op.data(), ov.data(), oa.data(),  ob.data(),  oc.data()};
  const float dt = 0.1f, eps_q = 1e-4f, eps_r = 1e-4f;
  kernels::filterStepScene(f, E, dt, eps_q, eps_r);
  std::vector<float> rp(E), rv(E), ra(E), rb(E), rc(E);
  for (int64_t e = 0; e < E; ++e) {
    const float q11 = fm::softplus(q[e]) + eps_q, q21 = q[E + e],
                q22 = fm::softplus(q[2 * E + e]) + eps_q;
    const float r11 = fm::softplus(r[e]) + eps_r, r21 = r[E + e],
                r22 = fm::softplus(r[2 * E + e]) + eps_r;
    const auto k = kernels::kalmanElement(p[e], v[e], ppp[e], ppv[e], pvv[e], u[e], q11 * q11,
                                          q11 * q21, q21 * q21 + q22 * q22, r11 * r11, r11 * r21,
                                          r21 * r21 + r22 * r22, tp[e], tv[e], dt);
    rp[e] = k.p;
    rv[e] = k.v;
    ra[e] = k.ppp;
    rb[e] = k.ppv;
    rc[e] = k.pvv;
  }
  EXPECT_EQ(mismatches(op, rp), 0);
  EXPECT_EQ(mismatches(ov, rv), 0);
  EXPECT_EQ(mismatches(oa, ra), 0);
  EXPECT_EQ(mismatches(ob, rb), 0);
  EXPECT_EQ(mismatches(oc, rc), 0);
}

TEST(Kernels, NoiseInputSceneGivesTheScalarFormulasBits) {
  const int64_t N = 6, L = 50, E = N * L * 2;
  const auto p = randomFloats(E, 30.0f, 14), v = randomFloats(E, 10.0f, 15);
  const auto u = randomFloats(2 * N, 1.0f, 16), resid = randomFloats(4 * N, 0.5f, 17);
  // T near the prior (centimetres to metres off), where the squash matters.
  auto tp = randomFloats(E, 0.5f, 18), tv = randomFloats(E, 0.2f, 19);
  for (int64_t e = 0; e < E; ++e) {
    tp[e] += p[e];
    tv[e] += v[e];
  }
  const float dt = 0.1f, h = 0.005f, ps = 1.0f / 50, vs = 1.0f / 30;
  for (const bool innovation : {false, true}) {
    SCOPED_TRACE(innovation ? "innovation" : "paper's input");
    std::vector<float> q(2 * E), r(innovation ? 4 * E + 4 * N : 2 * E), scratch(4 * E);
    kernels::NoiseInputScene f{p.data(),  v.data(),  u.data(),
                               tp.data(), tv.data(), innovation ? resid.data() : nullptr,
                               q.data(),  r.data()};
    kernels::noiseInputScene(f, N, L, dt, h, ps, vs, scratch.data());
    std::vector<float> q_ref(q.size()), r_ref(r.size());
    for (int64_t n = 0; n < N; ++n) {
      for (int64_t l = 0; l < L; ++l) {
        for (int a = 0; a < 2; ++a) {
          const int64_t e = (n * L + l) * 2 + a, j = n * L + l;
          const float pp = p[e] + dt * v[e] + h * u[2 * n + a], pv = v[e] + dt * u[2 * n + a];
          q_ref[4 * j + a] = pp * ps;
          q_ref[4 * j + 2 + a] = pv * vs;
          r_ref[4 * j + a] = tp[e] * ps;
          r_ref[4 * j + 2 + a] = tv[e] * vs;
          if (innovation) {
            r_ref[2 * E + 4 * j + a] = fm::asinh((tp[e] - pp) * 50.0f) * 0.25f;
            r_ref[2 * E + 4 * j + 2 + a] = fm::asinh((tv[e] - pv) * 50.0f) * 0.25f;
          }
        }
      }
    }
    if (innovation) std::copy(resid.begin(), resid.end(), r_ref.begin() + 4 * E);
    EXPECT_EQ(mismatches(q, q_ref), 0);
    EXPECT_EQ(mismatches(r, r_ref), 0);
  }
}

TEST(Kernels, MotionSceneIntegratesConstantAccelerationExactly) {
  const int64_t N = 6, L = 50;
  const float dt = 0.1f;
  const auto p0 = randomFloats(2 * N, 20.0f, 20), v0 = randomFloats(2 * N, 10.0f, 21);
  const auto a1 = randomFloats(2 * N, 1.0f, 22);
  std::vector<float> a(L * 2 * N);
  for (int64_t l = 0; l < L; ++l) std::copy(a1.begin(), a1.end(), a.begin() + l * 2 * N);
  std::vector<float> p(2 * N * L), v(2 * N * L);
  kernels::integrateMotionScene(a.data(), p0.data(), v0.data(), p.data(), v.data(), N, L, dt,
                                0.5f * dt * dt);
  double worst_p = 0, worst_v = 0;
  for (int64_t n = 0; n < N; ++n) {
    for (int64_t l = 0; l < L; ++l) {
      for (int ax = 0; ax < 2; ++ax) {
        const int64_t j = 2 * n + ax;
        const double t = (l + 1) * double(dt);  // frame l is t0 + (l + 1) dt
        const double pe = p0[j] + v0[j] * t + 0.5 * a1[j] * t * t, ve = v0[j] + a1[j] * t;
        const int64_t out = (n * L + l) * 2 + ax;  // the filter's layout [N, L, 2]
        worst_p = std::max(worst_p, std::abs(p[out] - pe) / std::max(1.0, std::abs(pe)));
        worst_v = std::max(worst_v, std::abs(v[out] - ve) / std::max(1.0, std::abs(ve)));
      }
    }
  }
  // Float inputs and outputs: a few float roundings (2^-24 ≈ 6e-8) each.
  EXPECT_LT(worst_p, 1e-6);
  EXPECT_LT(worst_v, 1e-6);
}

}  // namespace
}  // namespace iaknn::predictor
