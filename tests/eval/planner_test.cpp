// The closed loop's planners on hand-made predictions, against closed-form
// kinematics.
#include "eval/planner.h"

#include <gtest/gtest.h>

#include <cmath>

namespace iaknn::eval {
namespace {

// An agent predicted at constant speed v from x0 on lane y, 100 steps.
PredictedAgent constantAgent(std::int64_t id, double x0, double y, double v, double sigma = 0.0) {
  PredictedAgent a;
  a.id = id;
  for (int k = 1; k <= 100; ++k) {
    a.x_m.push_back(x0 + v * 0.1 * k);
    a.y_m.push_back(y);
    a.sigma_x_m.push_back(sigma * k / 100.0);
  }
  return a;
}

PlanInput input(const std::vector<PredictedAgent>& agents, double v) {
  PlanInput in;
  in.ego = {0.0, 0.0, v, 4.5};
  in.agents = &agents;
  in.desired_speed_mps = 25.0;
  return in;
}

sim::PlannerParams longHorizon() {
  sim::PlannerParams p;
  p.plan_horizon_s = 10.0;
  return p;
}

TEST(PlannerTest, TravelledStopsAtZeroSpeedInsteadOfReversing) {
  double v = -1.0;
  EXPECT_DOUBLE_EQ(travelled(10.0, 2.0, 3.0, &v), 30.0 + 9.0);
  EXPECT_DOUBLE_EQ(v, 16.0);
  // 10 m/s at -2 m/s² stops after 5 s and 25 m, and stays there.
  EXPECT_DOUBLE_EQ(travelled(10.0, -2.0, 8.0, &v), 25.0);
  EXPECT_DOUBLE_EQ(v, 0.0);
}

TEST(PlannerTest, AFreeRoadClosesOnTheDesiredSpeedWithinTheComfortBounds) {
  const std::vector<PredictedAgent> none;
  const sim::PlannerParams p;
  EXPECT_NEAR(safeAcceleration(input(none, 24.0), 0.0, p), 0.5, 1e-12);  // (25 - 24) / 2 s
  EXPECT_NEAR(safeAcceleration(input(none, 10.0), 0.0, p), p.accel_max_mps2, 1e-12);
  EXPECT_NEAR(safeAcceleration(input(none, 40.0), 0.0, p), -p.decel_comfort_mps2, 1e-12);
  // A vehicle in the next lane is no constraint.
  const std::vector<PredictedAgent> side = {constantAgent(1, 10.0, 3.7, 0.0)};
  EXPECT_NEAR(safeAcceleration(input(side, 24.0), 0.0, p), 0.5, 1e-12);
}

TEST(PlannerTest, BehindAStoppedVehicleTheAccelerationIsTheClosedFormStop) {
  // Stopped leader whose rear is 60 m ahead (centres 64.5 m apart). With no
  // time gap the binding constraint is the final one: stop margin_m short,
  // a* = -v² / (2 (60 - margin)).
  sim::PlannerParams p = longHorizon();
  p.time_gap_s = 0.0;
  const std::vector<PredictedAgent> lead = {constantAgent(1, 64.5, 0.0, 0.0)};
  const double v = 15.0;
  const double expected = -v * v / (2.0 * (60.0 - p.margin_m));
  bool feasible = false;
  const double a = safeAcceleration(input(lead, v), 0.0, p, &feasible);
  EXPECT_TRUE(feasible);
  // The grid is 0.05 m/s²: the largest candidate at or below a*.
  EXPECT_LE(a, expected + 1e-9);
  EXPECT_GT(a, expected - 0.05 - 1e-9);
  // The margin in σ only makes it brake harder.
  const std::vector<PredictedAgent> uncertain = {constantAgent(1, 64.5, 0.0, 0.0, 10.0)};
  EXPECT_LT(safeAcceleration(input(uncertain, v), 0.0, p), a - 0.3);
}

TEST(PlannerTest, TooCloseToStopComfortablyMeansEmergencyBrakingOrInfeasible) {
  const sim::PlannerParams p = longHorizon();
  // 20 m/s, 30 m to a stopped car: 20² / (2 · 28) = 7.1 m/s² is above the
  // comfort bound and below the emergency one.
  const std::vector<PredictedAgent> lead = {constantAgent(1, 34.5, 0.0, 0.0)};
  sim::PlannerParams no_gap = p;
  no_gap.time_gap_s = 0.0;
  bool feasible = false;
  const double a = safeAcceleration(input(lead, 20.0), 0.0, no_gap, &feasible);
  EXPECT_TRUE(feasible);
  EXPECT_LT(a, -p.decel_comfort_mps2);
  EXPECT_GT(a, -p.decel_max_mps2);
  // 5 m away at 20 m/s nothing helps.
  const std::vector<PredictedAgent> close = {constantAgent(1, 9.5, 0.0, 0.0)};
  EXPECT_DOUBLE_EQ(safeAcceleration(input(close, 20.0), 0.0, p, &feasible), -p.decel_max_mps2);
  EXPECT_FALSE(feasible);
}

TEST(PlannerTest, PredictionsMadeEarlierAreReadFromTheirCurrentStep) {
  // A leader predicted to stop 40 m ahead of where the ego was: read 30
  // steps late, the same prediction is 30 steps closer to its end.
  const sim::PlannerParams p = longHorizon();
  const std::vector<PredictedAgent> lead = {constantAgent(1, 80.0, 0.0, 0.0)};
  PlanInput now = input(lead, 20.0);
  PlanInput later = now;
  later.offset = 30;
  later.ego.x_m = 30.0;  // the ego moved on; the leader did not
  EXPECT_LT(safeAcceleration(later, 0.0, p), safeAcceleration(now, 0.0, p));
}

TEST(PlannerTest, MobilChangesToAFreeLaneAndRefusesWhenAFollowerClosesTheGap) {
  const sim::PlannerParams p;
  // A slow leader 25 m ahead in the ego's lane, the left lane empty.
  std::vector<PredictedAgent> agents = {constantAgent(1, 29.5, 0.0, 10.0)};
  const PlanInput in = input(agents, 22.0);
  const LaneChoice go = chooseLane(in, 0.0, 3.7, true, false, p);
  EXPECT_EQ(go.direction, +1);
  EXPECT_GT(go.gain_mps2, p.lc_gain_mps2);
  // Not to a side that does not exist.
  EXPECT_EQ(chooseLane(in, 0.0, 3.7, false, false, p).direction, 0);
  // A fast follower in the left lane, 8 m behind the ego's rear at 30 m/s:
  // its predicted positions break the margin during the manoeuvre.
  agents.push_back(constantAgent(2, -12.5, 3.7, 30.0));
  const PlanInput blocked = input(agents, 22.0);
  EXPECT_FALSE(laneChangeSafe(blocked, 3.7, 0.0, p));
  EXPECT_EQ(chooseLane(blocked, 0.0, 3.7, true, false, p).direction, 0);
  EXPECT_GT(followerDisadvantage(blocked, 3.7), 0.0);
  // The same follower 80 m back at the ego's speed is no threat.
  agents.back() = constantAgent(2, -80.0, 3.7, 22.0);
  EXPECT_TRUE(laneChangeSafe(input(agents, 22.0), 3.7, 0.0, p));
  EXPECT_EQ(chooseLane(input(agents, 22.0), 0.0, 3.7, true, false, p).direction, +1);
}

TEST(PlannerTest, NoChangeWithoutEnoughGain) {
  const sim::PlannerParams p;
  // The leader is far and as fast as the ego: nothing to gain.
  const std::vector<PredictedAgent> agents = {constantAgent(1, 120.0, 0.0, 25.0)};
  EXPECT_EQ(chooseLane(input(agents, 25.0), 0.0, 3.7, true, true, p).direction, 0);
}

}  // namespace
}  // namespace iaknn::eval
