// Shared body of the libsumo and TraCI backends. libsumo and libtraci expose
// the same API in two namespaces, from the same headers, so they cannot be
// included in one translation unit: each backend .cpp defines
// IAKNN_SUMO_NS and IAKNN_BACKEND_CLASS and includes this file.
// (Not a header: no include guard on purpose.)

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>

#include "core/error.h"
#include "core/units.h"
#include "sim/simulation.h"
#include "sim/sumo_inputs.h"

namespace iaknn::sim {
namespace {

namespace api = IAKNN_SUMO_NS;

[[maybe_unused]] const std::vector<int>& subscribedVars() {
  static const std::vector<int> kVars = {
      libsumo::VAR_POSITION,     libsumo::VAR_ANGLE,         libsumo::VAR_SPEED,
      libsumo::VAR_ACCELERATION, libsumo::VAR_LANE_ID,       libsumo::VAR_LANE_INDEX,
      libsumo::VAR_LANEPOSITION_LAT};
  return kVars;
}

template <class T>
[[maybe_unused]] const T* as(const libsumo::TraCIResults& r, int var) {
  const auto it = r.find(var);
  if (it == r.end()) return nullptr;
  return dynamic_cast<const T*>(it->second.get());
}

}  // namespace

class IAKNN_BACKEND_CLASS : public Simulation {
 public:
  explicit IAKNN_BACKEND_CLASS(SimulationOptions options) : options_(std::move(options)) {}
  ~IAKNN_BACKEND_CLASS() override { close(); }

  void start(const Scenario& scenario) override {
    scenario_ = scenario;
    network_ = &network(scenario.network);
    frame_ = network_->frame.get();
    // Only a frame that is not SUMO's own changes headings (the shipped
    // networks keep SUMO's angles to the bit).
    road_turns_ = !frame_->straight() || frame_->directionRad(0.0) != 0.0;
    if (!std::filesystem::exists(network_->netFile())) {
      throw InputError("network file '" + network_->netFile().string() + "' for network '" +
                       network_->name + "' is missing; build the 'networks' target (cmake --build build)");
    }
    const auto dir = options_.work_dir.empty() ? std::filesystem::temp_directory_path() /
                                                     ("iaknn-sumo-" + std::to_string(::getpid()))
                                               : options_.work_dir;
    inputs_ = writeSumoInputs(scenario, dir / "sumo");
    std::vector<std::string> args = inputs_.args();
    args.push_back("--log");
    log_path_ = dir / "sumo" / "sumo.log";
    args.push_back(log_path_.string());
    try {
      connect(args, dir / "sumo");
      open_ = true;
      readGeometry();
    } catch (const libsumo::TraCIException& e) {
      throw RuntimeFailure(std::string("SUMO failed to start (") + toString(backend()) +
                           "): " + e.what() + "; see " + (dir / "sumo" / "sumo.log").string());
    } catch (const std::exception& e) {
      throw RuntimeFailure(std::string("SUMO failed to start (") + toString(backend()) +
                           "): " + e.what() + "; see " + (dir / "sumo" / "sumo.log").string());
    }
    snapshot_ = WorldSnapshot{};
    end_step_ = static_cast<std::int64_t>(std::llround(inputs_.end_time_s / scenario.step_length_s));
  }

  bool step() override {
    if (!open_) throw RuntimeFailure("Simulation::step() called before start()");
    if (snapshot_.step >= end_step_) return false;
    try {
      api::Simulation::step();
      WorldSnapshot next;
      next.step = snapshot_.step + 1;
      next.time_s = api::Simulation::getTime();
      next.departed = api::Simulation::getDepartedIDList();
      next.arrived = api::Simulation::getArrivedIDList();
      next.teleported = api::Simulation::getStartingTeleportIDList();
      next.collided = api::Simulation::getCollidingVehiclesIDList();
      for (const auto& id : next.departed) admit(id);
      for (const auto& id : next.arrived) {
        const auto it = by_sumo_id_.find(id);
        if (it != by_sumo_id_.end()) {
          active_.erase(it->second);
          by_sumo_id_.erase(it);
        }
      }
      next.vehicles.reserve(active_.size());
#ifdef IAKNN_SUMO_DIRECT_GETTERS
      // In process, a getter is a lookup and a read; the subscription
      // machinery would serialise every value through tcpip::Storage and
      // build a map of result objects per vehicle per step.
      for (auto& [stable_id, v] : active_) {
        const std::string& id = v.state.sumo_id;
        Raw raw;
        const libsumo::TraCIPosition pos = api::Vehicle::getPosition(id);
        raw.x = pos.x;
        raw.y = pos.y;
        raw.lane_id = api::Vehicle::getLaneID(id);
        if (raw.lane_id.empty() || raw.x == libsumo::INVALID_DOUBLE_VALUE) continue;  // teleporting
        raw.angle = api::Vehicle::getAngle(id);
        raw.speed = api::Vehicle::getSpeed(id);
        raw.accel = api::Vehicle::getAcceleration(id);
        raw.lane_index = api::Vehicle::getLaneIndex(id);
        raw.lateral = api::Vehicle::getLateralLanePosition(id);
        fill(raw, &v);
        next.vehicles.push_back(v.state);
      }
#else
      const libsumo::SubscriptionResults results = api::Vehicle::getAllSubscriptionResults();
      for (auto& [stable_id, v] : active_) {
        const auto it = results.find(v.state.sumo_id);
        if (it == results.end()) continue;
        Raw raw;
        if (!unpack(it->second, &raw)) continue;  // teleporting: off the network
        fill(raw, &v);
        next.vehicles.push_back(v.state);
      }
#endif
      snapshot_ = std::move(next);
    } catch (const libsumo::TraCIException& e) {
      throw RuntimeFailure(std::string("SUMO failed at t = ") + std::to_string(snapshot_.time_s) +
                           " s: " + e.what());
    } catch (const std::runtime_error& e) {
      // libtraci reports a dead server as tcpip::SocketException.
      char t[32];
      std::snprintf(t, sizeof t, "%.1f", snapshot_.time_s);
      throw RuntimeFailure(std::string("SUMO failed at t = ") + t + " s: lost the connection to the SUMO server (" +
                           e.what() + "); did it crash or get killed? Its log: " + log_path_.string());
    }
    return true;
  }

