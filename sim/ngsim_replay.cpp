#include "sim/ngsim_replay.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/units.h"
#include "sim/sensor.h"
#include "sim/window_builder.h"

namespace iaknn::sim {

std::vector<WorldSnapshot> snapshotsFromNgsim(const std::vector<ngsim::Row>& rows) {
  using units::feetToMetres;
  std::map<std::int64_t, std::vector<const ngsim::Row*>> by_frame;
  for (const auto& r : rows) by_frame[r.frame_id].push_back(&r);
  std::vector<WorldSnapshot> out;
  if (by_frame.empty()) return out;
  std::map<std::int64_t, std::pair<double, double>> last_pos;
  std::map<std::int64_t, double> last_heading;
  const std::int64_t first = by_frame.begin()->first, last = by_frame.rbegin()->first;
  for (std::int64_t f = first; f <= last; ++f) {
    WorldSnapshot s;
    s.step = f;
    s.time_s = 0.1 * static_cast<double>(f);
    const auto it = by_frame.find(f);
    if (it != by_frame.end()) {
      for (const ngsim::Row* r : it->second) {
        VehicleState v;
        v.id = r->vehicle_id;
        v.sumo_id = std::to_string(r->vehicle_id);
        v.x_m = feetToMetres(r->local_y_ft);
        v.y_m = -feetToMetres(r->local_x_ft);
        v.speed_mps = feetToMetres(r->vel_ftps);
        v.accel_mps2 = feetToMetres(r->acc_ftps2);
        v.length_m = feetToMetres(r->length_ft);
        v.width_m = feetToMetres(r->width_ft);
        v.vclass = static_cast<VehicleClass>(r->vclass);
        v.ngsim_lane = r->lane_id;
        v.in_study_area = true;
        double heading = last_heading.count(v.id) ? last_heading[v.id] : 0.0;
        const auto lp = last_pos.find(v.id);
        if (lp != last_pos.end()) {
          const double dx = v.x_m - lp->second.first, dy = v.y_m - lp->second.second;
          if (std::hypot(dx, dy) > 0.05) heading = std::atan2(dy, dx);
        }
        v.heading_rad = heading;
        last_heading[v.id] = heading;
        last_pos[v.id] = {v.x_m, v.y_m};
        s.vehicles.push_back(v);
      }
    }
    std::sort(s.vehicles.begin(), s.vehicles.end(),
              [](const VehicleState& a, const VehicleState& b) { return a.id < b.id; });
    out.push_back(std::move(s));
  }
  return out;
}

SensorParams ngsimObservationParams() {
  const SensorParams n = sensorPreset("ngsim-like", 1.0);
  SensorParams p;  // every noise stage off
  p.derive_kinematics = true;
  p.derive_speed_frames = n.derive_speed_frames;
  p.derive_accel_frames = n.derive_accel_frames;
  p.accel_limit_mps2 = n.accel_limit_mps2;
  return p;
}

std::vector<SceneWindow> windowsFromNgsim(const std::vector<ngsim::Row>& rows, const WindowSpec& spec,
                                          int cadence_frames, const std::string& name, bool full_horizon,
                                          const std::vector<std::int64_t>* hosts) {
  const auto listed = [&](std::int64_t id) {
    return hosts == nullptr || std::binary_search(hosts->begin(), hosts->end(), id);
  };
  WindowBuilder builder(spec);
  std::vector<SceneWindow> windows;
  const auto cut = [&](std::int64_t step) {
    if (step % std::max(1, cadence_frames) != 0) return;
    for (std::int64_t host : builder.eligibleHosts(step)) {
      if (!listed(host)) continue;
      auto w = builder.build(host, step);
      if (!w) continue;
      for (int n = 1; n < spec.agents; ++n) {
        if (w->agent_ids[n] < 0 || listed(w->agent_ids[n])) continue;
        for (int k = 0; k < spec.horizon_frames; ++k) {
          w->target_mask[k * spec.agents + n] = 0;
          w->target(k, n, 0) = w->target(k, n, 1) = 0.0f;
          w->targets_observed[(k * spec.agents + n) * 2] = 0.0f;
          w->targets_observed[(k * spec.agents + n) * 2 + 1] = 0.0f;
        }
      }
      if (full_horizon) {
        bool full = true;
        for (int k = 0; k < spec.horizon_frames; ++k) full &= w->target_mask[k * spec.agents] != 0;
        if (!full) continue;
      }
      w->scenario = name;
      w->sensor_profile = "ngsim";
      w->noise_scale = 1.0;
      windows.push_back(std::move(*w));
    }
  };
  const auto snapshots = snapshotsFromNgsim(rows);
  Sensor sensor(ngsimObservationParams(), 0.1, 0);  // draws numbers, adds nothing
  for (const WorldSnapshot& s : snapshots) {
    builder.push(s, sensor.observe(s));
    cut(s.step - spec.horizon_frames);
  }
  // The file ends: cut the last windows too, with the future they have
  // (targets past the end are masked).
  if (!snapshots.empty() && !full_horizon) {
    const std::int64_t last = snapshots.back().step;
    for (std::int64_t step = std::max(snapshots.front().step, last - spec.horizon_frames + 1); step <= last; ++step) {
      cut(step);
    }
  }
  return windows;
}

}  // namespace iaknn::sim
