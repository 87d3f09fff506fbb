#include "sim/sensor.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "core/error.h"
#include "core/hash_mix.h"
#include "core/units.h"
#include "sim/scenario.h"

namespace iaknn::sim {

namespace {

// What the video-tracking presets share: σ modulated over time and between
// cameras, kinematics differenced from positions, box sizes off by a few
// decimetres.
void videoTracking(SensorParams& p, double k) {
  p.hetero_time_amp = 0.5;
  p.hetero_time_period_s = 60.0;
  p.hetero_space_amp = 0.5;
  p.hetero_camera_spacing_m = 150.0;
  p.derive_kinematics = k > 0.0;
  p.length_sigma_m = 0.3 * k;
  p.width_sigma_m = 0.1 * k;
}

}  // namespace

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
    // Video tracking as in NGSIM, calibrated to the real US-101 subset
    // (README, "Sensor calibration": each statistic of the noise signature
    // within 25 % of the real file's). Positions are smooth from frame to
    // frame: millimetres of white noise, a slow, smooth Gauss-Markov bias
    // (order 2) that frame statistics cannot see, and short tracking-jitter
    // events that produce NGSIM's heavy-tailed, often clipped accelerations;
    // all modulated over time and between cameras. Speeds and accelerations
    // are differenced positions as NGSIM's are (over 4 and 2 frames). Box
    // sizes off by a few decimetres; missed detections and outliers are rare,
    // as in the real file (no gaps; 21 second differences above 0.3 m in
    // 86,878).
    p.white_long_sigma_m = 0.002 * k;
    p.white_lat_sigma_m = 0.0015 * k;
    p.gm_long_sigma_m = 0.4 * k;
    p.gm_lat_sigma_m = 0.1 * k;
    p.gm_tau_s = 4.0;
    p.gm_order = 2;
    p.jitter_rate_hz = 0.34;
    p.jitter_duration_s = 1.0;
    p.jitter_long_amp_m = 0.2 * k;
    p.jitter_lat_amp_m = 0.08 * k;
    videoTracking(p, k);
    p.derive_speed_frames = 4;
    p.derive_accel_frames = 2;
    p.dropout_prob = std::min(1.0, 0.001 * k);
    p.outlier_prob = std::min(1.0, 0.0001 * k);
    p.outlier_sigma_m = 0.3;
    return p;
  }
  if (profile == "rough-video") {
    // The ngsim-like profile before its calibration to real NGSIM: white
    // and first-order Gauss-Markov error of decimetres, kinematics over
    // 0.5 s, 1 % dropouts, 2 m outliers. 30-45 times rougher from frame to
    // frame than NGSIM; kept as a harsher stress case.
    p.white_long_sigma_m = 0.3 * k;
    p.white_lat_sigma_m = 0.1 * k;
    p.gm_long_sigma_m = 0.5 * k;
    p.gm_lat_sigma_m = 0.15 * k;
    p.gm_tau_s = 2.0;
    videoTracking(p, k);
    p.derive_speed_frames = 5;
    p.derive_accel_frames = 5;
    p.dropout_prob = std::min(1.0, 0.01 * k);
    p.outlier_prob = std::min(1.0, 0.002 * k);
    p.outlier_sigma_m = 2.0;
    return p;
  }
  std::string names;
  for (const auto& n : sensorProfiles()) names += (names.empty() ? "" : ", ") + n;
  throw InputError("sensor profile '" + profile + "' is not known; allowed: " + names);
}

