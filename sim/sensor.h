#pragma once
#include <cstdint>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "core/vehicle_state.h"

namespace iaknn::sim {

// Parameters of the composable noise stages. Every σ is multiplied by
// noise_scale, so a stress sweep is one number. Units in the names.
struct SensorParams {
  // Stage 1: white Gaussian position noise, per frame.
  double white_long_sigma_m = 0.0;
  double white_lat_sigma_m = 0.0;
  // Stage 2: Gauss-Markov position error (a slow bias). Order 1: the
  // first-order autoregression e_k = phi e_{k-1} + sqrt(1 - phi^2) sigma w_k,
  // phi = exp(-dt / tau). Order 2: the same recursion applied twice in
  // cascade (critically damped), scaled to the same stationary sigma; its
  // increments are smooth, so the bias drifts over seconds without adding
  // frame-to-frame roughness (as NGSIM's slow error does).
  double gm_long_sigma_m = 0.0;
  double gm_lat_sigma_m = 0.0;
  double gm_tau_s = 2.0;
  int gm_order = 1;
  // Stage 2b: tracking jitter events. A video tracker's box wobbles now and
  // then: each vehicle starts an event with rate jitter_rate_hz (Poisson);
  // an event is a smooth raised-cosine bump of jitter_duration_s whose
  // amplitude per axis has a random sign and a size uniform within ±25 % of
  // jitter_*_amp_m (a wobble has a typical size, as the box slips between
  // image features). These bumps are what NGSIM's heavy-tailed,
  // often clipped accelerations come from (README, "Sensor calibration").
  double jitter_rate_hz = 0.0;
  double jitter_duration_s = 1.0;
  double jitter_long_amp_m = 0.0;
  double jitter_lat_amp_m = 0.0;
  // Stage 3: time-varying and heteroscedastic σ: position error of stages 1-2b is
  // multiplied by (1 + time_amp sin(2π t / time_period + φ_vehicle))
  // (1 + space_amp |sin(π x / camera_spacing)|) (video tracking degrades
  // between camera centres and over time).
  double hetero_time_amp = 0.0;
  double hetero_time_period_s = 60.0;
  double hetero_space_amp = 0.0;
  double hetero_camera_spacing_m = 150.0;
  // Stage 4: kinematics either read with noise or derived (NGSIM-style) by
  // backward differences of noisy positions: speed and heading over
  // derive_speed_frames, acceleration as the difference over
  // derive_accel_frames of speeds taken over derive_accel_frames, saturated
  // at ±accel_limit_mps2 (NGSIM: 11.2 ft/s²). NGSIM's published kinematics
  // are the centred versions of 4 and 2 frames; an online sensor cannot look
  // ahead, so its values are those, 2 frames (0.2 s) late.
  bool derive_kinematics = false;
  double speed_sigma_mps = 0.0;    // read mode
  double accel_sigma_mps2 = 0.0;   // read mode
  double heading_sigma_rad = 0.0;  // read mode
  int derive_speed_frames = 5;
  int derive_accel_frames = 5;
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
  // Per-vehicle noise mix (training data for noise-adaptive models): when
  // > 0, each vehicle's error of stages 1, 2, 2b, 4 (read), 5 and 6 (σ,
  // amplitudes and probabilities) is multiplied by its own factor, drawn
  // once, uniformly from [0, vehicle_scale_max], from a stream of its own
  // (a hash of the seed and the vehicle id), so one simulation holds every
  // noise level from clean to vehicle_scale_max times the profile's and the
  // other stages' random numbers are unchanged.
  double vehicle_scale_max = 0.0;
  // Stage 7: coverage, the vehicles a real subset holds. Each vehicle gets a
  // draw u uniform in [0, 1), once per vehicle and seed (a hash stream, so
  // the other stages' draws are unchanged), and is visible as a neighbour of
  // a host whose coverage level exceeds u: with a level of 0.1, one vehicle
  // in ten, for its whole life, as in NGSIM's shared subsets. The host
  // itself is always observed, so coverage thins neighbourhoods without
  // losing windows. Every host's level is `coverage`; with coverage_min <
  // coverage (the training mix), each host's level is drawn once, uniform
  // in [coverage_min, coverage]. Not scaled by noise_scale.
  double coverage = 1.0;
  double coverage_min = 1.0;
};

// Presets: none, gps, ngsim-like (calibrated to real NGSIM US-101),
// rough-video (the harsher pre-calibration profile), documented in README
// and sensor.cpp, with all σ and probabilities scaled by noise_scale.
// InputError for unknown names.
SensorParams sensorPreset(const std::string& profile, double noise_scale);

// ---- Sensors as data: every SensorParams field by name ------------------
// The one place a sensor parameter is named, ranged and validated
// (scenario files, suite files, --sensor-set and sweeps all come here).
struct SensorField {
  std::string name;
  std::string kind;  // "number", "integer" or "flag" (0 or 1)
  double min = 0.0, max = 0.0;
  std::string doc;
};
const std::vector<SensorField>& sensorFields();
// The value of one field as a number (flags 0/1). InputError naming the
// allowed fields for an unknown name.
double sensorField(const SensorParams& p, const std::string& name);
// What is wrong with setting a field to a value ("" when nothing): an
// unknown name with the allowed ones, or a value out of its range.
std::string sensorFieldError(const std::string& name, double value);
bool isSensorField(const std::string& name);
// Sets one field; InputError with sensorFieldError's message, prefixed by
// `where` (a file and field path) when given.
void setSensorField(SensorParams& p, const std::string& name, double value,
                    const std::string& where = "");

// A sensor as a scenario, suite or command line gives it: a named preset at
// a noise scale, then overrides of single fields (absolute values, applied
// after the preset's scaling, in order). A full parameter set is the
// preset "none" (all zero) plus overrides.
struct SensorSpec {
  std::string profile = "ngsim-like";
  double noise_scale = 1.0;
  std::vector<std::pair<std::string, double>> overrides;
  // The parameters; InputError for an unknown profile or field, or a value
  // out of range.
  SensorParams params() const;
  // "ngsim-like x1", "ngsim-like x1 {dropout_prob=0.05}".
  std::string label() const;
};
// Parses "FIELD=VALUE" (--sensor-set); InputError naming the flag.
std::pair<std::string, double> parseSensorSetting(const std::string& text,
                                                  const std::string& where);

// Vehicles farther than this along the road from the study area are not
// observed: none can be a window's host (inside the study area) or its
// neighbour (within WindowSpec::max_range_m = 100 m plus a vehicle length),
// and the video's view ends this far out too.
inline constexpr double kSensorReachM = 150.0;

// A seeded, stateful sensor: the same seed and truth sequence always gives
// the same observations. Observations keep each vehicle's id, class and lane
// (association is assumed); positions, kinematics and sizes are noisy.
class Sensor {
 public:
  Sensor(SensorParams params, double step_s, std::uint64_t seed);
  WorldSnapshot observe(const WorldSnapshot& truth);
  const SensorParams& params() const { return params_; }
  // The noise factor of a vehicle under vehicle_scale_max (1 when off).
  double vehicleScale(std::int64_t id) const;
  // Stage 7: a vehicle's coverage draw and its coverage level as a host
  // (VehicleState::coverage_draw / coverage_level).
  double coverageDraw(std::int64_t id) const;
  double coverageLevel(std::int64_t id) const;
  // Observe only vehicles with x_m in [min_x_m, max_x_m] (network frame);
  // the others are left out of the observation and draw no random numbers.
  void restrictTo(double min_x_m, double max_x_m) {
    min_x_m_ = min_x_m;
    max_x_m_ = max_x_m;
  }

