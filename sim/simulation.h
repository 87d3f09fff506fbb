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
};

std::unique_ptr<Simulation> makeSimulation(const SimulationOptions& options);

}  // namespace iaknn::sim
