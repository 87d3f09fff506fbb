#pragma once
#include <cstdint>
#include <map>
#include <random>
#include <string>

#include "core/vehicle_state.h"

namespace iaknn::sim {

// Parameters of the composable noise stages. Every σ is multiplied by
// noise_scale, so a stress sweep is one number. Units in the names.
struct SensorParams {
  // Stage 1: white Gaussian position noise, per frame.
  double white_long_sigma_m = 0.0;
  double white_lat_sigma_m = 0.0;
  // Stage 2: Gauss-Markov (first-order autoregressive) position error,
  // e_k = phi e_{k-1} + sqrt(1 - phi^2) sigma w_k, phi = exp(-dt / tau).
  double gm_long_sigma_m = 0.0;
  double gm_lat_sigma_m = 0.0;
  double gm_tau_s = 2.0;
  // Stage 3: time-varying and heteroscedastic σ: position σ of stages 1-2 is
  // multiplied by (1 + time_amp sin(2π t / time_period + φ_vehicle))
  // (1 + space_amp |sin(π x / camera_spacing)|) (video tracking degrades
  // between camera centres and over time).
  double hetero_time_amp = 0.0;
  double hetero_time_period_s = 60.0;
  double hetero_space_amp = 0.0;
  double hetero_camera_spacing_m = 150.0;
  // Stage 4: kinematics either read with noise or derived (NGSIM-style) by
  // backward differences of noisy positions over derive_window_frames,
  // acceleration saturated at ±accel_limit_mps2 (NGSIM: 11.2 ft/s²).
  bool derive_kinematics = false;
  double speed_sigma_mps = 0.0;     // read mode
  double accel_sigma_mps2 = 0.0;    // read mode
  double heading_sigma_rad = 0.0;   // read mode
  int derive_window_frames = 5;
  double accel_limit_mps2 = 11.2 * 0.3048;
  // Stage 5: size noise, a constant per-vehicle error (a tracker fixes a
  // box size per vehicle).
  double length_sigma_m = 0.0;
  double width_sigma_m = 0.0;
  // Stage 6: missed detections (vehicle absent from the frame) and outliers
  // (one frame with a large position error).
  double dropout_prob = 0.0;
  double outlier_prob = 0.0;
  double outlier_sigma_m = 0.0;
};

// Presets: none, gps, ngsim-like (documented in README and sensor.cpp), with
// all σ and probabilities scaled by noise_scale. InputError for unknown names.
SensorParams sensorPreset(const std::string& profile, double noise_scale);

// A seeded, stateful sensor: the same seed and truth sequence always gives
// the same observations. Observations keep each vehicle's id, class and lane
// (association is assumed); positions, kinematics and sizes are noisy.
class Sensor {
 public:
  Sensor(SensorParams params, double step_s, std::uint64_t seed);
  WorldSnapshot observe(const WorldSnapshot& truth);
  const SensorParams& params() const { return params_; }

 private:
  struct Track {
    double gm_long = 0.0, gm_lat = 0.0;
    double phase = 0.0;
    double length_err = 0.0, width_err = 0.0;
    std::map<std::int64_t, std::pair<double, double>> positions;  // step -> noisy (x, y)
    std::map<std::int64_t, double> speeds;                       // step -> derived speed
    std::int64_t last_step = -1;
  };
  SensorParams params_;
  double step_s_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  std::map<std::int64_t, Track> tracks_;
};

}  // namespace iaknn::sim
