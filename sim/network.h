#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace iaknn::sim {

// A route through a network and what share of an entry's demand takes it.
struct RouteSpec {
  std::string id;
  std::vector<std::string> edges;
};

// Everything the code knows about one network, in one table: where its
// .net.xml is, where the study area lies, its routes, and the mapping from
// SUMO lanes to NGSIM Lane_ID numbering (1 = leftmost).
struct Network {
  std::string name;
  std::string description;
  double study_start_m = 0.0;  // x range of the study area
  double study_end_m = 0.0;
  double min_x_m = 0.0;        // x range of the whole network
  double max_x_m = 0.0;
  bool has_onramp = false;
  bool has_offramp = false;
  bool has_hov_lane = false;
  std::string bottleneck_edge;
  RouteSpec mainline;          // through traffic
  RouteSpec onramp_through;    // on-ramp to mainline
  RouteSpec mainline_exit;     // mainline to off-ramp
  RouteSpec onramp_exit;       // on-ramp to off-ramp
  // edge id -> NGSIM Lane_ID for each SUMO lane index (0 = rightmost)
  std::map<std::string, std::vector<int>> ngsim_lanes;
  int mainline_lanes = 0;      // lanes counted for per-lane flow/density
  // SUMO departSpeed of mainline flows: 22 m/s lets the presets reach their
  // demand (insertion at "desired" caps inflow); "desired" starts test
  // traffic at its free speed.
  std::string mainline_depart_speed = "22";
  std::int64_t global_time_epoch_ms = 0;  // NGSIM Global_Time of simulated t = 0

  std::filesystem::path netFile() const;
  // NGSIM Lane_ID of a SUMO lane; 0 where the lane is not mapped (internal
  // junction lanes).
  int ngsimLane(const std::string& edge_id, int lane_index) const;
};

const std::vector<std::string>& networkNames();
// Throws InputError naming the allowed networks.
const Network& network(const std::string& name);

// Splits a SUMO lane id "edge_3" into edge id and index; false for ids that
// do not end in "_<int>".
bool splitLaneId(const std::string& lane_id, std::string* edge, int* index);

}  // namespace iaknn::sim
