// Realism report: each measure and distance on hand-made rows whose
// distributions, noise and lane changes are known in closed form.
#include "eval/realism.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>

#include "core/build_config.h"
#include "core/units.h"
#include "tests/common/cli.h"
#include "tests/common/temp_dir.h"

namespace iaknn::eval {
namespace {

using units::feetToMetres;
using units::metresToFeet;

ngsim::Row row(std::int64_t id, std::int64_t frame, double x_ft, double y_ft, double vel_ftps = 0.0,
               double acc_ftps2 = 0.0, int lane = 2, double headway_s = 0.0) {
  ngsim::Row r;
  r.vehicle_id = id;
  r.frame_id = frame;
  r.global_time_ms = 1118846978900 + 100 * frame;
  r.local_x_ft = x_ft;
  r.local_y_ft = y_ft;
  r.vel_ftps = vel_ftps;
  r.acc_ftps2 = acc_ftps2;
  r.lane_id = lane;
  r.time_headway_s = headway_s;
  return r;
}

void setTotalFrames(std::vector<ngsim::Row>* rows) {
  std::map<std::int64_t, std::int64_t> n;
  for (const auto& r : *rows) ++n[r.vehicle_id];
  for (auto& r : *rows) r.total_frames = n[r.vehicle_id];
}

// A small, varied traffic sample: vehicles at different speeds, half of them
// changing lane (12 ft lanes), noisy positions, headways with NGSIM's
// 0 / 9999.99 sentinels; rows interleaved by frame as in NGSIM files.
std::vector<ngsim::Row> traffic(std::uint64_t seed, double noise_ft, int vehicles = 12,
                                int frames = 150) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<ngsim::Row> rows;
  for (int k = 0; k < frames; ++k) {
    for (int i = 0; i < vehicles; ++i) {
      const double v_ftps = 10.0 + 7.0 * i;  // 3..26 m/s: every headway band
      const double t = 0.1 * k;
      double x = 18.0;
      if (i % 2 == 0) x += 12.0 * std::clamp((k - 60) / 30.0, 0.0, 1.0);  // a 3 s change to lane 3
      x += noise_ft * noise(rng);
      const double y = 50.0 * i + v_ftps * t + 0.5 * t * t + noise_ft * noise(rng);
      const double headway = i == 10 ? 0.0 : (i == 11 ? 9999.99 : 0.8 + 0.2 * i + 0.01 * (k % 7));
      rows.push_back(row(i + 1, 100 + k, x, y, v_ftps + t + 0.5 * noise(rng),
                         1.0 + 3.0 * noise(rng), x < 24.0 ? 2 : 3, headway));
      if (headway > 0.0 && headway < 9999.0) rows.back().space_headway_ft = headway * v_ftps;
    }
  }
  setTotalFrames(&rows);
  return rows;
}

// --- Distances ---

TEST(RealismDistances, IdenticalInputsGiveZeroDistances) {
  const auto rows = traffic(1, 0.3);
  auto shuffled = rows;
  std::shuffle(shuffled.begin(), shuffled.end(), std::mt19937_64(2));  // order must not matter
  const RealismStats a = measureRealism(rows);
  const RealismStats b = measureRealism(shuffled);
  const RealismReport report = compareRealism(a, b, &b);
  ASSERT_TRUE(report.has_truth);
  ASSERT_GT(report.statistics.size(), 15u);
  for (const auto& s : report.statistics) {
    SCOPED_TRACE(s.name);
    if (s.name == "stop_and_go.wave_speed_mps") {  // no jam in this sample: no wave
      EXPECT_TRUE(std::isnan(s.real) && std::isnan(s.observed));
      continue;
    }
    EXPECT_GT(s.real_n, 0);
    EXPECT_EQ(s.real_n, s.observed_n);
    for (const Distance* d : {&s.observed_distance, &s.truth_distance}) {
      switch (s.kind) {
        case StatisticKind::kScalar:
          EXPECT_NEAR(d->relative_difference, 0.0, 1e-9);
          break;
        case StatisticKind::kDistribution:
          EXPECT_EQ(d->ks, 0.0);
          EXPECT_NEAR(d->wasserstein, 0.0, 1e-12);
          break;
        case StatisticKind::kCurve:
          EXPECT_NEAR(d->max_abs_difference, 0.0, 1e-9);
          break;
      }
    }
  }
}

// N speeds evenly spread over [10, 20) m/s against the same shifted by c:
// W1 = c exactly; KS = c / 10 (the CDFs are c/10 apart where both ramp),
// up to one grid step 1/N (shifted points tie with unshifted ones, and
// rounding decides on which side).
TEST(RealismDistances, ShiftedSpeedGivesWassersteinShiftAndKs) {
  const int n = 1000;
  const double c_mps = 1.5;
  std::vector<ngsim::Row> real, sim;
  for (int k = 0; k < n; ++k) {
    const double v_mps = 10.0 + 10.0 * (k + 0.5) / n;
    real.push_back(row(1, k, 18.0, 0.0, metresToFeet(v_mps)));
    sim.push_back(row(1, k, 18.0, 0.0, metresToFeet(v_mps + c_mps)));
  }
  const RealismReport report = compareRealism(measureRealism(real), measureRealism(sim), nullptr);
  const StatisticComparison& speed = report.at("speed_mps");
  EXPECT_FALSE(report.has_truth);
  EXPECT_NEAR(speed.observed_distance.wasserstein, c_mps, 1e-9);
  EXPECT_NEAR(speed.observed_distance.ks, c_mps / 10.0, 1.5 / n);
  EXPECT_NEAR(speed.observed - speed.real, c_mps, 1e-9);
  EXPECT_TRUE(std::isnan(speed.truth_distance.ks));
}

// U[0, 10] against U[5, 20]: F_a − F_b = x/10 − (x − 5)/15 peaks at x = 10
// with 1 − 1/3 = 2/3; F_b <= F_a everywhere, so W1 = mean difference 7.5.
// Sampled on grids of 3000 and 4500 points: error below two grid steps.
TEST(RealismDistances, UniformsWithKnownOverlapGiveClosedFormKsAndWasserstein) {
  std::vector<double> a, b;
  for (int k = 0; k < 3000; ++k) a.push_back(10.0 * (k + 0.5) / 3000);
  for (int k = 0; k < 4500; ++k) b.push_back(5.0 + 15.0 * (k + 0.5) / 4500);
  EXPECT_NEAR(ksDistance(a, b), 2.0 / 3.0, 2.0 / 3000);
  EXPECT_NEAR(ksDistance(b, a), 2.0 / 3.0, 2.0 / 3000);
  EXPECT_NEAR(wasserstein1(a, b), 7.5, 1e-6);
  // Ties: identical discrete samples are at distance 0; disjoint ones at 1.
  EXPECT_EQ(ksDistance({1, 1, 2, 2, 3}, {3, 2, 1, 2, 1}), 0.0);
  EXPECT_EQ(ksDistance({1, 2}, {3, 4}), 1.0);
  EXPECT_NEAR(wasserstein1({1, 2}, {3, 4}), 2.0, 1e-12);
  EXPECT_TRUE(std::isnan(ksDistance({}, {1.0})));
  EXPECT_NEAR(relativeDifference(1.5, 1.0), 0.5, 1e-12);
  EXPECT_NEAR(relativeDifference(-3.0, -2.0), -0.5, 1e-12);
}

// --- Residual autocorrelation ---

// The residual of the SG fit is r = h * e with h = δ − c (c the SG weights),
// so for error autocovariance γ its autocovariance at lag k is
// Σ_i Σ_j h_i h_j γ(k + j − i): the exact expectation, against which the
// pooled estimate is compared.
std::vector<double> filteredAutocovariance(const std::function<double(int)>& gamma, int max_lag) {
  std::vector<double> h = savitzkyGolayQuadraticWeights(31);
  for (double& v : h) v = -v;
  h[15] += 1.0;
  std::vector<double> out;
  for (int k = 0; k <= max_lag; ++k) {
    double s = 0.0;
    for (int i = 0; i < 31; ++i) {
      for (int j = 0; j < 31; ++j) s += h[i] * h[j] * gamma(k + j - i);
    }
    out.push_back(s);
  }
  return out;
}

// Vehicles on a quadratic path (which the local quadratic reproduces
// exactly) plus AR(1) error e_k = φ e_{k−1} + w_k, w ~ N(0, σ_w) [ft]; φ = 0
// is white noise. Along and across get independent errors.
std::vector<ngsim::Row> noisyPaths(double phi, double sigma_w_ft, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> w(0.0, sigma_w_ft);
  std::vector<ngsim::Row> rows;
  for (int v = 1; v <= 60; ++v) {
    // Start each error in its stationary distribution.
    double ey = w(rng) / std::sqrt(1.0 - phi * phi), ex = w(rng) / std::sqrt(1.0 - phi * phi);
    for (int k = 0; k < 600; ++k) {
      const double t = 0.1 * k;
      rows.push_back(row(v, k, 18.0 + 0.05 * t * t + ex, 40.0 + 45.0 * t - 0.8 * t * t + ey, 45.0));
      ey = phi * ey + w(rng);
      ex = phi * ex + w(rng);
    }
  }
  return rows;
}

// Tolerance: 60 × 570 = 34,200 pooled residuals; Bartlett's formula gives a
// standard error of the lag-k estimate of sqrt((1 + 2 Σ ρ²) / N) ≈ 0.006
// (white) to 0.009 (φ = 0.6); 0.035 is about 4 standard errors.
constexpr double kAcfTolerance = 0.035;

TEST(RealismResidual, WhiteNoiseIsUncorrelatedBeyondLagZero) {
  const double sigma_ft = 0.2;
  const ResidualAutocorrelation acf = residualAutocorrelation(noisyPaths(0.0, sigma_ft, 7));
  EXPECT_EQ(acf.runs, 60);
  EXPECT_EQ(acf.residuals, 60 * (600 - 30));
  ASSERT_EQ(acf.along.size(), 31u);
  const auto expected = filteredAutocovariance([](int d) { return d == 0 ? 1.0 : 0.0; }, 30);
  EXPECT_DOUBLE_EQ(acf.along[0], 1.0);
  for (int k = 1; k <= 30; ++k) {
    SCOPED_TRACE(k);
    // The fit itself correlates its residuals slightly (|ρ| <= 0.09 by the
    // closed form); otherwise white noise stays white.
    EXPECT_LT(std::abs(expected[k] / expected[0]), 0.09);
    EXPECT_NEAR(acf.along[k], expected[k] / expected[0], kAcfTolerance);
    EXPECT_NEAR(acf.across[k], expected[k] / expected[0], kAcfTolerance);
    EXPECT_LT(std::abs(acf.along[k]), 0.09 + kAcfTolerance);
  }
  // Residual variance σ² (1 − c_0), c_0 the centre SG weight (Σ c² = c_0).
  const double c0 = savitzkyGolayQuadraticWeights(31)[15];
  EXPECT_NEAR(acf.along_std_m / feetToMetres(sigma_ft * std::sqrt(1.0 - c0)), 1.0, 0.02);
  EXPECT_NEAR(acf.across_std_m / feetToMetres(sigma_ft * std::sqrt(1.0 - c0)), 1.0, 0.02);
}

// The fit absorbs the slow part of a correlated error, so the residual ACF
// lies below φ^k (0.44 instead of 0.6 at lag 1, and it turns negative after
// 0.3 s); it matches the filtered φ^|d| closed form, and stays well clear
// of the white-noise curve: slow error shows up.
TEST(RealismResidual, Ar1ErrorFollowsTheFilteredPowersOfPhi) {
  const double phi = 0.6, sigma_w_ft = 0.1;
  const ResidualAutocorrelation acf = residualAutocorrelation(noisyPaths(phi, sigma_w_ft, 11));
  const auto expected =
      filteredAutocovariance([phi](int d) { return std::pow(phi, std::abs(d)); }, 30);
  for (int k = 0; k <= 30; ++k) {
    SCOPED_TRACE(k);
    EXPECT_NEAR(acf.along[k], expected[k] / expected[0], kAcfTolerance);
    EXPECT_NEAR(acf.across[k], expected[k] / expected[0], kAcfTolerance);
  }
  EXPECT_GT(acf.along[1], 0.35);
  EXPECT_LT(acf.along[1], phi);
  EXPECT_NEAR(acf.along[1], phi, 0.2);
  const double stationary_ft2 = sigma_w_ft * sigma_w_ft / (1.0 - phi * phi);
  EXPECT_NEAR(acf.along_std_m / feetToMetres(std::sqrt(stationary_ft2 * expected[0])), 1.0, 0.03);
}

TEST(RealismResidual, RunsShorterThanSixtyOneFramesAreSkipped) {
  std::vector<ngsim::Row> rows;
  for (int k = 0; k < 60; ++k) rows.push_back(row(1, k, 18.0, 4.5 * k));
  for (int k = 0; k < 100; ++k) {
    if (k != 50) rows.push_back(row(2, k, 18.0, 4.5 * k));  // two runs of 50 and 49
  }
  const ResidualAutocorrelation acf = residualAutocorrelation(rows);
  EXPECT_EQ(acf.runs, 0);
  EXPECT_EQ(acf.residuals, 0);
  EXPECT_TRUE(std::isnan(acf.along[0]));
  EXPECT_TRUE(std::isnan(acf.along_std_m));
}

// --- Lane changes ---

// 15 m/s along, and a box of 30 steps at 1 m/s across (frames 80..109)
// that takes the vehicle over the lane 2/3 boundary at 24 ft and 0.75 m
// (the hysteresis) past it. The 5-step centred mean of the lateral speed is
// 2/5 m/s one step outside the box (> 0.25) and 1/5 two steps outside
// (< 0.25): the change lasts 30 + 2 steps = 3.2 s.
TEST(RealismLaneChanges, KnownLateralProfileGivesDurationAndRate) {
  const double step_ft = metresToFeet(0.1);  // 1 m/s at 10 Hz
  std::vector<ngsim::Row> rows;
  double x = 18.0;
  for (int k = 0; k < 200; ++k) {
    if (k >= 80 && k < 110) x += step_ft;
    rows.push_back(row(1, k, x, metresToFeet(1.5 * k), metresToFeet(15.0), 0.0, x < 24.0 ? 2 : 3));
    rows.push_back(
        row(2, k, 30.0, metresToFeet(1.5 * k), metresToFeet(15.0), 0.0, 3));  // no change
  }
  const LaneChanges lc = laneChanges(rows, 12.0);
  EXPECT_EQ(lc.changes, 1);
  EXPECT_EQ(lc.lane_id_changes, 1);
  ASSERT_EQ(lc.durations_s.size(), 1u);
  EXPECT_NEAR(lc.durations_s[0], 3.2, 1e-9);
  // Two vehicles, 199 steps of 1.5 m and 0.1 s each.
  EXPECT_NEAR(lc.distance_km, 2 * 199 * 1.5 / 1000.0, 1e-9);
  EXPECT_NEAR(lc.per_vehicle_km, 1.0 / (2 * 199 * 1.5 / 1000.0), 1e-6);
  EXPECT_NEAR(lc.per_vehicle_h, 1.0 / (2 * 199 * 0.1 / 3600.0), 1e-6);
}

// Weaving at 0.3 m/s for 18 s from 13 ft, across the 24 ft line only: the
// interval is cut 5 s (50 steps) either side of the crossing step, 101
// steps. A Lane_ID flicker without lateral motion is no change (the raw
// Lane_ID count sees two), and a Lane_ID change across a gap in the frames
// is neither.
TEST(RealismLaneChanges, DurationIsCappedAtFiveSecondsEachSide) {
  const double step_ft = metresToFeet(0.03);
  std::vector<ngsim::Row> rows;
  double x = 13.0;
  for (int k = 0; k < 250; ++k) {
    if (k >= 20 && k < 200) x += step_ft;
    rows.push_back(row(1, k, x, 5.0 * k, 50.0, 0.0, x < 24.0 ? 2 : 3));
    rows.push_back(row(2, k, 18.0, 5.0 * k, 50.0, 0.0, k == 100 ? 3 : 2));  // flicker
    if (k != 50) rows.push_back(row(3, k, 18.0, 5.0 * k, 50.0, 0.0, k < 50 ? 1 : 2));  // gap at 50
  }
  const LaneChanges lc = laneChanges(rows, 12.0);
  EXPECT_EQ(lc.changes, 1);
  EXPECT_EQ(lc.lane_id_changes, 3);
  ASSERT_EQ(lc.durations_s.size(), 1u);
  EXPECT_NEAR(lc.durations_s[0], 10.1, 1e-9);
}

// --- Noise signature ---

// Constant speed v plus a known zig-zag ±a along and ±b across:
// second differences are ±4a and ±4b, the speed residual
// (ΔY / 0.1 s − v_Vel) is ±20a; v_Acc is 11.2 ft/s² on every 4th row.
TEST(RealismNoise, NoiseSignatureMatchesClosedForm) {
  const int n = 400;
  const double v_ftps = 40.0, a_ft = 0.1, b_ft = 0.05;
  std::vector<ngsim::Row> rows;
  for (int k = 0; k < n; ++k) {
    const double sign = k % 2 == 0 ? 1.0 : -1.0;
    rows.push_back(row(7, 1000 + k, 18.0 + b_ft * sign, 100.0 + v_ftps * 0.1 * k + a_ft * sign,
                       v_ftps, k % 4 == 0 ? 11.2 : 0.0));
  }
  std::shuffle(rows.begin(), rows.end(), std::mt19937_64(5));
  const NoiseSignature s = noiseSignature(rows);
  EXPECT_EQ(s.rows, n);
  EXPECT_EQ(s.pairs, n - 1);
  EXPECT_EQ(s.triples, n - 2);
  EXPECT_DOUBLE_EQ(s.accel_clip_share, 0.25);
  EXPECT_NEAR(s.accel_std_mps2, feetToMetres(11.2 * std::sqrt(0.25 * 0.75)), 1e-9);
  // n − 2 = 398 alternating triples: mean 0, std 4a.
  EXPECT_NEAR(s.d2_local_y_std_m, feetToMetres(4.0 * a_ft), 1e-9);
  EXPECT_NEAR(s.d2_local_x_std_m, feetToMetres(4.0 * b_ft), 1e-9);
  // n − 1 = 399 alternating pairs: mean −20a/399, std 20a sqrt(1 − 1/399²).
  EXPECT_NEAR(s.speed_residual_std_mps,
              feetToMetres(20.0 * a_ft * std::sqrt(1.0 - 1.0 / (399.0 * 399.0))), 1e-9);
}

// --- Headway, pooling ---

TEST(RealismHeadway, SentinelsSkippedAndBandsBySpeed) {
  std::vector<ngsim::Row> rows;
  const double speeds_mps[] = {2.0, 7.0, 12.0, 17.0, 25.0, 25.0};
  for (int i = 0; i < 6; ++i) {
    rows.push_back(row(i + 1, 1, 18.0, 0.0, metresToFeet(speeds_mps[i]), 0.0, 2, 1.0 + i));
    rows.push_back(
        row(i + 1, 2, 18.0, 1.0, metresToFeet(speeds_mps[i]), 0.0, 2, 0.0));  // no leader
    rows.push_back(
        row(i + 1, 3, 18.0, 2.0, metresToFeet(speeds_mps[i]), 0.0, 2, 9999.99));  // stopped
  }
  const RealismStats s = measureRealism(rows);
  EXPECT_EQ(s.vehicles, 6);
  EXPECT_EQ(s.time_headway_s.samples.size(), 6u);
  ASSERT_EQ(s.time_headway_by_band_s.size(), 5u);
  EXPECT_EQ(s.time_headway_by_band_s[0].samples, std::vector<double>({1.0}));
  EXPECT_EQ(s.time_headway_by_band_s[3].samples, std::vector<double>({4.0}));
  EXPECT_EQ(s.time_headway_by_band_s[4].samples, std::vector<double>({5.0, 6.0}));
  // Fixed bins: 1 s lands in [1, 1.25); densities integrate to 1 when no
  // sample is outside the edges.
  const Distribution& all = s.time_headway_s;
  EXPECT_EQ(all.counts[4], 1);
  double mass = 0.0;
  const auto d = all.density();
  for (std::size_t i = 0; i < d.size(); ++i) mass += d[i] * (all.edges[i + 1] - all.edges[i]);
  EXPECT_NEAR(mass, 1.0, 1e-12);
  const RealismReport report = compareRealism(s, s, nullptr);
  EXPECT_EQ(report.at("time_headway_s.speed_20_up").real_n, 2);
  EXPECT_THROW(report.at("no_such_statistic"), std::out_of_range);
}

TEST(RealismPool, KeepsVehiclesOfDifferentFilesApart) {
  // The same vehicle id in two runs: pooled, they are two vehicles, and no
  // Frame_ID repeats within one vehicle.
  std::vector<ngsim::Row> a, b;
  for (int k = 0; k < 5; ++k) {
    a.push_back(row(3, k, 18.0, k));
    b.push_back(row(3, k, 18.0, 100.0 + k));
    b.push_back(row(1, k, 18.0, 200.0 + k));
  }
  a.back().preceding = 3;
  const auto pooled = poolFiles({a, b});
  ASSERT_EQ(pooled.size(), 15u);
  std::set<std::int64_t> ids;
  for (const auto& r : pooled) ids.insert(r.vehicle_id);
  EXPECT_EQ(ids, (std::set<std::int64_t>{3, 4, 6}));
  EXPECT_EQ(pooled[4].preceding, 3);
  EXPECT_EQ(measureRealism(pooled).noise.pairs, 3 * 4);
  // The second file's frames follow the first's, 3000 frames apart.
  EXPECT_EQ(pooled[0].frame_id, 0);
  EXPECT_EQ(pooled[5].frame_id, 4 + 1 + 3000);
  EXPECT_EQ(pooled[5].global_time_ms - pooled[0].global_time_ms, 100 * 3005);
}

// --- Command line ---

using test::iaknn;
using test::quote;
using test::readFile;
using test::TempDir;

const char* const kPlots[] = {"noise_signature.png",
                              "residual_acf_along.png",
                              "residual_acf_across.png",
                              "speed.png",
                              "accel.png",
                              "time_headway.png",
                              "time_headway_speed_0_5.png",
                              "time_headway_speed_20_up.png",
                              "lane_change_rate.png",
                              "lane_change_duration.png",
                              "traffic_speed.png",
                              "traffic_accel.png",
                              "jerk.png",
                              "relative_speed.png",
                              "space_headway.png",
                              "space_headway_speed_5_10.png",
                              "time_headway_quantiles.png",
                              "space_headway_quantiles.png",
                              "gap_speed_cloud.png",
                              "stop_and_go_period.png",
                              "stop_and_go_amplitude.png",
                              "wave_speed.png",
                              "space_time_speed.png"};

TEST(RealismCli, WritesTableJsonAndPlots) {
  TempDir dir;
  ngsim::writeCsv(dir / "real.csv", traffic(1, 0.3));
  ngsim::writeCsv(dir / "obs.csv", traffic(2, 0.6));
  ngsim::writeCsv(dir / "truth.csv", traffic(3, 0.0));
  const auto r =
      iaknn(dir, "realism --real real.csv --observed obs.csv --truth truth.csv --out rep");
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  EXPECT_NE(r.out.find("| noise.d2_local_y_std_m |"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("KS "), std::string::npos);
  for (const char* p : kPlots)
    EXPECT_TRUE(std::filesystem::exists(dir / ("rep/" + std::string(p)))) << p;
  EXPECT_TRUE(std::filesystem::exists(dir / "rep/realism.md"));
  const auto j = nlohmann::json::parse(readFile(dir / "rep/realism.json"));
  EXPECT_EQ(j.at("software_version").get<std::string>(), kVersion);
  EXPECT_EQ(j.at("inputs").at("real"), "real.csv");
  EXPECT_EQ(j.at("inputs").at("truth"), nlohmann::json::array({"truth.csv"}));
  bool found = false;
  for (const auto& s : j.at("statistics")) {
    if (s.at("name") != "noise.d2_local_y_std_m") continue;
    found = true;
    // Twice the position noise: the second-difference std doubles.
    EXPECT_NEAR(s.at("distance").at("observed").at("relative_difference").get<double>(), 1.0, 0.15);
    EXPECT_NEAR(s.at("distance").at("truth").at("relative_difference").get<double>(), -1.0, 0.05);
  }
  EXPECT_TRUE(found);
}

TEST(RealismCli, PoolsTheCsvFilesOfAGenerateRun) {
  TempDir dir;
  ngsim::writeCsv(dir / "real.csv", traffic(1, 0.3));
  std::filesystem::create_directories(dir / "data/runs");
  ngsim::writeCsv(dir / "data/runs/a.observed.csv", traffic(2, 0.3, 4));
  ngsim::writeCsv(dir / "data/runs/a.truth.csv", traffic(3, 0.0, 4));
  ngsim::writeCsv(dir / "data/runs/b.observed.csv", traffic(4, 0.3, 4));
  const auto r = iaknn(dir, "realism --real real.csv --run data --out rep");
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  const auto j = nlohmann::json::parse(readFile(dir / "rep/realism.json"));
  EXPECT_EQ(j.at("inputs").at("observed").size(), 2u);
  EXPECT_EQ(j.at("inputs").at("truth").size(), 1u);
  EXPECT_EQ(j.at("sources").at("observed").at("vehicles"), 8);  // ids 1..4 in each file, kept apart
}

TEST(RealismCli, SampleLikeRealLeavesOutVehiclesInLanesTheRealOnesNeverUse) {
  TempDir dir;
  ngsim::writeCsv(dir / "real.csv", traffic(1, 0.3));  // lanes 2 and 3
  std::vector<ngsim::Row> sim = traffic(2, 0.3);
  for (const auto& r : traffic(3, 0.3, 1)) {  // one more vehicle, on a ramp far right
    ngsim::Row o = r;
    o.vehicle_id = 99;
    o.local_x_ft += 80.0;
    sim.push_back(o);
  }
  ngsim::writeCsv(dir / "obs.csv", sim);
  const auto all = iaknn(dir, "realism --real real.csv --observed obs.csv --out all");
  ASSERT_EQ(all.code, 0) << all.err;
  const auto cut =
      iaknn(dir, "realism --real real.csv --observed obs.csv --out cut --sample like-real");
  ASSERT_EQ(cut.code, 0) << cut.err;
  EXPECT_NE(cut.out.find("cut like the real ones: lanes 2-3"), std::string::npos) << cut.out;
  const auto vehicles = [&](const char* rep) {
    return nlohmann::json::parse(readFile(dir / rep / "realism.json"))
        .at("sources")
        .at("observed")
        .at("vehicles")
        .get<int>();
  };
  EXPECT_EQ(vehicles("all"), 13);
  // The ramp vehicle goes, and so do the vehicles outside the stretch that
  // 98 % of the real ones cover (here the real file's own extremes).
  const auto kept = sampleLikeReal(sim, realSampling(traffic(1, 0.3), 12.0), 3.70 / 0.3048);
  std::set<std::int64_t> ids;
  for (const auto& r : kept) ids.insert(r.vehicle_id);
  EXPECT_EQ(ids.count(99), 0u);
  EXPECT_GE(ids.size(), 8u);
  EXPECT_EQ(vehicles("cut"), static_cast<int>(ids.size()));
  EXPECT_EQ(iaknn(dir, "realism --real real.csv --observed obs.csv --out x --sample most").code, 2);
}

TEST(RealismCli, BadInputsExitTwoNamingTheFile) {
  TempDir dir;
  ngsim::writeCsv(dir / "obs.csv", traffic(2, 0.3, 2, 20));
  auto r = iaknn(dir, "realism --real missing-real.csv --observed obs.csv --out rep");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("missing-real.csv"), std::string::npos) << r.err;

  std::filesystem::create_directories(dir / "empty-run/runs");
  r = iaknn(dir, "realism --real obs.csv --run empty-run --out rep");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("empty-run"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("observed.csv"), std::string::npos) << r.err;

  r = iaknn(dir, "realism --real obs.csv --out rep");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--observed"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace iaknn::eval