namespace {

// name, kind, range, meaning, and where the field lives.
struct FieldEntry {
  SensorField f;
  double SensorParams::*number = nullptr;
  int SensorParams::*integer = nullptr;
  bool SensorParams::*flag = nullptr;
};

const std::vector<FieldEntry>& fieldTable() {
  using P = SensorParams;
  auto num = [](const char* n, double P::*m, double lo, double hi, const char* doc) {
    return FieldEntry{{n, "number", lo, hi, doc}, m, nullptr, nullptr};
  };
  auto integer = [](const char* n, int P::*m, double lo, double hi, const char* doc) {
    return FieldEntry{{n, "integer", lo, hi, doc}, nullptr, m, nullptr};
  };
  auto flag = [](const char* n, bool P::*m, const char* doc) {
    return FieldEntry{{n, "flag", 0, 1, doc}, nullptr, nullptr, m};
  };
  static const std::vector<FieldEntry> t = {
      num("white_long_sigma_m", &P::white_long_sigma_m, 0, 100,
          "stage 1: white position noise along the road"),
      num("white_lat_sigma_m", &P::white_lat_sigma_m, 0, 100,
          "stage 1: white position noise across the road"),
      num("gm_long_sigma_m", &P::gm_long_sigma_m, 0, 100,
          "stage 2: Gauss-Markov bias along the road"),
      num("gm_lat_sigma_m", &P::gm_lat_sigma_m, 0, 100,
          "stage 2: Gauss-Markov bias across the road"),
      num("gm_tau_s", &P::gm_tau_s, 0.01, 3600, "stage 2: bias correlation time"),
      integer("gm_order", &P::gm_order, 1, 2, "stage 2: 1 (AR(1)) or 2 (smooth cascade)"),
      num("jitter_rate_hz", &P::jitter_rate_hz, 0, 100,
          "stage 2b: tracking-jitter events per vehicle-second"),
      num("jitter_duration_s", &P::jitter_duration_s, 0.01, 60, "stage 2b: length of one event"),
      num("jitter_long_amp_m", &P::jitter_long_amp_m, 0, 100,
          "stage 2b: event size along the road"),
      num("jitter_lat_amp_m", &P::jitter_lat_amp_m, 0, 100, "stage 2b: event size across the road"),
      num("hetero_time_amp", &P::hetero_time_amp, 0, 10, "stage 3: σ modulation over time"),
      num("hetero_time_period_s", &P::hetero_time_period_s, 0.1, 1e5, "stage 3: its period"),
      num("hetero_space_amp", &P::hetero_space_amp, 0, 10, "stage 3: σ modulation between cameras"),
      num("hetero_camera_spacing_m", &P::hetero_camera_spacing_m, 1, 1e5,
          "stage 3: camera spacing"),
      flag("derive_kinematics", &P::derive_kinematics,
           "stage 4: 1 = speeds from differenced positions, 0 = read"),
      num("speed_sigma_mps", &P::speed_sigma_mps, 0, 100, "stage 4 (read): speed noise"),
      num("accel_sigma_mps2", &P::accel_sigma_mps2, 0, 100, "stage 4 (read): acceleration noise"),
      num("heading_sigma_rad", &P::heading_sigma_rad, 0, 3.2, "stage 4 (read): heading noise"),
      integer("derive_speed_frames", &P::derive_speed_frames, 1, 100,
              "stage 4 (derived): speed difference span"),
      integer("derive_accel_frames", &P::derive_accel_frames, 1, 100,
              "stage 4 (derived): acceleration span"),
      num("accel_limit_mps2", &P::accel_limit_mps2, 0.1, 1000,
          "stage 4 (derived): acceleration saturation"),
      num("length_sigma_m", &P::length_sigma_m, 0, 10, "stage 5: per-vehicle length error"),
      num("width_sigma_m", &P::width_sigma_m, 0, 10, "stage 5: per-vehicle width error"),
      num("dropout_prob", &P::dropout_prob, 0, 1,
          "stage 6: probability a vehicle is missed in a frame"),
      num("outlier_prob", &P::outlier_prob, 0, 1, "stage 6: probability of a one-frame outlier"),
      num("outlier_sigma_m", &P::outlier_sigma_m, 0, 1000, "stage 6: outlier size"),
      num("vehicle_scale_max", &P::vehicle_scale_max, 0, 100,
          "noise mix: each vehicle's error times its own factor, uniform in [0, this]; 0 = off"),
      num("coverage", &P::coverage, 0, 1,
          "stage 7: share of vehicles a host sees as neighbours, for their whole life"),
      num("coverage_min", &P::coverage_min, 0, 1,
          "stage 7 mix: each host's coverage uniform in [this, coverage]; >= coverage = off"),
  };
  return t;
}

const FieldEntry* findField(const std::string& name) {
  for (const auto& e : fieldTable()) {
    if (e.f.name == name) return &e;
  }
  return nullptr;
}

std::string fmtNumber(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

}  // namespace

const std::vector<SensorField>& sensorFields() {
  static const std::vector<SensorField> fields = [] {
    std::vector<SensorField> out;
    for (const auto& e : fieldTable()) out.push_back(e.f);
    return out;
  }();
  return fields;
}

std::string sensorFieldError(const std::string& name, double v) {
  const FieldEntry* e = findField(name);
  if (!e) {
    std::string names;
    for (const auto& f : fieldTable()) names += (names.empty() ? "" : ", ") + f.f.name;
    return "'" + name + "' is not a sensor parameter; allowed: " + names;
  }
  if (!std::isfinite(v) || v < e->f.min || v > e->f.max ||
      (e->f.kind != "number" && std::floor(v) != v)) {
    const std::string range =
        e->f.kind == "flag" ? "0 or 1"
        : e->f.kind == "integer"
            ? "a whole number in [" + fmtNumber(e->f.min) + ", " + fmtNumber(e->f.max) + "]"
            : "[" + fmtNumber(e->f.min) + ", " + fmtNumber(e->f.max) + "]";
    return "value " + fmtNumber(v) + " of '" + name + "' is out of range; allowed: " + range +
           " (" + e->f.doc + ")";
  }
  return "";
}

bool isSensorField(const std::string& name) { return findField(name) != nullptr; }

double sensorField(const SensorParams& p, const std::string& name) {
  const FieldEntry* e = findField(name);
  if (!e) throw InputError(sensorFieldError(name, 0.0));
  if (e->number) return p.*e->number;
  if (e->integer) return p.*e->integer;
  return p.*e->flag ? 1.0 : 0.0;
}

void setSensorField(SensorParams& p, const std::string& name, double v, const std::string& where) {
  const std::string error = sensorFieldError(name, v);
  if (!error.empty()) throw InputError(where.empty() ? error : where + ": " + error);
  const FieldEntry& e = *findField(name);
  if (e.number)
    p.*e.number = v;
  else if (e.integer)
    p.*e.integer = static_cast<int>(v);
  else
    p.*e.flag = v != 0.0;
}

SensorParams SensorSpec::params() const {
  SensorParams p = sensorPreset(profile, noise_scale);
  for (const auto& [name, value] : overrides) setSensorField(p, name, value, "sensor override");
  return p;
}

std::string SensorSpec::label() const {
  std::string s = profile + " x" + fmtNumber(noise_scale);
  if (!overrides.empty()) {
    s += " {";
    for (std::size_t i = 0; i < overrides.size(); ++i) {
      s += (i ? ", " : "") + overrides[i].first + "=" + fmtNumber(overrides[i].second);
    }
    s += "}";
  }
  return s;
}

std::pair<std::string, double> parseSensorSetting(const std::string& text,
                                                  const std::string& where) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size()) {
    throw InputError(where + ": '" + text + "' is not FIELD=VALUE (for example dropout_prob=0.05)");
  }
  const std::string name = text.substr(0, eq), value = text.substr(eq + 1);
  char* end = nullptr;
  const double v = std::strtod(value.c_str(), &end);
  if (end == value.c_str() || *end != '\0') {
    throw InputError(where + ": value '" + value + "' of '" + name + "' is not a number");
  }
  const std::string error = sensorFieldError(name, v);
  if (!error.empty()) throw InputError(where + ": " + error);
  return {name, v};
}

