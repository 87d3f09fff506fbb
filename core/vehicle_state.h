#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace iaknn {

// NGSIM v_Class numbering.
enum class VehicleClass : int { kMotorcycle = 1, kCar = 2, kTruck = 3 };

const char* toString(VehicleClass c);

// Ground truth (or an observation of it) for one vehicle at one instant.
// Positions are the front-bumper centre in the road-aligned frame of the
// network's reference path: x the arc length along it (NGSIM's Local_Y
// direction), y the offset to the left of it; heading relative to the road.
// On a straight network drawn along the x axis (the shipped ones) this is
// SUMO's own frame (RoadFrame maps between the two).
struct VehicleState {
  std::string sumo_id;
  std::int64_t id = -1;  // stable integer id, assigned in order of first appearance
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;  // CCW from the road's direction
  double speed_mps = 0.0;
  double accel_mps2 = 0.0;   // longitudinal
  std::string lane_id;       // SUMO lane id ("study_3"); empty off-lane
  int lane_index = -1;       // SUMO index, 0 = rightmost
  int ngsim_lane = 0;        // NGSIM Lane_ID, 1 = leftmost; 0 where unmapped
  double lateral_offset_m = 0.0;  // from the lane centre, + left
  double length_m = 0.0;
  double width_m = 0.0;
  VehicleClass vclass = VehicleClass::kCar;
  bool hov = false;
  bool in_study_area = false;
  // Sensor coverage (sim/sensor.h, stage 7): this vehicle is a neighbour in
  // the window of a host h only if coverage_draw < h.coverage_level. Truth
  // and full coverage keep 0 and 1: everyone is visible to everyone.
  double coverage_draw = 0.0;
  double coverage_level = 1.0;
};
// Whether `v` is visible in the neighbourhood of `host` (coverage).
inline bool coveredFor(const VehicleState& v, const VehicleState& host) {
  return v.coverage_draw < host.coverage_level;
}

struct WorldSnapshot {
  std::int64_t step = 0;
  double time_s = 0.0;
  std::vector<VehicleState> vehicles;  // sorted by id
  // Events during the step that produced this snapshot (SUMO ids).
  std::vector<std::string> departed;
  std::vector<std::string> arrived;
  std::vector<std::string> teleported;
  std::vector<std::string> collided;
};

}  // namespace iaknn
