#include "sim/network.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <map>
#include <numeric>

#include "core/error.h"
#include "sim/scenario.h"
#include "sim/simulation.h"
#include "tests/common/sim_helpers.h"
#include "tests/common/temp_dir.h"

namespace iaknn::sim {
namespace {

using test::inputErrorOf;
using test::TempDir;
using ::testing::HasSubstr;

// ---- the mapping table (NGSIM numbers lanes from the left, SUMO from the right) ----

TEST(NetworkTable, Us101LaneMapping) {
  const Network& n = network("us101");
  EXPECT_EQ(n.ngsimLane("study", 0), 6);  // auxiliary lane, rightmost
  EXPECT_EQ(n.ngsimLane("study", 1), 5);
  EXPECT_EQ(n.ngsimLane("study", 5), 1);  // leftmost
  EXPECT_EQ(n.ngsimLane("up", 0), 5);
  EXPECT_EQ(n.ngsimLane("up", 4), 1);
  EXPECT_EQ(n.ngsimLane("down", 0), 5);
  EXPECT_EQ(n.ngsimLane("bneck", 2), 3);
  EXPECT_EQ(n.ngsimLane("exit", 4), 1);
  EXPECT_EQ(n.ngsimLane("onramp", 0), 7);
  EXPECT_EQ(n.ngsimLane("offramp", 0), 8);
  // Unmapped: beyond the lane count, negative, unknown edge, internal lanes.
  EXPECT_EQ(n.ngsimLane("study", 6), 0);
  EXPECT_EQ(n.ngsimLane("up", 5), 0);
  EXPECT_EQ(n.ngsimLane("onramp", 1), 0);
  EXPECT_EQ(n.ngsimLane("study", -1), 0);
  EXPECT_EQ(n.ngsimLane("nowhere", 0), 0);
  EXPECT_EQ(n.ngsimLane(":merge_0", 0), 0);
  EXPECT_TRUE(n.has_onramp);
  EXPECT_TRUE(n.has_offramp);
  EXPECT_FALSE(n.has_hov_lane);
  EXPECT_EQ(n.mainline_lanes, 6);
  EXPECT_EQ(n.study_start_m, 0.0);
  EXPECT_EQ(n.study_end_m, 640.0);
}

// us101 with its study edge cut in three around the bottleneck: the same
// lanes and NGSIM ids along the whole study area, the bottleneck inside it.
TEST(NetworkTable, Us101WeaveKeepsUs101sLanesWithTheBottleneckInTheStudyArea) {
  const Network& weave = network("us101-weave");
  const Network& plain = network("us101");
  for (const char* edge : {"study", "weave", "study2"}) {
    SCOPED_TRACE(edge);
    EXPECT_EQ(weave.ngsim_lanes.at(edge), plain.ngsim_lanes.at("study"));
  }
  for (const char* edge : {"up", "down", "bneck", "exit", "onramp", "offramp"}) {
    EXPECT_EQ(weave.ngsim_lanes.at(edge), plain.ngsim_lanes.at(edge)) << edge;
  }
  EXPECT_EQ(weave.bottleneck_edge, "weave");
  EXPECT_EQ(plain.bottleneck_edge, "bneck");
  // Drawn along x from the origin, so the net's x is road x.
  const NetEdge* bottleneck = weave.net->edge("weave");
  ASSERT_NE(bottleneck, nullptr);
  for (const NetLane& lane : bottleneck->lanes) {
    EXPECT_NEAR(lane.shape.front().x_m, 300.0, 1e-6);
    EXPECT_NEAR(lane.shape.back().x_m, 360.0, 1e-6);
  }
  EXPECT_EQ(weave.mainline_lanes, plain.mainline_lanes);
  EXPECT_EQ(weave.study_start_m, plain.study_start_m);
  EXPECT_EQ(weave.study_end_m, plain.study_end_m);
}

TEST(NetworkTable, I80LaneMapping) {
  const Network& n = network("i80");
  EXPECT_EQ(n.ngsimLane("study_merge", 0), 7);  // merge lane
  EXPECT_EQ(n.ngsimLane("study_merge", 1), 6);
  EXPECT_EQ(n.ngsimLane("study_merge", 6), 1);
  EXPECT_EQ(n.ngsimLane("study", 0), 6);
  EXPECT_EQ(n.ngsimLane("study", 5), 1);  // HOV lane
  EXPECT_EQ(n.ngsimLane("study", 6), 0);
  EXPECT_EQ(n.ngsimLane("up", 5), 1);
  EXPECT_EQ(n.ngsimLane("onramp", 0), 7);
  EXPECT_EQ(n.ngsimLane("offramp", 0), 0);  // i80 has no off-ramp
  EXPECT_TRUE(n.has_onramp);
  EXPECT_FALSE(n.has_offramp);
  EXPECT_TRUE(n.has_hov_lane);
  EXPECT_EQ(n.study_end_m, 500.0);
}

TEST(NetworkTable, EveryEdgeMapsItsLanesToDistinctIdsDescendingByIndex) {
  for (const auto& name : networkNames()) {
    const Network& n = network(name);
    for (const auto& [edge, ids] : n.ngsim_lanes) {
      SCOPED_TRACE(name + "/" + edge);
      ASSERT_FALSE(ids.empty());
      for (std::size_t k = 1; k < ids.size(); ++k) EXPECT_LT(ids[k], ids[k - 1]);
      for (int id : ids) {
        EXPECT_GE(id, 1);
        EXPECT_LE(id, 8);
      }
    }
    // Routes use only mapped edges.
    for (const RouteSpec& r : n.routes) {
      for (const auto& e : r.edges) EXPECT_TRUE(n.ngsim_lanes.count(e)) << name << " route " << r.id << " edge " << e;
    }
  }
}

TEST(NetworkTable, NamesAndUnknownNetwork) {
  // The catalogue is the folders of networks/ that hold a descriptor.
  EXPECT_EQ(networkNames(),
            (std::vector<std::string>{"curve", "i80", "lane1", "lane2", "us101", "us101-weave"}));
  EXPECT_EQ(network("i80").name, "i80");
  const std::string msg = inputErrorOf([] { network("i405"); });
  EXPECT_THAT(msg, HasSubstr("'i405'"));
  EXPECT_THAT(msg, HasSubstr("curve, i80, lane1, lane2, us101, us101-weave"));
  EXPECT_THAT(msg, HasSubstr("path of a network folder"));
}

TEST(NetworkTable, NetFileHonoursTheEnvironmentOverride) {
  const char* old = std::getenv("IAKNN_NETWORK_DIR");
  const std::string saved = old ? old : "";
  const std::filesystem::path built = network("us101").netFile();
  TempDir dir;
  std::filesystem::copy_file(built, dir.path() / "us101.net.xml");
  ::setenv("IAKNN_NETWORK_DIR", dir.path().c_str(), 1);
  const std::filesystem::path source = std::filesystem::path(network("us101").dir);
  EXPECT_EQ(loadNetwork(source, true).netFile(), dir.path() / "us101.net.xml");
  ::setenv("IAKNN_NETWORK_DIR", (dir.path() / "empty").c_str(), 1);
  EXPECT_THAT(inputErrorOf([&] { loadNetwork(source, true); }), HasSubstr("build the 'networks' target"));
  ::setenv("IAKNN_NETWORK_DIR", "", 1);  // empty = not set
  EXPECT_EQ(loadNetwork(source, true).netFile(), built);
  if (old) {
    ::setenv("IAKNN_NETWORK_DIR", saved.c_str(), 1);
  } else {
    ::unsetenv("IAKNN_NETWORK_DIR");
  }
}

TEST(SplitLaneId, Cases) {
  std::string edge = "unchanged";
  int index = -7;
  EXPECT_TRUE(splitLaneId("study_3", &edge, &index));
  EXPECT_EQ(edge, "study");
  EXPECT_EQ(index, 3);
  EXPECT_TRUE(splitLaneId("study_merge_12", &edge, &index));  // last '_' splits
  EXPECT_EQ(edge, "study_merge");
  EXPECT_EQ(index, 12);
  EXPECT_TRUE(splitLaneId(":merge_0_1", &edge, &index));  // internal lane ids split too
  EXPECT_EQ(edge, ":merge_0");
  EXPECT_EQ(index, 1);
  EXPECT_TRUE(splitLaneId("_0", &edge, &index));
  EXPECT_EQ(edge, "");
  EXPECT_EQ(index, 0);

  edge = "unchanged";
  index = -7;
  for (const std::string bad : {"study", "study_", "study_x", "study_1a", "study_-1", ""}) {
    EXPECT_FALSE(splitLaneId(bad, &edge, &index)) << bad;
    EXPECT_EQ(edge, "unchanged") << bad;  // outputs untouched on failure
    EXPECT_EQ(index, -7) << bad;
  }
}

// ---- the mapping against the geometry SUMO actually built ----

class NetworkGeometry : public ::testing::TestWithParam<std::string> {};

// In the road frame (x along the reference path, y to its left), which on
// the straight networks is SUMO's own frame.
double meanY(const LaneShape& l) {
  double s = 0;
  for (const auto& p : l.road_shape) s += p.y_m;
  return s / static_cast<double>(l.road_shape.size());
}

TEST_P(NetworkGeometry, NgsimIdsIncreaseFromLeftToRightOnEveryEdge) {
  const std::string name = GetParam();
  const Network& net = network(name);
  TempDir dir;
  test::SmallScenario sc;
  sc.network = name;
  sc.warmup_s = 0;
  sc.duration_s = 1;
  const Scenario scenario = loadScenario(sc.write(dir));
  SimulationOptions opts;
  opts.work_dir = dir.path();
  auto sim = makeSimulation(opts);
  sim->start(scenario);
  const LaneGeometry geo = sim->laneGeometry();
  sim->close();

  ASSERT_FALSE(geo.lanes.empty());
  std::map<std::string, std::vector<const LaneShape*>> by_edge;
  for (const auto& l : geo.lanes) {
    SCOPED_TRACE(l.lane_id);
    EXPECT_NE(l.lane_id[0], ':') << "internal lanes must not be listed";
    ASSERT_GE(l.shape.size(), 2u);
    EXPECT_GT(l.width_m, 0.0);
    EXPECT_EQ(l.lane_id, l.edge_id + "_" + std::to_string(l.index));
    EXPECT_EQ(l.ngsim_lane, net.ngsimLane(l.edge_id, l.index));
    // Every lane of the built network is in the table (else the recorder
    // would drop vehicles on it).
    EXPECT_NE(l.ngsim_lane, 0) << "lane without an NGSIM id in the network descriptor";
    by_edge[l.edge_id].push_back(&l);
  }
  // Every edge in the table exists, with the table's lane count.
  for (const auto& [edge, ids] : net.ngsim_lanes) {
    ASSERT_TRUE(by_edge.count(edge)) << "edge " << edge << " missing from " << net.netFile();
    EXPECT_EQ(by_edge[edge].size(), ids.size()) << "lane count of edge " << edge;
  }
  // NGSIM 1 is the leftmost lane: on every edge, as the NGSIM id grows the
  // lane centre moves right (y decreases, y pointing left of travel).
  for (auto& [edge, lanes] : by_edge) {
    SCOPED_TRACE(name + " edge " + edge);
    std::sort(lanes.begin(), lanes.end(),
              [](const LaneShape* a, const LaneShape* b) { return a->ngsim_lane < b->ngsim_lane; });
    for (std::size_t k = 1; k < lanes.size(); ++k) {
      EXPECT_LT(meanY(*lanes[k]), meanY(*lanes[k - 1]) - 0.5 * lanes[k]->width_m)
          << lanes[k]->lane_id << " (NGSIM " << lanes[k]->ngsim_lane << ") is not right of "
          << lanes[k - 1]->lane_id << " (NGSIM " << lanes[k - 1]->ngsim_lane << ")";
      // Lanes of one edge are parallel: compare point by point where the
      // shapes have the same vertex count.
      if (lanes[k]->road_shape.size() == lanes[k - 1]->road_shape.size()) {
        for (std::size_t p = 0; p < lanes[k]->road_shape.size(); ++p) {
          EXPECT_LT(lanes[k]->road_shape[p].y_m, lanes[k - 1]->road_shape[p].y_m);
        }
      }
    }
  }
  // The Local_X origin (left edge of the road in the study area) lies left
  // of every study-area lane, touching the NGSIM-1 lane's left edge.
  bool saw_lane1 = false;
  for (const auto& l : geo.lanes) {
    ASSERT_EQ(l.road_shape.size(), l.shape.size());
    for (const auto& p : l.road_shape) {
      if (p.x_m < scenario.study_area.start_m || p.x_m > scenario.study_area.end_m) continue;
      EXPECT_LE(p.y_m + l.width_m / 2.0, geo.left_edge_y_m + 1e-9) << l.lane_id;
      if (l.ngsim_lane == 1) {
        saw_lane1 = true;
        EXPECT_NEAR(p.y_m + l.width_m / 2.0, geo.left_edge_y_m, 0.05) << l.lane_id;
      }
    }
  }
  EXPECT_TRUE(saw_lane1);
}

INSTANTIATE_TEST_SUITE_P(Networks, NetworkGeometry,
                         ::testing::Values("us101", "us101-weave", "i80", "curve"));

TEST(NetworkGeometryI80, HovLaneIsNgsimLaneOneAndExcludesPassengerCars) {
  TempDir dir;
  test::SmallScenario sc;
  sc.network = "i80";
  sc.warmup_s = 0;
  sc.duration_s = 1;
  const Scenario scenario = loadScenario(sc.write(dir));
  SimulationOptions opts;
  opts.work_dir = dir.path();
  auto sim = makeSimulation(opts);
  sim->start(scenario);
  const LaneGeometry geo = sim->laneGeometry();
  sim->close();
  int hov_lanes = 0;
  for (const auto& l : geo.lanes) {
    SCOPED_TRACE(l.lane_id);
    const auto has = [&](const std::string& c) {
      return std::find(l.allowed.begin(), l.allowed.end(), c) != l.allowed.end();
    };
    if (l.ngsim_lane == 1) {
      ++hov_lanes;
      EXPECT_TRUE(has("hov"));
      EXPECT_FALSE(has("passenger"));
      EXPECT_FALSE(has("truck"));
    } else {
      // Other lanes: all classes (empty list) or at least passenger cars.
      EXPECT_TRUE(l.allowed.empty() || has("passenger"));
    }
  }
  // up, study_merge, study, down, bneck, exit each have one HOV lane.
  EXPECT_EQ(hov_lanes, 6);
}

TEST(NetworkGeometryUs101, NoLaneIsRestrictedToHov) {
  TempDir dir;
  test::SmallScenario sc;
  sc.warmup_s = 0;
  sc.duration_s = 1;
  const Scenario scenario = loadScenario(sc.write(dir));
  SimulationOptions opts;
  opts.work_dir = dir.path();
  auto sim = makeSimulation(opts);
  sim->start(scenario);
  const LaneGeometry geo = sim->laneGeometry();
  sim->close();
  for (const auto& l : geo.lanes) {
    const bool passenger =
        l.allowed.empty() || std::find(l.allowed.begin(), l.allowed.end(), "passenger") != l.allowed.end();
    EXPECT_TRUE(passenger) << l.lane_id;
  }
}

}  // namespace
}  // namespace iaknn::sim
