#include "sim/network.h"

#include <cstdlib>

#include "core/build_config.h"
#include "core/error.h"

namespace iaknn::sim {
namespace {

// NGSIM ids of an n-lane mainline edge, by SUMO index (0 = rightmost):
// NGSIM counts from the left, SUMO from the right.
std::vector<int> mainline(int n, int first_ngsim = 1) {
  std::vector<int> ids(n);
  for (int k = 0; k < n; ++k) ids[k] = first_ngsim + (n - 1 - k);
  return ids;
}

std::vector<int> withRightLane(std::vector<int> lanes_left_to_right_by_index, int right_ngsim) {
  lanes_left_to_right_by_index.insert(lanes_left_to_right_by_index.begin(), right_ngsim);
  return lanes_left_to_right_by_index;
}

std::vector<Network> buildCatalog() {
  std::vector<Network> nets;

  // US-101 southbound (Hollywood Freeway) at the NGSIM site: 5 mainline
  // lanes, an auxiliary lane (NGSIM 6) from the Ventura on-ramp (7) to the
  // Cahuenga off-ramp (8). See networks/README.md for the geometry.
  Network us;
  us.name = "us101";
  us.description = "US-101 Hollywood Fwy: 5 lanes + auxiliary lane between on- and off-ramp, 640 m study area";
  us.study_start_m = 0.0;
  us.study_end_m = 640.0;
  us.min_x_m = -1000.0;
  us.max_x_m = 1740.0;
  us.has_onramp = us.has_offramp = true;
  us.bottleneck_edge = "bneck";
  us.mainline = {"main", {"up", "study", "down", "bneck", "exit"}};
  us.onramp_through = {"ramp_main", {"onramp", "study", "down", "bneck", "exit"}};
  us.mainline_exit = {"main_exit", {"up", "study", "offramp"}};
  us.onramp_exit = {"ramp_exit", {"onramp", "study", "offramp"}};
  us.ngsim_lanes = {{"up", mainline(5)},
                    {"study", withRightLane(mainline(5), 6)},
                    {"down", mainline(5)},
                    {"bneck", mainline(5)},
                    {"exit", mainline(5)},
                    {"onramp", {7}},
                    {"offramp", {8}}};
  us.mainline_lanes = 6;  // 5 + auxiliary inside the study area
  us.global_time_epoch_ms = 1118847000000;  // 15 June 2005, 7:50 am PDT
  nets.push_back(us);

  // I-80 eastbound at Emeryville: 6 lanes, lane 1 (leftmost) HOV, the
  // Powell St on-ramp (7) merging through a 200 m merge lane (also 7).
  Network i80;
  i80.name = "i80";
  i80.description = "I-80 Emeryville: 6 lanes (lane 1 HOV) + on-ramp merge lane, 500 m study area";
  i80.study_start_m = 0.0;
  i80.study_end_m = 500.0;
  i80.min_x_m = -1000.0;
  i80.max_x_m = 1600.0;
  i80.has_onramp = true;
  i80.has_hov_lane = true;
  i80.bottleneck_edge = "bneck";
  i80.mainline = {"main", {"up", "study_merge", "study", "down", "bneck", "exit"}};
  i80.onramp_through = {"ramp_main", {"onramp", "study_merge", "study", "down", "bneck", "exit"}};
  i80.ngsim_lanes = {{"up", mainline(6)},
                     {"study_merge", withRightLane(mainline(6), 7)},
                     {"study", mainline(6)},
                     {"down", mainline(6)},
                     {"bneck", mainline(6)},
                     {"exit", mainline(6)},
                     {"onramp", {7}}};
  i80.mainline_lanes = 6;
  i80.global_time_epoch_ms = 1113433200000;  // 13 April 2005, 4:00 pm PDT
  nets.push_back(i80);

  // Test network: one lane, no ramps, the road ends 60 m after the study
  // area so that predictions there are cut short by vehicles leaving.
  Network one;
  one.name = "lane1";
  one.description = "Test: one straight lane, 640 m study area, road ends at 700 m";
  one.study_start_m = 0.0;
  one.study_end_m = 640.0;
  one.min_x_m = -1000.0;
  one.max_x_m = 700.0;
  one.mainline = {"main", {"road"}};
  one.ngsim_lanes = {{"road", {1}}};
  one.mainline_lanes = 1;
  one.mainline_depart_speed = "desired";
  one.global_time_epoch_ms = 1118847000000;
  nets.push_back(one);
  return nets;
}

const std::vector<Network>& catalog() {
  static const std::vector<Network> kNets = buildCatalog();
  return kNets;
}

}  // namespace

std::filesystem::path Network::netFile() const {
  // IAKNN_NETWORK_DIR overrides the build tree (installed copies, tests).
  const char* dir = std::getenv("IAKNN_NETWORK_DIR");
  return std::filesystem::path(dir && *dir ? dir : kNetworkDir) / (name + ".net.xml");
}

int Network::ngsimLane(const std::string& edge_id, int lane_index) const {
  const auto it = ngsim_lanes.find(edge_id);
  if (it == ngsim_lanes.end() || lane_index < 0 ||
      lane_index >= static_cast<int>(it->second.size())) {
    return 0;
  }
  return it->second[lane_index];
}

const std::vector<std::string>& networkNames() {
  static const std::vector<std::string> kNames = [] {
    std::vector<std::string> n;
    for (const auto& net : catalog()) n.push_back(net.name);
    return n;
  }();
  return kNames;
}

const Network& network(const std::string& name) {
  for (const auto& n : catalog()) {
    if (n.name == name) return n;
  }
  std::string names;
  for (const auto& n : networkNames()) names += (names.empty() ? "" : ", ") + n;
  throw InputError("unknown network '" + name + "'; allowed: " + names);
}

bool splitLaneId(const std::string& lane_id, std::string* edge, int* index) {
  const auto pos = lane_id.rfind('_');
  if (pos == std::string::npos || pos + 1 >= lane_id.size()) return false;
  int v = 0;
  for (std::size_t i = pos + 1; i < lane_id.size(); ++i) {
    if (lane_id[i] < '0' || lane_id[i] > '9') return false;
    v = v * 10 + (lane_id[i] - '0');
  }
  *edge = lane_id.substr(0, pos);
  *index = v;
  return true;
}

}  // namespace iaknn::sim
