#include "sim/sensor.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/units.h"
#include "sim/scenario.h"

namespace iaknn::sim {

SensorParams sensorPreset(const std::string& profile, double k) {
  SensorParams p;
  if (profile == "none") {
    return p;
  }
  if (profile == "gps") {
    // Consumer GNSS on every vehicle: metre-level error that wanders slowly
    // (multipath, atmosphere), Doppler speed with small noise, no dropouts.
    p.white_long_sigma_m = 0.3 * k;
    p.white_lat_sigma_m = 0.3 * k;
    p.gm_long_sigma_m = 1.0 * k;
    p.gm_lat_sigma_m = 1.0 * k;
    p.gm_tau_s = 10.0;
    p.derive_kinematics = false;
    p.speed_sigma_mps = 0.1 * k;
    p.accel_sigma_mps2 = 0.2 * k;
    p.heading_sigma_rad = 0.01 * k;
    p.outlier_prob = std::min(1.0, 0.001 * k);
    p.outlier_sigma_m = 5.0;
    return p;
  }
  if (profile == "ngsim-like") {
    // Video tracking as in NGSIM: sub-metre position error, larger along the
    // road than across, correlated over ~2 s, varying over time and between
    // cameras; speeds and accelerations from differenced positions with the
    // ±11.2 ft/s² saturation; box sizes off by a few decimetres; occasional
    // lost frames and mismatches.
    p.white_long_sigma_m = 0.3 * k;
    p.white_lat_sigma_m = 0.1 * k;
    p.gm_long_sigma_m = 0.5 * k;
    p.gm_lat_sigma_m = 0.15 * k;
    p.gm_tau_s = 2.0;
    p.hetero_time_amp = 0.5;
    p.hetero_time_period_s = 60.0;
    p.hetero_space_amp = 0.5;
    p.hetero_camera_spacing_m = 150.0;
    p.derive_kinematics = k > 0.0;
    p.derive_window_frames = 5;
    p.length_sigma_m = 0.3 * k;
    p.width_sigma_m = 0.1 * k;
    p.dropout_prob = std::min(1.0, 0.01 * k);
    p.outlier_prob = std::min(1.0, 0.002 * k);
    p.outlier_sigma_m = 2.0;
    return p;
  }
  std::string names;
  for (const auto& n : sensorProfiles()) names += (names.empty() ? "" : ", ") + n;
  throw InputError("sensor profile '" + profile + "' is not known; allowed: " + names);
}

Sensor::Sensor(SensorParams params, double step_s, std::uint64_t seed)
    : params_(params), step_s_(step_s), rng_(seed ^ 0xD1B54A32D192ED03ULL) {}

WorldSnapshot Sensor::observe(const WorldSnapshot& truth) {
  const SensorParams& p = params_;
  WorldSnapshot obs;
  obs.step = truth.step;
  obs.time_s = truth.time_s;
  obs.departed = truth.departed;
  obs.arrived = truth.arrived;
  obs.teleported = truth.teleported;
  obs.collided = truth.collided;
  obs.vehicles.reserve(truth.vehicles.size());
  const double phi = p.gm_tau_s > 0 ? std::exp(-step_s_ / p.gm_tau_s) : 0.0;
  const double gm_gain = std::sqrt(std::max(0.0, 1.0 - phi * phi));

  // Vehicles in id order: the random stream is consumed deterministically.
  for (const VehicleState& t : truth.vehicles) {
    auto [it, fresh] = tracks_.try_emplace(t.id);
    Track& tr = it->second;
    if (fresh) {
      tr.gm_long = p.gm_long_sigma_m * normal_(rng_);  // start in the stationary distribution
      tr.gm_lat = p.gm_lat_sigma_m * normal_(rng_);
      tr.phase = 2.0 * units::kPi * uniform_(rng_);
      tr.length_err = p.length_sigma_m * normal_(rng_);
      tr.width_err = p.width_sigma_m * normal_(rng_);
    } else {
      tr.gm_long = phi * tr.gm_long + gm_gain * p.gm_long_sigma_m * normal_(rng_);
      tr.gm_lat = phi * tr.gm_lat + gm_gain * p.gm_lat_sigma_m * normal_(rng_);
    }
    // Draw every random number every frame, used or not, so that changing one
    // stage's parameter does not reshuffle the others.
    const double w_long = normal_(rng_), w_lat = normal_(rng_);
    const double u_drop = uniform_(rng_), u_out = uniform_(rng_);
    const double o_long = normal_(rng_), o_lat = normal_(rng_);
    const double n_speed = normal_(rng_), n_accel = normal_(rng_), n_head = normal_(rng_);

    const double time_factor =
        1.0 + p.hetero_time_amp *
                  std::sin(2.0 * units::kPi * truth.time_s / p.hetero_time_period_s + tr.phase);
    const double space_factor =
        1.0 + p.hetero_space_amp * std::abs(std::sin(units::kPi * t.x_m / p.hetero_camera_spacing_m));
    const double scale = time_factor * space_factor;
    double e_long = scale * (p.white_long_sigma_m * w_long + tr.gm_long);
    double e_lat = scale * (p.white_lat_sigma_m * w_lat + tr.gm_lat);
    if (u_out < p.outlier_prob) {
      e_long += p.outlier_sigma_m * o_long;
      e_lat += p.outlier_sigma_m * o_lat;
    }
    // Longitudinal/lateral relative to the vehicle's heading.
    const double c = std::cos(t.heading_rad), s = std::sin(t.heading_rad);
    VehicleState o = t;
    o.x_m = t.x_m + c * e_long - s * e_lat;
    o.y_m = t.y_m + s * e_long + c * e_lat;
    o.length_m = std::max(0.5, t.length_m + tr.length_err);
    o.width_m = std::max(0.3, t.width_m + tr.width_err);

    if (p.derive_kinematics) {
      tr.positions[truth.step] = {o.x_m, o.y_m};
      const int k = std::max(1, p.derive_window_frames);
      const auto back = tr.positions.find(truth.step - k);
      if (back != tr.positions.end()) {
        const double dx = o.x_m - back->second.first, dy = o.y_m - back->second.second;
        o.speed_mps = std::hypot(dx, dy) / (k * step_s_);
        if (std::hypot(dx, dy) > 1e-3) o.heading_rad = std::atan2(dy, dx);
        tr.speeds[truth.step] = o.speed_mps;
        const auto vback = tr.speeds.find(truth.step - k);
        o.accel_mps2 = vback != tr.speeds.end()
                           ? std::clamp((o.speed_mps - vback->second) / (k * step_s_),
                                        -p.accel_limit_mps2, p.accel_limit_mps2)
                           : 0.0;
      } else {
        // Not enough history yet: fall back to the true reading (a tracker's
        // initialisation), flagged by nothing; windows need 2 s of history.
        tr.speeds[truth.step] = o.speed_mps;
      }
      // Keep only what the differences need.
      while (!tr.positions.empty() && tr.positions.begin()->first < truth.step - 2 * k) {
        tr.positions.erase(tr.positions.begin());
      }
      while (!tr.speeds.empty() && tr.speeds.begin()->first < truth.step - 2 * k) {
        tr.speeds.erase(tr.speeds.begin());
      }
    } else {
      o.speed_mps = std::max(0.0, t.speed_mps + p.speed_sigma_mps * n_speed);
      o.accel_mps2 = t.accel_mps2 + p.accel_sigma_mps2 * n_accel;
      o.heading_rad = t.heading_rad + p.heading_sigma_rad * n_head;
    }
    tr.last_step = truth.step;
    if (u_drop < p.dropout_prob) continue;  // missed detection
    obs.vehicles.push_back(std::move(o));
  }
  // Forget vehicles not seen for 10 s (arrived, or teleported away).
  for (auto it = tracks_.begin(); it != tracks_.end();) {
    if (it->second.last_step < truth.step - 100) {
      it = tracks_.erase(it);
    } else {
      ++it;
    }
  }
  return obs;
}

}  // namespace iaknn::sim
