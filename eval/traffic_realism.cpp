#include "eval/traffic_realism.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <utility>

#include "core/error.h"
#include "core/units.h"
#include "eval/realism.h"

namespace iaknn::eval {
namespace {

constexpr double kFrameS = 0.1;  // NGSIM's 10 Hz

void require(bool ok, const std::string& field, const std::string& allowed, double value) {
  if (ok) return;
  throw InputError("traffic statistics option '" + field + "': value " + std::to_string(value) +
                   " is not allowed; allowed: " + allowed);
}

// Σ w_j v_{k−m+j} for every k with a full window.
std::vector<double> filterValid(const std::vector<double>& v, const std::vector<double>& w,
                                double scale) {
  const std::size_t n = w.size();
  std::vector<double> out;
  for (std::size_t k = 0; k + n <= v.size(); ++k) {
    double s = 0.0;
    for (std::size_t j = 0; j < n; ++j) s += w[j] * v[k + j];
    out.push_back(s * scale);
  }
  return out;
}

std::vector<double> localY(const Track& run) {
  std::vector<double> y;
  for (const ngsim::Row* r : run) y.push_back(units::feetToMetres(r->local_y_ft));
  return y;
}

// The smoothed speed of a run, one value per frame with a full window
// (frames m .. n−m−1).
std::vector<double> runSpeed(const Track& run, const std::vector<double>& slope) {
  return filterValid(localY(run), slope, 1.0 / kFrameS);
}

// Centred mean over up to 2·half + 1 values, truncated at the ends.
std::vector<double> centredMean(const std::vector<double>& v, int half, int first = 0) {
  const int n = static_cast<int>(v.size());
  std::vector<double> out(v.size(), 0.0);
  for (int k = first; k < n; ++k) {
    double s = 0.0;
    int c = 0;
    for (int j = std::max(first, k - half); j <= std::min(n - 1, k + half); ++j, ++c) s += v[j];
    out[k] = s / c;
  }
  return out;
}

}  // namespace

void validate(const TrafficOptions& o) {
  const auto odd = [](int w) { return w >= 5 && w % 2 == 1; };
  require(odd(o.smoothing_window_frames), "smoothing_window_frames", "an odd number >= 5",
          o.smoothing_window_frames);
  require(odd(o.gap_window_frames), "gap_window_frames", "an odd number >= 5",
          o.gap_window_frames);
  require(o.leader_jump_m > 0, "leader_jump_m", "> 0", o.leader_jump_m);
  require(o.congestion_speed_mps > 0, "congestion_speed_mps", "> 0", o.congestion_speed_mps);
  require(o.min_period_s >= 1.0, "min_period_s", ">= 1", o.min_period_s);
  require(o.period_step_s > 0 && o.period_step_s <= o.min_period_s, "period_step_s",
          "in (0, min_period_s]", o.period_step_s);
  require(o.map_cell_m > 0, "map_cell_m", "> 0", o.map_cell_m);
  require(o.map_cell_s >= kFrameS, "map_cell_s", ">= 0.1", o.map_cell_s);
  for (double s : o.wave_separations_m)
    require(s >= o.map_cell_m, "wave_separations_m", "each >= map_cell_m", s);
  require(!o.wave_separations_m.empty(), "wave_separations_m", "at least one separation", 0);
  require(o.wave_speed_min_mps > 0, "wave_speed_min_mps", "> 0", o.wave_speed_min_mps);
  require(o.wave_speed_max_mps > o.wave_speed_min_mps, "wave_speed_max_mps",
          "> wave_speed_min_mps", o.wave_speed_max_mps);
  require(o.wave_speed_step_mps > 0, "wave_speed_step_mps", "> 0", o.wave_speed_step_mps);
  require(o.wave_slow_fraction > 0 && o.wave_slow_fraction < 1, "wave_slow_fraction", "in (0, 1)",
          o.wave_slow_fraction);
  require(o.min_wave_pairs >= 3, "min_wave_pairs", ">= 3", o.min_wave_pairs);
  require(o.lane_hysteresis_m >= 0, "lane_hysteresis_m", ">= 0", o.lane_hysteresis_m);
  require(o.lateral_smoothing_frames >= 1, "lateral_smoothing_frames", ">= 1",
          o.lateral_smoothing_frames);
  require(o.lateral_speed_threshold_mps > 0, "lateral_speed_threshold_mps", "> 0",
          o.lateral_speed_threshold_mps);
  require(o.max_side_s > 0, "max_side_s", "> 0", o.max_side_s);
}

std::vector<Track> contiguousRuns(const std::vector<ngsim::Row>& rows) {
  std::map<std::int64_t, Track> by_vehicle;
  for (const auto& r : rows) by_vehicle[r.vehicle_id].push_back(&r);
  std::vector<Track> runs;
  for (auto& [id, track] : by_vehicle) {
    std::sort(track.begin(), track.end(),
              [](const ngsim::Row* a, const ngsim::Row* b) { return a->frame_id < b->frame_id; });
    Track run;
    for (const ngsim::Row* r : track) {
      if (!run.empty() && r->frame_id != run.back()->frame_id + 1) {
        runs.push_back(std::move(run));
        run.clear();
      }
      run.push_back(r);
    }
    if (!run.empty()) runs.push_back(std::move(run));
  }
  return runs;
}

std::vector<double> savitzkyGolayWeights(int window_frames, int derivative) {
  if (window_frames < 5 || window_frames % 2 == 0) {
    throw InputError("Savitzky-Golay window: value '" + std::to_string(window_frames) +
                     "' is not allowed; allowed: an odd number of frames >= 5");
  }
  if (derivative < 0 || derivative > 2) {
    throw InputError("Savitzky-Golay derivative: value '" + std::to_string(derivative) +
                     "' is not allowed; allowed: 0, 1, 2");
  }
  // Least-squares a0 + a1 j + a2 j² over j = −m..m; with S2 = Σ j², S4 = Σ j⁴
  // and N points: a0 = Σ (S4 − S2 j²) y / D, a1 = Σ j y / S2,
  // a2 = Σ (N j² − S2) y / D, D = N S4 − S2².
  const int m = window_frames / 2;
  double s2 = 0.0, s4 = 0.0;
  for (int j = -m; j <= m; ++j) {
    s2 += double(j) * j;
    s4 += double(j) * j * j * j;
  }
  const double n = window_frames, d = n * s4 - s2 * s2;
  std::vector<double> w;
  for (int j = -m; j <= m; ++j) {
    const double jj = double(j) * j;
    if (derivative == 0) w.push_back((s4 - s2 * jj) / d);
    if (derivative == 1) w.push_back(j / s2);
    if (derivative == 2) w.push_back(2.0 * (n * jj - s2) / d);
  }
  return w;
}

Kinematics smoothedKinematics(const std::vector<ngsim::Row>& rows, const TrafficOptions& o) {
  validate(o);
  const auto slope = savitzkyGolayWeights(o.smoothing_window_frames, 1);
  const auto curvature = savitzkyGolayWeights(o.smoothing_window_frames, 2);
  const auto gap_slope = savitzkyGolayWeights(o.gap_window_frames, 1);
  Kinematics k;
  const auto append = [](std::vector<double>* to, const std::vector<double>& from) {
    to->insert(to->end(), from.begin(), from.end());
  };
  for (const Track& run : contiguousRuns(rows)) {
    const std::vector<double> y = localY(run);
    append(&k.speed_mps, filterValid(y, slope, 1.0 / kFrameS));
    const std::vector<double> accel = filterValid(y, curvature, 1.0 / (kFrameS * kFrameS));
    append(&k.accel_mps2, accel);
    append(&k.jerk_mps3, filterValid(accel, slope, 1.0 / kFrameS));
    // Space_Headway stretches with one leader: positive, no jump.
    std::vector<double> gap;
    const auto flush = [&] {
      append(&k.relative_speed_mps, filterValid(gap, gap_slope, 1.0 / kFrameS));
      gap.clear();
    };
    for (const ngsim::Row* r : run) {
      const double g = units::feetToMetres(r->space_headway_ft);
      if (g <= 0.0 || (!gap.empty() && std::abs(g - gap.back()) > o.leader_jump_m)) flush();
      if (g > 0.0) gap.push_back(g);
    }
    flush();
  }
  return k;
}

double dominantPeriod(const std::vector<double>& series, double dt_s, double min_period_s,
                      double step_s) {
  const std::size_t n = series.size();
  const double length_s = static_cast<double>(n) * dt_s;
  if (n < 3 || length_s < min_period_s) return kNaN;
  // Remove the least-squares line.
  double st = 0, sv = 0, stt = 0, stv = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * dt_s;
    st += t;
    sv += series[k];
    stt += t * t;
    stv += t * series[k];
  }
  const double nn = static_cast<double>(n);
  const double b = (nn * stv - st * sv) / (nn * stt - st * st), a = (sv - b * st) / nn;
  std::vector<double> r(n);
  for (std::size_t k = 0; k < n; ++k) r[k] = series[k] - a - b * static_cast<double>(k) * dt_s;
  double best = kNaN, best_power = -1.0;
  for (double period = min_period_s; period <= length_s + 1e-9; period += step_s) {
    // Σ r_k e^{iωt_k}, the phasor turned one sample at a time (a rotation,
    // not two trigonometric calls a sample: this loop is most of `realism`).
    const double w = 2.0 * M_PI / period;
    const double cw = std::cos(w * dt_s), sw = std::sin(w * dt_s);
    double c = 0.0, s = 0.0, pc = 1.0, ps = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      c += r[k] * pc;
      s += r[k] * ps;
      const double next_c = pc * cw - ps * sw;
      ps = ps * cw + pc * sw;
      pc = next_c;
    }
    if (c * c + s * s > best_power) {
      best_power = c * c + s * s;
      best = period;
    }
  }
  return best;
}

