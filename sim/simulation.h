#pragma once
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/vehicle_state.h"
#include "sim/network.h"
#include "sim/scenario.h"

namespace iaknn::sim {

enum class Backend { kLibsumo, kTraci };
Backend parseBackend(const std::string& name);  // "libsumo" | "traci"; InputError otherwise
const char* toString(Backend b);

// One lane of the loaded network, as SUMO built it.
struct LaneShape {
  std::string lane_id;
  std::string edge_id;
  int index = 0;            // SUMO index, 0 = rightmost
  int ngsim_lane = 0;       // 0 where unmapped
  double width_m = 0.0;
  std::vector<Point2> shape;       // centre line, network frame (as SUMO reports it)
  std::vector<Point2> road_shape;  // the same in the road frame
  std::vector<std::string> allowed;  // vClasses; empty = all
};

struct LaneGeometry {
  std::vector<LaneShape> lanes;  // normal lanes only, no junction-internal ones
  // Lateral position (road frame) of the left edge of the leftmost
  // study-area lane: the NGSIM Local_X origin.
  double left_edge_y_m = 0.0;
  std::shared_ptr<const RoadFrame> frame;  // the network's road frame
};

struct SimulationOptions {
  Backend backend = Backend::kLibsumo;
  // TraCI: empty host = launch `sumo` on a free local port; otherwise
  // connect to a server already running this scenario's inputs.
  std::string traci_host;
  int traci_port = 0;
  std::filesystem::path work_dir;  // where generated SUMO inputs and logs go
};

// One interface, two backends. Each step() advances SUMO by one step length
// and refreshes the ground-truth snapshot.
class Simulation {
 public:
  virtual ~Simulation() = default;
  virtual void start(const Scenario& scenario) = 0;
  // Returns false once the scenario's end time has been reached.
  virtual bool step() = 0;
  virtual const WorldSnapshot& snapshot() const = 0;
  virtual const LaneGeometry& laneGeometry() const = 0;
  virtual void close() = 0;
  virtual Backend backend() const = 0;

  // Closed loop (drive): a vehicle taken over is no longer driven by SUMO's
  // models. Its speed and lane are what commandSpeed / commandLaneChange
  // say, with SUMO's safe-speed, acceleration bounds and lane-change safety
  // checks off (speed mode 0, lane-change mode 0), so a planner's mistakes
  // are its own. release() hands it back (SUMO's default modes).
  virtual void takeControl(const std::string& sumo_id) = 0;
  virtual void release(const std::string& sumo_id) = 0;
  // Applies from the next step on. Also works on vehicles not taken over:
  // SUMO then still brakes within the vehicle's limits (tests use it to stop
  // a leader).
  virtual void commandSpeed(const std::string& sumo_id, double speed_mps) = 0;
  // Towards the lane of this index on the vehicle's edge, held for duration_s.
  virtual void commandLaneChange(const std::string& sumo_id, int lane_index, double duration_s) = 0;
  // The vehicle's speed limit where it is (lane limit × its speed factor).
  virtual double allowedSpeed(const std::string& sumo_id) = 0;
};

std::unique_ptr<Simulation> makeSimulation(const SimulationOptions& options);

}  // namespace iaknn::sim
