// iaknn networks [NAME|PATH]: the catalogue, or what one network holds.
#include <algorithm>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "apps/commands.h"
#include "sim/network.h"

namespace iaknn::apps {
namespace {

std::string join(const std::vector<std::string>& v, const char* sep = " ") {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : sep) + s;
  return out;
}

std::string lanesText(const std::vector<int>& ids) {
  std::string out;
  for (std::size_t i = 0; i < ids.size(); ++i) out += (i ? " " : "") + std::to_string(ids[i]);
  return out;
}

// Road x range of an edge: its lanes' shapes in the road frame.
std::pair<double, double> edgeRange(const sim::Network& n, const sim::NetEdge& e) {
  double lo = 1e300, hi = -1e300;
  for (const auto& l : e.lanes) {
    for (const auto& p : l.shape) {
      const double x = n.frame->toRoad(p.x_m, p.y_m).x_m;
      lo = std::min(lo, x);
      hi = std::max(hi, x);
    }
  }
  return {lo, hi};
}

std::string restriction(const sim::NetLane& l) {
  if (!l.allow.empty()) return "allow " + join(l.allow);
  if (!l.disallow.empty()) return "disallow " + join(l.disallow);
  return "";
}

int describe(const sim::Network& n, bool json) {
  if (json) {
    nlohmann::json j;
    j["name"] = n.name;
    j["description"] = n.description;
    j["folder"] = n.dir.string();
    j["net_file"] = n.net_file.string();
    j["reference_path"] = n.reference_path;
    j["road_x_m"] = {n.min_x_m, n.max_x_m};
    j["study_area_m"] = {n.study_start_m, n.study_end_m};
    j["mainline_lanes"] = n.mainline_lanes;
    j["bottleneck_edge"] = n.bottleneck_edge;
    j["hov_lanes"] = n.hov_lanes;
    j["global_time_epoch_ms"] = n.global_time_epoch_ms;
    for (const auto& r : n.routes) {
      j["routes"].push_back({{"id", r.id},
                             {"edges", r.edges},
                             {"demand", r.demand},
                             {"offramp", r.offramp},
                             {"share", r.share},
                             {"depart_speed", r.depart_speed}});
    }
    for (const auto& [id, e] : n.net->edges) {
      const auto [lo, hi] = edgeRange(n, e);
      nlohmann::json je{{"id", id},
                        {"lanes", e.lanes.size()},
                        {"ngsim_lanes", n.ngsim_lanes.at(id)},
                        {"road_x_m", {lo, hi}}};
      for (const auto& l : e.lanes) {
        if (!restriction(l).empty()) je["restrictions"][l.id] = restriction(l);
      }
      j["edges"].push_back(je);
    }
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("network      %s%s\n", n.name.c_str(), n.catalogue ? " (catalogue)" : "");
  if (!n.description.empty()) std::printf("             %s\n", n.description.c_str());
  std::printf("folder       %s\n", n.dir.string().c_str());
  std::printf("net file     %s\n", n.net_file.string().c_str());
  std::printf("reference    %s (road x %.1f .. %.1f m, %s)\n", join(n.reference_path).c_str(),
              n.min_x_m, n.max_x_m, n.frame->straight() ? "straight" : "curved");
  std::printf("study area   x %.1f .. %.1f m (%.0f m), %d lanes for per-lane flow\n",
              n.study_start_m, n.study_end_m, n.study_end_m - n.study_start_m, n.mainline_lanes);
  if (!n.bottleneck_edge.empty()) std::printf("bottleneck   %s\n", n.bottleneck_edge.c_str());
  if (!n.hov_lanes.empty()) {
    std::vector<std::string> h;
    for (int id : n.hov_lanes) h.push_back(std::to_string(id));
    std::printf("HOV lanes    %s (NGSIM Lane_ID)\n", join(h, ", ").c_str());
  }
  std::printf("\nroutes\n");
  for (const auto& r : n.routes) {
    std::printf(
        "  %-12s %-8s %-18s departSpeed %-7s %s\n", r.id.c_str(), r.demand.c_str(),
        r.offramp ? ("off-ramp, share " + std::to_string(r.share).substr(0, 4)).c_str() : "through",
        r.depart_speed.c_str(), join(r.edges).c_str());
  }
  std::printf("\nedges (lanes listed rightmost first, as NGSIM Lane_IDs)\n");
  std::printf("  %-14s %5s  %-20s %s\n", "edge", "lanes", "NGSIM ids", "road x (m)");
  for (const auto& [id, e] : n.net->edges) {
    const auto [lo, hi] = edgeRange(n, e);
    std::printf("  %-14s %5zu  %-20s %.1f .. %.1f\n", id.c_str(), e.lanes.size(),
                lanesText(n.ngsim_lanes.at(id)).c_str(), lo, hi);
    for (const auto& l : e.lanes) {
      if (!restriction(l).empty())
        std::printf("    %s: %s\n", l.id.c_str(), restriction(l).c_str());
    }
  }
  return 0;
}

}  // namespace

Command addNetworksCommand(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand("networks",
                                     "List the catalogue networks, or describe one (by name or "
                                     "folder): edges, lanes, study area, routes");
  auto network = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  cmd->add_option("network", *network, "Catalogue name (us101) or network folder (./my-road)");
  cmd->add_flag("--json", *json, "Machine-readable output");
  return {
      cmd, [=] {
        if (!network->empty()) return describe(sim::network(*network), *json);
        if (*json) {
          nlohmann::json j = nlohmann::json::array();
          for (const auto& name : sim::networkNames()) {
            const auto& n = sim::network(name);
            j.push_back(
                {{"name", n.name}, {"description", n.description}, {"folder", n.dir.string()}});
          }
          std::printf("%s\n", j.dump(2).c_str());
          return 0;
        }
        const std::vector<std::string> names = sim::networkNames();
        int width = 0;  // the longest name sets the column
        for (const auto& name : names) width = std::max(width, static_cast<int>(name.size()));
        for (const auto& name : names) {
          const auto& n = sim::network(name);
          std::printf("%-*s %s\n", width, n.name.c_str(), n.description.c_str());
        }
        std::printf(
            "\nA scenario names one of these, or a network folder (network: ../my-roads/weave); "
            "`iaknn networks NAME` describes one.\n");
        return 0;
      }};
}

}  // namespace iaknn::apps
