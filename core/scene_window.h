#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace iaknn {

// Shape of a scene window. Defaults: h = 2 s history, L = 5 s horizon at
// 10 Hz, N = 6 agents (host + 5).
struct WindowSpec {
  double dt_s = 0.1;
  int history_frames = 20;
  int horizon_frames = 50;
  int agents = 6;
  // Neighbour candidates: centre within this lateral distance of the host
  // (own lane and the two adjacent ones at 3.7 m lanes, whatever their ids:
  // auxiliary lane, ramps and vehicles mid-lane-change included) and within
  // max_range_m along the road.
  double lateral_window_m = 5.55;
  double max_range_m = 100.0;
  double lane_width_m = 3.7;
  double repulsion_exponent_max = 10.0;  // clamp of (|v_i|+|v_j|)dt - d_ij
};

// Bumped whenever the feature layout or meaning changes; checkpoints and
// datasets record it.
inline constexpr int kFeatureLayoutVersion = 1;

// Per agent and frame: px, py, vx, vy, ax, ay, w, l, d_1..d_{N-1}, e_1..e_{N-1}.
inline int featureCount(int agents) { return 8 + 2 * (agents - 1); }
std::vector<std::string> featureNames(int agents);
enum Feature : int { kPx = 0, kPy, kVx, kVy, kAx, kAy, kWidth, kLength, kFirstDistance };

// One six-vehicle neighbourhood over the observed history, the model input,
// and (once known) the ground truth it is scored against. Scene frame:
// origin at the host's centre at the last observed frame, y along the
// direction of travel, x lateral to the right (NGSIM Local_X/Local_Y
// convention). Metres, seconds. Positions are vehicle centres.
struct SceneWindow {
  std::string scenario;
  std::uint64_t seed = 0;
  std::string sensor_profile;
  double noise_scale = 0.0;
  std::int64_t frame = 0;  // step of the last observed frame
  double time_s = 0.0;
  std::int64_t host_id = -1;
  double origin_x_m = 0.0;  // network frame position of the scene origin
  double origin_y_m = 0.0;
  int history = 0, horizon = 0, agents = 0, features = 0;

  std::vector<std::int64_t> agent_ids;    // [N], -1 = padding
  std::vector<std::uint8_t> agent_mask;   // [N]
  std::vector<float> inputs;              // [H][N][F]
  std::vector<std::uint8_t> input_mask;   // [H][N]
  std::vector<float> history_truth;       // [H][N][2]
  std::vector<float> targets;             // [L][N][2]
  std::vector<std::uint8_t> target_mask;  // [L][N]
  // The same future as the sensor reported it ([L][N][2]; the truth where
  // it reported nothing, a copy of targets for real data, whose only
  // positions are measured ones; empty when read from a file written
  // before the array existed).
  // Training against it (train --target observed) makes a model predict
  // what a sensor will report, which is what a real file scores.
  std::vector<float> targets_observed;

  float& input(int h, int n, int f) { return inputs[(h * agents + n) * features + f]; }
  float input(int h, int n, int f) const { return inputs[(h * agents + n) * features + f]; }
  float& target(int k, int n, int axis) { return targets[(k * agents + n) * 2 + axis]; }
  float target(int k, int n, int axis) const { return targets[(k * agents + n) * 2 + axis]; }
};

// The same scene reflected across the host's line of travel (x -> -x): the
// lateral position, velocity and acceleration of every agent, in the
// inputs, the history truth and both futures. Widths, lengths, distances
// and repulsion terms keep their values. The neighbours are re-ordered as
// the window builder orders them (by lane offset, left first, then along
// the road), so the right lane's are now first, and each agent's distance
// and repulsion slots follow the new order. The lane offsets are read off
// the last frame's x, rounded to lanes of `lane_width_m` (WindowSpec's).
void mirrorLateral(SceneWindow& w, double lane_width_m = 3.7);

}  // namespace iaknn
