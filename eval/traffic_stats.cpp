#include "eval/traffic_stats.h"

namespace iaknn::eval {

TrafficStats::TrafficStats(double study_length_m, int lanes, double step_s)
    : length_m_(study_length_m), lanes_(lanes), step_s_(step_s) {}

void TrafficStats::add(const WorldSnapshot& snap) {
  recorded_s_ += step_s_;
  departed_ += static_cast<std::int64_t>(snap.departed.size());
  arrived_ += static_cast<std::int64_t>(snap.arrived.size());
  collision_events_ += static_cast<std::int64_t>(snap.collided.size());
  teleport_events_ += static_cast<std::int64_t>(snap.teleported.size());
  collided_.insert(snap.collided.begin(), snap.collided.end());
  teleported_.insert(snap.teleported.begin(), snap.teleported.end());
  for (const auto& v : snap.vehicles) {
    if (!v.in_study_area) {
      last_lane_.erase(v.id);
      continue;
    }
    seen_.insert(v.id);
    time_spent_s_ += step_s_;
    distance_m_ += v.speed_mps * step_s_;
    lane_distance_m_[v.ngsim_lane] += v.speed_mps * step_s_;
    lane_time_s_[v.ngsim_lane] += step_s_;
    const auto it = last_lane_.find(v.id);
    if (it != last_lane_.end() && it->second != v.ngsim_lane) ++lane_changes_;
    last_lane_[v.id] = v.ngsim_lane;
  }
}

double TrafficStats::meanSpeedMps() const {
  return time_spent_s_ > 0 ? distance_m_ / time_spent_s_ : 0.0;
}

double TrafficStats::flowPerLaneVph() const {
  if (recorded_s_ <= 0 || lanes_ <= 0) return 0.0;
  return distance_m_ / (length_m_ * recorded_s_) * 3600.0 / lanes_;
}

double TrafficStats::densityPerLaneVpkm() const {
  if (recorded_s_ <= 0 || lanes_ <= 0) return 0.0;
  return time_spent_s_ / (length_m_ * recorded_s_) * 1000.0 / lanes_;
}

nlohmann::json TrafficStats::toJson() const {
  nlohmann::json lanes = nlohmann::json::object();
  for (const auto& [lane, dist] : lane_distance_m_) {
    const double t = lane_time_s_.at(lane);
    lanes[std::to_string(lane)] = {
        {"flow_vph", recorded_s_ > 0 ? dist / (length_m_ * recorded_s_) * 3600.0 : 0.0},
        {"density_vpkm", recorded_s_ > 0 ? t / (length_m_ * recorded_s_) * 1000.0 : 0.0},
        {"mean_speed_mps", t > 0 ? dist / t : 0.0}};
  }
  const double vkm = distance_m_ / 1000.0;
  return {{"vehicles", vehicles()},
          {"recorded_s", recorded_s_},
          {"mean_speed_mps", meanSpeedMps()},
          {"flow_per_lane_vph", flowPerLaneVph()},
          {"density_per_lane_vpkm", densityPerLaneVpkm()},
          {"lanes", lanes},
          {"vehicle_km", vkm},
          {"lane_changes", lane_changes_},
          {"lane_changes_per_vehicle_km", vkm > 0 ? lane_changes_ / vkm : 0.0},
          {"departed", departed_},
          {"arrived", arrived_},
          {"collisions", static_cast<std::int64_t>(collided_.size())},
          {"collision_events", collision_events_},
          {"teleports", static_cast<std::int64_t>(teleported_.size())},
          {"teleport_events", teleport_events_}};
}

}  // namespace iaknn::eval