StopAndGo stopAndGo(const std::vector<ngsim::Row>& rows, const TrafficOptions& o) {
  validate(o);
  const auto slope = savitzkyGolayWeights(o.smoothing_window_frames, 1);
  StopAndGo out;
  for (const Track& run : contiguousRuns(rows)) {
    if (static_cast<int>(run.size()) < o.smoothing_window_frames) continue;
    const std::vector<double> v = runSpeed(run, slope);
    if (static_cast<double>(v.size()) * kFrameS < o.min_period_s) continue;
    ++out.runs;
    double mean = 0.0;
    for (double x : v) mean += x;
    mean /= static_cast<double>(v.size());
    if (mean >= o.congestion_speed_mps) continue;
    ++out.congested_runs;
    // A W-frame quadratic fit passes little above 1 / (W · 0.1 s) Hz: every
    // (W / 8)th sample is still twice as dense as that needs (5th at 4 s).
    const std::size_t every = std::max(1, o.smoothing_window_frames / 8);
    std::vector<double> decimated;
    for (std::size_t k = 0; k < v.size(); k += every) decimated.push_back(v[k]);
    out.period_s.push_back(dominantPeriod(decimated, static_cast<double>(every) * kFrameS,
                                          o.min_period_s, o.period_step_s));
    // Amplitude of the sinusoid with the detrended series' variance.
    double st = 0, stt = 0, stv = 0, sv = 0;
    const double n = static_cast<double>(v.size());
    for (std::size_t k = 0; k < v.size(); ++k) {
      st += double(k);
      stt += double(k) * double(k);
      stv += double(k) * v[k];
      sv += v[k];
    }
    const double b = (n * stv - st * sv) / (n * stt - st * st), a = (sv - b * st) / n;
    double ss = 0.0;
    for (std::size_t k = 0; k < v.size(); ++k) ss += std::pow(v[k] - a - b * double(k), 2);
    out.amplitude_mps.push_back(std::sqrt(2.0 * ss / n));
  }
  return out;
}