  void takeControl(const std::string& id) override {
    guard("take over", id, [&] {
      api::Vehicle::setSpeedMode(id, 0);
      api::Vehicle::setLaneChangeMode(id, 0);
    });
  }
  void release(const std::string& id) override {
    guard("release", id, [&] {
      api::Vehicle::setSpeed(id, -1.0);       // back to the car-following model
      api::Vehicle::setSpeedMode(id, 31);     // SUMO's defaults
      api::Vehicle::setLaneChangeMode(id, 1621);
    });
  }
  void commandSpeed(const std::string& id, double speed_mps) override {
    guard("set the speed of", id, [&] { api::Vehicle::setSpeed(id, std::max(0.0, speed_mps)); });
  }
  void commandLaneChange(const std::string& id, int lane_index, double duration_s) override {
    guard("change the lane of", id, [&] { api::Vehicle::changeLane(id, lane_index, duration_s); });
  }
  double allowedSpeed(const std::string& id) override {
    double v = 0.0;
    guard("read the allowed speed of", id, [&] { v = api::Vehicle::getAllowedSpeed(id); });
    return v;
  }

  const WorldSnapshot& snapshot() const override { return snapshot_; }
  const LaneGeometry& laneGeometry() const override { return geometry_; }
  Backend backend() const override;

  void close() override {
    if (open_) {
      open_ = false;
      try {
        api::Simulation::close();
      } catch (const std::exception&) {
        // Closing a simulation whose server already died is not an error.
      }
    }
    afterClose();
  }

 private:
  struct Tracked {
    VehicleState state;
    int last_ngsim_lane = 0;
  };

  template <class F>
  void guard(const char* what, const std::string& id, F&& f) {
    if (!open_) throw RuntimeFailure(std::string("cannot ") + what + " '" + id + "': SUMO is not running");
    try {
      f();
    } catch (const libsumo::TraCIException& e) {
      throw RuntimeFailure(std::string("SUMO could not ") + what + " vehicle '" + id + "' at t = " +
                           std::to_string(snapshot_.time_s) + " s: " + e.what());
    }
  }
  void connect(const std::vector<std::string>& args, const std::filesystem::path& dir);
  void afterClose();

  void admit(const std::string& sumo_id) {
    if (by_sumo_id_.count(sumo_id)) return;
    Tracked t;
    t.state.sumo_id = sumo_id;
    t.state.id = next_id_++;
    t.state.length_m = api::Vehicle::getLength(sumo_id);
    t.state.width_m = api::Vehicle::getWidth(sumo_id);
    const std::string vclass = api::Vehicle::getVehicleClass(sumo_id);
    t.state.vclass = vclass == "truck" || vclass == "trailer" || vclass == "bus"
                         ? VehicleClass::kTruck
                         : (vclass == "motorcycle" || vclass == "moped") ? VehicleClass::kMotorcycle
                                                                          : VehicleClass::kCar;
    t.state.hov = vclass == "hov";
#ifndef IAKNN_SUMO_DIRECT_GETTERS
    api::Vehicle::subscribe(sumo_id, subscribedVars());
#endif
    by_sumo_id_[sumo_id] = t.state.id;
    active_.emplace(t.state.id, std::move(t));
  }

  // One vehicle's values for a step, from subscription results or getters.
  struct Raw {
    double x = 0, y = 0, angle = 0, speed = 0, accel = 0, lateral = 0;
    int lane_index = -1;
    std::string lane_id;
  };

