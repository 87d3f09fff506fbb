#pragma once
// Traffic statistics of NGSIM-format trajectories: how vehicles drive, not
// how the sensor saw them. Each one is computed the same way on real and
// simulated files, from the columns the real US-101 subset has (Local_X,
// Local_Y, Space_Headway, Frame_ID), with the positions smoothed identically
// so that measurement error does not count as driving. README, "Traffic
// statistics", gives the definitions.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/ngsim.h"

namespace iaknn::eval {

struct TrafficOptions {
  // Savitzky–Golay local quadratic over this many frames (4 s) on Local_Y:
  // speed and acceleration are its first and second derivative, jerk the
  // same fit's slope of the acceleration. At 4 s the ngsim-like sensor adds
  // ~10 % to the truth's acceleration std (measured on us101-moderate).
  int smoothing_window_frames = 41;
  // Relative speed to the leader: the slope of Space_Headway over this many
  // frames, on stretches where it moves less than leader_jump_m a frame
  // (a larger step is a new leader).
  int gap_window_frames = 21;
  double leader_jump_m = 2.0;
  // Stop-and-go: a vehicle's contiguous run is "in congestion" when its mean
  // smoothed speed is below congestion_speed_mps; its dominant period is
  // the peak of the periodogram of the detrended speed over periods from
  // min_period_s to the run's length, in period_step_s steps.
  double congestion_speed_mps = 15.0;
  double min_period_s = 10.0;
  double period_step_s = 0.1;
  // Space–time speed map (cells along Local_Y × time, mean smoothed speed),
  // and the upstream wave speed: the candidate c in [−max, −min] m/s that
  // best correlates the slow cells (below wave_slow_fraction × the median
  // cell speed) at x + s with those at x, τ = s / |c| later, pooled over
  // the separations s.
  double map_cell_m = 20.0;
  double map_cell_s = 2.0;
  std::vector<double> wave_separations_m = {60.0, 100.0, 140.0, 180.0};
  double wave_speed_min_mps = 1.0;
  double wave_speed_max_mps = 12.0;
  double wave_speed_step_mps = 0.1;
  double wave_slow_fraction = 0.5;
  int min_wave_pairs = 10;  // time pairs per (x, s) series to use it
  // Lane changes: crossings of the lane boundaries (multiples of the lane
  // width in Local_X) by the lateral centre, smoothed with a centred mean of
  // lateral_smoothing_frames, counted only once it is lane_hysteresis_m
  // past the boundary, so wobble on a line does not count. Duration: the
  // interval around the crossing where the smoothed lateral speed exceeds
  // lateral_speed_threshold_mps, at most max_side_s either side.
  double lane_hysteresis_m = 0.75;
  int lateral_smoothing_frames = 5;
  double lateral_speed_threshold_mps = 0.25;
  double max_side_s = 5.0;
};

// Throws InputError naming the field and its allowed values.
void validate(const TrafficOptions& options);

// Each vehicle's rows (grouped by Vehicle_ID) split into runs of consecutive
// frames (Frame_ID step 1), each sorted by frame.
using Track = std::vector<const ngsim::Row*>;
std::vector<Track> contiguousRuns(const std::vector<ngsim::Row>& rows);

// Savitzky–Golay weights of a centred local quadratic over window_frames
// (odd, >= 5) points: derivative 0 (smoothed value), 1 (slope per frame)
// or 2 (second derivative per frame²).
std::vector<double> savitzkyGolayWeights(int window_frames, int derivative);

// Smoothed kinematics of every contiguous run (Frame_ID step 1) at least
// smoothing_window_frames long, one sample per frame with a full window.
struct Kinematics {
  std::vector<double> speed_mps, accel_mps2, jerk_mps3;  // jerk: shorter by a window
  std::vector<double> relative_speed_mps;  // v_leader − v, from Space_Headway
};
Kinematics smoothedKinematics(const std::vector<ngsim::Row>& rows, const TrafficOptions& options);

struct StopAndGo {
  std::vector<double> period_s;       // one per congested run
  std::vector<double> amplitude_mps;  // √2 · std of the detrended smoothed speed
  std::int64_t runs = 0;              // runs long enough to look at
  std::int64_t congested_runs = 0;
};
StopAndGo stopAndGo(const std::vector<ngsim::Row>& rows, const TrafficOptions& options);

// Dominant period [s] of a series sampled every dt_s (the periodogram peak
// over [min_period_s, length], step_s apart) after removing its linear
// trend; NaN when the series is shorter than min_period_s.
double dominantPeriod(const std::vector<double>& series, double dt_s, double min_period_s,
                      double step_s);

struct SpaceTimeMap {
  double cell_m = 0.0, cell_s = 0.0;
  double x0_m = 0.0, t0_s = 0.0;  // lower corner of cell (0, 0)
  int nx = 0, nt = 0;
  std::vector<double> speed_mps;  // nx × nt, x major; NaN: no sample
  double at(int ix, int it) const { return speed_mps[static_cast<std::size_t>(ix) * nt + it]; }
};
SpaceTimeMap spaceTimeMap(const std::vector<ngsim::Row>& rows, const TrafficOptions& options);

struct WaveSpeed {
  // < 0: upstream; NaN when the best correlation is at an end of the range.
  double speed_mps = std::numeric_limits<double>::quiet_NaN();
  double correlation = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> candidates_mps, correlations;  // the curve behind the peak
};
WaveSpeed waveSpeed(const SpaceTimeMap& map, const TrafficOptions& options);

struct LaneChanges {
  std::int64_t changes = 0;          // boundary crossings past the hysteresis
  std::int64_t lane_id_changes = 0;  // raw Lane_ID changes between consecutive frames, for reference
  double distance_km = 0.0;          // vehicle-km over consecutive frames (|ΔLocal_Y|)
  double time_h = 0.0;               // vehicle-hours over consecutive frames
  double per_vehicle_km = 0.0;
  double per_vehicle_h = 0.0;
  std::vector<double> durations_s;   // one per change with lateral motion at the crossing
};
LaneChanges laneChanges(const std::vector<ngsim::Row>& rows, double lane_width_ft,
                        const TrafficOptions& options = {});

// How a real file's vehicles were cut out: the lanes they keep to and the
// stretch of Local_Y each of them covers. The shared US-101 subset holds only
// vehicles that cross the whole study area in lanes 1–5 (none starts past
// 13.4 m, ends before 630 m or enters the auxiliary lane), so a simulated
// file is compared with it like for like by keeping its vehicles cut the
// same way (README, "Traffic statistics").
struct RealSampling {
  std::vector<int> lanes;     // floor(Local_X / lane width) holding >= min_lane_share of rows
  double start_max_ft = 0.0;  // start_quantile of the vehicles' first Local_Y
  double end_min_ft = 0.0;    // end_quantile of their last Local_Y
  std::int64_t vehicles = 0;
};
struct SamplingOptions {
  double min_lane_share = 0.01;
  double start_quantile = 0.98;  // a few odd vehicles do not widen the cut
  double end_quantile = 0.02;
};
RealSampling realSampling(const std::vector<ngsim::Row>& real, double lane_width_ft,
                          const SamplingOptions& options = {});
// The vehicles of rows whose first Local_Y is at most start_max_ft, whose
// last is at least end_min_ft, and whose every row lies in one of the lanes.
std::vector<ngsim::Row> sampleLikeReal(const std::vector<ngsim::Row>& rows,
                                       const RealSampling& sampling, double lane_width_ft);
// "lanes 1-5, Local_Y from <= 44 ft to >= 2068 ft" (lanes as NGSIM ids).
std::string describe(const RealSampling& sampling);

}  // namespace iaknn::eval
