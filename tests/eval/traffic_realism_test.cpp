// Traffic statistics on hand-made trajectories whose answers are known in
// closed form: a platoon at a fixed headway, a sinusoidal speed wave
// travelling upstream, a lane change of known duration, wobble on a line.
#include "eval/traffic_realism.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "core/error.h"
#include "core/units.h"
#include "eval/realism.h"

namespace iaknn::eval {
namespace {

using units::metresToFeet;

ngsim::Row row(std::int64_t id, std::int64_t frame, double x_m, double y_m) {
  ngsim::Row r;
  r.vehicle_id = id;
  r.frame_id = frame;
  r.local_x_ft = metresToFeet(x_m);
  r.local_y_ft = metresToFeet(y_m);
  r.lane_id = static_cast<int>(std::floor(r.local_x_ft / 12.0)) + 1;
  return r;
}

// Sets v_Vel, Space_Headway and Time_Headway from the positions: the leader
// is the next vehicle ahead in the same lane at the same frame.
void setHeadways(std::vector<ngsim::Row>* rows) {
  for (auto& r : *rows) {
    double best = 1e300;
    for (const auto& o : *rows) {
      if (o.frame_id == r.frame_id && o.lane_id == r.lane_id && o.local_y_ft > r.local_y_ft)
        best = std::min(best, o.local_y_ft - r.local_y_ft);
    }
    r.space_headway_ft = best < 1e299 ? best : 0.0;
    r.time_headway_s = best < 1e299 && r.vel_ftps > 0 ? best / r.vel_ftps : 0.0;
  }
}

TEST(TrafficSavitzkyGolay, DerivativesAreExactOnQuadratics) {
  for (int w : {5, 21, 41}) {
    const int m = w / 2;
    for (int d = 0; d <= 2; ++d) {
      const auto c = savitzkyGolayWeights(w, d);
      ASSERT_EQ(c.size(), static_cast<std::size_t>(w));
      // y = 3 + 2 j − 0.5 j² at the centre j = 0: value 3, slope 2, y'' = −1.
      double v = 0.0;
      for (int j = -m; j <= m; ++j) v += c[j + m] * (3.0 + 2.0 * j - 0.5 * j * j);
      EXPECT_NEAR(v, d == 0 ? 3.0 : (d == 1 ? 2.0 : -1.0), 1e-9) << w << " " << d;
    }
  }
  // The value weights equal the closed form the noise residuals use.
  const auto a = savitzkyGolayWeights(31, 0), b = savitzkyGolayQuadraticWeights(31);
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-12);
  EXPECT_THROW(savitzkyGolayWeights(4, 0), InputError);
  EXPECT_THROW(savitzkyGolayWeights(21, 3), InputError);
}

// Ten cars 1.5 s apart at 12 m/s in one lane for 60 s, then the platoon
// accelerating at 0.5 m/s² together: every time headway is 1.5 s at
// 12 m/s (space headway 18 m), the smoothed speed is the true one,
// acceleration 0 then 0.5, jerk 0 away from the switch, relative speed 0.
TEST(TrafficPlatoon, FixedHeadwayGivesItsQuantilesAndExactKinematics) {
  std::vector<ngsim::Row> rows;
  const double v0 = 12.0, h = 1.5;
  for (int i = 0; i < 10; ++i) {
    for (int k = 0; k < 600; ++k) {
      auto r = row(i + 1, k, 5.5, 400.0 - i * v0 * h + v0 * 0.1 * k);
      r.vel_ftps = metresToFeet(v0);
      rows.push_back(r);
    }
  }
  setHeadways(&rows);
  const RealismStats s = measureRealism(rows);
  // v_Vel 12 m/s: band [10, 15). Nine followers have a leader.
  const Distribution& band = s.time_headway_by_band_s[2];
  EXPECT_EQ(band.samples.size(), 9u * 600u);
  for (double p : {0.1, 0.5, 0.9}) {
    EXPECT_NEAR(band.quantile(p), h, 1e-9);
    EXPECT_NEAR(s.space_headway_by_band_m[2].quantile(p), v0 * h, 1e-6);
  }
  for (double v : s.traffic_speed_mps.samples) ASSERT_NEAR(v, v0, 1e-6);
  for (double a : s.traffic_accel_mps2.samples) ASSERT_NEAR(a, 0.0, 1e-6);
  for (double j : s.traffic_jerk_mps3.samples) ASSERT_NEAR(j, 0.0, 1e-6);
  ASSERT_FALSE(s.relative_speed_mps.samples.empty());
  for (double r : s.relative_speed_mps.samples) ASSERT_NEAR(r, 0.0, 1e-6);
  EXPECT_EQ(s.lane_changes.changes, 0);
  // 12 m/s is below the 15 m/s congestion threshold, but a constant speed
  // has no oscillation.
  for (double a : s.amplitude_mps.samples) EXPECT_NEAR(a, 0.0, 1e-6);

  // Uniform acceleration: SG quadratics are exact.
  std::vector<ngsim::Row> accel;
  for (int k = 0; k < 300; ++k) {
    const double t = 0.1 * k;
    accel.push_back(row(1, k, 5.5, 10.0 + 8.0 * t + 0.25 * t * t));
  }
  const Kinematics kin = smoothedKinematics(accel, {});
  ASSERT_EQ(kin.speed_mps.size(), 300u - 40u);
  for (std::size_t i = 0; i < kin.speed_mps.size(); ++i) {
    EXPECT_NEAR(kin.speed_mps[i], 8.0 + 0.5 * 0.1 * static_cast<double>(i + 20), 1e-6);
    EXPECT_NEAR(kin.accel_mps2[i], 0.5, 1e-6);
  }
  for (double j : kin.jerk_mps3) EXPECT_NEAR(j, 0.0, 1e-6);
}

TEST(TrafficStopAndGo, SinusoidalSpeedGivesItsPeriodAndAmplitude) {
  // 90 s of v = 9 + 3 sin(2π t / 25) (congested: mean 9 < 15 m/s), and a
  // free-flowing car at 25 m/s that does not count.
  std::vector<ngsim::Row> rows;
  double y = 0.0;
  for (int k = 0; k < 900; ++k) {
    const double t = 0.1 * k;
    rows.push_back(row(1, k, 5.5, y));
    // Exact integral of the speed over the next step.
    const double w = 2.0 * M_PI / 25.0;
    y += 9.0 * 0.1 - 3.0 / w * (std::cos(w * (t + 0.1)) - std::cos(w * t));
    rows.push_back(row(2, k, 9.0, 25.0 * t));
  }
  const StopAndGo s = stopAndGo(rows, {});
  EXPECT_EQ(s.runs, 2);
  EXPECT_EQ(s.congested_runs, 1);
  ASSERT_EQ(s.period_s.size(), 1u);
  EXPECT_NEAR(s.period_s[0], 25.0, 0.5);
  // 86 s of the smoothed series: 3.44 periods, so the sine's std is not
  // exactly 3/√2; and the 4 s smoothing damps it by ~1 %.
  EXPECT_NEAR(s.amplitude_mps[0], 3.0, 0.15);

  EXPECT_NEAR(dominantPeriod(std::vector<double>(100, 1.0), 0.1, 10.0, 0.1), 10.0, 1e-9);
  EXPECT_TRUE(std::isnan(dominantPeriod(std::vector<double>(50, 1.0), 0.1, 10.0, 0.1)));
}

// Speed field v(x, t) = 8 + 6 sin(2π (t − x / c) / 60 s) with c = −5 m/s:
// stop-and-go waves of 60 s travelling upstream at 5 m/s. Vehicles enter
// every 2 s and drive the field. The map's wave speed is c, and each
// vehicle sees the waves at its own (Doppler) period T / (1 + v̄ / |c|).
TEST(TrafficWaves, UpstreamWaveGivesItsSpeedAndTheVehiclesPeriods) {
  const double c = -5.0, period = 60.0;
  const auto field = [&](double x, double t) {
    return 8.0 + 6.0 * std::sin(2.0 * M_PI * (t - x / c) / period);
  };
  std::vector<ngsim::Row> rows;
  std::vector<double> expected_period;
  for (int id = 1; id <= 300; ++id) {
    const double t0 = 2.0 * id;
    double x = 0.0, t = t0;
    const double phase0 = (t - x / c) / period;
    int frames = 0;
    while (x < 600.0 && t < 900.0) {
      rows.push_back(row(id, static_cast<std::int64_t>(std::lround(t * 10.0)), 5.5, x));
      for (int sub = 0; sub < 10; ++sub) x += field(x, t + 0.01 * sub) * 0.01;
      t += 0.1;
      ++frames;
    }
    // Mean frequency over the run: phase advanced / duration.
    const double cycles = (t - x / c) / period - phase0;
    if (frames > 400) expected_period.push_back(frames * 0.1 / cycles);
  }
  const TrafficOptions o;
  const WaveSpeed w = waveSpeed(spaceTimeMap(rows, o), o);
  EXPECT_NEAR(w.speed_mps, c, 0.5);
  EXPECT_GT(w.correlation, 0.5);

  const StopAndGo s = stopAndGo(rows, o);
  ASSERT_GT(s.period_s.size(), 100u);
  std::vector<double> got = s.period_s, want = expected_period;
  std::sort(got.begin(), got.end());
  std::sort(want.begin(), want.end());
  EXPECT_NEAR(got[got.size() / 2], want[want.size() / 2], 0.1 * want[want.size() / 2]);

  // Uniform free flow has no slow cells: no wave.
  std::vector<ngsim::Row> free;
  for (int id = 1; id <= 50; ++id) {
    for (int k = 0; k < 240; ++k) free.push_back(row(id, 20 * id + k, 5.5, 25.0 * 0.1 * k));
  }
  EXPECT_TRUE(std::isnan(waveSpeed(spaceTimeMap(free, o), o).speed_mps));
}

// A lane change from the centre of lane 1 to the centre of lane 2 (12 ft
// lanes) along x(t) = x0 + W (1 − cos(π t / D)) / 2 over D = 4 s. Its
// lateral speed W π / (2D) sin(π t / D) exceeds the 0.25 m/s threshold
// for D (1 − 2 asin(2 D · 0.25 / (W π)) / π).
TEST(TrafficLaneChanges, KnownDurationAndWobbleOnALineDoesNotCount) {
  const double lane_m = 12.0 * 0.3048, d = 4.0;
  std::vector<ngsim::Row> rows;
  for (int k = 0; k < 300; ++k) {
    const double t = 0.1 * k - 10.0;
    const double u = std::clamp(t / d, 0.0, 1.0);
    rows.push_back(row(1, k, 0.5 * lane_m + lane_m * (1.0 - std::cos(M_PI * u)) / 2.0, 15.0 * 0.1 * k));
  }
  // Wobble of ±0.4 m (period 3 s) plus 5 cm noise centred on the 24 ft line.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 0.05);
  for (int k = 0; k < 600; ++k) {
    const double x = 2.0 * lane_m + 0.4 * std::sin(2.0 * M_PI * 0.1 * k / 3.0) + noise(rng);
    rows.push_back(row(2, k, x, 15.0 * 0.1 * k));
  }
  const LaneChanges lc = laneChanges(rows, 12.0);
  EXPECT_EQ(lc.changes, 1);
  EXPECT_GT(lc.lane_id_changes, 30);  // the raw Lane_ID flickers with the wobble
  ASSERT_EQ(lc.durations_s.size(), 1u);
  const double want = d * (1.0 - 2.0 * std::asin(2.0 * d * 0.25 / (lane_m * M_PI)) / M_PI);
  EXPECT_NEAR(lc.durations_s[0], want, 0.2);

  // Without hysteresis the wobble counts every crossing.
  TrafficOptions no_hysteresis;
  no_hysteresis.lane_hysteresis_m = 0.0;
  EXPECT_GT(laneChanges(rows, 12.0, no_hysteresis).changes, 30);
  // Two lanes in one manoeuvre count twice.
  std::vector<ngsim::Row> two;
  for (int k = 0; k < 200; ++k)
    two.push_back(row(3, k, 0.5 * lane_m + 2.0 * lane_m * std::clamp((k - 50) / 60.0, 0.0, 1.0),
                      1.5 * k));
  EXPECT_EQ(laneChanges(two, 12.0).changes, 2);
}

TEST(TrafficOptionsValidation, NamesTheFieldAndItsAllowedValues) {
  TrafficOptions o;
  o.smoothing_window_frames = 40;
  try {
    validate(o);
    FAIL() << "an even window was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("smoothing_window_frames"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("odd"), std::string::npos);
  }
  o = {};
  o.wave_speed_max_mps = 0.5;
  EXPECT_THROW(validate(o), InputError);
  EXPECT_THROW(laneChanges({}, 0.0), InputError);
}

// A vehicle driving in lane `lane` (0-based, 12 ft lanes) from y0 to y1,
// 1 m a frame and its last row at y1, with its first `lane_rows` rows in
// lane `other`.
std::vector<ngsim::Row> drive(std::int64_t id, int lane, double y0_m, double y1_m, int other = -1,
                              int lane_rows = 0) {
  std::vector<ngsim::Row> out;
  for (int k = 0;; ++k) {
    const double y = std::min(y0_m + k * 1.0, y1_m);
    const int l = k < lane_rows ? other : lane;
    out.push_back(row(id, 100 + k, (l + 0.5) * 12.0 * 0.3048, y));
    if (y >= y1_m) break;
  }
  return out;
}

TEST(TrafficSampling, KeepsTheVehiclesCutTheWayTheRealOnesWere) {
  // "Real": 50 vehicles crossing 10 -> 630 m in lanes 0-4, and one that
  // touches lane 5 for 3 rows (far below 1 % of the rows): lane 5 is not
  // one of the real file's lanes.
  std::vector<ngsim::Row> real;
  for (int v = 0; v < 50; ++v) {
    for (const auto& r : drive(v + 1, v % 5, 10.0 + 0.05 * v, 630.0)) real.push_back(r);
  }
  for (const auto& r : drive(99, 2, 12.0, 632.0, 5, 3)) real.push_back(r);
  const RealSampling s = realSampling(real, 12.0);
  EXPECT_EQ(s.lanes, (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(s.vehicles, 51);
  // 98th percentile of the 51 starts (10..12.45 m): the 50th, 12.40 m; 2nd
  // percentile of the ends (630 m but one): 630 m.
  EXPECT_NEAR(s.start_max_ft, metresToFeet(12.40), 1e-6);
  EXPECT_NEAR(s.end_min_ft, metresToFeet(630.0), 1e-6);
  EXPECT_EQ(describe(s).substr(0, 10), "lanes 1-5,");

  // Simulated: only vehicle 1 is cut like the real ones.
  std::vector<ngsim::Row> sim;
  for (const auto& part : {drive(1, 3, 0.0, 640.0),          // whole crossing, lane 4
                           drive(2, 3, 200.0, 640.0),        // on the road when recording began
                           drive(3, 1, 0.0, 400.0),          // still on it when it ended
                           drive(4, 5, 0.0, 640.0),          // auxiliary lane
                           drive(5, 2, 0.0, 640.0, 5, 40)})  // through the auxiliary lane
    for (const auto& r : part) sim.push_back(r);
  const std::vector<ngsim::Row> cut = sampleLikeReal(sim, s, 12.0);
  ASSERT_EQ(cut.size(), drive(1, 3, 0.0, 640.0).size());
  for (const auto& r : cut) EXPECT_EQ(r.vehicle_id, 1);
  EXPECT_THROW(realSampling({}, 12.0), InputError);
  EXPECT_THROW(realSampling(real, 0.0), InputError);
}

}  // namespace
}  // namespace iaknn::eval