SpaceTimeMap spaceTimeMap(const std::vector<ngsim::Row>& rows, const TrafficOptions& o) {
  validate(o);
  const auto slope = savitzkyGolayWeights(o.smoothing_window_frames, 1);
  const int m = o.smoothing_window_frames / 2;
  struct Sample {
    double x, t, v;
  };
  std::vector<Sample> samples;
  for (const Track& run : contiguousRuns(rows)) {
    if (static_cast<int>(run.size()) < o.smoothing_window_frames) continue;
    const std::vector<double> v = runSpeed(run, slope);
    for (std::size_t k = 0; k < v.size(); ++k) {
      const ngsim::Row& r = *run[k + static_cast<std::size_t>(m)];
      samples.push_back({units::feetToMetres(r.local_y_ft), double(r.frame_id) * kFrameS, v[k]});
    }
  }
  SpaceTimeMap map;
  map.cell_m = o.map_cell_m;
  map.cell_s = o.map_cell_s;
  if (samples.empty()) return map;
  double x0 = samples[0].x, x1 = x0, t0 = samples[0].t, t1 = t0;
  for (const auto& s : samples) {
    x0 = std::min(x0, s.x), x1 = std::max(x1, s.x);
    t0 = std::min(t0, s.t), t1 = std::max(t1, s.t);
  }
  map.x0_m = std::floor(x0 / o.map_cell_m) * o.map_cell_m;
  map.t0_s = std::floor(t0 / o.map_cell_s) * o.map_cell_s;
  map.nx = static_cast<int>(std::floor((x1 - map.x0_m) / o.map_cell_m)) + 1;
  map.nt = static_cast<int>(std::floor((t1 - map.t0_s) / o.map_cell_s)) + 1;
  std::vector<double> sum(static_cast<std::size_t>(map.nx) * map.nt, 0.0);
  std::vector<std::int64_t> count(sum.size(), 0);
  for (const auto& s : samples) {
    const int ix = std::min(map.nx - 1, static_cast<int>((s.x - map.x0_m) / o.map_cell_m));
    const int it = std::min(map.nt - 1, static_cast<int>((s.t - map.t0_s) / o.map_cell_s));
    sum[static_cast<std::size_t>(ix) * map.nt + it] += s.v;
    ++count[static_cast<std::size_t>(ix) * map.nt + it];
  }
  map.speed_mps.assign(sum.size(), kNaN);
  for (std::size_t i = 0; i < sum.size(); ++i) {
    if (count[i] > 0) map.speed_mps[i] = sum[i] / static_cast<double>(count[i]);
  }
  return map;
}

