// MetricsAccumulator: the exact sums behind a report survive a round trip
// and merge to what one accumulator fed every point gives.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/error.h"
#include "eval/metrics.h"

namespace iaknn {
namespace {

void feed(eval::MetricsAccumulator* m, std::mt19937* rng, int first, int windows) {
  std::normal_distribution<double> d(0.0, 1.5);
  const float cov[3] = {2.0f, 0.3f, 1.0f};
  for (int w = first; w < first + windows; ++w) {
    m->addWindow();
    for (int k = 0; k < 50; ++k) m->addPoint(k, w % 2 == 0, d(*rng), d(*rng), w % 3 ? cov : nullptr);
    m->addTrajectory(w % 2 == 0, std::abs(d(*rng)), w % 5 != 0, std::abs(d(*rng)) * 2);
  }
}

TEST(MetricsAccumulatorTest, RawRoundTripAndMergeEqualOneAccumulator) {
  std::mt19937 rng(3);
  eval::MetricsAccumulator a, b, all;
  std::mt19937 rng_all(3);
  feed(&a, &rng, 0, 40);
  feed(&b, &rng, 40, 25);
  feed(&all, &rng_all, 0, 65);
  eval::MetricsAccumulator merged = eval::MetricsAccumulator::fromRaw(a.raw());
  merged.merge(eval::MetricsAccumulator::fromRaw(b.raw()));
  const auto x = merged.toJson(), y = all.toJson();
  EXPECT_EQ(x["windows"], y["windows"]);
  EXPECT_EQ(x["host"]["points"], y["host"]["points"]);
  EXPECT_EQ(x["all"]["complete_predictions"], y["all"]["complete_predictions"]);
  for (int t = 1; t <= 5; ++t) {
    const std::string k = std::to_string(t);
    EXPECT_NEAR(x["all"]["rmse_m"][k].get<double>(), y["all"]["rmse_m"][k].get<double>(), 1e-12);
    EXPECT_NEAR(x["host"]["nll"][k].get<double>(), y["host"]["nll"][k].get<double>(), 1e-12);
    EXPECT_DOUBLE_EQ(x["host"]["coverage_1sigma"][k].get<double>(), y["host"]["coverage_1sigma"][k].get<double>());
  }
  EXPECT_NEAR(x["all"]["ade_m"].get<double>(), y["all"]["ade_m"].get<double>(), 1e-12);
  EXPECT_NEAR(x["all"]["miss_rate"].get<double>(), y["all"]["miss_rate"].get<double>(), 1e-12);
}

TEST(MetricsAccumulatorTest, MalformedRawOrOtherHorizonIsAnInputError) {
  eval::MetricsAccumulator a(50), b(30);
  EXPECT_THROW(a.merge(b), InputError);
  nlohmann::json raw = a.raw();
  raw["host"]["sq"] = std::vector<double>(3, 0.0);
  EXPECT_THROW(eval::MetricsAccumulator::fromRaw(raw), InputError);
  EXPECT_THROW(eval::MetricsAccumulator::fromRaw(nlohmann::json::object()), InputError);
}

}  // namespace
}  // namespace iaknn