  static bool unpack(const libsumo::TraCIResults& r, Raw* raw) {
    const auto* pos = as<libsumo::TraCIPosition>(r, libsumo::VAR_POSITION);
    const auto* lane = as<libsumo::TraCIString>(r, libsumo::VAR_LANE_ID);
    if (pos == nullptr || lane == nullptr || lane->value.empty() ||
        pos->x == libsumo::INVALID_DOUBLE_VALUE) {
      return false;
    }
    raw->x = pos->x;
    raw->y = pos->y;
    raw->lane_id = lane->value;
    if (const auto* a = as<libsumo::TraCIDouble>(r, libsumo::VAR_ANGLE)) raw->angle = a->value;
    if (const auto* v = as<libsumo::TraCIDouble>(r, libsumo::VAR_SPEED)) raw->speed = v->value;
    if (const auto* a = as<libsumo::TraCIDouble>(r, libsumo::VAR_ACCELERATION)) raw->accel = a->value;
    if (const auto* i = as<libsumo::TraCIInt>(r, libsumo::VAR_LANE_INDEX)) raw->lane_index = i->value;
    if (const auto* l = as<libsumo::TraCIDouble>(r, libsumo::VAR_LANEPOSITION_LAT)) raw->lateral = l->value;
    return true;
  }

  void fill(const Raw& raw, Tracked* t) {
    VehicleState& s = t->state;
    const RoadPoint rp = frame_->toRoad(raw.x, raw.y);
    s.x_m = rp.x_m;
    s.y_m = rp.y_m;
    s.heading_rad = units::sumoAngleToHeadingRad(raw.angle);
    // SUMO's angle is the body's, rear to front: relative to the road under
    // the body, a car keeping its lane on a curve heads along the road.
    if (road_turns_) {
      s.heading_rad =
          std::remainder(s.heading_rad - frame_->chordDirectionRad(s.x_m - s.length_m, s.x_m), 2 * M_PI);
    }
    s.speed_mps = raw.speed;
    s.accel_mps2 = raw.accel;
    s.lane_index = raw.lane_index;
    s.lateral_offset_m = raw.lateral;
    const std::string& lane_id = raw.lane_id;
    s.lane_id = lane_id;
    std::string edge;
    int index = 0;
    int ngsim = 0;
    if (lane_id[0] != ':' && splitLaneId(lane_id, &edge, &index)) {
      ngsim = network_->ngsimLane(edge, index);
    }
    // On a junction-internal lane keep the lane the vehicle came from, so the
    // NGSIM lane id does not flicker to 0 at edge boundaries.
    if (ngsim == 0) ngsim = t->last_ngsim_lane;
    t->last_ngsim_lane = ngsim;
    s.ngsim_lane = ngsim;
    s.in_study_area = ngsim != 0 && s.x_m >= scenario_.study_area.start_m &&
                      s.x_m <= scenario_.study_area.end_m;
  }

  void readGeometry() {
    geometry_ = LaneGeometry{};
    double left_edge = -1e300;
    for (const std::string& id : api::Lane::getIDList()) {
      if (id.empty() || id[0] == ':') continue;
      LaneShape ls;
      ls.lane_id = id;
      splitLaneId(id, &ls.edge_id, &ls.index);
      ls.ngsim_lane = network_->ngsimLane(ls.edge_id, ls.index);
      ls.width_m = api::Lane::getWidth(id);
      for (const auto& p : api::Lane::getShape(id).value) {
        ls.shape.push_back({p.x, p.y});
        const RoadPoint rp = frame_->toRoad(p.x, p.y);
        ls.road_shape.push_back({rp.x_m, rp.y_m});
      }
      ls.allowed = api::Lane::getAllowed(id);
      if (ls.ngsim_lane == 1) {
        for (const auto& p : ls.road_shape) {
          if (p.x_m >= scenario_.study_area.start_m && p.x_m <= scenario_.study_area.end_m) {
            left_edge = std::max(left_edge, p.y_m + ls.width_m / 2.0);
          }
        }
      }
      geometry_.lanes.push_back(std::move(ls));
    }
    std::sort(geometry_.lanes.begin(), geometry_.lanes.end(),
              [](const LaneShape& a, const LaneShape& b) { return a.lane_id < b.lane_id; });
    geometry_.left_edge_y_m = left_edge > -1e299 ? left_edge : 0.0;
    geometry_.frame = network_->frame;
  }

  SimulationOptions options_;
  Scenario scenario_;
  const Network* network_ = nullptr;
  const RoadFrame* frame_ = nullptr;
  bool road_turns_ = false;
  SumoInputs inputs_;
  bool open_ = false;
  std::int64_t end_step_ = 0;
  std::int64_t next_id_ = 1;
  std::map<std::int64_t, Tracked> active_;            // by stable id: deterministic order
  std::map<std::string, std::int64_t> by_sumo_id_;
  WorldSnapshot snapshot_;
  LaneGeometry geometry_;
  int server_pid_ = -1;  // TraCI: the sumo we launched
  std::filesystem::path log_path_;
};

}  // namespace iaknn::sim
