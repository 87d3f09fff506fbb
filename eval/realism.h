#pragma once
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "core/ngsim.h"
#include "eval/traffic_realism.h"

namespace iaknn::eval {

// The frame-to-frame noise signature of an NGSIM-format trajectory file,
// computed over consecutive frames (Frame_ID step 1) of each vehicle. These
// are the statistics the ngsim-like sensor is calibrated against (README,
// "Sensor calibration"); SI units.
struct NoiseSignature {
  double accel_clip_share = 0.0;      // rows with |v_Acc| at the ±11.2 ft/s² clip
  double accel_std_mps2 = 0.0;        // std of v_Acc
  double d2_local_y_std_m = 0.0;      // std of Y_k − 2 Y_{k−1} + Y_{k−2} (along the road)
  double d2_local_x_std_m = 0.0;      // the same across the road
  double speed_residual_std_mps = 0.0;  // std of (Y_k − Y_{k−1}) / 0.1 s − v_Vel_k
  std::int64_t rows = 0;
  std::int64_t pairs = 0;     // consecutive-frame pairs
  std::int64_t triples = 0;   // consecutive-frame triples
};

NoiseSignature noiseSignature(const std::vector<ngsim::Row>& rows);

// |v_Acc| at or above this is counted as clipped (NGSIM writes 11.20).
inline constexpr double kAccelClipFtps2 = 11.2 - 0.005;

// --- Realism report: one real NGSIM file against simulated NGSIM output. ---
//
// Every measure below reads rows in any order; a vehicle's rows are grouped by
// Vehicle_ID and sorted by Frame_ID, and "consecutive" means Frame_ID step 1
// at 10 Hz. Inputs are in NGSIM units, results in SI.

struct RealismOptions {
  // Residuals around a Savitzky–Golay local quadratic: a centred window of
  // this many frames (3 s), on contiguous runs of at least min_run_frames.
  int fit_window_frames = 31;
  int min_run_frames = 61;
  int max_lag_frames = 30;
  // Time-headway and space-headway speed bands [m/s]: band i is
  // [edges[i], edges[i+1]), the last one open-ended.
  std::vector<double> headway_band_edges_mps = {0.0, 5.0, 10.0, 15.0, 20.0};
  // Lane boundaries in Local_X: NGSIM US-101 and I-80 have 12 ft lanes; the
  // shipped SUMO networks 3.70 m ones.
  double real_lane_width_ft = 12.0;
  double sim_lane_width_ft = 3.70 / 0.3048;
  TrafficOptions traffic;
};

// Autocorrelation of position residuals (value − local quadratic fit), pooled
// over every residual with a full centred window, so slow (correlated) error
// shows up as a slowly decaying curve and white error as a spike at lag 0.
struct ResidualAutocorrelation {
  std::vector<double> along;   // Local_Y, lags 0..max_lag_frames; along[0] = 1
  std::vector<double> across;  // Local_X
  double along_std_m = 0.0;
  double across_std_m = 0.0;
  std::int64_t residuals = 0;  // per axis
  std::int64_t runs = 0;       // contiguous runs long enough to use
};

ResidualAutocorrelation residualAutocorrelation(const std::vector<ngsim::Row>& rows,
                                                const RealismOptions& options = {});

// Savitzky–Golay smoothing weights of a centred local quadratic over
// window_frames (odd) points: fit_k = Σ_j weight[j] · value_{k − m + j}.
std::vector<double> savitzkyGolayQuadraticWeights(int window_frames);

// Raw samples plus a histogram on fixed edges, so that real and simulated
// histograms line up; distances use the samples, not the bins.
struct Distribution {
  std::vector<double> samples;
  std::vector<double> edges;          // bin i is [edges[i], edges[i+1])
  std::vector<std::int64_t> counts;   // edges.size() − 1 bins
  std::int64_t below = 0, above = 0;  // outside the edges
  // Count / (all samples · bin width) per bin, at bin centres.
  std::vector<double> centres() const;
  std::vector<double> density() const;
  double mean() const;
  double quantile(double p) const;  // linear between order statistics; NaN when empty
};

// Bins `samples` on `edges` (ascending, at least two).
Distribution makeDistribution(std::vector<double> samples, std::vector<double> edges);

// Fixed bin edges of each distribution.
std::vector<double> speedEdgesMps();             // 0..40 m/s, 1 m/s bins
std::vector<double> accelEdgesMps2();            // −6..6 m/s², 0.25 m/s² bins
std::vector<double> timeHeadwayEdgesS();         // 0..10 s, 0.25 s bins
std::vector<double> laneChangeDurationEdgesS();  // 0..11 s, 0.5 s bins
std::vector<double> jerkEdgesMps3();             // −2..2 m/s³, 0.05 m/s³ bins
std::vector<double> relativeSpeedEdgesMps();     // −10..10 m/s, 0.25 m/s bins
std::vector<double> spaceHeadwayEdgesM();        // 0..120 m, 2 m bins
std::vector<double> periodEdgesS();              // 0..120 s, 2 s bins
std::vector<double> amplitudeEdgesMps();         // 0..12 m/s, 0.25 m/s bins

// Everything the report compares, measured on one (pooled) file.
struct RealismStats {
  std::int64_t rows = 0;
  std::int64_t vehicles = 0;
  NoiseSignature noise;
  ResidualAutocorrelation residual;
  Distribution speed_mps;                            // v_Vel
  Distribution accel_mps2;                           // v_Acc
  Distribution time_headway_s;                       // Time_Headway in (0, 9999)
  std::vector<Distribution> time_headway_by_band_s;  // per RealismOptions::headway_band_edges_mps
  // Traffic statistics (traffic_realism.h): smoothed Local_Y kinematics,
  // Space_Headway (front to front) by the same v_Vel bands, stop-and-go
  // and lane changes.
  Distribution traffic_speed_mps, traffic_accel_mps2, traffic_jerk_mps3;
  Distribution relative_speed_mps;
  Distribution space_headway_m;
  std::vector<Distribution> space_headway_by_band_m;
  std::vector<double> cloud_speed_mps, cloud_space_headway_m;  // every 10th frame, for the plot
  StopAndGo stop_and_go;
  Distribution period_s, amplitude_mps;
  SpaceTimeMap map;
  WaveSpeed wave;
  LaneChanges lane_changes;
  Distribution lane_change_duration_s;
};

// lane_width_ft: the site's lanes (RealismOptions' real or sim width).
RealismStats measureRealism(const std::vector<ngsim::Row>& rows, double lane_width_ft = 12.0,
                            const RealismOptions& options = {});

// Several files as one: vehicles are renumbered so that equal Vehicle_IDs of
// different files (different runs) stay different vehicles, and each file's
// frames follow the previous file's after a gap (300 s), so that runs of one
// scenario stand apart on the space-time map instead of overlaying.
std::vector<ngsim::Row> poolFiles(const std::vector<std::vector<ngsim::Row>>& files);

// Distances between two samples (empty sample: NaN).
double ksDistance(std::vector<double> a, std::vector<double> b);  // max |F_a − F_b|
double wasserstein1(std::vector<double> a, std::vector<double> b);  // ∫ |F_a − F_b| dx, in a's unit
double relativeDifference(double sim, double real);                 // (sim − real) / |real|

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// How far a simulated statistic is from the real one; only the fields of
// its kind are set.
struct Distance {
  double relative_difference = kNaN;  // scalar: (sim − real) / |real|
  double ks = kNaN;                   // distribution: max |CDF difference|
  double wasserstein = kNaN;          // distribution: W1, in the statistic's unit
  double max_abs_difference = kNaN;   // curve: max over lags ≥ 1 of |sim − real|
};

enum class StatisticKind { kScalar, kDistribution, kCurve };

struct StatisticComparison {
  std::string name;  // e.g. "noise.accel_std_mps2", "speed_mps", "time_headway_s.speed_5-10"
  std::string unit;
  StatisticKind kind = StatisticKind::kScalar;
  // Scalar: the value; distribution: the mean; curve: the value at 1 s lag.
  double real = kNaN, observed = kNaN, truth = kNaN;     // truth NaN when not given
  std::int64_t real_n = 0, observed_n = 0, truth_n = 0;  // samples behind it
  Distance observed_distance, truth_distance;
};

struct RealismReport {
  std::vector<StatisticComparison> statistics;
  bool has_truth = false;
  // Throws std::out_of_range for an unknown name.
  const StatisticComparison& at(const std::string& name) const;
};

// truth may be null (no ground-truth file given).
RealismReport compareRealism(const RealismStats& real, const RealismStats& observed,
                             const RealismStats* truth, const RealismOptions& options = {});

// Input paths recorded in realism.json.
struct RealismInputs {
  std::string real;
  std::vector<std::string> observed;
  std::vector<std::string> truth;
  // Names of the two simulated sources in the plots and the table.
  std::string observed_label = "observed";
  std::string truth_label = "truth";
};

// Writes DIR/realism.json (version, inputs, options, every statistic and the
// curves and histograms behind it), DIR/realism.md (the table) and the PNGs
// (noise_signature, residual_acf_along/across, speed, accel, time_headway,
// time_headway_speed_*, lane_change_rate, lane_change_duration), all
// atomically. Returns the Markdown.
std::string writeRealismReport(const std::filesystem::path& dir, const RealismReport& report,
                               const RealismStats& real, const RealismStats& observed,
                               const RealismStats* truth, const RealismInputs& inputs,
                               const RealismOptions& options = {});

}  // namespace iaknn::eval