namespace {

// Pearson correlation of map row ix + ks at cell times with row ix at the
// same times + lag_cells (linearly interpolated); adds r · pairs and pairs.
void correlateRows(const SpaceTimeMap& map, int ix, int ks, double lag_cells, int min_pairs,
                   double* weighted, double* pairs) {
  std::vector<double> u, w;
  for (int it = 0; it < map.nt; ++it) {
    const double down = map.at(ix + ks, it);
    const double pos = it + lag_cells;
    const int i0 = static_cast<int>(std::floor(pos));
    if (!std::isfinite(down) || i0 < 0 || i0 + 1 >= map.nt) continue;
    const double f = pos - i0, a = map.at(ix, i0), b = map.at(ix, i0 + 1);
    if (!std::isfinite(a) || !std::isfinite(b)) continue;
    u.push_back(a + f * (b - a));
    w.push_back(down);
  }
  if (static_cast<int>(u.size()) < min_pairs) return;
  const double n = static_cast<double>(u.size());
  double mu = 0, mw = 0;
  for (std::size_t i = 0; i < u.size(); ++i) mu += u[i], mw += w[i];
  mu /= n, mw /= n;
  double suw = 0, suu = 0, sww = 0;
  for (std::size_t i = 0; i < u.size(); ++i) {
    suw += (u[i] - mu) * (w[i] - mw);
    suu += (u[i] - mu) * (u[i] - mu);
    sww += (w[i] - mw) * (w[i] - mw);
  }
  if (suu <= 0 || sww <= 0) return;
  *weighted += suw / std::sqrt(suu * sww) * n;
  *pairs += n;
}

}  // namespace

