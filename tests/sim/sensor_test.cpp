// Sensor noise stages against their closed-form statistics on a synthetic
// truth sequence (vehicles driving straight along +x, heading 0, so the
// longitudinal error is the x error and the lateral error the y error).
#include "sim/sensor.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <vector>

#include "core/error.h"
#include "tests/common/temp_dir.h"

namespace iaknn::sim {
namespace {

using test::inputErrorOf;
using ::testing::HasSubstr;

constexpr double kDt = 0.1;
constexpr double kPi = 3.14159265358979323846;

// Truth for `vehicles` vehicles at `speed` along +x, vehicle i on y = 10 i,
// starting at x = 50 + 3 i. Positions are recomputed per step (no drift).
struct StraightTraffic {
  int vehicles = 200;
  double speed = 20.0;
  double accel = 0.0;  // truth reading, and the kinematics x = x0 + v t + a t²/2
  WorldSnapshot snap;

  explicit StraightTraffic(int n, double v = 20.0, double a = 0.0)
      : vehicles(n), speed(v), accel(a) {
    for (int i = 0; i < n; ++i) {
      VehicleState s;
      s.id = i;
      s.sumo_id = "veh" + std::to_string(i);
      s.heading_rad = 0.0;
      s.length_m = 4.5;
      s.width_m = 1.8;
      s.lane_id = "study_1";
      s.lane_index = 1;
      s.ngsim_lane = 3;
      s.in_study_area = true;
      snap.vehicles.push_back(s);
    }
  }
  double x(int i, std::int64_t step) const {
    const double t = static_cast<double>(step) * kDt;
    return 50.0 + 3.0 * i + speed * t + 0.5 * accel * t * t;
  }
  const WorldSnapshot& at(std::int64_t step) {
    snap.step = step;
    snap.time_s = static_cast<double>(step) * kDt;
    for (int i = 0; i < vehicles; ++i) {
      VehicleState& s = snap.vehicles[i];
      s.x_m = x(i, step);
      s.y_m = 10.0 * i;
      s.speed_mps = speed + accel * snap.time_s;
      s.accel_mps2 = accel;
    }
    return snap;
  }
};

// Errors err[vehicle][step] (longitudinal = x, lateral = y) of one run.
struct Errors {
  std::vector<std::vector<double>> lon, lat;
  std::int64_t observed = 0, expected = 0;
};

Errors runErrors(const SensorParams& p, int vehicles, int steps, std::uint64_t seed = 7) {
  StraightTraffic traffic(vehicles);
  Sensor sensor(p, kDt, seed);
  Errors e;
  e.lon.assign(vehicles, {});
  e.lat.assign(vehicles, {});
  for (int k = 0; k < steps; ++k) {
    const WorldSnapshot& truth = traffic.at(k);
    const WorldSnapshot obs = sensor.observe(truth);
    e.expected += vehicles;
    e.observed += static_cast<std::int64_t>(obs.vehicles.size());
    for (const VehicleState& o : obs.vehicles) {
      const VehicleState& t = truth.vehicles[o.id];
      e.lon[o.id].push_back(o.x_m - t.x_m);
      e.lat[o.id].push_back(o.y_m - t.y_m);
    }
  }
  return e;
}

struct Moments {
  double n = 0, mean = 0, std = 0;
};

Moments moments(const std::vector<std::vector<double>>& v) {
  double n = 0, s = 0, s2 = 0;
  for (const auto& row : v) {
    for (double x : row) {
      n += 1;
      s += x;
      s2 += x * x;
    }
  }
  Moments m;
  m.n = n;
  m.mean = s / n;
  m.std = std::sqrt(s2 / n - m.mean * m.mean);
  return m;
}

void presetScaling() {
  for (const char* profile : {"gps", "ngsim-like", "rough-video"}) {
    SCOPED_TRACE(profile);
    const SensorParams one = sensorPreset(profile, 1.0);
    const SensorParams two = sensorPreset(profile, 2.0);
    EXPECT_GT(one.white_long_sigma_m, 0.0);
    EXPECT_DOUBLE_EQ(two.white_long_sigma_m, 2.0 * one.white_long_sigma_m);
    EXPECT_DOUBLE_EQ(two.white_lat_sigma_m, 2.0 * one.white_lat_sigma_m);
    EXPECT_DOUBLE_EQ(two.gm_long_sigma_m, 2.0 * one.gm_long_sigma_m);
    EXPECT_DOUBLE_EQ(two.gm_lat_sigma_m, 2.0 * one.gm_lat_sigma_m);
    EXPECT_DOUBLE_EQ(two.length_sigma_m, 2.0 * one.length_sigma_m);
    EXPECT_DOUBLE_EQ(two.width_sigma_m, 2.0 * one.width_sigma_m);
    EXPECT_DOUBLE_EQ(two.speed_sigma_mps, 2.0 * one.speed_sigma_mps);
    EXPECT_DOUBLE_EQ(two.accel_sigma_mps2, 2.0 * one.accel_sigma_mps2);
    EXPECT_DOUBLE_EQ(two.dropout_prob, 2.0 * one.dropout_prob);
    EXPECT_DOUBLE_EQ(two.outlier_prob, 2.0 * one.outlier_prob);
    EXPECT_DOUBLE_EQ(two.jitter_long_amp_m, 2.0 * one.jitter_long_amp_m);
    EXPECT_DOUBLE_EQ(two.jitter_lat_amp_m, 2.0 * one.jitter_lat_amp_m);
    // Correlation times and event rates are not magnitudes and do not scale.
    EXPECT_DOUBLE_EQ(two.gm_tau_s, one.gm_tau_s);
    EXPECT_DOUBLE_EQ(two.jitter_rate_hz, one.jitter_rate_hz);
    EXPECT_DOUBLE_EQ(two.jitter_duration_s, one.jitter_duration_s);
  }
  // The documented magnitudes at scale 1 and the NGSIM saturation.
  const SensorParams n = sensorPreset("ngsim-like", 1.0);
  EXPECT_DOUBLE_EQ(n.white_long_sigma_m, 0.002);
  EXPECT_DOUBLE_EQ(n.jitter_long_amp_m, 0.2);
  EXPECT_EQ(n.gm_order, 2);
  EXPECT_EQ(n.derive_speed_frames, 4);
  EXPECT_EQ(n.derive_accel_frames, 2);
  EXPECT_TRUE(n.derive_kinematics);
  const SensorParams r = sensorPreset("rough-video", 1.0);
  EXPECT_DOUBLE_EQ(r.white_long_sigma_m, 0.3);
  EXPECT_EQ(r.gm_order, 1);
  EXPECT_DOUBLE_EQ(r.jitter_rate_hz, 0.0);
  EXPECT_NEAR(n.accel_limit_mps2, 11.2 * 0.3048, 1e-12);
  // Probabilities are capped at 1.
  EXPECT_DOUBLE_EQ(sensorPreset("rough-video", 100.0).dropout_prob, 1.0);
  EXPECT_DOUBLE_EQ(sensorPreset("ngsim-like", 10000.0).outlier_prob, 1.0);
}

void presetUnknown() {
  const std::string msg = inputErrorOf([] { sensorPreset("lidar", 1.0); });
  EXPECT_THAT(msg, HasSubstr("'lidar'"));
  EXPECT_THAT(msg, HasSubstr("none"));
  EXPECT_THAT(msg, HasSubstr("gps"));
  EXPECT_THAT(msg, HasSubstr("ngsim-like"));
}

void expectExactTruth(const SensorParams& p) {
  StraightTraffic traffic(5, 20.0, 0.5);
  Sensor sensor(p, kDt, 3);
  for (int k = 0; k < 50; ++k) {
    const WorldSnapshot& truth = traffic.at(k);
    const WorldSnapshot obs = sensor.observe(truth);
    ASSERT_EQ(obs.vehicles.size(), truth.vehicles.size());
    EXPECT_EQ(obs.step, truth.step);
    EXPECT_EQ(obs.time_s, truth.time_s);
    for (std::size_t i = 0; i < obs.vehicles.size(); ++i) {
      const VehicleState& o = obs.vehicles[i];
      const VehicleState& t = truth.vehicles[i];
      EXPECT_EQ(o.id, t.id);
      EXPECT_EQ(o.sumo_id, t.sumo_id);
      EXPECT_EQ(o.x_m, t.x_m);
      EXPECT_EQ(o.y_m, t.y_m);
      EXPECT_EQ(o.speed_mps, t.speed_mps);
      EXPECT_EQ(o.accel_mps2, t.accel_mps2);
      EXPECT_EQ(o.heading_rad, t.heading_rad);
      EXPECT_EQ(o.length_m, t.length_m);
      EXPECT_EQ(o.width_m, t.width_m);
      EXPECT_EQ(o.lane_id, t.lane_id);
      EXPECT_EQ(o.ngsim_lane, t.ngsim_lane);
      EXPECT_EQ(o.in_study_area, t.in_study_area);
    }
  }
}

TEST(SensorPreset, NoiseScaleMultipliesSigmasAndUnknownNamesAreErrors) {
  presetScaling();
  presetUnknown();
}

// Sensors as data: every SensorParams field is named once, with its range,
// and set or read by that name.
TEST(SensorFields, EveryFieldIsNamedOnceAndRoundTrips) {
  const auto& fields = sensorFields();
  std::set<std::string> names;
  for (const auto& f : fields)
    EXPECT_TRUE(names.insert(f.name).second) << f.name << " listed twice";
  // One entry per member of SensorParams (25 numbers, 3 integers, 1 flag).
  EXPECT_EQ(fields.size(), 29u);
  // Each name reaches its own member: give every field a distinct legal
  // value, then read every one back.
  SensorParams p;
  std::map<std::string, double> want;
  int i = 0;
  for (const auto& f : fields) {
    const double v = f.kind == "flag"      ? 1.0
                     : f.kind == "integer" ? f.max
                                           : f.min + (f.max - f.min) * (0.01 + 0.001 * i);
    setSensorField(p, f.name, v);
    want[f.name] = v;
    ++i;
  }
  for (const auto& f : fields) EXPECT_EQ(sensorField(p, f.name), want[f.name]) << f.name;
  EXPECT_TRUE(p.derive_kinematics);
  EXPECT_EQ(p.gm_order, 2);
}

TEST(SensorFields, UnknownNamesAndBadValuesAreNamedWithWhatIsAllowed) {
  SensorParams p;
  std::string msg =
      inputErrorOf([&] { setSensorField(p, "dropout", 0.1, "suite.yaml: field 'sweep'"); });
  EXPECT_THAT(msg, HasSubstr("suite.yaml: field 'sweep'"));
  EXPECT_THAT(msg, HasSubstr("'dropout' is not a sensor parameter"));
  EXPECT_THAT(msg, HasSubstr("white_long_sigma_m, white_lat_sigma_m"));
  msg = inputErrorOf([&] { setSensorField(p, "dropout_prob", 1.5); });
  EXPECT_THAT(msg, HasSubstr("out of range; allowed: [0, 1]"));
  msg = inputErrorOf([&] { setSensorField(p, "derive_speed_frames", 2.5); });
  EXPECT_THAT(msg, HasSubstr("whole number in [1, 100]"));
  msg = inputErrorOf([&] { setSensorField(p, "derive_kinematics", 2); });
  EXPECT_THAT(msg, HasSubstr("0 or 1"));
  EXPECT_EQ(parseSensorSetting("dropout_prob=0.05", "--sensor-set"),
            (std::pair<std::string, double>{"dropout_prob", 0.05}));
  EXPECT_THAT(inputErrorOf([] { parseSensorSetting("dropout_prob", "--sensor-set"); }),
              HasSubstr("FIELD=VALUE"));
  EXPECT_THAT(inputErrorOf([] { parseSensorSetting("dropout_prob=lots", "--sensor-set"); }),
              HasSubstr("not a number"));
  EXPECT_THAT(inputErrorOf([] { parseSensorSetting("lidar_range=5", "--sensor-set"); }),
              HasSubstr("not a sensor parameter"));
}

TEST(SensorSpec, OverridesReplaceFieldsAfterThePresetsScaling) {
  const SensorSpec plain{"ngsim-like", 2.0, {}};
  const SensorSpec over{"ngsim-like", 2.0, {{"dropout_prob", 0.05}, {"gm_long_sigma_m", 1.5}}};
  const SensorParams a = plain.params(), b = over.params();
  EXPECT_EQ(b.dropout_prob, 0.05);
  EXPECT_EQ(b.gm_long_sigma_m, 1.5);
  EXPECT_EQ(a.gm_long_sigma_m, 0.8);  // the preset's 0.4 at scale 2
  for (const auto& f : sensorFields()) {
    if (f.name != "dropout_prob" && f.name != "gm_long_sigma_m") {
      EXPECT_EQ(sensorField(a, f.name), sensorField(b, f.name)) << f.name;
    }
  }
  EXPECT_EQ(plain.label(), "ngsim-like x2");
  EXPECT_EQ(over.label(), "ngsim-like x2 {dropout_prob=0.05, gm_long_sigma_m=1.5}");
  // The last override of a field wins; a bad one is refused when resolved.
  EXPECT_EQ((SensorSpec{"gps", 1.0, {{"outlier_prob", 0.1}, {"outlier_prob", 0.2}}}
                 .params()
                 .outlier_prob),
            0.2);
  EXPECT_THAT(inputErrorOf([] {
                SensorSpec{"gps", 1.0, {{"outlier_prob", -1}}}.params();
              }),
              HasSubstr("sensor override: value -1 of 'outlier_prob' is out of range"));
}

TEST(Sensor, NoneProfileAndZeroScaleReturnTheTruthExactly) {
  {
    SCOPED_TRACE("none");
    expectExactTruth(sensorPreset("none", 1.0));
  }
  {
    SCOPED_TRACE("ngsim-like x0");
    expectExactTruth(sensorPreset("ngsim-like", 0.0));
  }
}

TEST(Sensor, WhiteNoiseHasZeroMeanAndTheConfiguredSigma) {
  SensorParams p;
  p.white_long_sigma_m = 0.5;
  p.white_lat_sigma_m = 0.2;
  const Errors e = runErrors(p, 200, 2000);
  const Moments lon = moments(e.lon), lat = moments(e.lat);
  ASSERT_EQ(lon.n, 200.0 * 2000.0);
  // Sampling distribution of i.i.d. normals: SE(mean) = σ/√n, SE(std) ≈ σ/√(2n).
  EXPECT_NEAR(lon.mean, 0.0, 4 * 0.5 / std::sqrt(lon.n));
  EXPECT_NEAR(lon.std, 0.5, 4 * 0.5 / std::sqrt(2 * lon.n));
  EXPECT_NEAR(lat.mean, 0.0, 4 * 0.2 / std::sqrt(lat.n));
  EXPECT_NEAR(lat.std, 0.2, 4 * 0.2 / std::sqrt(2 * lat.n));
  // White: successive errors uncorrelated.
  double num = 0, den = 0;
  for (const auto& row : e.lon) {
    for (std::size_t t = 0; t + 1 < row.size(); ++t) {
      num += row[t] * row[t + 1];
      den += row[t] * row[t];
    }
  }
  EXPECT_NEAR(num / den, 0.0, 4 / std::sqrt(lon.n));
}

TEST(Sensor, GaussMarkovIsStationaryWithExponentialAutocorrelation) {
  SensorParams p;
  p.gm_long_sigma_m = 0.8;
  p.gm_lat_sigma_m = 0.3;
  p.gm_tau_s = 2.0;
  const int V = 200, T = 2000;
  const Errors e = runErrors(p, V, T);
  const double phi = std::exp(-kDt / p.gm_tau_s);
  const double n = static_cast<double>(V) * T;
  // For an AR(1) series, var(sample variance) ≈ 2σ⁴/n (1+φ²)/(1-φ²), so
  // SE(std) ≈ σ √((1+φ²)/(1-φ²)/(2n)).
  const double inflation = (1 + phi * phi) / (1 - phi * phi);
  const Moments lon = moments(e.lon), lat = moments(e.lat);
  EXPECT_NEAR(lon.std, 0.8, 4 * 0.8 * std::sqrt(inflation / (2 * n)));
  EXPECT_NEAR(lat.std, 0.3, 4 * 0.3 * std::sqrt(inflation / (2 * n)));
  // Stationary from the first frame (tracks start in the stationary
  // distribution): the std over vehicles at frame 0 is already σ.
  double s2 = 0;
  for (int v = 0; v < V; ++v) s2 += e.lon[v][0] * e.lon[v][0];
  EXPECT_NEAR(std::sqrt(s2 / V), 0.8, 4 * 0.8 / std::sqrt(2.0 * V));

  for (int k : {1, 5, 10, 20, 40}) {
    SCOPED_TRACE("lag " + std::to_string(k));
    double num = 0, den = 0;
    for (const auto& row : e.lon) {
      for (int t = 0; t < T; ++t) {
        den += row[t] * row[t];
        if (t + k < T) num += row[t] * row[t + k];
      }
    }
    const double r = num / den;
    const double expect = std::exp(-k * kDt / p.gm_tau_s);
    // Bartlett's variance of the lag-k autocorrelation of an AR(1) series.
    const double p2k = std::pow(phi, 2 * k);
    const double var = ((1 + phi * phi) * (1 - p2k) / (1 - phi * phi) - 2 * k * p2k) / n;
    EXPECT_NEAR(r, expect, 4 * std::sqrt(var) + 1e-3);
  }
}

// Autocorrelation at lag k pooled over vehicles.
double autocorrelation(const std::vector<std::vector<double>>& e, int k) {
  double num = 0, den = 0;
  for (const auto& row : e) {
    for (std::size_t t = 0; t < row.size(); ++t) {
      den += row[t] * row[t];
      if (t + k < row.size()) num += row[t] * row[t + static_cast<std::size_t>(k)];
    }
  }
  return num / den;
}

// Std of the per-frame second difference e_k − 2 e_{k−1} + e_{k−2}.
double secondDifferenceStd(const std::vector<std::vector<double>>& e) {
  double n = 0, s2 = 0;
  for (const auto& row : e) {
    for (std::size_t t = 2; t < row.size(); ++t) {
      const double d = row[t] - 2 * row[t - 1] + row[t - 2];
      s2 += d * d;
      n += 1;
    }
  }
  return std::sqrt(s2 / n);
}

TEST(Sensor, GaussMarkovOrderTwoIsStationarySmoothAndHasTheCascadeAutocorrelation) {
  // Two identical AR(1) stages in cascade: ρ(k) = φ^k (1 + k (1 − φ²)/(1 + φ²)),
  // so the second difference has variance σ² (6 − 8ρ(1) + 2ρ(2)), against
  // σ² (6 − 8φ + 2φ²) for order 1: 0.022 σ against 0.447 σ at τ = 2 s.
  SensorParams p;
  p.gm_long_sigma_m = 0.8;
  p.gm_lat_sigma_m = 0.3;
  p.gm_tau_s = 2.0;
  p.gm_order = 2;
  const int V = 200, T = 2000;
  const Errors e = runErrors(p, V, T);
  const double phi = std::exp(-kDt / p.gm_tau_s);
  const auto rho = [&](int k) {
    return std::pow(phi, k) * (1 + k * (1 - phi * phi) / (1 + phi * phi));
  };
  // The effective sample size of so smooth a series is small: a loose 5 %
  // on the std (about 4 standard errors for 200 vehicles × 100 s).
  EXPECT_NEAR(moments(e.lon).std, 0.8, 0.05 * 0.8);
  EXPECT_NEAR(moments(e.lat).std, 0.3, 0.05 * 0.3);
  // Stationary from the first frame.
  double s2 = 0;
  for (int v = 0; v < V; ++v) s2 += e.lon[v][0] * e.lon[v][0];
  EXPECT_NEAR(std::sqrt(s2 / V), 0.8, 4 * 0.8 / std::sqrt(2.0 * V));
  for (int k : {5, 20, 40}) {
    SCOPED_TRACE("lag " + std::to_string(k));
    EXPECT_NEAR(autocorrelation(e.lon, k), rho(k), 0.03);
  }
  const double d2 = secondDifferenceStd(e.lon);
  EXPECT_NEAR(d2, 0.8 * std::sqrt(6 - 8 * rho(1) + 2 * rho(2)), 0.03 * d2);
  SensorParams q = p;
  q.gm_order = 1;
  const double d2_first = secondDifferenceStd(runErrors(q, 50, 400).lon);
  EXPECT_NEAR(d2_first, 0.8 * std::sqrt(6 - 8 * phi + 2 * phi * phi), 0.03 * d2_first);
  EXPECT_GT(d2_first, 15 * d2);
}

TEST(Sensor, JitterEventsHaveCampbellsMeanSquareAndSmoothBumps) {
  // Shot noise with rate λ, pulse b(t) = (1 − cos 2πt/W)/2 and amplitude ±a s,
  // s uniform in [0.75, 1.25]: E[e²] = λ E[a² s²] ∫ b² dt = λ a² (1 + 1/48) (3/8) W.
  SensorParams p;
  p.jitter_rate_hz = 0.5;
  p.jitter_duration_s = 1.0;
  p.jitter_long_amp_m = 0.2;
  p.jitter_lat_amp_m = 0.05;
  const Errors e = runErrors(p, 200, 1200);
  const double ms = p.jitter_rate_hz * (1.0 + 1.0 / 48.0) * 0.375 * p.jitter_duration_s;
  const Moments lon = moments(e.lon), lat = moments(e.lat);
  // About 12,000 events: the mean square is known to a few per cent.
  EXPECT_NEAR(lon.std * lon.std, ms * 0.04, 0.08 * ms * 0.04);
  EXPECT_NEAR(lat.std * lat.std, ms * 0.0025, 0.08 * ms * 0.0025);
  EXPECT_NEAR(lon.mean, 0.0, 0.01);
  // Bumps are smooth: a second difference never exceeds the bump's largest
  // curvature times dt² (a (2π/W)²/2 for one event; three overlapping at most
  // in practice), far below the 0.2 m amplitude.
  double worst = 0;
  for (const auto& row : e.lon) {
    for (std::size_t t = 2; t < row.size(); ++t) {
      worst = std::max(worst, std::abs(row[t] - 2 * row[t - 1] + row[t - 2]));
    }
  }
  const double one_bump = 1.25 * 0.2 * 0.5 * std::pow(2 * kPi / p.jitter_duration_s, 2) * kDt * kDt;
  EXPECT_LT(worst, 3 * one_bump);
  EXPECT_GT(worst, 0.5 * one_bump);
}

TEST(Sensor, RestrictedRangeObservesOnlyVehiclesInside) {
  SensorParams p;
  p.white_long_sigma_m = 0.1;
  StraightTraffic traffic(20);  // x = 50 + 3 i + 20 t
  Sensor sensor(p, kDt, 3);
  sensor.restrictTo(60.0, 90.0);
  for (int k = 0; k < 3; ++k) {
    const WorldSnapshot& truth = traffic.at(k);
    const WorldSnapshot obs = sensor.observe(truth);
    std::vector<std::int64_t> inside;
    for (const auto& v : truth.vehicles) {
      if (v.x_m >= 60.0 && v.x_m <= 90.0) inside.push_back(v.id);
    }
    ASSERT_FALSE(inside.empty());
    ASSERT_EQ(obs.vehicles.size(), inside.size()) << "step " << k;
    for (std::size_t i = 0; i < inside.size(); ++i) EXPECT_EQ(obs.vehicles[i].id, inside[i]);
  }
}

void heteroTime() {
  // σ(t) = σ (1 + A sin(2πt/P + φ_v)) with an unknown per-vehicle phase.
  // Over whole periods: E[e²] = σ²(1 + A²/2), and the first harmonic of e²
  // has amplitude 2Aσ² (from (1 + A sin u)² = 1 + A²/2 + 2A sin u - A²/2 cos 2u).
  SensorParams p;
  p.white_long_sigma_m = 1.0;
  p.hetero_time_amp = 0.8;
  p.hetero_time_period_s = 60.0;
  const int V = 200, T = 1800;  // 3 whole periods of 600 steps
  const Errors e = runErrors(p, V, T);
  const double A = p.hetero_time_amp;
  const Moments lon = moments(e.lon);
  EXPECT_NEAR(lon.std, std::sqrt(1 + A * A / 2), 0.01);

  const double w = 2 * kPi / p.hetero_time_period_s;
  double amp_sum = 0, peak2 = 0, trough2 = 0, npeak = 0, ntrough = 0;
  for (int v = 0; v < V; ++v) {
    double c = 0, d = 0;
    for (int k = 0; k < T; ++k) {
      const double t = k * kDt, e2 = e.lon[v][k] * e.lon[v][k];
      c += 2.0 / T * e2 * std::sin(w * t);
      d += 2.0 / T * e2 * std::cos(w * t);
    }
    amp_sum += std::hypot(c, d);
    // e² ≈ ... + 2A (cos φ sin wt + sin φ cos wt): the phase estimate.
    const double phase = std::atan2(d, c);
    for (int k = 0; k < T; ++k) {
      const double s = std::sin(w * k * kDt + phase), e2 = e.lon[v][k] * e.lon[v][k];
      if (s > 0.9) {
        peak2 += e2;
        npeak += 1;
      } else if (s < -0.9) {
        trough2 += e2;
        ntrough += 1;
      }
    }
  }
  EXPECT_NEAR(amp_sum / V, 2 * A, 0.06);
  // Near the peak σ ≈ 1 + 0.95A, near the trough ≈ 1 - 0.95A: a ratio ≈ 7.
  const double peak_std = std::sqrt(peak2 / npeak), trough_std = std::sqrt(trough2 / ntrough);
  EXPECT_GT(peak_std, 1 + 0.85 * A);
  EXPECT_LT(trough_std, 1 - 0.85 * A);
  EXPECT_GT(peak_std, 4 * trough_std);
}

void heteroSpace() {
  // σ(x) = σ (1 + A |sin(πx / spacing)|): 1 at camera centres, 1 + A midway.
  SensorParams p;
  p.white_long_sigma_m = 1.0;
  p.hetero_space_amp = 1.0;
  p.hetero_camera_spacing_m = 150.0;
  const int V = 2000, T = 100;
  // Vehicles standing still at x = 0 (camera) or x = 75 (midway).
  WorldSnapshot truth;
  for (int i = 0; i < V; ++i) {
    VehicleState s;
    s.id = i;
    s.x_m = i % 2 == 0 ? 0.0 : 75.0;
    s.y_m = 5.0 * i;
    s.length_m = 4.5;
    s.width_m = 1.8;
    truth.vehicles.push_back(s);
  }
  Sensor sensor(p, kDt, 11);
  double s2[2] = {0, 0}, n[2] = {0, 0};
  for (int k = 0; k < T; ++k) {
    truth.step = k;
    truth.time_s = k * kDt;
    const WorldSnapshot obs = sensor.observe(truth);
    for (const VehicleState& o : obs.vehicles) {
      const double err = o.x_m - truth.vehicles[o.id].x_m;
      s2[o.id % 2] += err * err;
      n[o.id % 2] += 1;
    }
  }
  const double se = 4.0 / std::sqrt(2 * n[0]);
  EXPECT_NEAR(std::sqrt(s2[0] / n[0]), 1.0, se);
  EXPECT_NEAR(std::sqrt(s2[1] / n[1]), 2.0, 2 * se);
}

void derivedConstantSpeed() {
  SensorParams p;
  p.derive_kinematics = true;
  p.derive_speed_frames = 5;
  p.derive_accel_frames = 5;
  // Truth readings that differ from the motion, so the derived values
  // cannot come from them: speed 20 m/s of motion, 20 reported; accel 0.7 reported, 0 real.
  StraightTraffic traffic(3, 20.0);
  Sensor sensor(p, kDt, 5);
  for (int k = 0; k < 60; ++k) {
    WorldSnapshot truth = traffic.at(k);
    for (auto& v : truth.vehicles) v.accel_mps2 = 0.7;
    const WorldSnapshot obs = sensor.observe(truth);
    ASSERT_EQ(obs.vehicles.size(), 3u);
    for (const VehicleState& o : obs.vehicles) {
      if (k < 5) {
        // Not enough history: the tracker's initial reading is the truth's.
        EXPECT_EQ(o.speed_mps, 20.0);
        EXPECT_EQ(o.accel_mps2, 0.7);
      } else {
        EXPECT_NEAR(o.speed_mps, 20.0, 1e-9) << "step " << k;
        EXPECT_NEAR(o.accel_mps2, 0.0, 1e-7) << "step " << k;
        EXPECT_NEAR(o.heading_rad, 0.0, 1e-12);
      }
    }
  }
}

void derivedConstantAccel() {
  // x = x0 + v0 t + a t²/2: the backward difference over k frames gives
  // v0 + a (t - k dt / 2), and the difference of those gives exactly a.
  SensorParams p;
  p.derive_kinematics = true;
  p.derive_speed_frames = 5;
  p.derive_accel_frames = 5;
  const double v0 = 15.0, a = 1.5;
  StraightTraffic traffic(2, v0, a);
  Sensor sensor(p, kDt, 5);
  for (int k = 0; k < 80; ++k) {
    const WorldSnapshot obs = sensor.observe(traffic.at(k));
    const double t = k * kDt;
    for (const VehicleState& o : obs.vehicles) {
      if (k >= 5) {
        EXPECT_NEAR(o.speed_mps, v0 + a * (t - 5 * kDt / 2), 1e-8) << "step " << k;
      }
      if (k >= 10) {
        EXPECT_NEAR(o.accel_mps2, a, 1e-6) << "step " << k;
      }
    }
  }
}

void derivedNgsimSpans() {
  // Speed over 4 frames and acceleration over 2 (ngsim-like): on
  // x = x0 + v0 t + a t²/2 the speed is v(t − 0.2 s) and the acceleration a,
  // exactly: NGSIM's centred values, 2 frames late.
  SensorParams p;
  p.derive_kinematics = true;
  p.derive_speed_frames = 4;
  p.derive_accel_frames = 2;
  const double v0 = 12.0, a = -2.0;
  StraightTraffic traffic(2, v0, a);
  Sensor sensor(p, kDt, 5);
  for (int k = 0; k < 40; ++k) {
    const WorldSnapshot obs = sensor.observe(traffic.at(k));
    const double t = k * kDt;
    for (const VehicleState& o : obs.vehicles) {
      if (k < 4) continue;
      EXPECT_NEAR(o.speed_mps, v0 + a * (t - 0.2), 1e-8) << "step " << k;
      EXPECT_NEAR(o.accel_mps2, a, 1e-6) << "step " << k;
    }
  }
}

void derivedSaturation() {
  SensorParams p;
  p.white_long_sigma_m = 2.0;
  p.white_lat_sigma_m = 0.5;
  p.derive_kinematics = true;
  p.derive_speed_frames = 5;
  p.derive_accel_frames = 5;
  const double limit = 11.2 * 0.3048;
  ASSERT_NEAR(p.accel_limit_mps2, limit, 1e-12);
  StraightTraffic traffic(50, 20.0);
  Sensor sensor(p, kDt, 9);
  int at_limit = 0, total = 0;
  for (int k = 0; k < 300; ++k) {
    const WorldSnapshot obs = sensor.observe(traffic.at(k));
    for (const VehicleState& o : obs.vehicles) {
      ASSERT_LE(std::abs(o.accel_mps2), limit + 1e-12) << "step " << k;
      if (k >= 10) {
        ++total;
        at_limit += std::abs(o.accel_mps2) == p.accel_limit_mps2;
      }
    }
  }
  // σ_speed ≈ √2·2/0.5 ≈ 5.7 m/s, σ_accel ≈ 16 m/s² ≫ 3.4: most readings saturate.
  EXPECT_GT(at_limit, total / 2);
}

void dropouts() {
  SensorParams p;
  p.dropout_prob = 0.05;
  const Errors e = runErrors(p, 200, 1000);
  const double rate = 1.0 - static_cast<double>(e.observed) / static_cast<double>(e.expected);
  EXPECT_NEAR(rate, 0.05, 4 * std::sqrt(0.05 * 0.95 / e.expected));
  // A dropped vehicle is missing, not moved: the observed ones are exact.
  for (const auto& row : e.lon) {
    for (double x : row) ASSERT_EQ(x, 0.0);
  }
}

void outliers() {
  SensorParams p;
  p.outlier_prob = 0.01;
  p.outlier_sigma_m = 50.0;
  const Errors e = runErrors(p, 200, 1000);
  double n = 0, hits = 0, s2 = 0;
  for (const auto& row : e.lon) {
    for (double x : row) {
      n += 1;
      if (x != 0.0) {
        hits += 1;
        s2 += x * x;
      }
    }
  }
  EXPECT_NEAR(hits / n, 0.01, 4 * std::sqrt(0.01 * 0.99 / n));
  EXPECT_NEAR(std::sqrt(s2 / hits), 50.0, 4 * 50.0 / std::sqrt(2 * hits));
}

void sizeNoise() {
  SensorParams p;
  p.length_sigma_m = 0.3;
  p.width_sigma_m = 0.1;
  const int V = 400;
  StraightTraffic traffic(V);
  Sensor sensor(p, kDt, 21);
  std::map<std::int64_t, std::pair<double, double>> first;
  for (int k = 0; k < 50; ++k) {
    const WorldSnapshot obs = sensor.observe(traffic.at(k));
    for (const VehicleState& o : obs.vehicles) {
      auto [it, fresh] = first.try_emplace(o.id, o.length_m, o.width_m);
      if (!fresh) {
        ASSERT_EQ(o.length_m, it->second.first) << "vehicle " << o.id << " step " << k;
        ASSERT_EQ(o.width_m, it->second.second) << "vehicle " << o.id << " step " << k;
      }
    }
  }
  double sl = 0, sw = 0, ml = 0;
  for (const auto& [id, lw] : first) {
    ml += lw.first - 4.5;
    sl += (lw.first - 4.5) * (lw.first - 4.5);
    sw += (lw.second - 1.8) * (lw.second - 1.8);
  }
  EXPECT_NEAR(ml / V, 0.0, 4 * 0.3 / std::sqrt(V));
  EXPECT_NEAR(std::sqrt(sl / V), 0.3, 4 * 0.3 / std::sqrt(2.0 * V));
  EXPECT_NEAR(std::sqrt(sw / V), 0.1, 4 * 0.1 / std::sqrt(2.0 * V));
}

std::vector<WorldSnapshot> observeAll(const SensorParams& p, std::uint64_t seed, int steps) {
  StraightTraffic traffic(20);
  Sensor sensor(p, kDt, seed);
  std::vector<WorldSnapshot> out;
  for (int k = 0; k < steps; ++k) out.push_back(sensor.observe(traffic.at(k)));
  return out;
}

bool sameObservations(const std::vector<WorldSnapshot>& a, const std::vector<WorldSnapshot>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    if (a[k].vehicles.size() != b[k].vehicles.size()) return false;
    for (std::size_t i = 0; i < a[k].vehicles.size(); ++i) {
      const VehicleState &u = a[k].vehicles[i], &v = b[k].vehicles[i];
      if (u.id != v.id || u.x_m != v.x_m || u.y_m != v.y_m || u.speed_mps != v.speed_mps ||
          u.accel_mps2 != v.accel_mps2 || u.heading_rad != v.heading_rad ||
          u.length_m != v.length_m || u.width_m != v.width_m) {
        return false;
      }
    }
  }
  return true;
}

void sameSeed() {
  const SensorParams p = sensorPreset("ngsim-like", 1.0);
  const auto a = observeAll(p, 42, 200);
  const auto b = observeAll(p, 42, 200);
  const auto c = observeAll(p, 43, 200);
  EXPECT_TRUE(sameObservations(a, b));
  EXPECT_FALSE(sameObservations(a, c));
  // Different in (nearly) every position, not just somewhere.
  int differ = 0, total = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    std::map<std::int64_t, double> xa;
    for (const auto& v : a[k].vehicles) xa[v.id] = v.x_m;
    for (const auto& v : c[k].vehicles) {
      if (!xa.count(v.id)) continue;
      ++total;
      differ += xa[v.id] != v.x_m;
    }
  }
  EXPECT_GT(differ, total * 99 / 100);
}