Sensor::Sensor(SensorParams params, double step_s, std::uint64_t seed)
    : params_(params), step_s_(step_s), seed_(seed), rng_(seed ^ 0xD1B54A32D192ED03ULL) {}

namespace {

// SplitMix64 of (seed, id, salt) as a uniform in [0, 1): a stream apart
// from the sensor's generator, so that turning a per-vehicle draw on leaves
// every other draw as it was.
double hashUniform(std::uint64_t seed, std::int64_t id, std::uint64_t salt) {
  const std::uint64_t z =
      mix64(seed ^ (static_cast<std::uint64_t>(id) * 0x9E3779B97F4A7C15ULL) ^ salt);
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

}  // namespace

double Sensor::vehicleScale(std::int64_t id) const {
  if (params_.vehicle_scale_max <= 0.0) return 1.0;
  return params_.vehicle_scale_max * hashUniform(seed_, id, 0x5851F42D4C957F2DULL);
}

double Sensor::coverageDraw(std::int64_t id) const {
  return params_.coverage >= 1.0 && params_.coverage_min >= 1.0
             ? 0.0
             : hashUniform(seed_, id, 0x2545F4914F6CDD1DULL);
}

double Sensor::coverageLevel(std::int64_t id) const {
  const double hi = params_.coverage, lo = std::min(params_.coverage_min, hi);
  if (lo >= hi) return hi;
  return lo + (hi - lo) * hashUniform(seed_, id, 0x9FB21C651E98DF25ULL);
}

namespace {

// Unit-variance state of an order-2 Gauss-Markov bias: the driver u (an
// AR(1)) and the normalised cascade output b.
struct Gm2 {
  double u, b;
};

// One step of the order-2 cascade with pole phi, normalised so that b stays
// at unit variance: var of the raw cascade is (1 + phi²) / (1 − phi²).
void stepGm2(double phi, double w, double& u, double& b) {
  const double g = std::sqrt(std::max(0.0, 1.0 - phi * phi));
  const double norm = std::sqrt((1.0 - phi * phi) / (1.0 + phi * phi));
  u = phi * u + g * w;
  // b_raw = phi b_raw + g u, written for b = norm · b_raw.
  b = phi * b + norm * g * u;
}

}  // namespace

void Sensor::stepBias(Track& tr, bool fresh) {
  const SensorParams& p = params_;
  const double phi = p.gm_tau_s > 0 ? std::exp(-step_s_ / p.gm_tau_s) : 0.0;
  const double gm_gain = std::sqrt(std::max(0.0, 1.0 - phi * phi));
  // In a stationary order-2 cascade, corr(u, b) = 1 / sqrt(1 + phi²).
  const double gm2_rho = 1.0 / std::sqrt(1.0 + phi * phi);
  const double g1 = normal_(rng_), g2 = normal_(rng_), g3 = normal_(rng_), g4 = normal_(rng_);
  if (p.gm_order == 2) {
    if (fresh) {  // the joint stationary distribution of (u, b)
      tr.gm_long2 = g1;
      tr.gm_long = gm2_rho * g1 + std::sqrt(1.0 - gm2_rho * gm2_rho) * g2;
      tr.gm_lat2 = g3;
      tr.gm_lat = gm2_rho * g3 + std::sqrt(1.0 - gm2_rho * gm2_rho) * g4;
    } else {
      stepGm2(phi, g1, tr.gm_long2, tr.gm_long);
      stepGm2(phi, g3, tr.gm_lat2, tr.gm_lat);
    }
  } else if (fresh) {
    tr.gm_long = g1;  // start in the stationary distribution
    tr.gm_lat = g3;
  } else {
    tr.gm_long = phi * tr.gm_long + gm_gain * g1;
    tr.gm_lat = phi * tr.gm_lat + gm_gain * g3;
  }
}

void Sensor::startTrack(Track& tr, std::int64_t id) {
  tr.scale = vehicleScale(id);
  tr.coverage_draw = coverageDraw(id);
  tr.coverage_level = coverageLevel(id);
  tr.phase = 2.0 * units::kPi * uniform_(rng_);
  tr.length_err = tr.scale * params_.length_sigma_m * normal_(rng_);
  tr.width_err = tr.scale * params_.width_sigma_m * normal_(rng_);
}

Sensor::FrameDraws Sensor::drawFrame() {
  FrameDraws d{};
  d.w_long = normal_(rng_);
  d.w_lat = normal_(rng_);
  d.u_drop = uniform_(rng_);
  d.u_out = uniform_(rng_);
  d.o_long = normal_(rng_);
  d.o_lat = normal_(rng_);
  d.n_speed = normal_(rng_);
  d.n_accel = normal_(rng_);
  d.n_head = normal_(rng_);
  d.u_jit = uniform_(rng_);
  d.j_long = uniform_(rng_);
  d.j_lat = uniform_(rng_);
  return d;
}

// Tracking jitter: starts an event, sums the active raised-cosine bumps.
std::pair<double, double> Sensor::jitter(Track& tr, double time_s, const FrameDraws& d) const {
  const SensorParams& p = params_;
  if (d.u_jit < p.jitter_rate_hz * step_s_) {
    // j in [0, 1): the sign from one half, the size from within it.
    const auto amp = [](double amp_m, double j) {
      const double size = 0.75 + 0.5 * (2.0 * std::fmod(j, 0.5));
      return (j < 0.5 ? -1.0 : 1.0) * amp_m * size;
    };
    tr.jitters.push_back(
        {time_s, amp(p.jitter_long_amp_m, d.j_long), amp(p.jitter_lat_amp_m, d.j_lat)});
  }
  double jit_long = 0.0, jit_lat = 0.0;
  for (auto j = tr.jitters.begin(); j != tr.jitters.end();) {
    const double u = (time_s - j->start_s) / p.jitter_duration_s;
    if (u >= 1.0) {
      j = tr.jitters.erase(j);
      continue;
    }
    const double bump = 0.5 * (1.0 - std::cos(2.0 * units::kPi * u));
    jit_long += j->long_m * bump;
    jit_lat += j->lat_m * bump;
    ++j;
  }
  return {jit_long, jit_lat};
}

// White noise, the bias and the jitter, scaled by the vehicle's factor and
// the time- and space-varying σ; then outliers. Along and across the
// vehicle's heading.
std::pair<double, double> Sensor::positionError(const Track& tr, const VehicleState& t,
                                                double time_s, const FrameDraws& d,
                                                std::pair<double, double> jit) const {
  const SensorParams& p = params_;
  const double f = tr.scale;
  const double time_factor =
      1.0 +
      p.hetero_time_amp * std::sin(2.0 * units::kPi * time_s / p.hetero_time_period_s + tr.phase);
  const double space_factor =
      1.0 + p.hetero_space_amp * std::abs(std::sin(units::kPi * t.x_m / p.hetero_camera_spacing_m));
  const double scale = f * time_factor * space_factor;
  double e_long =
      scale * (p.white_long_sigma_m * d.w_long + p.gm_long_sigma_m * tr.gm_long + jit.first);
  double e_lat =
      scale * (p.white_lat_sigma_m * d.w_lat + p.gm_lat_sigma_m * tr.gm_lat + jit.second);
  if (d.u_out < std::min(1.0, f * p.outlier_prob)) {
    e_long += p.outlier_sigma_m * d.o_long;
    e_lat += p.outlier_sigma_m * d.o_lat;
  }
  return {e_long, e_lat};
}

void Sensor::deriveKinematics(Track& tr, std::int64_t step, const VehicleState& t,
                              VehicleState& o) const {
  const SensorParams& p = params_;
  tr.positions[step] = {o.x_m, o.y_m};
  const int kv = std::max(1, p.derive_speed_frames), ka = std::max(1, p.derive_accel_frames);
  const auto back = tr.positions.find(step - kv);
  const auto aback = tr.positions.find(step - ka);
  // Speed over the acceleration span, kept for the next differences.
  const double speed_a =
      aback != tr.positions.end()
          ? std::hypot(o.x_m - aback->second.first, o.y_m - aback->second.second) / (ka * step_s_)
          : t.speed_mps;
  tr.speeds[step] = speed_a;
  if (back != tr.positions.end()) {
    const double dx = o.x_m - back->second.first, dy = o.y_m - back->second.second;
    o.speed_mps = std::hypot(dx, dy) / (kv * step_s_);
    if (std::hypot(dx, dy) > 1e-3) o.heading_rad = std::atan2(dy, dx);
    const auto vback = tr.speeds.find(step - ka);
    o.accel_mps2 = vback != tr.speeds.end() && aback != tr.positions.end()
                       ? std::clamp((speed_a - vback->second) / (ka * step_s_), -p.accel_limit_mps2,
                                    p.accel_limit_mps2)
                       : 0.0;
  }
  // (Without enough history the true reading stands: a tracker's
  // initialisation, flagged by nothing; windows need 2 s of history.)
  // Keep only what the differences need.
  const int keep = 2 * std::max(kv, ka);
  while (!tr.positions.empty() && tr.positions.begin()->first < step - keep) {
    tr.positions.erase(tr.positions.begin());
  }
  while (!tr.speeds.empty() && tr.speeds.begin()->first < step - keep) {
    tr.speeds.erase(tr.speeds.begin());
  }
}

void Sensor::readKinematics(const Track& tr, const VehicleState& t, const FrameDraws& d,
                            VehicleState& o) const {
  const SensorParams& p = params_;
  const double f = tr.scale;
  o.speed_mps = std::max(0.0, t.speed_mps + f * p.speed_sigma_mps * d.n_speed);
  o.accel_mps2 = t.accel_mps2 + f * p.accel_sigma_mps2 * d.n_accel;
  o.heading_rad = t.heading_rad + f * p.heading_sigma_rad * d.n_head;
}

// Forgets vehicles not seen for 10 s (arrived, or teleported away).
void Sensor::forgetStale(std::int64_t step) {
  for (auto it = tracks_.begin(); it != tracks_.end();) {
    if (it->second.last_step < step - 100) {
      it = tracks_.erase(it);
    } else {
      ++it;
    }
  }
}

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
  // Vehicles in id order: the random stream is consumed deterministically.
  for (const VehicleState& t : truth.vehicles) {
    if (t.x_m < min_x_m_ || t.x_m > max_x_m_) continue;
    auto [it, fresh] = tracks_.try_emplace(t.id);
    Track& tr = it->second;
    stepBias(tr, fresh);
    if (fresh) startTrack(tr, t.id);
    const FrameDraws d = drawFrame();
    const auto jit = jitter(tr, truth.time_s, d);
    const auto [e_long, e_lat] = positionError(tr, t, truth.time_s, d, jit);
    const double c = std::cos(t.heading_rad), s = std::sin(t.heading_rad);
    VehicleState o = t;
    o.x_m = t.x_m + c * e_long - s * e_lat;
    o.y_m = t.y_m + s * e_long + c * e_lat;
    o.length_m = std::max(0.5, t.length_m + tr.length_err);
    o.width_m = std::max(0.3, t.width_m + tr.width_err);
    if (p.derive_kinematics) {
      deriveKinematics(tr, truth.step, t, o);
    } else {
      readKinematics(tr, t, d, o);
    }
    tr.last_step = truth.step;
    if (d.u_drop < std::min(1.0, tr.scale * p.dropout_prob)) continue;  // missed detection
    o.coverage_draw = tr.coverage_draw;
    o.coverage_level = tr.coverage_level;
    obs.vehicles.push_back(std::move(o));
  }
  forgetStale(truth.step);
  return obs;
}

}  // namespace iaknn::sim