WaveSpeed waveSpeed(const SpaceTimeMap& speed_map, const TrafficOptions& o) {
  validate(o);
  WaveSpeed out;
  // The slow cells, as 1 against 0 for the others: on a sparse sample
  // (one vehicle in ten) the raw speeds correlate along every upstream
  // line through slow trends in demand; the jams themselves do not.
  std::vector<double> finite;
  for (double v : speed_map.speed_mps) {
    if (std::isfinite(v)) finite.push_back(v);
  }
  if (finite.empty()) return out;
  std::nth_element(finite.begin(), finite.begin() + finite.size() / 2, finite.end());
  const double slow = o.wave_slow_fraction * finite[finite.size() / 2];
  SpaceTimeMap map = speed_map;
  for (double& v : map.speed_mps) {
    if (std::isfinite(v)) v = v < slow ? 1.0 : 0.0;
  }
  double best = -2.0;
  std::size_t best_i = 0;
  for (double c = o.wave_speed_min_mps; c <= o.wave_speed_max_mps + 1e-9;
       c += o.wave_speed_step_mps) {
    double weighted = 0.0, pairs = 0.0;
    for (double s : o.wave_separations_m) {
      const int ks = static_cast<int>(std::lround(s / map.cell_m));
      // A wave travelling upstream at c reaches x a time ks·cell / c after x + s.
      const double lag_cells = ks * map.cell_m / c / map.cell_s;
      for (int ix = 0; ix + ks < map.nx; ++ix)
        correlateRows(map, ix, ks, lag_cells, o.min_wave_pairs, &weighted, &pairs);
    }
    const double r = pairs > 0 ? weighted / pairs : kNaN;
    out.candidates_mps.push_back(-c);
    out.correlations.push_back(r);
    if (std::isfinite(r) && r > best) {
      best = r;
      best_i = out.correlations.size() - 1;
      out.speed_mps = -c;
      out.correlation = r;
    }
  }
  // A maximum at either end of the range is no peak: no wave in the range.
  if (best_i == 0 || best_i + 1 == out.correlations.size()) out.speed_mps = kNaN;
  return out;
}

LaneChanges laneChanges(const std::vector<ngsim::Row>& rows, double lane_width_ft,
                        const TrafficOptions& o) {
  validate(o);
  if (!(lane_width_ft > 0)) {
    throw InputError("lane width: value " + std::to_string(lane_width_ft) +
                     " ft is not allowed; allowed: > 0");
  }
  using units::feetToMetres;
  const double w = feetToMetres(lane_width_ft), h = o.lane_hysteresis_m;
  const int side = static_cast<int>(std::lround(o.max_side_s / kFrameS));
  const double thr = o.lateral_speed_threshold_mps;
  LaneChanges lc;
  std::int64_t steps = 0;
  for (const Track& run : contiguousRuns(rows)) {
    const int n = static_cast<int>(run.size());
    std::vector<double> x, lat(n, 0.0);
    for (const ngsim::Row* r : run) x.push_back(feetToMetres(r->local_x_ft));
    for (int k = 1; k < n; ++k) {
      lat[k] = std::abs(x[k] - x[k - 1]) / kFrameS;
      lc.distance_km += feetToMetres(std::abs(run[k]->local_y_ft - run[k - 1]->local_y_ft)) / 1e3;
      ++steps;
      if (run[k]->lane_id != run[k - 1]->lane_id) ++lc.lane_id_changes;
    }
    if (n < 2) continue;
    const std::vector<double> xs = centredMean(x, o.lateral_smoothing_frames / 2);
    // Lateral speed of step k (frame k−1 → k), k >= 1, smoothed the same way.
    const std::vector<double> smooth = centredMean(lat, o.lateral_smoothing_frames / 2, 1);
    int lane = static_cast<int>(std::floor(xs[0] / w));
    for (int k = 1; k < n; ++k) {
      if (xs[k] >= lane * w - h && xs[k] < (lane + 1) * w + h) continue;
      const int to = static_cast<int>(std::floor(xs[k] / w));
      lc.changes += std::abs(to - lane);
      // The step that crossed the boundary next to the old lane.
      const double boundary = to > lane ? (lane + 1) * w : lane * w;
      int kc = k;
      while (kc > 1 && (to > lane ? xs[kc - 1] >= boundary : xs[kc - 1] < boundary)) --kc;
      lane = to;
      if (smooth[kc] <= thr) continue;
      int b = kc, e = kc;
      while (b - 1 >= 1 && kc - (b - 1) <= side && smooth[b - 1] > thr) --b;
      while (e + 1 <= n - 1 && (e + 1) - kc <= side && smooth[e + 1] > thr) ++e;
      lc.durations_s.push_back((e - b + 1) * kFrameS);
    }
  }
  lc.time_h = static_cast<double>(steps) * kFrameS / 3600.0;
  lc.per_vehicle_km = lc.distance_km > 0 ? static_cast<double>(lc.changes) / lc.distance_km : kNaN;
  lc.per_vehicle_h = lc.time_h > 0 ? static_cast<double>(lc.changes) / lc.time_h : kNaN;
  return lc;
}

