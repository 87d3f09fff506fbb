// predictor/fast_math.h against libm in double precision.
#include "predictor/fast_math.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>

namespace iaknn::predictor {
namespace {

namespace fm = fastmath;

// Worst relative error of f against ref over n points spread evenly in
// [lo, hi] (plus the ends), relative to max(|ref|, floor).
double worstRelative(const std::function<float(float)>& f, const std::function<double(double)>& ref,
                     double lo, double hi, double floor = 0.0, int n = 400001) {
  double worst = 0.0;
  for (int i = 0; i < n; ++i) {
    const float x = static_cast<float>(lo + (hi - lo) * i / (n - 1));
    const double want = ref(static_cast<double>(x));
    const double err = std::abs(static_cast<double>(f(x)) - want) / std::max(std::abs(want), floor);
    worst = std::max(worst, err);
  }
  return worst;
}

// The same on a logarithmic grid of positive x in [lo, hi].
double worstRelativeLog(const std::function<float(float)>& f,
                        const std::function<double(double)>& ref, double lo, double hi,
                        int n = 400001) {
  return worstRelative(
      [&](float t) { return f(static_cast<float>(std::exp(double(t)))); },
      [&](double t) { return ref(static_cast<double>(static_cast<float>(std::exp(t)))); },
      std::log(lo), std::log(hi), 0.0, n);
}

// A float has 2^-24 ≈ 6e-8 relative rounding; a few ulps of agreement.
constexpr double kTol = 4e-7;

TEST(FastMath, ExpAndExpm1MatchLibmOverTheFloatRange) {
  EXPECT_LT(worstRelative(
                fm::exp, [](double x) { return std::exp(x); }, -87, 88),
            kTol);
  EXPECT_LT(worstRelative(
                fm::exp, [](double x) { return std::exp(x); }, -1, 1),
            kTol);
  EXPECT_LT(worstRelative(
                fm::expm1, [](double x) { return std::expm1(x); }, -30, 30),
            kTol);
  // Near 0, where e^x - 1 cancels: still relative.
  EXPECT_LT(worstRelative(
                fm::expm1, [](double x) { return std::expm1(x); }, -1e-3, 1e-3),
            kTol);
  EXPECT_EQ(fm::exp(0.0f), 1.0f);
  EXPECT_EQ(fm::expm1(0.0f), 0.0f);
}

TEST(FastMath, LogAndLog1pMatchLibm) {
  const auto ln = [](double x) { return std::log(x); };
  // Relative to |ln x| away from 1, absolute near it (ln x → 0 there).
  EXPECT_LT(worstRelativeLog(fm::log, ln, 1.2e-38, 3e38), kTol);
  EXPECT_LT(worstRelative(fm::log, ln, 0.5, 2.0, 1e-30), kTol);
  EXPECT_EQ(fm::log(1.0f), 0.0f);
  EXPECT_LT(worstRelativeLog(
                fm::log1p, [](double u) { return std::log1p(u); }, 1e-30, 1e30),
            kTol);
  EXPECT_EQ(fm::log1p(0.0f), 0.0f);
  EXPECT_LT(worstRelative(
                fm::log1pUnit, [](double u) { return std::log1p(u); }, 0, 1),
            kTol);
  EXPECT_LT(worstRelativeLog(
                fm::log1pUnit, [](double u) { return std::log1p(u); }, 1e-30, 1),
            kTol);
}

TEST(FastMath, SoftplusAsinhSigmoidTanhMatchLibm) {
  const auto softplus = [](double x) {
    return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x));
  };
  EXPECT_LT(worstRelative(fm::softplus, softplus, -80, 80), kTol);
  const auto asinh = [](double y) { return std::asinh(y); };
  EXPECT_LT(worstRelative(fm::asinh, asinh, -1e3, 1e3), kTol);
  EXPECT_LT(worstRelativeLog(fm::asinh, asinh, 1e-30, 3e38), kTol);
  EXPECT_LT(worstRelativeLog([](float y) { return -fm::asinh(-y); }, asinh, 1e-30, 3e38), kTol);
  EXPECT_LT(worstRelative(
                fm::sigmoid, [](double x) { return 1.0 / (1.0 + std::exp(-x)); }, -80, 80),
            kTol);
  const auto tanh = [](double x) { return std::tanh(x); };
  EXPECT_LT(worstRelative(fm::tanh, tanh, -20, 20), kTol);
  EXPECT_LT(worstRelativeLog(fm::tanh, tanh, 1e-30, 1e3), kTol);
  EXPECT_EQ(fm::tanh(100.0f), 1.0f);
  EXPECT_EQ(fm::tanh(-100.0f), -1.0f);
}

TEST(FastMath, NanPropagatesAndInfinityIsKept) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  for (auto f :
       {fm::exp, fm::expm1, fm::log, fm::log1p, fm::softplus, fm::asinh, fm::sigmoid, fm::tanh}) {
    EXPECT_TRUE(std::isnan(f(nan)));
  }
  EXPECT_EQ(fm::log(inf), inf);
  EXPECT_EQ(fm::softplus(inf), inf);
  // e^x is clamped at e^-87, the smallest normal float's order.
  EXPECT_GE(fm::softplus(-inf), 0.0f);
  EXPECT_LT(fm::softplus(-inf), 2e-38f);
}

}  // namespace
}  // namespace iaknn::predictor
