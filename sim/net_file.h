#pragma once
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "sim/road_frame.h"

namespace iaknn::sim {

// What the harness reads from a SUMO .net.xml without starting SUMO: enough
// to validate a network descriptor and to build its road frame.
struct NetLane {
  std::string id;
  int index = 0;         // 0 = rightmost
  double width_m = 3.2;  // SUMO's default lane width
  double length_m = 0.0;
  std::vector<Point2> shape;
  std::vector<std::string> allow;     // as written; empty = see disallow
  std::vector<std::string> disallow;  // as written
  bool allows(const std::string& vclass) const;
};

struct NetEdge {
  std::string id;
  std::string from, to;          // junction ids
  std::vector<Point2> geometry;  // the edge's line: junction to junction, or its shape
  std::string spread_type = "right";
  std::vector<NetLane> lanes;  // by index
};

struct NetFile {
  std::filesystem::path path;
  std::map<std::string, NetEdge> edges;  // normal edges only (no junction-internal ones)
  std::set<std::pair<std::string, std::string>> connections;  // (from edge, to edge)
  const NetEdge* edge(const std::string& id) const {
    const auto it = edges.find(id);
    return it == edges.end() ? nullptr : &it->second;
  }
};

// Parses a .net.xml. InputError naming the file for a missing, unreadable or
// malformed file, or one without edges.
NetFile readNetFile(const std::filesystem::path& path);

}  // namespace iaknn::sim
