#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "sim/net_file.h"
#include "sim/road_frame.h"

namespace iaknn::sim {

// A route through a network and the demand that feeds it.
struct RouteSpec {
  std::string id;
  std::vector<std::string> edges;
  std::string demand = "mainline";  // scenario demand key: mainline | onramp
  bool offramp = false;             // takes the scenario's offramp_share of its demand
  double share = 1.0;               // of that share, among the off-ramp routes of one demand
  std::string depart_speed;         // SUMO departSpeed of its flow
};

// One network, read from its folder: a descriptor (network.yaml) and the
// net it describes (plain-XML sources built with netconvert, or a .net.xml).
// The descriptor is the single source of truth for the study area, routes
// and NGSIM lane numbering; the C++ holds no table. See networks/README.md.
struct Network {
  std::string name;
  std::string description;
  std::filesystem::path dir;                // the network's folder
  std::filesystem::path descriptor;         // dir / network.yaml
  std::filesystem::path net_file;           // the .net.xml SUMO loads
  bool catalogue = false;                   // one of networks/ (named by name, not by path)
  std::vector<std::string> reference_path;  // mainline edges, in order
  double study_start_m = 0.0;               // road x range of the study area
  double study_end_m = 0.0;
  double min_x_m = 0.0;  // road x range of the reference path
  double max_x_m = 0.0;
  bool has_onramp = false;
  bool has_offramp = false;
  bool has_hov_lane = false;
  std::vector<int> hov_lanes;  // NGSIM ids of the HOV-only lanes along the path
  std::string bottleneck_edge;
  std::vector<RouteSpec> routes;
  // edge id -> NGSIM Lane_ID for each SUMO lane index (0 = rightmost)
  std::map<std::string, std::vector<int>> ngsim_lanes;
  int mainline_lanes = 0;  // lanes counted for per-lane flow/density
  // SUMO departSpeed of mainline flows: 22 m/s lets the presets reach their
  // demand (insertion at "desired" caps inflow); "desired" starts test
  // traffic at its free speed.
  std::string mainline_depart_speed = "desired";
  std::int64_t global_time_epoch_ms = 0;  // NGSIM Global_Time of simulated t = 0
  std::shared_ptr<const NetFile> net;
  std::shared_ptr<const RoadFrame> frame;

  const std::filesystem::path& netFile() const { return net_file; }
  // NGSIM Lane_ID of a SUMO lane; 0 where the lane is not mapped (internal
  // junction lanes).
  int ngsimLane(const std::string& edge_id, int lane_index) const;
  // The name scenarios and outputs record: the catalogue name, or the
  // folder's absolute path.
  std::string ref() const { return catalogue ? name : dir.string(); }
};

// Catalogue networks: the folders of networks/ that hold a network.yaml.
const std::vector<std::string>& networkNames();
// A network by catalogue name, or by folder path (absolute, or relative to
// `base`, which is the scenario file's folder). Loaded once per process and
// kept. Throws InputError naming the descriptor, the field and what is
// allowed, or the allowed networks for an unknown name.
const Network& network(const std::string& name_or_path, const std::filesystem::path& base = {});
// Is `s` a path (rather than a catalogue name)?
bool isNetworkPath(const std::string& s);

// Reads a descriptor without caching (tests, `iaknn networks`).
Network loadNetwork(const std::filesystem::path& dir, bool catalogue = false);

// Splits a SUMO lane id "edge_3" into edge id and index; false for ids that
// do not end in "_<int>".
bool splitLaneId(const std::string& lane_id, std::string* edge, int* index);

}  // namespace iaknn::sim
