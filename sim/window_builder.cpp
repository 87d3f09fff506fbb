#include "sim/window_builder.h"

#include <algorithm>
#include <cmath>

namespace iaknn::sim {

std::pair<double, double> centreOf(const VehicleState& v) {
  return {v.x_m - 0.5 * v.length_m * std::cos(v.heading_rad),
          v.y_m - 0.5 * v.length_m * std::sin(v.heading_rad)};
}

std::pair<float, float> recordedCentreOf(const VehicleState& v) {
  const auto [cx, cy] = centreOf(v);
  return {static_cast<float>(cx), static_cast<float>(cy)};
}

void toScene(double x, double y, double ox, double oy, float* sx, float* sy) {
  *sx = static_cast<float>(-(y - oy));
  *sy = static_cast<float>(x - ox);
}

WindowBuilder::WindowBuilder(WindowSpec spec) : spec_(spec) {}

void WindowBuilder::push(const WorldSnapshot& truth, const WorldSnapshot& observed) {
  Frame f;
  f.truth = truth;
  f.observed = observed;
  for (int i = 0; i < static_cast<int>(truth.vehicles.size()); ++i)
    f.truth_index[truth.vehicles[i].id] = i;
  for (int i = 0; i < static_cast<int>(observed.vehicles.size()); ++i) {
    f.observed_index[observed.vehicles[i].id] = i;
  }
  frames_.push_back(std::move(f));
  const std::size_t keep =
      static_cast<std::size_t>(spec_.history_frames + spec_.horizon_frames + 1);
  while (frames_.size() > keep) frames_.pop_front();
}

const WindowBuilder::Frame* WindowBuilder::frameAt(std::int64_t step) const {
  if (frames_.empty()) return nullptr;
  const std::int64_t first = frames_.front().truth.step;
  const std::int64_t i = step - first;
  if (i < 0 || i >= static_cast<std::int64_t>(frames_.size())) return nullptr;
  const Frame& f = frames_[static_cast<std::size_t>(i)];
  return f.truth.step == step ? &f : nullptr;
}

std::vector<std::int64_t> WindowBuilder::eligibleHosts(std::int64_t step) const {
  std::vector<std::int64_t> hosts;
  const Frame* last = frameAt(step);
  if (last == nullptr) return hosts;
  for (const VehicleState& v : last->observed.vehicles) {
    bool ok = v.in_study_area;
    for (int h = 1; ok && h < spec_.history_frames; ++h) {
      const Frame* f = frameAt(step - h);
      if (f == nullptr) {
        ok = false;
        break;
      }
      const auto it = f->observed_index.find(v.id);
      ok = it != f->observed_index.end() && f->observed.vehicles[it->second].in_study_area;
    }
    if (ok) hosts.push_back(v.id);
  }
  return hosts;
}

std::vector<std::int64_t> WindowBuilder::selectNeighbours(const Frame& f,
                                                          const VehicleState& host) const {
  const auto [hx, hy] = centreOf(host);
  struct Cand {
    int lane_offset;  // -1 left, 0 same, +1 right (scene x sign)
    double dlong_m;
    std::int64_t id;
  };
  std::vector<Cand> cands;
  for (const VehicleState& v : f.observed.vehicles) {
    if (v.id == host.id || !coveredFor(v, host)) continue;
    const auto [x, y] = centreOf(v);
    const double dlat = -(y - hy);  // + right
    const double dlong = x - hx;
    if (std::abs(dlat) > spec_.lateral_window_m || std::abs(dlong) > spec_.max_range_m) continue;
    const int offset = static_cast<int>(std::lround(dlat / spec_.lane_width_m));
    cands.push_back({std::clamp(offset, -1, 1), dlong, v.id});
  }
  // The N-1 closest along the road (ties by id, for determinism)...
  std::sort(cands.begin(), cands.end(), [](const Cand& a, const Cand& b) {
    const double da = std::abs(a.dlong_m), db = std::abs(b.dlong_m);
    return da != db ? da < db : a.id < b.id;
  });
  if (rule_ == Neighbours::kPlanning) {
    // The closest first in each of the planner's roles, in this order.
    const std::pair<int, int> roles[] = {{0, +1}, {-1, +1}, {+1, +1}, {-1, -1}, {+1, -1}};
    std::vector<Cand> first;
    for (const auto& [lane, dir] : roles) {
      for (auto it = cands.begin(); it != cands.end(); ++it) {
        if (it->lane_offset == lane && (dir > 0 ? it->dlong_m > 0 : it->dlong_m <= 0)) {
          first.push_back(*it);
          cands.erase(it);
          break;
        }
      }
    }
    cands.insert(cands.begin(), first.begin(), first.end());
  }
  if (static_cast<int>(cands.size()) > spec_.agents - 1) cands.resize(spec_.agents - 1);
  // ...ordered by lane offset, then longitudinal offset, so a slot has a role.
  std::sort(cands.begin(), cands.end(), [](const Cand& a, const Cand& b) {
    if (a.lane_offset != b.lane_offset) return a.lane_offset < b.lane_offset;
    if (a.dlong_m != b.dlong_m) return a.dlong_m < b.dlong_m;
    return a.id < b.id;
  });
  std::vector<std::int64_t> ids;
  for (const auto& c : cands) ids.push_back(c.id);
  return ids;
}

std::optional<SceneWindow> WindowBuilder::build(std::int64_t host_id, std::int64_t step) const {
  const Frame* last = frameAt(step);
  if (last == nullptr) return std::nullopt;
  const auto hit = last->observed_index.find(host_id);
  if (hit == last->observed_index.end()) return std::nullopt;
  const VehicleState& host = last->observed.vehicles[hit->second];

  const int H = spec_.history_frames, L = spec_.horizon_frames, N = spec_.agents;
  const int F = featureCount(N);
  SceneWindow w;
  w.frame = step;
  w.time_s = last->truth.time_s;
  w.host_id = host_id;
  std::tie(w.origin_x_m, w.origin_y_m) = centreOf(host);
  w.history = H;
  w.horizon = L;
  w.agents = N;
  w.features = F;
  w.agent_ids.assign(N, -1);
  w.agent_mask.assign(N, 0);
  w.inputs.assign(static_cast<std::size_t>(H) * N * F, 0.0f);
  w.input_mask.assign(static_cast<std::size_t>(H) * N, 0);
  w.history_truth.assign(static_cast<std::size_t>(H) * N * 2, 0.0f);
  w.targets.assign(static_cast<std::size_t>(L) * N * 2, 0.0f);
  w.target_mask.assign(static_cast<std::size_t>(L) * N, 0);
  w.targets_observed.assign(static_cast<std::size_t>(L) * N * 2, 0.0f);

  w.agent_ids[0] = host_id;
  const auto neighbours = selectNeighbours(*last, host);
  for (std::size_t j = 0; j < neighbours.size(); ++j) w.agent_ids[j + 1] = neighbours[j];
  for (int n = 0; n < N; ++n) w.agent_mask[n] = w.agent_ids[n] >= 0;

  std::vector<float> speed(N);
  for (int h = 0; h < H; ++h) {
    const Frame* f = frameAt(step - (H - 1 - h));
    if (f == nullptr) continue;
    for (int n = 0; n < N; ++n) {
      if (!w.agent_mask[n]) continue;
      const auto tit = f->truth_index.find(w.agent_ids[n]);
      if (tit != f->truth_index.end()) {
        const auto [cx, cy] = centreOf(f->truth.vehicles[tit->second]);
        toScene(cx, cy, w.origin_x_m, w.origin_y_m, &w.history_truth[(h * N + n) * 2],
                &w.history_truth[(h * N + n) * 2 + 1]);
      }
      const auto oit = f->observed_index.find(w.agent_ids[n]);
      if (oit == f->observed_index.end()) continue;
      const VehicleState& v = f->observed.vehicles[oit->second];
      w.input_mask[h * N + n] = 1;
      const auto [cx, cy] = centreOf(v);
      toScene(cx, cy, w.origin_x_m, w.origin_y_m, &w.input(h, n, kPx), &w.input(h, n, kPy));
      // Speed along the heading through the bicycle-model transform
      // (x' = v cos θ, y' = v sin θ in the network frame), then into the
      // scene frame; the acceleration reading is longitudinal.
      const double c = std::cos(v.heading_rad), s = std::sin(v.heading_rad);
      w.input(h, n, kVx) = static_cast<float>(-(v.speed_mps * s));
      w.input(h, n, kVy) = static_cast<float>(v.speed_mps * c);
      w.input(h, n, kAx) = static_cast<float>(-(v.accel_mps2 * s));
      w.input(h, n, kAy) = static_cast<float>(v.accel_mps2 * c);
      w.input(h, n, kWidth) = static_cast<float>(v.width_m);
      w.input(h, n, kLength) = static_cast<float>(v.length_m);
    }
    // Pairwise distances and repulsive forces e_ij = exp((|v_i|+|v_j|)dt - d_ij).
    for (int i = 0; i < N; ++i) {
      if (!w.input_mask[h * N + i]) continue;
      int slot = 0;
      for (int j = 0; j < N; ++j) {
        if (j == i) continue;
        if (w.input_mask[h * N + j]) {
          const double dx = w.input(h, i, kPx) - w.input(h, j, kPx);
          const double dy = w.input(h, i, kPy) - w.input(h, j, kPy);
          const double d = std::hypot(dx, dy);
          const double vi = std::hypot(w.input(h, i, kVx), w.input(h, i, kVy));
          const double vj = std::hypot(w.input(h, j, kVx), w.input(h, j, kVy));
          const double expo = std::min((vi + vj) * spec_.dt_s - d, spec_.repulsion_exponent_max);
          w.input(h, i, kFirstDistance + slot) = static_cast<float>(d);
          w.input(h, i, kFirstDistance + (N - 1) + slot) = static_cast<float>(std::exp(expo));
        }
        ++slot;
      }
    }
  }
  fillTargets(w, step);
  return w;
}

void WindowBuilder::fillTargets(SceneWindow& w, std::int64_t step) const {
  const int L = w.horizon, N = w.agents;
  for (int k = 0; k < L; ++k) {
    for (int n = 0; n < N; ++n) {
      if (!w.agent_mask[n]) continue;
      const auto p = truthInScene(w, w.agent_ids[n], step + 1 + k);
      if (!p) continue;
      w.target(k, n, 0) = static_cast<float>(p->first);
      w.target(k, n, 1) = static_cast<float>(p->second);
      w.target_mask[k * N + n] = 1;
      // What the sensor will report there (the truth where it reports nothing).
      float* o = &w.targets_observed[(k * N + n) * 2];
      o[0] = w.target(k, n, 0);
      o[1] = w.target(k, n, 1);
      const Frame* f = frameAt(step + 1 + k);
      const auto oit = f->observed_index.find(w.agent_ids[n]);
      if (oit == f->observed_index.end()) continue;
      const auto [cx, cy] = centreOf(f->observed.vehicles[oit->second]);
      toScene(cx, cy, w.origin_x_m, w.origin_y_m, &o[0], &o[1]);
    }
  }
}

std::optional<std::pair<double, double>> WindowBuilder::truthInScene(const SceneWindow& w,
                                                                     std::int64_t id,
                                                                     std::int64_t step) const {
  const Frame* f = frameAt(step);
  if (f == nullptr) return std::nullopt;
  const auto it = f->truth_index.find(id);
  if (it == f->truth_index.end()) return std::nullopt;
  const auto [cx, cy] = centreOf(f->truth.vehicles[it->second]);
  float sx = 0, sy = 0;
  toScene(cx, cy, w.origin_x_m, w.origin_y_m, &sx, &sy);
  return std::make_pair(static_cast<double>(sx), static_cast<double>(sy));
}

}  // namespace iaknn::sim
