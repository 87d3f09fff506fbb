#pragma once
// Elementary float functions as plain arithmetic and bit operations, so that
// GCC vectorises the inference loops that call them (libm's expf, logf,
// asinhf and tanhf are scalar calls, and ATen's vectorised ones cost a pass
// over memory per operation). No FMA and no -ffast-math: the same bits on
// every x86-64. Accurate to a few float ulps, tested against libm
// (tests/predictor/fast_math_test.cpp). No torch here.
#include <cstdint>
#include <cstring>

namespace iaknn::predictor::fastmath {

inline float fromBits(int32_t i) {
  float f;
  std::memcpy(&f, &i, sizeof f);
  return f;
}
inline int32_t toBits(float f) {
  int32_t i;
  std::memcpy(&i, &f, sizeof i);
  return i;
}

// ln 2 split so that n * kLn2Hi is exact for |n| < 2^11.
constexpr float kLn2Hi = 0.693145751953125f;
constexpr float kLn2Lo = 1.428606820309417232e-6f;
constexpr float kLog2e = 1.44269504088896341f;

// x = n ln2 + r with |r| <= ln2 / 2; n rounded to nearest by the 1.5 * 2^23
// shift (valid for the clamped range).
struct Reduced {
  float n, r;
};
inline Reduced reduce(float x) {
  const float shift = 12582912.0f;
  const float n = (x * kLog2e + shift) - shift;
  return {n, (x - n * kLn2Hi) - n * kLn2Lo};
}

// 2^n for integral n in [-126, 127], built in the exponent bits (unsigned,
// so a NaN's conversion cannot overflow a signed shift).
inline float pow2(float n) {
  const uint32_t biased = static_cast<uint32_t>(static_cast<int32_t>(n)) + 127u;
  return fromBits(static_cast<int32_t>(biased << 23));
}

// e^r - 1 for |r| <= 0.35 by its Taylor series to r^8 (truncation < 3e-9
// relative).
inline float expm1Reduced(float r) {
  const float p =
      1.0f / 2 +
      r * (1.0f / 6 +
           r * (1.0f / 24 + r * (1.0f / 120 + r * (1.0f / 720 + r * (1.0f / 5040 + r / 40320)))));
  return r + r * r * p;
}

// e^x; x clamped to [-87, 88] (the normal float range), NaN stays NaN.
inline float exp(float x) {
  x = x < -87.0f ? -87.0f : (x > 88.0f ? 88.0f : x);
  const Reduced k = reduce(x);
  return (1.0f + expm1Reduced(k.r)) * pow2(k.n);
}

// e^x - 1, accurate near 0 (relative); x clamped to [-87, 88].
inline float expm1(float x) {
  x = x < -87.0f ? -87.0f : (x > 88.0f ? 88.0f : x);
  const Reduced k = reduce(x);
  const float scale = pow2(k.n);
  return expm1Reduced(k.r) * scale + (scale - 1.0f);
}

// ln x for normal positive x: x = 2^e m with m in [√½, √2), ln m =
// 2 atanh(s), s = (m - 1) / (m + 1), |s| <= 0.172, by its series to s^11
// (truncation < 2e-11). NaN and +inf pass through.
inline float log(float x) {
  const int32_t bits = toBits(x);
  int32_t e = (bits >> 23) - 127;
  float m = fromBits((bits & 0x007fffff) | 0x3f800000);  // [1, 2)
  const bool high = m > 1.41421356f;
  m = high ? 0.5f * m : m;
  e = high ? e + 1 : e;
  const float s = (m - 1.0f) / (m + 1.0f);
  const float s2 = s * s;
  const float tail =
      s2 * (2.0f / 3 + s2 * (2.0f / 5 + s2 * (2.0f / 7 + s2 * (2.0f / 9 + s2 * (2.0f / 11)))));
  const float fe = static_cast<float>(e);
  const float y = fe * kLn2Hi + (2.0f * s + (s * tail + fe * kLn2Lo));
  // Bitwise or, no branch: GCC if-converts only branch-free selects.
  return ((x != x) | (x > 3.4028234e38f)) ? x : y;
}

// ln(1 + u) for u >= 0, accurate for small u: ln(w) u / (w - 1), w = 1 + u.
inline float log1p(float u) {
  const float w = 1.0f + u;
  const float d = w - 1.0f;
  const bool tiny = d == 0.0f;
  const float ratio = u / (tiny ? 1.0f : d);  // computed always: no branch
  return tiny ? u : log(w) * ratio;
}

// ln(1 + u) for u in [0, 1] with one division: 2 atanh(s), s = u / (2 + u)
// <= 1/3, by its series to s^15 (truncation < 2e-9 relative).
inline float log1pUnit(float u) {
  const float s = u / (2.0f + u);
  const float s2 = s * s;
  const float tail =
      s2 * (1.0f / 3 +
            s2 * (1.0f / 5 +
                  s2 * (1.0f / 7 +
                        s2 * (1.0f / 9 + s2 * (1.0f / 11 + s2 * (1.0f / 13 + s2 * (1.0f / 15)))))));
  return 2.0f * s + 2.0f * s * tail;
}

// ln(1 + e^x), as max(x, 0) + ln(1 + e^-|x|), which cannot overflow.
inline float softplus(float x) {
  const float a = x < 0.0f ? -x : x;
  return (x > 0.0f ? x : 0.0f) + log1pUnit(exp(-a));
}

// asinh y = sign(y) ln(a + √(a² + 1)), a = |y|, written as
// ln(1 + a + a² / (1 + √(1 + a²))) (no cancellation near 0); ln(2a) once a²
// would overflow.
inline float asinh(float y) {
  const float a = y < 0.0f ? -y : y;
  const bool huge = a > 1e18f;
  const float a2 = huge ? 0.0f : a * a;
  const float near = log1p(a + a2 / (1.0f + __builtin_sqrtf(1.0f + a2)));
  const float v = huge ? log(a) + (kLn2Hi + kLn2Lo) : near;
  return y < 0.0f ? -v : v;
}

// 1 / (1 + e^-x).
inline float sigmoid(float x) { return 1.0f / (1.0f + exp(-x)); }

// tanh x = sign(x) t / (t + 2), t = e^{2|x|} - 1 (relative accuracy near 0).
inline float tanh(float x) {
  const float a = x < 0.0f ? -x : x;
  const float t = expm1(2.0f * a);
  const float v = t / (t + 2.0f);
  return x < 0.0f ? -v : v;
}

}  // namespace iaknn::predictor::fastmath