 private:
  struct Jitter {
    double start_s, long_m, lat_m;
  };
  struct Track {
    double scale = 1.0;  // per-vehicle noise factor (vehicle_scale_max)
    double coverage_draw = 0.0, coverage_level = 1.0;  // stage 7
    double gm_long = 0.0, gm_lat = 0.0;
    double gm_long2 = 0.0, gm_lat2 = 0.0;  // second stage of an order-2 bias
    std::vector<Jitter> jitters;           // active events
    double phase = 0.0;
    double length_err = 0.0, width_err = 0.0;
    std::map<std::int64_t, std::pair<double, double>> positions;  // step -> noisy (x, y)
    std::map<std::int64_t, double> speeds;                        // step -> speed over accel frames
    std::int64_t last_step = -1;
  };
  // Every random number of one vehicle's frame, drawn every frame whether a
  // stage uses it or not, so that changing one stage's parameter does not
  // reshuffle the others.
  struct FrameDraws {
    double w_long, w_lat, u_drop, u_out, o_long, o_lat, n_speed, n_accel, n_head, u_jit, j_long,
        j_lat;
  };
  // The stages of observe(), one vehicle at a time, in the order they draw.
  void stepBias(Track& tr, bool fresh);         // Gauss-Markov bias
  void startTrack(Track& tr, std::int64_t id);  // factor, phase, size errors
  FrameDraws drawFrame();
  std::pair<double, double> jitter(Track& tr, double time_s, const FrameDraws& d) const;
  std::pair<double, double> positionError(const Track& tr, const VehicleState& t, double time_s,
                                          const FrameDraws& d, std::pair<double, double> jit) const;
  void deriveKinematics(Track& tr, std::int64_t step, const VehicleState& t,
                        VehicleState& o) const;  // from the noisy positions
  void readKinematics(const Track& tr, const VehicleState& t, const FrameDraws& d,
                      VehicleState& o) const;  // the true ones with noise
  void forgetStale(std::int64_t step);

  SensorParams params_;
  double step_s_;
  std::uint64_t seed_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  std::map<std::int64_t, Track> tracks_;
  double min_x_m_ = -1e300, max_x_m_ = 1e300;
};

}  // namespace iaknn::sim
