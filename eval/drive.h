#pragma once
// The closed loop (`iaknn drive`, docs/closed-loop.md): the scenario's egos
// observe their neighbourhoods through the sensor, a predictor gives their
// neighbours' futures, and a planner drives them through libsumo. One
// episode per model, on the same seed.
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "core/vehicle_state.h"
#include "eval/renderer.h"
#include "predictor/predictor.h"
#include "sim/scenario.h"
#include "sim/simulation.h"

namespace iaknn::eval {

struct DriveOptions {
  std::string sensor_profile = "ngsim-like";
  double noise_scale = 1.0;
  std::vector<std::pair<std::string, double>> sensor_overrides;
  std::string planner;  // empty: the scenario's ego.planner
  sim::SimulationOptions sim;
  bool progress = true;
  // Called after every step, before the egos act (tests: stop a leader).
  std::function<void(sim::Simulation&, const WorldSnapshot&)> on_step;
  // A video following one ego over its driven span: the ego in magenta,
  // its planned path, and the neighbours' predicted futures it acted on.
  std::filesystem::path video_path;  // empty: none
  int video_ego = 0;                 // which ego (0 = the first)
  RenderOptions render;              // size and fps; the view is kFollow
};

// A contact SUMO reported: with whom, where the other was relative to the
// ego (front bumpers, network frame; dx > 0: ahead), and both speeds.
struct CollisionEvent {
  double time_s = 0.0;
  std::string other;  // SUMO id; empty when SUMO listed only the ego
  double dx_m = 0.0, dy_m = 0.0, ego_speed_mps = 0.0, other_speed_mps = 0.0;
};

// One ego's episode, over the time it was driven by the planner (for
// `sumo`, the same span: from its first full window in the study area until
// it leaves the study area, arrives, or the run ends).
struct EgoMetrics {
  std::string sumo_id;
  std::int64_t id = -1;
  bool inserted = false, driven = false;
  double depart_s = -1.0, start_s = -1.0, end_s = -1.0;
  double driven_s = 0.0, distance_m = 0.0;
  int collisions = 0;
  std::vector<CollisionEvent> collision_events;
  double min_ttc_s = 1e9;        // to the true leader, closing only
  double ttc_below_1_5_s = 0.0;  // time with TTC < 1.5 s
  double min_gap_m = 1e9;        // bumper to bumper, to the true leader
  int hard_brakes = 0;           // times its acceleration went below -3 m/s²
  double hard_brake_s = 0.0;
  double sum_jerk2 = 0.0;
  int jerk_n = 0;
  int lane_changes = 0, lane_changes_aborted = 0;
  double follower_min_accel_mps2 = 0.0;  // its follower's lowest (true) acceleration
  double follower_hard_brake_s = 0.0;    // time its follower spent below -3 m/s²
  double progressMps() const { return driven_s > 0 ? distance_m / driven_s : 0.0; }
  double rmsJerk() const { return jerk_n > 0 ? std::sqrt(sum_jerk2 / jerk_n) : 0.0; }
};

// Open-loop error of the episode's predictions of the egos' neighbours,
// against what SUMO then did (with the egos in it).
struct NeighbourError {
  std::vector<double> horizons_s = {1.0, 3.0, 5.0};
  std::vector<double> sum_sq, n;
  double rmse(std::size_t i) const { return n[i] > 0 ? std::sqrt(sum_sq[i] / n[i]) : NAN; }
};

struct DriveEpisode {
  std::string model;  // name in tables
  std::string planner;
  std::vector<EgoMetrics> egos;
  NeighbourError neighbours;
  std::vector<double> ttc_samples_s;  // per driven step with a closing leader, capped at 10 s
  std::int64_t steps = 0, predictions = 0, video_frames = 0;
  std::string video_path;  // as written (.mp4, or .avi on the MJPG fallback)
  double simulated_s = 0.0, wall_s = 0.0, model_s = 0.0;
  // Steps with at least one ego driven: their simulated and wall time, and
  // the most egos driven at once (benchmarks).
  double driving_sim_s = 0.0, driving_wall_s = 0.0;
  int max_driven_at_once = 0;
  int collisions() const;
  double drivenS() const;
};

// One episode. model may be null only for the `sumo` planner.
DriveEpisode runDriveEpisode(const sim::Scenario& scenario, predictor::Predictor* model,
                             const std::string& model_name, const DriveOptions& options);

}  // namespace iaknn::eval