namespace {

struct Extent {
  std::int64_t first_frame = 0, last_frame = 0;
  double first_y_ft = 0.0, last_y_ft = 0.0;
  bool in_lanes = true;
};

int laneIndex(double local_x_ft, double lane_width_ft) {
  return static_cast<int>(std::floor(local_x_ft / lane_width_ft));
}

// Each vehicle's first and last Local_Y (by frame), and whether every row
// lies in one of lanes (none given: any lane).
std::map<std::int64_t, Extent> extents(const std::vector<ngsim::Row>& rows,
                                       const std::vector<int>* lanes, double lane_width_ft) {
  std::map<std::int64_t, Extent> out;
  for (const auto& r : rows) {
    auto [it, fresh] = out.try_emplace(r.vehicle_id);
    Extent& e = it->second;
    if (fresh || r.frame_id < e.first_frame) {
      e.first_frame = r.frame_id;
      e.first_y_ft = r.local_y_ft;
    }
    if (fresh || r.frame_id > e.last_frame) {
      e.last_frame = r.frame_id;
      e.last_y_ft = r.local_y_ft;
    }
    if (lanes && std::find(lanes->begin(), lanes->end(), laneIndex(r.local_x_ft, lane_width_ft)) ==
                     lanes->end())
      e.in_lanes = false;
  }
  return out;
}

// Distribution's own quantile (linear between order statistics).
double quantileOf(std::vector<double> v, double p) {
  Distribution d;
  d.samples = std::move(v);
  return d.quantile(p);
}

}  // namespace

RealSampling realSampling(const std::vector<ngsim::Row>& real, double lane_width_ft,
                          const SamplingOptions& o) {
  if (real.empty()) throw InputError("real sampling: the real file holds no rows");
  if (!(lane_width_ft > 0)) {
    throw InputError("real sampling: lane width " + std::to_string(lane_width_ft) +
                     " ft is not allowed; allowed: > 0");
  }
  RealSampling s;
  std::map<int, std::int64_t> per_lane;
  for (const auto& r : real) ++per_lane[laneIndex(r.local_x_ft, lane_width_ft)];
  for (const auto& [lane, n] : per_lane) {
    if (static_cast<double>(n) >= o.min_lane_share * static_cast<double>(real.size()))
      s.lanes.push_back(lane);
  }
  std::vector<double> starts, ends;
  for (const auto& [id, e] : extents(real, nullptr, lane_width_ft)) {
    starts.push_back(e.first_y_ft);
    ends.push_back(e.last_y_ft);
  }
  s.vehicles = static_cast<std::int64_t>(starts.size());
  s.start_max_ft = quantileOf(starts, o.start_quantile);
  s.end_min_ft = quantileOf(ends, o.end_quantile);
  return s;
}

std::vector<ngsim::Row> sampleLikeReal(const std::vector<ngsim::Row>& rows,
                                       const RealSampling& sampling, double lane_width_ft) {
  const auto ext = extents(rows, &sampling.lanes, lane_width_ft);
  std::vector<ngsim::Row> out;
  for (const auto& r : rows) {
    const Extent& e = ext.at(r.vehicle_id);
    if (e.in_lanes && e.first_y_ft <= sampling.start_max_ft && e.last_y_ft >= sampling.end_min_ft)
      out.push_back(r);
  }
  return out;
}

std::string describe(const RealSampling& s) {
  std::string lanes;
  for (std::size_t i = 0; i < s.lanes.size();) {
    std::size_t j = i;
    while (j + 1 < s.lanes.size() && s.lanes[j + 1] == s.lanes[j] + 1) ++j;
    lanes += (lanes.empty() ? "" : ", ") + std::to_string(s.lanes[i] + 1);
    if (j > i) lanes += "-" + std::to_string(s.lanes[j] + 1);
    i = j + 1;
  }
  const auto ft = [](double v) { return std::to_string(static_cast<long long>(std::lround(v))); };
  return "lanes " + lanes + ", Local_Y from <= " + ft(s.start_max_ft) +
         " ft to >= " + ft(s.end_min_ft) + " ft";
}

}  // namespace iaknn::eval