void stagesIndependent() {
  // Every random number is drawn every frame: the white-noise errors are the
  // same whether or not dropouts are enabled (for the frames kept).
  SensorParams p;
  p.white_long_sigma_m = 0.5;
  SensorParams q = p;
  q.dropout_prob = 0.2;
  const auto a = observeAll(p, 5, 100);
  const auto b = observeAll(q, 5, 100);
  int compared = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    std::map<std::int64_t, double> xa;
    for (const auto& v : a[k].vehicles) xa[v.id] = v.x_m;
    for (const auto& v : b[k].vehicles) {
      ASSERT_EQ(v.x_m, xa.at(v.id)) << "step " << k << " vehicle " << v.id;
      ++compared;
    }
  }
  EXPECT_LT(compared, 20 * 100 * 9 / 10);  // some were dropped
  EXPECT_GT(compared, 20 * 100 / 2);
}

// Grouped: the test binary loads libsumo and libtorch, so each ctest
// process costs about a second before any test code runs.
#define IAKNN_PART(f) \
  do {                \
    SCOPED_TRACE(#f); \
    f();              \
  } while (0)

TEST(Sensor, HeteroscedasticSigmaVariesOverTimeAndBetweenCameras) {
  IAKNN_PART(heteroTime);
  IAKNN_PART(heteroSpace);
}

TEST(Sensor, DerivedKinematicsAreBackwardDifferencesWithSaturatedAcceleration) {
  IAKNN_PART(derivedConstantSpeed);
  IAKNN_PART(derivedConstantAccel);
  IAKNN_PART(derivedNgsimSpans);
  IAKNN_PART(derivedSaturation);
}

TEST(Sensor, DropoutsOutliersAndSizeNoiseMatchTheConfiguration) {
  IAKNN_PART(dropouts);
  IAKNN_PART(outliers);
  IAKNN_PART(sizeNoise);
}

TEST(Sensor, VehicleScaleMixMultipliesEachVehiclesErrorByItsOwnUniformFactor) {
  SensorParams off;
  off.white_long_sigma_m = 0.5;
  off.white_lat_sigma_m = 0.2;
  off.gm_long_sigma_m = 0.3;
  off.gm_lat_sigma_m = 0.1;
  SensorParams mix = off;
  mix.vehicle_scale_max = 4.0;
  constexpr int kVehicles = 400, kSteps = 200;
  const Errors base = runErrors(off, kVehicles, kSteps), mixed = runErrors(mix, kVehicles, kSteps);
  const Sensor factors(mix, kDt, 7);  // runErrors' seed
  EXPECT_EQ(Sensor(off, kDt, 7).vehicleScale(3), 1.0);
  double sum = 0.0;
  int below_one = 0;
  for (int i = 0; i < kVehicles; ++i) {
    const double f = factors.vehicleScale(i);
    ASSERT_GE(f, 0.0);
    ASSERT_LT(f, 4.0);
    sum += f;
    below_one += f < 1.0;
    // The other stages' random numbers are the same: the error is f times
    // the error without the mix, at every frame.
    ASSERT_EQ(mixed.lon[i].size(), base.lon[i].size());
    for (std::size_t t = 0; t < base.lon[i].size(); ++t) {
      ASSERT_NEAR(mixed.lon[i][t], f * base.lon[i][t], 1e-9) << "vehicle " << i << " frame " << t;
      ASSERT_NEAR(mixed.lat[i][t], f * base.lat[i][t], 1e-9) << "vehicle " << i << " frame " << t;
    }
  }
  // Factors uniform on [0, 4): mean 2 with SE (4/√12)/√n; P(f < 1) = 1/4
  // with SE √(pq/n); 4 SE each.
  EXPECT_NEAR(sum / kVehicles, 2.0, 4 * (4.0 / std::sqrt(12.0)) / std::sqrt(kVehicles));
  EXPECT_NEAR(below_one / double(kVehicles), 0.25, 4 * std::sqrt(0.25 * 0.75 / kVehicles));
  // Probabilities scale too: dropout 0.1·f, mean rate 0.1·E[f] = 0.2; the
  // rate varies between vehicles (SD 0.1·4/√12), so SE ≈ 0.0058 over 400.
  SensorParams drop;
  drop.dropout_prob = 0.1;
  drop.vehicle_scale_max = 4.0;
  const Errors d = runErrors(drop, kVehicles, kSteps);
  EXPECT_NEAR(1.0 - double(d.observed) / double(d.expected), 0.2, 0.025);
  // The same seed gives the same factors; another seed others.
  EXPECT_EQ(Sensor(mix, kDt, 7).vehicleScale(11), factors.vehicleScale(11));
  EXPECT_NE(Sensor(mix, kDt, 8).vehicleScale(11), factors.vehicleScale(11));
}

// Stage 7: each vehicle's coverage draw is uniform and fixed for its life,
// the share of vehicles a host sees is the configured coverage, the mix's
// host levels are uniform in [coverage_min, coverage], and turning coverage
// on changes no other stage's numbers.
TEST(Sensor, CoverageKeepsItsShareOfVehiclesForTheirWholeLife) {
  SensorParams base;
  base.white_long_sigma_m = 0.3;
  base.dropout_prob = 0.05;
  SensorParams cov = base;
  cov.coverage = 0.3;
  constexpr int kVehicles = 2000, kSteps = 30;
  StraightTraffic traffic(kVehicles);
  Sensor plain(base, kDt, 7), covered(cov, kDt, 7);
  std::vector<double> draw(kVehicles, -1.0);
  for (int k = 0; k < kSteps; ++k) {
    const WorldSnapshot a = plain.observe(traffic.at(k)), b = covered.observe(traffic.at(k));
    // Every vehicle is still observed (the host is), at the same positions.
    ASSERT_EQ(a.vehicles.size(), b.vehicles.size());
    for (std::size_t i = 0; i < a.vehicles.size(); ++i) {
      const VehicleState &va = a.vehicles[i], &vb = b.vehicles[i];
      ASSERT_EQ(va.id, vb.id);
      ASSERT_EQ(va.x_m, vb.x_m);
      ASSERT_EQ(va.coverage_draw, 0.0);
      ASSERT_EQ(va.coverage_level, 1.0);
      ASSERT_EQ(vb.coverage_level, 0.3);
      ASSERT_GE(vb.coverage_draw, 0.0);
      ASSERT_LT(vb.coverage_draw, 1.0);
      if (draw[vb.id] < 0) draw[vb.id] = vb.coverage_draw;
      ASSERT_EQ(draw[vb.id], vb.coverage_draw) << "vehicle " << vb.id << " frame " << k;
    }
  }
  // Visible share: binomial, 4 SE.
  const VehicleState host = covered.observe(traffic.at(kSteps)).vehicles.front();
  int visible = 0;
  for (int i = 0; i < kVehicles; ++i) {
    VehicleState v;
    v.coverage_draw = draw[i];
    visible += coveredFor(v, host);
  }
  EXPECT_NEAR(visible / double(kVehicles), 0.3, 4 * std::sqrt(0.3 * 0.7 / kVehicles));
  // Another seed covers other vehicles; the same seed the same ones.
  EXPECT_EQ(Sensor(cov, kDt, 7).coverageDraw(5), draw[5]);
  EXPECT_NE(Sensor(cov, kDt, 8).coverageDraw(5), draw[5]);

  // The mix: host levels uniform in [0.1, 1): mean 0.55, SD 0.9/√12.
  SensorParams mix;
  mix.coverage = 1.0;
  mix.coverage_min = 0.1;
  const Sensor m(mix, kDt, 3);
  double sum = 0, lo = 1, hi = 0;
  for (int i = 0; i < kVehicles; ++i) {
    const double l = m.coverageLevel(i);
    sum += l;
    lo = std::min(lo, l);
    hi = std::max(hi, l);
  }
  EXPECT_NEAR(sum / kVehicles, 0.55, 4 * 0.9 / std::sqrt(12.0 * kVehicles));
  EXPECT_GE(lo, 0.1);
  EXPECT_LT(hi, 1.0);
  EXPECT_LT(lo, 0.11);
  EXPECT_GT(hi, 0.99);
  // coverage_min above coverage is no mix.
  mix.coverage = 0.4;
  mix.coverage_min = 0.9;
  EXPECT_EQ(Sensor(mix, kDt, 3).coverageLevel(17), 0.4);
}

TEST(Sensor, SeededAndEachStageDrawsItsOwnNumbers) {
  IAKNN_PART(sameSeed);
  IAKNN_PART(stagesIndependent);
}

}  // namespace
}  // namespace iaknn::sim
