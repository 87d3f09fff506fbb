#pragma once
#include <cstdint>
#include <map>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "core/vehicle_state.h"

namespace iaknn::eval {

// Macroscopic traffic measures of the study area, by Edie's generalised
// definitions over the recorded (post-warm-up) time-space region:
// flow = distance travelled / (length x time), density = time spent /
// (length x time), space-mean speed = distance / time spent.
class TrafficStats {
 public:
  TrafficStats(double study_length_m, int lanes, double step_s);
  void add(const WorldSnapshot& snapshot);
  nlohmann::json toJson() const;

  double meanSpeedMps() const;
  double flowPerLaneVph() const;      // averaged over lanes
  double densityPerLaneVpkm() const;  // averaged over lanes
  std::int64_t vehicles() const { return static_cast<std::int64_t>(seen_.size()); }
  std::int64_t laneChanges() const { return lane_changes_; }

 private:
  double length_m_;
  int lanes_;
  double step_s_;
  double recorded_s_ = 0.0;
  double time_spent_s_ = 0.0;           // vehicle-seconds
  double distance_m_ = 0.0;             // vehicle-metres
  std::map<int, double> lane_distance_m_;
  std::map<int, double> lane_time_s_;
  std::set<std::int64_t> seen_;
  std::map<std::int64_t, int> last_lane_;
  std::int64_t lane_changes_ = 0;
  std::int64_t departed_ = 0, arrived_ = 0;
  std::set<std::string> collided_, teleported_;
  std::int64_t collision_events_ = 0, teleport_events_ = 0;
};

}  // namespace iaknn::eval
