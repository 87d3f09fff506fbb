#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <vector>

#include "core/ngsim.h"
#include "core/vehicle_state.h"
#include "sim/network.h"
#include "sim/simulation.h"

namespace iaknn::sim {

// Turns ground-truth snapshots into NGSIM rows for the vehicles inside the
// study area: real column layout and units, Preceding/Following and headways
// computed per lane as NGSIM defines them (front-to-front).
class TrajectoryRecorder {
 public:
  TrajectoryRecorder(const Network& net, const LaneGeometry& geometry, double study_start_m);

  void record(const WorldSnapshot& snapshot);
  // Write v_Vel and v_Acc as NGSIM published them, centred differences of
  // the recorded positions (ngsim::deriveKinematics), instead of the
  // snapshots' readings. For observations whose kinematics a sensor derived
  // online (2 frames late), this is the file NGSIM's processing would give.
  void setNgsimKinematics(bool on) { ngsim_kinematics_ = on; }
  // Rows in (Frame_ID, Vehicle_ID) order with Total_Frames filled in.
  std::vector<ngsim::Row> rows() const;
  void writeCsv(const std::filesystem::path& path) const;

 private:
  const Network& net_;
  std::shared_ptr<const RoadFrame> frame_;
  double left_edge_y_m_;
  double study_start_m_;
  std::vector<ngsim::Row> rows_;
  bool ngsim_kinematics_ = false;
};

}  // namespace iaknn::sim
