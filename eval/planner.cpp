#include "eval/planner.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace iaknn::eval {
namespace {

// Steps j = 1..checkedSteps of the plan that the predictions still cover.
int checkedSteps(const PlanInput& in, double horizon_s) {
  int steps = std::numeric_limits<int>::max();
  for (const PredictedAgent& a : *in.agents) steps = std::min(steps, a.steps() - in.offset);
  if (in.agents->empty()) steps = 0;
  return std::max(0, std::min(steps, static_cast<int>(std::lround(horizon_s / in.dt_s))));
}

bool inLane(const PlanInput& in, const PredictedAgent& a, int k, double lane_y_m) {
  return std::abs(a.y_m[k] - lane_y_m) < in.lane_half_width_m;
}

// Whether every agent in the lane keeps the margin ahead of (ahead) or
// behind (!ahead) the ego over steps 1..steps at acceleration a.
bool keepsMargin(const PlanInput& in, double lane_y_m, double a, int steps, bool ahead,
                 const sim::PlannerParams& p) {
  const EgoKinematics& e = in.ego;
  for (int j = 1; j <= steps; ++j) {
    double v = 0.0;
    const double x = e.x_m + travelled(e.speed_mps, a, j * in.dt_s, &v);
    for (const PredictedAgent& ag : *in.agents) {
      const int k = j + in.offset - 1;
      if (!inLane(in, ag, k, lane_y_m)) continue;
      const double half = 0.5 * (ag.length_m + e.length_m);
      const double sigma = p.k_sigma * ag.sigma_x_m[k];
      if (ahead && ag.x_m[k] >= x) {
        const double gap = ag.x_m[k] - x - half;
        if (gap < p.time_gap_s * v + p.margin_m + sigma) return false;
      } else if (!ahead && ag.x_m[k] < x) {
        // The follower's speed from its predicted path.
        const int k0 = std::max(0, k - 1), k1 = std::min(ag.steps() - 1, k + 1);
        const double vf = k1 > k0 ? std::max(0.0, (ag.x_m[k1] - ag.x_m[k0]) / ((k1 - k0) * in.dt_s))
                                  : v;
        const double gap = x - ag.x_m[k] - half;
        if (gap < p.time_gap_s * vf + p.margin_m + sigma) return false;
      }
    }
  }
  return true;
}

}  // namespace

double travelled(double v_mps, double a_mps2, double t_s, double* speed_mps) {
  if (a_mps2 < 0.0 && v_mps + a_mps2 * t_s < 0.0) {
    const double t_stop = -v_mps / a_mps2;
    if (speed_mps) *speed_mps = 0.0;
    return v_mps * t_stop + 0.5 * a_mps2 * t_stop * t_stop;
  }
  if (speed_mps) *speed_mps = v_mps + a_mps2 * t_s;
  return v_mps * t_s + 0.5 * a_mps2 * t_s * t_s;
}

double safeAcceleration(const PlanInput& in, double lane_y_m, const sim::PlannerParams& p,
                        bool* feasible) {
  const int steps = checkedSteps(in, p.plan_horizon_s);
  // Free road: close on the desired speed within the comfort bounds.
  const double free = std::clamp((in.desired_speed_mps - in.ego.speed_mps) / p.speed_gain_s,
                                 -p.decel_comfort_mps2, p.accel_max_mps2);
  if (feasible) *feasible = true;
  // Feasibility only shrinks as a grows (the ego only gets closer), so the
  // first feasible candidate from the top is the largest; 0.05 m/s² steps.
  for (double a = free; a >= -p.decel_max_mps2 - 1e-9; a -= 0.05) {
    if (keepsMargin(in, lane_y_m, a, steps, true, p)) return a;
  }
  if (feasible) *feasible = false;
  return -p.decel_max_mps2;
}

bool laneChangeSafe(const PlanInput& in, double target_y_m, double accel_mps2,
                    const sim::PlannerParams& p) {
  const int steps = checkedSteps(in, p.lc_duration_s);
  return keepsMargin(in, target_y_m, accel_mps2, steps, true, p) &&
         keepsMargin(in, target_y_m, accel_mps2, steps, false, p);
}

double followerDisadvantage(const PlanInput& in, double target_y_m) {
  const int k = in.offset;  // the predictions' step for now + 1
  const PredictedAgent* best = nullptr;
  for (const PredictedAgent& a : *in.agents) {
    if (k + 1 >= a.steps() || !inLane(in, a, k, target_y_m) || a.x_m[k] >= in.ego.x_m) continue;
    if (best == nullptr || a.x_m[k] > best->x_m[k]) best = &a;
  }
  if (best == nullptr) return 0.0;
  const double vf = (best->x_m[k + 1] - best->x_m[k]) / in.dt_s;
  const double closing = vf - in.ego.speed_mps;
  if (closing <= 0.0) return 0.0;
  const double gap = std::max(0.1, in.ego.x_m - best->x_m[k] - 0.5 * (best->length_m + in.ego.length_m));
  return closing * closing / (2.0 * gap);
}

LaneChoice chooseLane(const PlanInput& in, double lane_y_m, double lane_width_m, bool left_ok,
                      bool right_ok, const sim::PlannerParams& p) {
  LaneChoice best;
  const double a_current = safeAcceleration(in, lane_y_m, p);
  for (const int dir : {+1, -1}) {
    if ((dir > 0 && !left_ok) || (dir < 0 && !right_ok)) continue;
    const double target = lane_y_m + dir * lane_width_m;
    const double a_target = safeAcceleration(in, target, p);
    const double gain = a_target - a_current - p.lc_politeness * followerDisadvantage(in, target);
    if (gain <= p.lc_gain_mps2 || gain <= best.gain_mps2) continue;
    // During the manoeuvre the ego is in both lanes: the slower of the two.
    if (!laneChangeSafe(in, target, std::min(a_current, a_target), p)) continue;
    best = {dir, gain};
  }
  return best;
}

}  // namespace iaknn::eval
