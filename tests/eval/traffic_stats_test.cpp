#include "eval/traffic_stats.h"

#include <gtest/gtest.h>

#include <cmath>

namespace iaknn::eval {
namespace {

VehicleState vehicle(std::int64_t id, int lane, double x, double speed, bool in_study = true) {
  VehicleState v;
  v.id = id;
  v.sumo_id = "veh" + std::to_string(id);
  v.ngsim_lane = lane;
  v.x_m = x;
  v.speed_mps = speed;
  v.in_study_area = in_study;
  return v;
}

WorldSnapshot snapshot(std::int64_t step, double dt, std::vector<VehicleState> vs) {
  WorldSnapshot s;
  s.step = step;
  s.time_s = step * dt;
  s.vehicles = std::move(vs);
  return s;
}

// Two vehicles at constant speed for N steps through a 100 m, 2-lane study
// area. By hand (Edie, region = 100 m x N*dt s):
//  distance travelled = 10*0.1*50 + 20*0.1*50 = 150 m, time spent = 2*5 = 10 s
//  flow    = 150 / (100 m * 5 s) = 0.3 veh/s over 2 lanes = 540 veh/h/lane
//  density = 10 / (100 m * 5 s) = 0.02 veh/m over 2 lanes = 10 veh/km/lane
//  speed   = 150 / 10 = 15 m/s (space-mean)
// Per lane: one vehicle in 100 m all the time = 10 veh/km, flow v/L = 360
// and 720 veh/h.
TEST(TrafficStats, EdieMeasuresOfTwoConstantSpeedVehicles) {
  const double dt = 0.1;
  const int n = 50;
  TrafficStats stats(100.0, 2, dt);
  for (int k = 1; k <= n; ++k) {
    stats.add(snapshot(k, dt, {vehicle(1, 1, 10 + k * 1.0, 10.0), vehicle(2, 2, 5 + k * 2.0, 20.0)}));
  }
  EXPECT_NEAR(stats.flowPerLaneVph(), 540.0, 1e-9);
  EXPECT_NEAR(stats.densityPerLaneVpkm(), 10.0, 1e-9);
  EXPECT_NEAR(stats.meanSpeedMps(), 15.0, 1e-12);
  EXPECT_EQ(stats.vehicles(), 2);
  EXPECT_EQ(stats.laneChanges(), 0);

  const nlohmann::json j = stats.toJson();
  EXPECT_NEAR(j.at("recorded_s").get<double>(), 5.0, 1e-12);
  EXPECT_NEAR(j.at("flow_per_lane_vph").get<double>(), 540.0, 1e-9);
  EXPECT_NEAR(j.at("density_per_lane_vpkm").get<double>(), 10.0, 1e-9);
  EXPECT_NEAR(j.at("mean_speed_mps").get<double>(), 15.0, 1e-12);
  EXPECT_NEAR(j.at("vehicle_km").get<double>(), 0.150, 1e-12);
  EXPECT_EQ(j.at("vehicles").get<std::int64_t>(), 2);
  const auto& lanes = j.at("lanes");
  ASSERT_EQ(lanes.size(), 2u);
  EXPECT_NEAR(lanes.at("1").at("flow_vph").get<double>(), 360.0, 1e-9);
  EXPECT_NEAR(lanes.at("1").at("density_vpkm").get<double>(), 10.0, 1e-9);
  EXPECT_NEAR(lanes.at("1").at("mean_speed_mps").get<double>(), 10.0, 1e-12);
  EXPECT_NEAR(lanes.at("2").at("flow_vph").get<double>(), 720.0, 1e-9);
  EXPECT_NEAR(lanes.at("2").at("density_vpkm").get<double>(), 10.0, 1e-9);
  EXPECT_NEAR(lanes.at("2").at("mean_speed_mps").get<double>(), 20.0, 1e-12);
  EXPECT_EQ(j.at("lane_changes").get<std::int64_t>(), 0);
  EXPECT_EQ(j.at("lane_changes_per_vehicle_km").get<double>(), 0.0);
  EXPECT_EQ(j.at("collisions").get<std::int64_t>(), 0);
  EXPECT_EQ(j.at("teleports").get<std::int64_t>(), 0);
}

TEST(TrafficStats, VehiclesOutsideTheStudyAreaAddNothingButTimeStillRuns) {
  // One vehicle inside for the first half, outside for the second half; a
  // second vehicle never inside. Region = 200 m x 2 s, 1 lane.
  const double dt = 0.5;
  TrafficStats stats(200.0, 1, dt);
  stats.add(snapshot(1, dt, {vehicle(1, 3, 10, 8.0), vehicle(2, 3, -50, 30.0, false)}));
  stats.add(snapshot(2, dt, {vehicle(1, 3, 14, 8.0), vehicle(2, 3, -35, 30.0, false)}));
  stats.add(snapshot(3, dt, {vehicle(1, 3, 250, 8.0, false)}));
  stats.add(snapshot(4, dt, {}));
  // distance 2 * 8 * 0.5 = 8 m, time 1 s; flow = 8/(200*2) veh/s = 72 veh/h,
  // density = 1/(200*2) veh/m = 2.5 veh/km, speed 8 m/s.
  EXPECT_NEAR(stats.flowPerLaneVph(), 72.0, 1e-9);
  EXPECT_NEAR(stats.densityPerLaneVpkm(), 2.5, 1e-9);
  EXPECT_NEAR(stats.meanSpeedMps(), 8.0, 1e-12);
  EXPECT_EQ(stats.vehicles(), 1);
}

TEST(TrafficStats, LaneChangesInsideTheStudyAreaAreCounted) {
  const double dt = 0.1;
  TrafficStats stats(100.0, 3, dt);
  const std::vector<int> lanes_of_1 = {1, 1, 2, 2, 2, 3, 2, 2};  // 3 changes
  const std::vector<int> lanes_of_2 = {3, 3, 3, 3, 3, 3, 3, 3};  // none
  for (std::size_t k = 0; k < lanes_of_1.size(); ++k) {
    stats.add(snapshot(static_cast<std::int64_t>(k + 1), dt,
                       {vehicle(1, lanes_of_1[k], 10 + k, 10.0), vehicle(2, lanes_of_2[k], 50 + k, 10.0)}));
  }
  EXPECT_EQ(stats.laneChanges(), 3);
  const nlohmann::json j = stats.toJson();
  EXPECT_EQ(j.at("lane_changes").get<std::int64_t>(), 3);
  // 2 vehicles * 8 steps * 10 m/s * 0.1 s = 16 m = 0.016 veh-km.
  EXPECT_NEAR(j.at("vehicle_km").get<double>(), 0.016, 1e-12);
  EXPECT_NEAR(j.at("lane_changes_per_vehicle_km").get<double>(), 3 / 0.016, 1e-6);
}

TEST(TrafficStats, ALaneChangeOutsideTheStudyAreaIsNotCounted) {
  const double dt = 0.1;
  TrafficStats stats(100.0, 2, dt);
  stats.add(snapshot(1, dt, {vehicle(1, 1, 95, 10.0)}));
  stats.add(snapshot(2, dt, {vehicle(1, 1, 105, 10.0, false)}));
  stats.add(snapshot(3, dt, {vehicle(1, 2, 110, 10.0, false)}));  // changes outside
  EXPECT_EQ(stats.laneChanges(), 0);
  // Two vehicles that swap lanes inside: two changes.
  stats.add(snapshot(4, dt, {vehicle(2, 1, 10, 10.0), vehicle(3, 2, 10, 10.0)}));
  stats.add(snapshot(5, dt, {vehicle(2, 2, 11, 10.0), vehicle(3, 1, 11, 10.0)}));
  EXPECT_EQ(stats.laneChanges(), 2);
}

TEST(TrafficStats, CollisionsAndTeleportsAreCountedOncePerVehicle) {
  const double dt = 0.1;
  TrafficStats stats(100.0, 1, dt);
  for (int k = 1; k <= 5; ++k) {
    WorldSnapshot s = snapshot(k, dt, {vehicle(1, 1, 10, 5.0), vehicle(2, 1, 12, 5.0)});
    if (k >= 2 && k <= 4) s.collided = {"veh1", "veh2"};  // SUMO reports them every step
    if (k == 5) s.collided = {"veh7"};
    if (k == 1 || k == 3) s.teleported = {"veh9"};        // the same vehicle twice
    if (k == 1) s.departed = {"veh1", "veh2"};
    if (k == 5) s.arrived = {"veh3"};
    stats.add(s);
  }
  const nlohmann::json j = stats.toJson();
  EXPECT_EQ(j.at("collisions").get<std::int64_t>(), 3);        // veh1, veh2, veh7
  EXPECT_EQ(j.at("collision_events").get<std::int64_t>(), 7);  // 3 * 2 + 1
  EXPECT_EQ(j.at("teleports").get<std::int64_t>(), 1);         // veh9
  EXPECT_EQ(j.at("teleport_events").get<std::int64_t>(), 2);
  EXPECT_EQ(j.at("departed").get<std::int64_t>(), 2);
  EXPECT_EQ(j.at("arrived").get<std::int64_t>(), 1);
}

TEST(TrafficStats, EmptyRunGivesZerosNotNaN) {
  TrafficStats none(100.0, 2, 0.1);
  EXPECT_EQ(none.flowPerLaneVph(), 0.0);
  EXPECT_EQ(none.densityPerLaneVpkm(), 0.0);
  EXPECT_EQ(none.meanSpeedMps(), 0.0);
  TrafficStats empty_road(100.0, 2, 0.1);
  for (int k = 1; k <= 10; ++k) empty_road.add(snapshot(k, 0.1, {}));
  const nlohmann::json j = empty_road.toJson();
  for (const char* key : {"mean_speed_mps", "flow_per_lane_vph", "density_per_lane_vpkm",
                          "lane_changes_per_vehicle_km"}) {
    EXPECT_EQ(j.at(key).get<double>(), 0.0) << key;
  }
  EXPECT_TRUE(j.at("lanes").empty());
  EXPECT_NEAR(j.at("recorded_s").get<double>(), 1.0, 1e-12);
}

TEST(TrafficStats, StandingVehiclesAddDensityButNoFlow) {
  // A jam: 3 stopped vehicles in 60 m of one lane for 2 s: density
  // 3/60 m = 50 veh/km, flow 0, speed 0.
  TrafficStats stats(60.0, 1, 0.1);
  for (int k = 1; k <= 20; ++k) {
    stats.add(snapshot(k, 0.1, {vehicle(1, 1, 10, 0.0), vehicle(2, 1, 20, 0.0), vehicle(3, 1, 30, 0.0)}));
  }
  EXPECT_NEAR(stats.densityPerLaneVpkm(), 50.0, 1e-9);
  EXPECT_EQ(stats.flowPerLaneVph(), 0.0);
  EXPECT_EQ(stats.meanSpeedMps(), 0.0);
}

}  // namespace
}  // namespace iaknn::eval
