// The calibration objective: which statistics count, in which group, and
// how a group's mean distances are weighted into one number.
#include "eval/calibration.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"

namespace iaknn::eval {
namespace {

StatisticComparison scalar(const std::string& name, double real, double sim, std::int64_t n) {
  StatisticComparison c;
  c.name = name;
  c.kind = StatisticKind::kScalar;
  c.real = real;
  c.observed = sim;
  c.real_n = c.observed_n = n;
  c.observed_distance.relative_difference = relativeDifference(sim, real);
  return c;
}

StatisticComparison distribution(const std::string& name, double ks, std::int64_t n) {
  StatisticComparison c;
  c.name = name;
  c.kind = StatisticKind::kDistribution;
  c.real = 1.0;
  c.observed = std::isfinite(ks) ? 1.0 : kNaN;
  c.real_n = n;
  c.observed_n = std::isfinite(ks) ? n : 0;
  c.observed_distance.ks = ks;
  return c;
}

TEST(CalibrationScore, GroupsMeanTheirDistancesAndWeightsCombineThem) {
  EXPECT_EQ(calibrationGroup("time_headway_s.speed_10_15.p50"), "time_headway_quantiles");
  EXPECT_EQ(calibrationGroup("space_headway_m.speed_20_up.p90"), "space_headway_quantiles");
  EXPECT_EQ(calibrationGroup("time_headway_s.speed_10_15"), "headway_distributions");
  EXPECT_EQ(calibrationGroup("traffic.jerk_mps3"), "kinematics");
  EXPECT_EQ(calibrationGroup("stop_and_go.wave_speed_mps"), "stop_and_go");
  EXPECT_EQ(calibrationGroup("lane_change.duration_s"), "lane_changes");
  EXPECT_EQ(calibrationGroup("noise.accel_std_mps2"), "");  // the sensor's, not driving
  EXPECT_EQ(calibrationGroup("speed_mps"), "");
  EXPECT_EQ(calibrationGroup("time_headway_s"), "");

  RealismReport r;
  r.statistics = {
      scalar("time_headway_s.speed_10_15.p50", 2.0, 2.5, 1000),  // 0.25
      distribution("traffic.speed_mps", 0.3, 1000),
      distribution("traffic.jerk_mps3", kNaN, 1000),             // missing in the sim: 1
      scalar("noise.accel_std_mps2", 1.0, 5.0, 1000),            // not scored
      scalar("space_headway_m.speed_0_5.p10", 8.0, 30.0, 50),    // too few real samples
      scalar("lane_change.per_vehicle_km", 1.0, 4.0, 20),        // +300 %, capped at 2
  };
  auto w = defaultCalibrationWeights();
  w["lane_changes"] = 2.0;
  const CalibrationScore s = scoreCalibration(r, w);
  ASSERT_EQ(s.statistics.size(), 4u);
  EXPECT_NEAR(s.by_group.at("time_headway_quantiles"), 0.25, 1e-12);
  EXPECT_NEAR(s.by_group.at("kinematics"), 0.65, 1e-12);
  EXPECT_NEAR(s.by_group.at("lane_changes"), 2.0, 1e-12);
  EXPECT_EQ(s.by_group.count("space_headway_quantiles"), 0u);
  EXPECT_NEAR(s.total, (0.25 + 0.65 + 2.0 * 2.0) / 4.0, 1e-12);
  w["kinematics"] = 0.0;  // a zero weight drops the group
  EXPECT_NEAR(scoreCalibration(r, w).total, (0.25 + 4.0) / 3.0, 1e-12);

  EXPECT_THROW(scoreCalibration(r, {{"comfort", 1.0}}), InputError);
  EXPECT_THROW(scoreCalibration(r, {{"kinematics", -1.0}}), InputError);
}

}  // namespace
}  // namespace iaknn::eval
