#include "eval/realism.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <tuple>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/error.h"
#include "core/units.h"
#include "eval/plot.h"

namespace iaknn::eval {
namespace {

// Welford's running variance: stable for the large, near-cancelling sums of
// second differences.
struct RunningStd {
  std::int64_t n = 0;
  double mean = 0.0, m2 = 0.0;
  void add(double x) {
    ++n;
    const double d = x - mean;
    mean += d / static_cast<double>(n);
    m2 += d * (x - mean);
  }
  double std() const { return n > 1 ? std::sqrt(m2 / static_cast<double>(n)) : 0.0; }
};

constexpr double kFrameS = 0.1;  // NGSIM's 10 Hz

}  // namespace

NoiseSignature noiseSignature(const std::vector<ngsim::Row>& rows) {
  using units::feetToMetres;
  NoiseSignature s;
  RunningStd acc, d2y, d2x, vres;
  std::int64_t clipped = 0;
  for (const Track& run : contiguousRuns(rows)) {
    for (std::size_t k = 0; k < run.size(); ++k) {
      const ngsim::Row& r = *run[k];
      acc.add(feetToMetres(r.acc_ftps2));
      if (std::abs(r.acc_ftps2) >= kAccelClipFtps2) ++clipped;
      if (k < 1) continue;
      const ngsim::Row& p = *run[k - 1];
      vres.add(feetToMetres(r.local_y_ft - p.local_y_ft) / 0.1 - feetToMetres(r.vel_ftps));
      if (k < 2) continue;
      const ngsim::Row& q = *run[k - 2];
      d2y.add(feetToMetres(r.local_y_ft - 2.0 * p.local_y_ft + q.local_y_ft));
      d2x.add(feetToMetres(r.local_x_ft - 2.0 * p.local_x_ft + q.local_x_ft));
    }
  }
  s.rows = acc.n;
  s.pairs = vres.n;
  s.triples = d2y.n;
  s.accel_clip_share = acc.n ? static_cast<double>(clipped) / static_cast<double>(acc.n) : 0.0;
  s.accel_std_mps2 = acc.std();
  s.d2_local_y_std_m = d2y.std();
  s.d2_local_x_std_m = d2x.std();
  s.speed_residual_std_mps = vres.std();
  return s;
}

namespace {

// Residuals value − SG fit at every point of a run with a full centred window.
std::vector<double> fitResiduals(const std::vector<double>& v, const std::vector<double>& w) {
  const int window = static_cast<int>(w.size());
  const int n = static_cast<int>(v.size());
  std::vector<double> out;
  for (int k = window / 2; k + window / 2 < n; ++k) {
    double fit = 0.0;
    for (int j = 0; j < window; ++j) fit += w[j] * v[k - window / 2 + j];
    out.push_back(v[k] - fit);
  }
  return out;
}

// Pooled autocorrelation of residual segments at lags 0..max_lag: each lag's
// mean product over the pairs that exist (within one segment), over the mean
// square; the pooled mean is subtracted first. Fills std_m with the rms.
std::vector<double> pooledAutocorrelation(const std::vector<std::vector<double>>& segments,
                                          int max_lag, double* std_m) {
  double sum = 0.0;
  std::int64_t n = 0;
  for (const auto& s : segments) {
    for (double r : s) sum += r;
    n += static_cast<std::int64_t>(s.size());
  }
  std::vector<double> acf(max_lag + 1, kNaN);
  *std_m = kNaN;
  if (n < 2) return acf;
  const double mean = sum / static_cast<double>(n);
  std::vector<double> prod(max_lag + 1, 0.0);
  std::vector<std::int64_t> count(max_lag + 1, 0);
  for (const auto& s : segments) {
    for (std::size_t k = 0; k < s.size(); ++k) {
      for (int lag = 0; lag <= max_lag && k + lag < s.size(); ++lag) {
        prod[lag] += (s[k] - mean) * (s[k + lag] - mean);
        ++count[lag];
      }
    }
  }
  const double var = prod[0] / static_cast<double>(count[0]);
  *std_m = std::sqrt(var);
  if (var <= 0.0) return acf;
  for (int lag = 0; lag <= max_lag; ++lag) {
    if (count[lag] > 0) acf[lag] = prod[lag] / static_cast<double>(count[lag]) / var;
  }
  return acf;
}

std::vector<double> uniformEdges(double lo, double hi, double step) {
  std::vector<double> e;
  const int n = static_cast<int>(std::lround((hi - lo) / step));
  for (int i = 0; i <= n; ++i) e.push_back(lo + step * i);
  return e;
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// "0_5", "5_10", ..., "20_up": band names usable in keys and file names.
std::vector<std::string> bandNames(const std::vector<double>& edges) {
  std::vector<std::string> names;
  for (std::size_t i = 0; i < edges.size(); ++i) {
    names.push_back(fmt("%g", edges[i]) + "_" +
                    (i + 1 < edges.size() ? fmt("%g", edges[i + 1]) : "up"));
  }
  return names;
}

}  // namespace

std::vector<double> savitzkyGolayQuadraticWeights(int window_frames) {
  return savitzkyGolayWeights(window_frames, 0);
}

ResidualAutocorrelation residualAutocorrelation(const std::vector<ngsim::Row>& rows,
                                                const RealismOptions& options) {
  using units::feetToMetres;
  const std::vector<double> w = savitzkyGolayQuadraticWeights(options.fit_window_frames);
  if (options.min_run_frames < options.fit_window_frames || options.max_lag_frames < 0) {
    throw InputError(
        "realism options: min_run_frames must be >= fit_window_frames and max_lag_frames >= 0");
  }
  ResidualAutocorrelation out;
  std::vector<std::vector<double>> along, across;
  for (const Track& run : contiguousRuns(rows)) {
    if (static_cast<int>(run.size()) < options.min_run_frames) continue;
    std::vector<double> y, x;
    for (const ngsim::Row* r : run) {
      y.push_back(feetToMetres(r->local_y_ft));
      x.push_back(feetToMetres(r->local_x_ft));
    }
    along.push_back(fitResiduals(y, w));
    across.push_back(fitResiduals(x, w));
    out.residuals += static_cast<std::int64_t>(along.back().size());
    ++out.runs;
  }
  out.along = pooledAutocorrelation(along, options.max_lag_frames, &out.along_std_m);
  out.across = pooledAutocorrelation(across, options.max_lag_frames, &out.across_std_m);
  return out;
}

std::vector<double> Distribution::centres() const {
  std::vector<double> c;
  for (std::size_t i = 0; i + 1 < edges.size(); ++i) c.push_back(0.5 * (edges[i] + edges[i + 1]));
  return c;
}

std::vector<double> Distribution::density() const {
  std::vector<double> d;
  const double n = static_cast<double>(samples.size());
  for (std::size_t i = 0; i < counts.size(); ++i) {
    d.push_back(n > 0 ? static_cast<double>(counts[i]) / (n * (edges[i + 1] - edges[i])) : kNaN);
  }
  return d;
}

double Distribution::mean() const {
  if (samples.empty()) return kNaN;
  double s = 0.0;
  for (double v : samples) s += v;
  return s / static_cast<double>(samples.size());
}

double Distribution::quantile(double p) const {
  if (samples.empty()) return kNaN;
  std::vector<double> v = samples;
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(p, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(std::floor(pos));
  if (i + 1 >= v.size()) return v.back();
  return v[i] + (pos - static_cast<double>(i)) * (v[i + 1] - v[i]);
}

Distribution makeDistribution(std::vector<double> samples, std::vector<double> edges) {
  if (edges.size() < 2 || !std::is_sorted(edges.begin(), edges.end())) {
    throw std::invalid_argument("makeDistribution: edges must be ascending, at least two");
  }
  Distribution d;
  d.samples = std::move(samples);
  d.edges = std::move(edges);
  d.counts.assign(d.edges.size() - 1, 0);
  for (double v : d.samples) {
    if (v < d.edges.front()) {
      ++d.below;
    } else if (v >= d.edges.back()) {
      ++d.above;
    } else {
      const auto it = std::upper_bound(d.edges.begin(), d.edges.end(), v);
      ++d.counts[static_cast<std::size_t>(it - d.edges.begin()) - 1];
    }
  }
  return d;
}

std::vector<double> speedEdgesMps() { return uniformEdges(0.0, 40.0, 1.0); }
std::vector<double> accelEdgesMps2() { return uniformEdges(-6.0, 6.0, 0.25); }
std::vector<double> timeHeadwayEdgesS() { return uniformEdges(0.0, 10.0, 0.25); }
std::vector<double> laneChangeDurationEdgesS() { return uniformEdges(0.0, 11.0, 0.5); }
std::vector<double> jerkEdgesMps3() { return uniformEdges(-2.0, 2.0, 0.05); }
std::vector<double> relativeSpeedEdgesMps() { return uniformEdges(-10.0, 10.0, 0.25); }
std::vector<double> spaceHeadwayEdgesM() { return uniformEdges(0.0, 120.0, 2.0); }
std::vector<double> periodEdgesS() { return uniformEdges(0.0, 120.0, 2.0); }
std::vector<double> amplitudeEdgesMps() { return uniformEdges(0.0, 12.0, 0.25); }

namespace {

// Band index of speed v on ascending edges (the last band open-ended); −1
// below the first edge.
int bandOf(const std::vector<double>& edges, double v) {
  return static_cast<int>(std::upper_bound(edges.begin(), edges.end(), v) - edges.begin()) - 1;
}

// The column-level measures: v_Vel, v_Acc, the two headways by v_Vel band
// and the gap–speed cloud.
void measureColumns(const std::vector<ngsim::Row>& rows, const RealismOptions& options,
                    RealismStats* s) {
  using units::feetToMetres;
  std::vector<std::int64_t> ids;
  std::vector<double> speed, accel, headway, gap;
  const auto& bands = options.headway_band_edges_mps;
  std::vector<std::vector<double>> time_by_band(bands.size()), gap_by_band(bands.size());
  for (const auto& r : rows) {
    ids.push_back(r.vehicle_id);
    const double v = feetToMetres(r.vel_ftps);
    speed.push_back(v);
    accel.push_back(feetToMetres(r.acc_ftps2));
    const int band = bandOf(bands, v);
    // NGSIM writes Space_Headway 0 without a leader.
    if (r.space_headway_ft > 0.0) {
      const double g = feetToMetres(r.space_headway_ft);
      gap.push_back(g);
      if (band >= 0) gap_by_band[static_cast<std::size_t>(band)].push_back(g);
      if (r.frame_id % 10 == 0) {
        s->cloud_speed_mps.push_back(v);
        s->cloud_space_headway_m.push_back(g);
      }
    }
    // Time_Headway 0 without a leader and 9999.99 when stopped behind one.
    if (r.time_headway_s <= 0.0 || r.time_headway_s >= 9999.0) continue;
    headway.push_back(r.time_headway_s);
    if (band >= 0) time_by_band[static_cast<std::size_t>(band)].push_back(r.time_headway_s);
  }
  std::sort(ids.begin(), ids.end());
  s->vehicles = std::unique(ids.begin(), ids.end()) - ids.begin();
  s->speed_mps = makeDistribution(std::move(speed), speedEdgesMps());
  s->accel_mps2 = makeDistribution(std::move(accel), accelEdgesMps2());
  s->time_headway_s = makeDistribution(std::move(headway), timeHeadwayEdgesS());
  s->space_headway_m = makeDistribution(std::move(gap), spaceHeadwayEdgesM());
  for (auto& b : time_by_band)
    s->time_headway_by_band_s.push_back(makeDistribution(std::move(b), timeHeadwayEdgesS()));
  for (auto& b : gap_by_band)
    s->space_headway_by_band_m.push_back(makeDistribution(std::move(b), spaceHeadwayEdgesM()));
}

}  // namespace

RealismStats measureRealism(const std::vector<ngsim::Row>& rows, double lane_width_ft,
                            const RealismOptions& options) {
  validate(options.traffic);
  RealismStats s;
  s.rows = static_cast<std::int64_t>(rows.size());
  measureColumns(rows, options, &s);
  s.noise = noiseSignature(rows);
  s.residual = residualAutocorrelation(rows, options);
  Kinematics k = smoothedKinematics(rows, options.traffic);
  s.traffic_speed_mps = makeDistribution(std::move(k.speed_mps), speedEdgesMps());
  s.traffic_accel_mps2 = makeDistribution(std::move(k.accel_mps2), accelEdgesMps2());
  s.traffic_jerk_mps3 = makeDistribution(std::move(k.jerk_mps3), jerkEdgesMps3());
  s.relative_speed_mps =
      makeDistribution(std::move(k.relative_speed_mps), relativeSpeedEdgesMps());
  s.stop_and_go = stopAndGo(rows, options.traffic);
  s.period_s = makeDistribution(s.stop_and_go.period_s, periodEdgesS());
  s.amplitude_mps = makeDistribution(s.stop_and_go.amplitude_mps, amplitudeEdgesMps());
  s.map = spaceTimeMap(rows, options.traffic);
  s.wave = waveSpeed(s.map, options.traffic);
  s.lane_changes = laneChanges(rows, lane_width_ft, options.traffic);
  s.lane_change_duration_s =
      makeDistribution(s.lane_changes.durations_s, laneChangeDurationEdgesS());
  return s;
}

// Longer than the longest lag the wave speed looks at (180 m at 1 m/s).
constexpr std::int64_t kPoolGapFrames = 3000;

std::vector<ngsim::Row> poolFiles(const std::vector<std::vector<ngsim::Row>>& files) {
  std::vector<ngsim::Row> out;
  bool first = true;
  std::int64_t next_free = 0;   // smallest id above every id given out so far
  std::int64_t next_frame = 0;  // first frame a later file may use
  for (const auto& file : files) {
    if (file.empty()) continue;
    std::int64_t lo = file.front().vehicle_id, hi = lo;
    std::int64_t f_lo = file.front().frame_id, f_hi = f_lo;
    for (const auto& r : file) {
      lo = std::min(lo, r.vehicle_id);
      hi = std::max(hi, r.vehicle_id);
      f_lo = std::min(f_lo, r.frame_id);
      f_hi = std::max(f_hi, r.frame_id);
    }
    // The first file keeps its ids and frames; later ones start above
    // everything so far, their frames kPoolGapFrames after the last file's,
    // so that runs of one scenario do not overlay on the space-time map.
    const std::int64_t shift = first ? 0 : next_free - lo;
    const std::int64_t frame_shift = first ? 0 : next_frame - f_lo;
    for (ngsim::Row r : file) {
      r.vehicle_id += shift;
      if (r.preceding != 0) r.preceding += shift;
      if (r.following != 0) r.following += shift;
      r.frame_id += frame_shift;
      r.global_time_ms += 100 * frame_shift;
      out.push_back(r);
    }
    next_free = std::max(next_free, hi + shift + 1);
    next_frame = std::max(next_frame, f_hi + frame_shift + 1 + kPoolGapFrames);
    first = false;
  }
  return out;
}

double ksDistance(std::vector<double> a, std::vector<double> b) {
  if (a.empty() || b.empty()) return kNaN;
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  const double na = static_cast<double>(a.size()), nb = static_cast<double>(b.size());
  std::size_t i = 0, j = 0;
  double d = 0.0;
  // Both CDFs step at each distinct value; ties advance together.
  while (i < a.size() && j < b.size()) {
    const double x = std::min(a[i], b[j]);
    while (i < a.size() && a[i] <= x) ++i;
    while (j < b.size() && b[j] <= x) ++j;
    d = std::max(d, std::abs(static_cast<double>(i) / na - static_cast<double>(j) / nb));
  }
  return d;
}

double wasserstein1(std::vector<double> a, std::vector<double> b) {
  if (a.empty() || b.empty()) return kNaN;
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  const double na = static_cast<double>(a.size()), nb = static_cast<double>(b.size());
  const double inf = std::numeric_limits<double>::infinity();
  std::size_t i = 0, j = 0;
  double w = 0.0, prev = 0.0;
  bool started = false;
  // W1 = ∫ |F_a − F_b| dx, both CDFs constant between consecutive values.
  while (i < a.size() || j < b.size()) {
    const double x = std::min(i < a.size() ? a[i] : inf, j < b.size() ? b[j] : inf);
    if (started)
      w += std::abs(static_cast<double>(i) / na - static_cast<double>(j) / nb) * (x - prev);
    while (i < a.size() && a[i] <= x) ++i;
    while (j < b.size() && b[j] <= x) ++j;
    prev = x;
    started = true;
  }
  return w;
}

double relativeDifference(double sim, double real) {
  if (!std::isfinite(sim) || !std::isfinite(real)) return kNaN;
  if (real == 0.0) return sim == 0.0 ? 0.0 : kNaN;
  return (sim - real) / std::abs(real);
}

const StatisticComparison& RealismReport::at(const std::string& name) const {
  for (const auto& s : statistics) {
    if (s.name == name) return s;
  }
  throw std::out_of_range("realism report: no statistic '" + name + "'");
}

namespace {

// The statistics in report order, each read the same way from every source.
struct ScalarSpec {
  std::string name, unit;
  std::function<double(const RealismStats&)> value;
  std::function<std::int64_t(const RealismStats&)> n;
};

const std::vector<ScalarSpec>& scalarSpecs() {
  static const std::vector<ScalarSpec> specs = {
      {"noise.accel_clip_share", "share",
       [](const RealismStats& s) { return s.noise.accel_clip_share; },
       [](const RealismStats& s) { return s.noise.rows; }},
      {"noise.accel_std_mps2", "m/s²", [](const RealismStats& s) { return s.noise.accel_std_mps2; },
       [](const RealismStats& s) { return s.noise.rows; }},
      {"noise.d2_local_y_std_m", "m",
       [](const RealismStats& s) { return s.noise.d2_local_y_std_m; },
       [](const RealismStats& s) { return s.noise.triples; }},
      {"noise.d2_local_x_std_m", "m",
       [](const RealismStats& s) { return s.noise.d2_local_x_std_m; },
       [](const RealismStats& s) { return s.noise.triples; }},
      {"noise.speed_residual_std_mps", "m/s",
       [](const RealismStats& s) { return s.noise.speed_residual_std_mps; },
       [](const RealismStats& s) { return s.noise.pairs; }},
      {"residual.along_std_m", "m", [](const RealismStats& s) { return s.residual.along_std_m; },
       [](const RealismStats& s) { return s.residual.residuals; }},
      {"residual.across_std_m", "m", [](const RealismStats& s) { return s.residual.across_std_m; },
       [](const RealismStats& s) { return s.residual.residuals; }},
      {"lane_change.per_vehicle_km", "1/veh-km",
       [](const RealismStats& s) { return s.lane_changes.per_vehicle_km; },
       [](const RealismStats& s) { return s.lane_changes.changes; }},
      {"lane_change.per_vehicle_h", "1/veh-h",
       [](const RealismStats& s) { return s.lane_changes.per_vehicle_h; },
       [](const RealismStats& s) { return s.lane_changes.changes; }},
      {"stop_and_go.congested_share", "share",
       [](const RealismStats& s) {
         return s.stop_and_go.runs ? static_cast<double>(s.stop_and_go.congested_runs) /
                                         static_cast<double>(s.stop_and_go.runs)
                                   : kNaN;
       },
       [](const RealismStats& s) { return s.stop_and_go.runs; }},
      {"stop_and_go.wave_speed_mps", "m/s (< 0 upstream)",
       [](const RealismStats& s) { return s.wave.speed_mps; },
       [](const RealismStats& s) { return static_cast<std::int64_t>(s.map.nx) * s.map.nt; }},
  };
  return specs;
}

// p10 / p50 / p90 of the time and space headway in each speed band.
std::vector<ScalarSpec> quantileSpecs(const RealismOptions& options) {
  std::vector<ScalarSpec> specs;
  const auto names = bandNames(options.headway_band_edges_mps);
  using Bands = std::vector<Distribution> RealismStats::*;
  for (const auto& [prefix, unit, bands] :
       {std::tuple<std::string, std::string, Bands>{"time_headway_s", "s",
                                                    &RealismStats::time_headway_by_band_s},
        std::tuple<std::string, std::string, Bands>{"space_headway_m", "m",
                                                    &RealismStats::space_headway_by_band_m}}) {
    for (std::size_t i = 0; i < names.size(); ++i) {
      for (int p : {10, 50, 90}) {
        specs.push_back(
            {prefix + ".speed_" + names[i] + ".p" + std::to_string(p), unit,
             [bands = bands, i, p](const RealismStats& s) {
               return i < (s.*bands).size() ? (s.*bands)[i].quantile(p / 100.0) : kNaN;
             },
             [bands = bands, i](const RealismStats& s) {
               return i < (s.*bands).size()
                          ? static_cast<std::int64_t>((s.*bands)[i].samples.size())
                          : std::int64_t{0};
             }});
      }
    }
  }
  return specs;
}

// Distributions by name, in report order (headway bands from the options).
std::vector<std::pair<std::string, const Distribution*>> distributionsOf(
    const RealismStats& s, const RealismOptions& options) {
  std::vector<std::pair<std::string, const Distribution*>> d = {
      {"speed_mps", &s.speed_mps},
      {"accel_mps2", &s.accel_mps2},
      {"time_headway_s", &s.time_headway_s}};
  const auto names = bandNames(options.headway_band_edges_mps);
  for (std::size_t i = 0; i < s.time_headway_by_band_s.size() && i < names.size(); ++i) {
    d.emplace_back("time_headway_s.speed_" + names[i], &s.time_headway_by_band_s[i]);
  }
  d.emplace_back("space_headway_m", &s.space_headway_m);
  for (std::size_t i = 0; i < s.space_headway_by_band_m.size() && i < names.size(); ++i) {
    d.emplace_back("space_headway_m.speed_" + names[i], &s.space_headway_by_band_m[i]);
  }
  d.emplace_back("traffic.speed_mps", &s.traffic_speed_mps);
  d.emplace_back("traffic.accel_mps2", &s.traffic_accel_mps2);
  d.emplace_back("traffic.jerk_mps3", &s.traffic_jerk_mps3);
  d.emplace_back("traffic.relative_speed_mps", &s.relative_speed_mps);
  d.emplace_back("stop_and_go.period_s", &s.period_s);
  d.emplace_back("stop_and_go.amplitude_mps", &s.amplitude_mps);
  d.emplace_back("lane_change.duration_s", &s.lane_change_duration_s);
  return d;
}

// The unit of a distribution from the suffix of its own name segment:
// "traffic.jerk_mps3", "space_headway_m.speed_5_10", "stop_and_go.period_s".
std::string unitOf(const std::string& name) {
  std::string seg = name;
  auto dot = seg.rfind('.');
  if (dot != std::string::npos && seg.compare(dot + 1, 6, "speed_") == 0 &&
      dot + 7 < seg.size() && std::isdigit(static_cast<unsigned char>(seg[dot + 7])))
    seg = seg.substr(0, dot);  // a speed band: the unit is the segment before
  dot = seg.rfind('.');
  if (dot != std::string::npos) seg = seg.substr(dot + 1);
  const auto ends = [&](const std::string& suffix) {
    return seg.size() >= suffix.size() &&
           seg.compare(seg.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  if (ends("_mps3")) return "m/s³";
  if (ends("_mps2")) return "m/s²";
  if (ends("_mps")) return "m/s";
  if (ends("_m")) return "m";
  return "s";
}

constexpr int kOneSecondLag = 10;

double at1s(const std::vector<double>& acf) {
  if (acf.empty()) return kNaN;
  return acf[std::min<std::size_t>(kOneSecondLag, acf.size() - 1)];
}

double maxAbsDifference(const std::vector<double>& sim, const std::vector<double>& real) {
  double d = kNaN;
  for (std::size_t k = 1; k < std::min(sim.size(), real.size()); ++k) {
    if (!std::isfinite(sim[k]) || !std::isfinite(real[k])) continue;
    const double v = std::abs(sim[k] - real[k]);
    d = std::isfinite(d) ? std::max(d, v) : v;
  }
  return d;
}

}  // namespace

RealismReport compareRealism(const RealismStats& real, const RealismStats& observed,
                             const RealismStats* truth, const RealismOptions& options) {
  RealismReport report;
  report.has_truth = truth != nullptr;
  std::vector<ScalarSpec> scalars = scalarSpecs();
  for (auto& q : quantileSpecs(options)) scalars.push_back(std::move(q));
  for (const auto& spec : scalars) {
    StatisticComparison c;
    c.name = spec.name;
    c.unit = spec.unit;
    c.kind = StatisticKind::kScalar;
    c.real = spec.value(real);
    c.real_n = spec.n(real);
    c.observed = spec.value(observed);
    c.observed_n = spec.n(observed);
    c.observed_distance.relative_difference = relativeDifference(c.observed, c.real);
    if (truth) {
      c.truth = spec.value(*truth);
      c.truth_n = spec.n(*truth);
      c.truth_distance.relative_difference = relativeDifference(c.truth, c.real);
    }
    report.statistics.push_back(c);
  }
  const auto curve = [&](const std::string& name,
                         const std::vector<double> ResidualAutocorrelation::*acf) {
    StatisticComparison c;
    c.name = name;
    c.unit = "1 (at 1 s lag)";
    c.kind = StatisticKind::kCurve;
    c.real = at1s(real.residual.*acf);
    c.real_n = real.residual.residuals;
    c.observed = at1s(observed.residual.*acf);
    c.observed_n = observed.residual.residuals;
    c.observed_distance.max_abs_difference =
        maxAbsDifference(observed.residual.*acf, real.residual.*acf);
    if (truth) {
      c.truth = at1s(truth->residual.*acf);
      c.truth_n = truth->residual.residuals;
      c.truth_distance.max_abs_difference =
          maxAbsDifference(truth->residual.*acf, real.residual.*acf);
    }
    report.statistics.push_back(c);
  };
  curve("residual.along_acf", &ResidualAutocorrelation::along);
  curve("residual.across_acf", &ResidualAutocorrelation::across);
  const auto r = distributionsOf(real, options);
  const auto o = distributionsOf(observed, options);
  const std::vector<std::pair<std::string, const Distribution*>> t =
      truth ? distributionsOf(*truth, options)
            : std::vector<std::pair<std::string, const Distribution*>>{};
  for (std::size_t i = 0; i < r.size(); ++i) {
    StatisticComparison c;
    c.name = r[i].first;
    c.unit = unitOf(c.name);
    c.kind = StatisticKind::kDistribution;
    c.real = r[i].second->mean();
    c.real_n = static_cast<std::int64_t>(r[i].second->samples.size());
    c.observed = o[i].second->mean();
    c.observed_n = static_cast<std::int64_t>(o[i].second->samples.size());
    c.observed_distance.ks = ksDistance(o[i].second->samples, r[i].second->samples);
    c.observed_distance.wasserstein = wasserstein1(o[i].second->samples, r[i].second->samples);
    if (truth) {
      c.truth = t[i].second->mean();
      c.truth_n = static_cast<std::int64_t>(t[i].second->samples.size());
      c.truth_distance.ks = ksDistance(t[i].second->samples, r[i].second->samples);
      c.truth_distance.wasserstein = wasserstein1(t[i].second->samples, r[i].second->samples);
    }
    report.statistics.push_back(c);
  }
  return report;
}

namespace {

const char* kindName(StatisticKind k) {
  switch (k) {
    case StatisticKind::kScalar:
      return "scalar";
    case StatisticKind::kDistribution:
      return "distribution";
    case StatisticKind::kCurve:
      return "curve";
  }
  return "scalar";
}

// NaN as null (JSON has no NaN).
nlohmann::ordered_json number(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}

nlohmann::ordered_json distanceJson(const Distance& d, StatisticKind kind) {
  switch (kind) {
    case StatisticKind::kScalar:
      return {{"relative_difference", number(d.relative_difference)}};
    case StatisticKind::kDistribution:
      return {{"ks", number(d.ks)}, {"wasserstein", number(d.wasserstein)}};
    case StatisticKind::kCurve:
      return {{"max_abs_difference", number(d.max_abs_difference)}};
  }
  return {};
}

std::vector<nlohmann::ordered_json> numbers(const std::vector<double>& v) {
  std::vector<nlohmann::ordered_json> out;
  for (double x : v) out.push_back(number(x));
  return out;
}

nlohmann::ordered_json histogramJson(const Distribution& d) {
  return {{"n", d.samples.size()}, {"mean", number(d.mean())}, {"edges", d.edges},
          {"counts", d.counts},    {"below", d.below},         {"above", d.above}};
}

nlohmann::ordered_json statsJson(const RealismStats& s, const RealismOptions& options) {
  std::vector<nlohmann::ordered_json> along, across;
  for (double v : s.residual.along) along.push_back(number(v));
  for (double v : s.residual.across) across.push_back(number(v));
  nlohmann::ordered_json hist = nlohmann::ordered_json::object();
  for (const auto& [name, d] : distributionsOf(s, options)) hist[name] = histogramJson(*d);
  return {
      {"rows", s.rows},
      {"vehicles", s.vehicles},
      {"noise_signature",
       {{"accel_clip_share", s.noise.accel_clip_share},
        {"accel_std_mps2", s.noise.accel_std_mps2},
        {"d2_local_y_std_m", s.noise.d2_local_y_std_m},
        {"d2_local_x_std_m", s.noise.d2_local_x_std_m},
        {"speed_residual_std_mps", s.noise.speed_residual_std_mps},
        {"rows", s.noise.rows},
        {"pairs", s.noise.pairs},
        {"triples", s.noise.triples}}},
      {"residual",
       {{"along_std_m", number(s.residual.along_std_m)},
        {"across_std_m", number(s.residual.across_std_m)},
        {"residuals", s.residual.residuals},
        {"runs", s.residual.runs},
        {"lag_frames_dt_s", kFrameS},
        {"along_acf", along},
        {"across_acf", across}}},
      {"stop_and_go",
       {{"runs", s.stop_and_go.runs},
        {"congested_runs", s.stop_and_go.congested_runs},
        {"wave_speed_mps", number(s.wave.speed_mps)},
        {"wave_correlation", number(s.wave.correlation)},
        {"wave_candidates_mps", s.wave.candidates_mps},
        {"wave_correlations", numbers(s.wave.correlations)}}},
      {"space_time_map",
       {{"cell_m", s.map.cell_m},
        {"cell_s", s.map.cell_s},
        {"x0_m", s.map.x0_m},
        {"t0_s", s.map.t0_s},
        {"nx", s.map.nx},
        {"nt", s.map.nt},
        {"speed_mps_x_major", numbers(s.map.speed_mps)}}},
      {"lane_changes",
       {{"changes", s.lane_changes.changes},
        {"lane_id_changes", s.lane_changes.lane_id_changes},
        {"distance_km", s.lane_changes.distance_km},
        {"time_h", s.lane_changes.time_h},
        {"per_vehicle_km", number(s.lane_changes.per_vehicle_km)},
        {"per_vehicle_h", number(s.lane_changes.per_vehicle_h)}}},
      {"histograms", hist},
  };
}

nlohmann::ordered_json trafficOptionsJson(const TrafficOptions& o) {
  return {{"smoothing_window_frames", o.smoothing_window_frames},
          {"gap_window_frames", o.gap_window_frames},
          {"leader_jump_m", o.leader_jump_m},
          {"congestion_speed_mps", o.congestion_speed_mps},
          {"min_period_s", o.min_period_s},
          {"period_step_s", o.period_step_s},
          {"map_cell_m", o.map_cell_m},
          {"map_cell_s", o.map_cell_s},
          {"wave_separations_m", o.wave_separations_m},
          {"wave_speed_min_mps", o.wave_speed_min_mps},
          {"wave_speed_max_mps", o.wave_speed_max_mps},
          {"wave_speed_step_mps", o.wave_speed_step_mps},
          {"wave_slow_fraction", o.wave_slow_fraction},
          {"min_wave_pairs", o.min_wave_pairs},
          {"lane_hysteresis_m", o.lane_hysteresis_m},
          {"lateral_smoothing_frames", o.lateral_smoothing_frames},
          {"lateral_speed_threshold_mps", o.lateral_speed_threshold_mps},
          {"max_side_s", o.max_side_s}};
}

std::string cell(double v) { return std::isfinite(v) ? fmt("%.4g", v) : "n/a"; }

std::string distanceCell(const Distance& d, StatisticKind kind) {
  switch (kind) {
    case StatisticKind::kScalar:
      return std::isfinite(d.relative_difference) ? fmt("%+.1f %%", 100.0 * d.relative_difference)
                                                  : "n/a";
    case StatisticKind::kDistribution:
      return "KS " + cell(d.ks) + ", W1 " + cell(d.wasserstein);
    case StatisticKind::kCurve:
      return "max abs " + cell(d.max_abs_difference);
  }
  return "";
}

// Real solid (colour 0), observed solid (1), truth dashed (2): the
// dashed style has gaps, which hide the shape of the series it is on.
struct Source {
  std::string name;
  const RealismStats* stats;
  bool dashed;
  int colour;
};

void densityPlot(const std::filesystem::path& path, const std::string& title,
                 const std::string& x_label, const std::vector<Source>& sources,
                 const Distribution* (*pick)(const RealismStats&, std::size_t),
                 std::size_t index = 0) {
  std::vector<Series> series;
  for (const auto& src : sources) {
    const Distribution* d = pick(*src.stats, index);
    series.push_back({src.name, d->centres(), d->density(), src.dashed, src.colour});
  }
  writeLinePlot(path, title, x_label, "density", series);
}

// Bars of width 2·half centred at x[i], as one line series.
Series bars(const std::string& name, const std::vector<double>& x, const std::vector<double>& y,
            double half, int colour) {
  Series s{name, {}, {}, false, colour};
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double h = std::isfinite(y[i]) ? y[i] : 0.0;
    for (const auto& [px, py] : std::vector<std::pair<double, double>>{
             {x[i] - half, 0.0}, {x[i] - half, h}, {x[i] + half, h}, {x[i] + half, 0.0}}) {
      s.x.push_back(px);
      s.y.push_back(py);
    }
    s.x.push_back(x[i] + half);  // break the line between bars
    s.y.push_back(kNaN);
  }
  return s;
}

// p10 / p50 / p90 of a headway by speed band, one line per quantile and source.
void quantilePlot(const std::filesystem::path& path, const std::string& title,
                  const std::string& y_label, const std::vector<Source>& sources,
                  std::vector<Distribution> RealismStats::*bands, const RealismOptions& options) {
  const auto& edges = options.headway_band_edges_mps;
  std::vector<Series> series;
  for (const auto& src : sources) {
    for (int p : {10, 50, 90}) {
      Series s{p == 50 ? src.name + " p10/p50/p90" : "", {}, {}, p != 50, src.colour};
      for (std::size_t i = 0; i < (src.stats->*bands).size() && i < edges.size(); ++i) {
        s.x.push_back(i + 1 < edges.size() ? 0.5 * (edges[i] + edges[i + 1]) : edges[i] + 2.5);
        s.y.push_back((src.stats->*bands)[i].quantile(p / 100.0));
      }
      series.push_back(s);
    }
  }
  writeLinePlot(path, title, "speed band centre [m/s]", y_label, series);
}

void spaceTimePlot(const std::filesystem::path& path, const std::vector<Source>& sources) {
  std::vector<HeatmapPanel> panels;
  double hi = 1.0;
  for (const auto& src : sources) {
    const SpaceTimeMap& m = src.stats->map;
    if (m.nx == 0 || m.nt == 0) continue;
    for (double v : m.speed_mps) {
      if (std::isfinite(v)) hi = std::max(hi, v);
    }
    // Rows along the road (x major), columns in time: the map's own layout.
    panels.push_back({src.name, 0.0, m.nt * m.cell_s, m.x0_m, m.x0_m + m.nx * m.cell_m, m.nt, m.nx,
                      m.speed_mps});
  }
  if (panels.empty()) return;
  writeHeatmaps(path, "space-time speed (mean smoothed speed per cell; grey: no vehicle)",
                "time [s]", "Local_Y [m]", "m/s", panels, 0.0, std::ceil(hi / 5.0) * 5.0);
}

void writeTrafficPlots(const std::filesystem::path& dir, const std::vector<Source>& sources,
                       const RealismOptions& options) {
  using Pick = const Distribution* (*)(const RealismStats&, std::size_t);
  const std::vector<std::tuple<std::string, std::string, std::string, Pick>> plots = {
      {"traffic_speed.png", "speed from smoothed Local_Y", "speed [m/s]",
       [](const RealismStats& s, std::size_t) { return &s.traffic_speed_mps; }},
      {"traffic_accel.png", "acceleration from smoothed Local_Y", "acceleration [m/s2]",
       [](const RealismStats& s, std::size_t) { return &s.traffic_accel_mps2; }},
      {"jerk.png", "jerk from smoothed Local_Y", "jerk [m/s3]",
       [](const RealismStats& s, std::size_t) { return &s.traffic_jerk_mps3; }},
      {"relative_speed.png", "relative speed to the leader (slope of Space_Headway)",
       "v_leader - v [m/s]",
       [](const RealismStats& s, std::size_t) { return &s.relative_speed_mps; }},
      {"space_headway.png", "space headway (Space_Headway, front to front), all speeds",
       "space headway [m]", [](const RealismStats& s, std::size_t) { return &s.space_headway_m; }},
      {"stop_and_go_period.png", "dominant period of congested vehicles' speed", "period [s]",
       [](const RealismStats& s, std::size_t) { return &s.period_s; }},
      {"stop_and_go_amplitude.png", "speed oscillation amplitude of congested vehicles",
       "amplitude [m/s]", [](const RealismStats& s, std::size_t) { return &s.amplitude_mps; }},
  };
  for (const auto& [file, title, x_label, pick] : plots)
    densityPlot(dir / file, title, x_label, sources, pick);
  const auto names = bandNames(options.headway_band_edges_mps);
  for (std::size_t i = 0; i < sources[0].stats->space_headway_by_band_m.size(); ++i) {
    std::string label = names[i];
    std::replace(label.begin(), label.end(), '_', '-');
    densityPlot(
        dir / ("space_headway_speed_" + names[i] + ".png"),
        "space headway at speed " + label + " m/s", "space headway [m]", sources,
        [](const RealismStats& s, std::size_t b) { return &s.space_headway_by_band_m[b]; }, i);
  }
  quantilePlot(dir / "time_headway_quantiles.png", "time headway by speed band",
               "time headway [s]", sources, &RealismStats::time_headway_by_band_s, options);
  quantilePlot(dir / "space_headway_quantiles.png", "space headway by speed band",
               "space headway [m]", sources, &RealismStats::space_headway_by_band_m, options);
  // The car-following cloud, at most 4,000 points a source.
  std::vector<Series> cloud;
  for (const auto& src : sources) {
    Series s{src.name, {}, {}, false, src.colour, true};
    const std::size_t n = src.stats->cloud_speed_mps.size(), stride = n / 4000 + 1;
    for (std::size_t i = 0; i < n; i += stride) {
      s.x.push_back(src.stats->cloud_speed_mps[i]);
      s.y.push_back(std::min(src.stats->cloud_space_headway_m[i], 120.0));
    }
    cloud.push_back(s);
  }
  writeLinePlot(dir / "gap_speed_cloud.png", "space headway against speed (every 10th frame)",
                "speed (v_Vel) [m/s]", "space headway [m]", cloud);
  std::vector<Series> wave;
  for (const auto& src : sources) {
    Series s{src.name, src.stats->wave.candidates_mps, {}, src.dashed, src.colour};
    for (double r : src.stats->wave.correlations) s.y.push_back(1.0 + r);
    wave.push_back(s);
  }
  writeLinePlot(dir / "wave_speed.png",
                "space-time map correlation along upstream waves (peak: wave speed)",
                "wave speed [m/s]", "1 + correlation", wave);
  spaceTimePlot(dir / "space_time_speed.png", sources);
}

void writePlots(const std::filesystem::path& dir, const std::vector<Source>& sources,
                const RealismOptions& options) {
  const RealismStats& real = *sources[0].stats;
  // Noise signature as sim / real per statistic.
  {
    std::vector<Series> series;
    const double offset = sources.size() > 2 ? 0.18 : 0.0;
    for (std::size_t si = 1; si < sources.size(); ++si) {
      std::vector<double> x, y;
      for (int i = 0; i < 5; ++i) {
        const auto& spec = scalarSpecs()[static_cast<std::size_t>(i)];
        const double r = spec.value(real);
        x.push_back(i + 1 + (si == 1 ? -offset : offset));
        y.push_back(r != 0.0 ? spec.value(*sources[si].stats) / r : kNaN);
      }
      series.push_back(bars(sources[si].name + " / real", x, y, 0.15, sources[si].colour));
    }
    Series one{"real = 1", {}, {}, true, sources[0].colour};
    for (int k = 0; k <= 24; ++k) {
      one.x.push_back(0.6 + 0.2 * k);
      one.y.push_back(1.0);
    }
    series.push_back(one);
    writeLinePlot(dir / "noise_signature.png",
                  "noise signature, sim/real: 1 clip share 2 accel std 3 d2 Y 4 d2 X 5 speed resid",
                  "statistic", "ratio", series);
  }
  // Residual autocorrelation, drawn as 1 + ACF: writeLinePlot's y axis
  // starts at 0, and the negative lobes matter as much as the positive ones.
  for (const auto& [axis, acf] :
       {std::pair{std::string("along"), &ResidualAutocorrelation::along},
        std::pair{std::string("across"), &ResidualAutocorrelation::across}}) {
    std::vector<Series> series;
    Series zero{"ACF = 0", {}, {}, true, 7};
    for (const auto& src : sources) {
      Series s{src.name, {}, {}, src.dashed, src.colour};
      const auto& v = src.stats->residual.*acf;
      for (std::size_t k = 0; k < v.size(); ++k) {
        s.x.push_back(static_cast<double>(k) * kFrameS);
        s.y.push_back(1.0 + v[k]);
        if (series.empty()) {
          zero.x.push_back(static_cast<double>(k) * kFrameS);
          zero.y.push_back(1.0);
        }
      }
      series.push_back(s);
    }
    series.push_back(zero);
    writeLinePlot(dir / ("residual_acf_" + axis + ".png"),
                  "autocorrelation of " + axis + "-road residuals around a 3 s local quadratic fit",
                  "lag [s]", "1 + ACF", series);
  }
  densityPlot(dir / "speed.png", "speed (v_Vel)", "speed [m/s]", sources,
              [](const RealismStats& s, std::size_t) { return &s.speed_mps; });
  densityPlot(dir / "accel.png", "acceleration (v_Acc)", "acceleration [m/s2]", sources,
              [](const RealismStats& s, std::size_t) { return &s.accel_mps2; });
  densityPlot(dir / "time_headway.png", "time headway (Time_Headway), all speeds",
              "time headway [s]", sources,
              [](const RealismStats& s, std::size_t) { return &s.time_headway_s; });
  const auto names = bandNames(options.headway_band_edges_mps);
  for (std::size_t i = 0; i < real.time_headway_by_band_s.size(); ++i) {
    const std::string band = names[i];
    std::string label = band;
    std::replace(label.begin(), label.end(), '_', '-');
    densityPlot(
        dir / ("time_headway_speed_" + band + ".png"), "time headway at speed " + label + " m/s",
        "time headway [s]", sources,
        [](const RealismStats& s, std::size_t b) { return &s.time_headway_by_band_s[b]; }, i);
  }
  densityPlot(dir / "lane_change_duration.png", "lane-change duration (lateral speed > threshold at a boundary crossing)",
              "duration [s]", sources,
              [](const RealismStats& s, std::size_t) { return &s.lane_change_duration_s; });
  {
    std::vector<Series> series;
    for (std::size_t si = 0; si < sources.size(); ++si) {
      const auto& lc = sources[si].stats->lane_changes;
      series.push_back(bars(sources[si].name + " (" + std::to_string(lc.changes) + ")", {1.0 + si},
                            {lc.per_vehicle_km}, 0.3, sources[si].colour));
    }
    writeLinePlot(dir / "lane_change_rate.png", "lane changes per vehicle-km", "source",
                  "per veh-km", series);
  }
  writeTrafficPlots(dir, sources, options);
}

}  // namespace

std::string writeRealismReport(const std::filesystem::path& dir, const RealismReport& report,
                               const RealismStats& real, const RealismStats& observed,
                               const RealismStats* truth, const RealismInputs& inputs,
                               const RealismOptions& options) {
  std::vector<Source> sources = {{"real", &real, false, 0},
                                 {inputs.observed_label, &observed, false, 1}};
  if (truth) sources.push_back({inputs.truth_label, truth, true, 2});

  nlohmann::ordered_json stats = nlohmann::ordered_json::array();
  for (const auto& s : report.statistics) {
    nlohmann::ordered_json j = {{"name", s.name},
                                {"unit", s.unit},
                                {"kind", kindName(s.kind)},
                                {"real", number(s.real)},
                                {"observed", number(s.observed)}};
    if (report.has_truth) j["truth"] = number(s.truth);
    j["n"] = {{"real", s.real_n}, {"observed", s.observed_n}};
    if (report.has_truth) j["n"]["truth"] = s.truth_n;
    j["distance"] = {{"observed", distanceJson(s.observed_distance, s.kind)}};
    if (report.has_truth) j["distance"]["truth"] = distanceJson(s.truth_distance, s.kind);
    stats.push_back(j);
  }
  nlohmann::ordered_json sources_json = nlohmann::ordered_json::object();
  for (const auto& src : sources) sources_json[src.name] = statsJson(*src.stats, options);
  const nlohmann::ordered_json j = {
      {"software_version", kVersion},
      {"inputs", {{"real", inputs.real}, {"observed", inputs.observed}, {"truth", inputs.truth}}},
      {"options",
       {{"fit_window_frames", options.fit_window_frames},
        {"min_run_frames", options.min_run_frames},
        {"max_lag_frames", options.max_lag_frames},
        {"headway_band_edges_mps", options.headway_band_edges_mps},
        {"real_lane_width_ft", options.real_lane_width_ft},
        {"sim_lane_width_ft", options.sim_lane_width_ft},
        {"traffic", trafficOptionsJson(options.traffic)}}},
      {"statistics", stats},
      {"sources", sources_json},
  };

  std::string md = "# Realism: real NGSIM against simulated\n\n";
  md += "Real `" + inputs.real + "`: " + std::to_string(real.rows) + " rows, " +
        std::to_string(real.vehicles) +
        " vehicles. Simulated observed: " + std::to_string(inputs.observed.size()) + " file(s), " +
        std::to_string(observed.rows) + " rows, " + std::to_string(observed.vehicles) +
        " vehicles.";
  if (truth) {
    md += " Simulated truth: " + std::to_string(inputs.truth.size()) + " file(s), " +
          std::to_string(truth->rows) + " rows, " + std::to_string(truth->vehicles) + " vehicles.";
  }
  md +=
      "\n\nScalars: value and (sim − real) / |real|. Distributions: mean, and the "
      "Kolmogorov–Smirnov (KS) and "
      "Wasserstein-1 (W1, in the unit) distances of the raw samples. Residual ACF: the "
      "autocorrelation at 1 s lag of "
      "positions around a 3 s local quadratic fit, and the largest |sim − real| over lags 0.1–3 "
      "s.\n\n";
  md += truth ? "| statistic | unit | real | sim observed | sim truth | distance observed | "
                "distance truth |\n"
                "|---|---|---|---|---|---|---|\n"
              : "| statistic | unit | real | sim observed | distance observed "
                "|\n|---|---|---|---|---|\n";
  for (const auto& s : report.statistics) {
    md += "| " + s.name + " | " + s.unit + " | " + cell(s.real) + " | " + cell(s.observed) + " | ";
    if (truth) md += cell(s.truth) + " | ";
    md += distanceCell(s.observed_distance, s.kind) + " |";
    if (truth) md += " " + distanceCell(s.truth_distance, s.kind) + " |";
    md += "\n";
  }
  md += "\nsoftware " + std::string(kVersion) + "\n";

  writePlots(dir, sources, options);
  writeFileAtomically(dir / "realism.json", j.dump(2) + "\n");
  writeFileAtomically(dir / "realism.md", md);
  return md;
}

}  // namespace iaknn::eval
