#pragma once
// The closed loop's planners (docs/closed-loop.md): pure functions of the
// ego's true state and its neighbours' predicted futures, so that each rule
// is tested without SUMO.
#include <cstdint>
#include <vector>

#include "sim/scenario.h"

namespace iaknn::eval {

// One neighbour's predicted future in the network frame (x along the road,
// y to the left), vehicle centres, at t + k dt for k = 1..steps.
struct PredictedAgent {
  std::int64_t id = -1;
  double length_m = 4.5;
  std::vector<double> x_m, y_m;
  std::vector<double> sigma_x_m;  // σ along the road; 0 without a covariance
  std::vector<double> sigma_y_m;  // σ across it (drawn in videos)
  int steps() const { return static_cast<int>(x_m.size()); }
};

// The ego as it knows itself (its own odometry: the truth), centre.
struct EgoKinematics {
  double x_m = 0.0, y_m = 0.0;
  double speed_mps = 0.0;
  double length_m = 4.5;
};

struct PlanInput {
  EgoKinematics ego;
  // Predictions made `offset` steps ago: their step k is now + (k - offset).
  const std::vector<PredictedAgent>* agents = nullptr;
  int offset = 0;
  double dt_s = 0.1;
  double desired_speed_mps = 30.0;
  // A vehicle is in a lane when its centre is within this of the lane's
  // centre line: half a 3.7 m lane plus half a car's width, so that a car
  // whose body crosses the line (cutting in, or straddling it) counts.
  double lane_half_width_m = 2.75;
};

// The ego's position after t seconds at constant acceleration a from speed
// v, stopping at 0 (it does not reverse); its speed then in *speed.
double travelled(double v_mps, double a_mps2, double t_s, double* speed_mps);

// predictive-acc: the largest acceleration, first within the comfort bounds
// and else down to emergency braking, that keeps the gap to every agent
// predicted ahead in the lane centred at lane_y_m above
// time_gap · v + margin + k_sigma · σ at every checked step of the
// horizon. *feasible = false when even emergency braking does not (the
// result is then -decel_max).
double safeAcceleration(const PlanInput& in, double lane_y_m, const sim::PlannerParams& p,
                        bool* feasible = nullptr);

// Whether the target lane stays safe over the manoeuvre at acceleration a:
// its predicted leaders keep the gap ahead of the ego and its predicted
// followers the gap behind, both with the same margin rule.
bool laneChangeSafe(const PlanInput& in, double target_y_m, double accel_mps2,
                    const sim::PlannerParams& p);

// MOBIL's politeness term: the braking the nearest predicted follower in the
// target lane would need not to close on the ego (0 when there is none).
double followerDisadvantage(const PlanInput& in, double target_y_m);

struct LaneChoice {
  int direction = 0;  // +1 left, -1 right, 0 stay
  double gain_mps2 = 0.0;
};

// predictive-lc's decision: the side (of those allowed) whose MOBIL gain
// a_target - a_current - politeness · follower disadvantage exceeds
// lc_gain, and whose manoeuvre is safe; the larger gain wins.
LaneChoice chooseLane(const PlanInput& in, double lane_y_m, double lane_width_m, bool left_ok,
                      bool right_ok, const sim::PlannerParams& p);

}  // namespace iaknn::eval
