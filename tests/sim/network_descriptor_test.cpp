// Network descriptors (network.yaml): what they hold, and clear errors for bad
// ones. The networks live in temporary folders outside the repository.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "sim/network.h"
#include "sim/scenario.h"
#include "sim/sumo_inputs.h"
#include "sim/window_builder.h"
#include "tests/common/temp_dir.h"

namespace iaknn::sim {
namespace {

using test::inputErrorOf;
using test::TempDir;
using ::testing::HasSubstr;

// A descriptor over a copy of the built US-101 net, with one line replaced.
const char* kUs101Descriptor = R"(name: mine
description: my copy of US-101
net_file: road.net.xml
reference_path: [up, study, down, bneck, exit]
origin: {edge: study}
study_area: {start_m: 0, end_m: 640}
routes:
  - {id: main, edges: [up, study, down, bneck, exit], demand: mainline}
  - {id: main_exit, edges: [up, study, offramp], demand: mainline, offramp: true}
  - {id: ramp_main, edges: [onramp, study, down, bneck, exit], demand: onramp}
  - {id: ramp_exit, edges: [onramp, study, offramp], demand: onramp, offramp: true}
bottleneck_edge: bneck
mainline_lanes: 6
mainline_depart_speed: 22
global_time_epoch_ms: 1118847000000
ngsim_lanes: {onramp: [7], offramp: [8]}
)";

std::filesystem::path us101Copy(const TempDir& dir, const std::string& from = "",
                                const std::string& to = "") {
  std::filesystem::create_directories(dir / "mine");
  std::filesystem::copy_file(network("us101").netFile(), dir / "mine" / "road.net.xml",
                             std::filesystem::copy_options::overwrite_existing);
  std::string d = kUs101Descriptor;
  if (!from.empty()) {
    const auto pos = d.find(from);
    EXPECT_NE(pos, std::string::npos) << from;
    d.replace(pos, from.size(), to);
  }
  dir.write("mine/network.yaml", d);
  return dir / "mine";
}

std::string loadError(const TempDir& dir, const std::string& from, const std::string& to) {
  const auto folder = us101Copy(dir, from, to);
  return inputErrorOf([&] { loadNetwork(folder); });
}

TEST(NetworkDescriptor, ACopyOfTheUs101DescriptorEqualsTheCatalogueEntry) {
  TempDir dir;
  const Network mine = loadNetwork(us101Copy(dir));
  const Network& us = network("us101");
  EXPECT_EQ(mine.name, "mine");
  EXPECT_FALSE(mine.catalogue);
  EXPECT_EQ(mine.ref(), (dir / "mine").string());
  EXPECT_EQ(mine.ngsim_lanes, us.ngsim_lanes);
  EXPECT_EQ(mine.reference_path, us.reference_path);
  EXPECT_EQ(mine.study_start_m, us.study_start_m);
  EXPECT_EQ(mine.study_end_m, us.study_end_m);
  EXPECT_EQ(mine.min_x_m, -1000.0);
  EXPECT_EQ(mine.max_x_m, 1740.0);
  EXPECT_EQ(mine.mainline_lanes, 6);
  EXPECT_TRUE(mine.has_onramp && mine.has_offramp);
  EXPECT_FALSE(mine.has_hov_lane);
  ASSERT_EQ(mine.routes.size(), 4u);
  EXPECT_EQ(mine.routes[1].share, 1.0);
  EXPECT_EQ(mine.routes[2].depart_speed, "desired");  // on-ramp flows start at their free speed
  EXPECT_EQ(mine.routes[0].depart_speed, "22");
}

TEST(NetworkDescriptor, LaneNumbersDefaultToTheOrderAcrossTheRoad) {
  // Without overrides, the auxiliary lane is 6 (from the order), and each
  // ramp takes the number of the lane it runs into or out of.
  TempDir dir;
  const Network n = loadNetwork(us101Copy(dir, "ngsim_lanes: {onramp: [7], offramp: [8]}\n", ""));
  EXPECT_EQ(n.ngsim_lanes.at("study"), (std::vector<int>{6, 5, 4, 3, 2, 1}));
  EXPECT_EQ(n.ngsim_lanes.at("up"), (std::vector<int>{5, 4, 3, 2, 1}));
  EXPECT_EQ(n.ngsim_lanes.at("onramp"), (std::vector<int>{6}));
  EXPECT_EQ(n.ngsim_lanes.at("offramp"), (std::vector<int>{6}));
}

TEST(NetworkDescriptor, BadDescriptorsNameTheFileFieldAndWhatIsAllowed) {
  TempDir dir;
  std::string e =
      loadError(dir, "bottleneck_edge: bneck", "bottleneck_edge: bneck\nspeed_limit: 3");
  EXPECT_THAT(
      e, HasSubstr("network.yaml: field 'speed_limit': unknown key; allowed keys here are: name,"));

  e = loadError(dir, "[up, study, down, bneck, exit]\norigin",
                "[up, study, dwn, bneck, exit]\norigin");
  EXPECT_THAT(e, HasSubstr("field 'reference_path[2]': edge 'dwn' is not in"));
  EXPECT_THAT(e, HasSubstr("road.net.xml; its edges: bneck, down, exit"));

  e = loadError(dir, "end_m: 640", "end_m: 2000");
  EXPECT_THAT(
      e, HasSubstr(
             "field 'study_area.end_m': value 2000 is off the reference path (the reference path "
             "runs from x = -1000 to 1740 m"));
  e = loadError(dir, "start_m: 0", "start_m: -1200");
  EXPECT_THAT(e, HasSubstr("field 'study_area.start_m'"));

  e = loadError(dir, "edges: [up, study, offramp], demand: mainline",
                "edges: [up, down, offramp], demand: mainline");
  EXPECT_THAT(
      e,
      HasSubstr("field 'routes[1].edges': does not connect: no lane of edge 'up' leads to 'down'; "
                "from 'up' one can reach: study"));
  e = loadError(dir, "reference_path: [up, study, down, bneck, exit]",
                "reference_path: [up, study, offramp, bneck]");
  EXPECT_THAT(e, HasSubstr("field 'reference_path': does not connect"));

  e = loadError(dir, "net_file: road.net.xml", "net_file: elsewhere.net.xml");
  EXPECT_THAT(e, HasSubstr("field 'net_file': file '"));
  EXPECT_THAT(e, HasSubstr("elsewhere.net.xml' does not exist"));

  e = loadError(dir, "ngsim_lanes: {onramp: [7], offramp: [8]}", "ngsim_lanes: {study: [1, 2]}");
  EXPECT_THAT(
      e,
      HasSubstr("field 'ngsim_lanes.study': must list one NGSIM Lane_ID per lane of edge 'study', "
                "rightmost (SUMO index 0) first: 6 numbers"));

  e = loadError(dir, "mainline_lanes: 6", "hov_lanes: [1]");
  EXPECT_THAT(e, HasSubstr("field 'hov_lanes[0]': lane 1 is not HOV-only on edge 'up': up_4"));

  e = loadError(dir, "origin: {edge: study}", "origin: {edge: onramp}");
  EXPECT_THAT(
      e,
      HasSubstr(
          "field 'origin.edge': edge 'onramp' is not on the reference path; allowed: up, study"));

  e = loadError(dir, "demand: onramp}\n  - {id: ramp_exit", "demand: ramp}\n  - {id: ramp_exit");
  EXPECT_THAT(e, HasSubstr("field 'routes[2].demand': value 'ramp' is not allowed; allowed values: "
                           "mainline, onramp"));

  e = loadError(dir, "net_file: road.net.xml",
                "net_file: road.net.xml\nsources: {nodes: a.nod.xml, edges: a.edg.xml}");
  EXPECT_THAT(e, HasSubstr("give exactly one of net_file and sources"));

  e = loadError(dir, "mainline_depart_speed: 22", "mainline_depart_speed: fast");
  EXPECT_THAT(e,
              HasSubstr("field 'mainline_depart_speed': value 'fast' is not a SUMO departSpeed"));

  // A net file that is not a net.
  us101Copy(dir);
  dir.write("mine/road.net.xml", "<net><edge id='a'");
  e = inputErrorOf([&] { loadNetwork(dir / "mine"); });
  EXPECT_THAT(e, HasSubstr("road.net.xml: not a valid XML file at line 1"));

  // No descriptor, no folder.
  EXPECT_THAT(inputErrorOf([&] { loadNetwork(dir / "nowhere"); }), HasSubstr("does not exist"));
  std::filesystem::create_directories(dir / "empty");
  EXPECT_THAT(inputErrorOf([&] { loadNetwork(dir / "empty"); }), HasSubstr("has no network.yaml"));
}

TEST(NetworkDescriptor, OffRampSharesOfOneDemandSumToOne) {
  TempDir dir;
  const auto folder = us101Copy(dir, "demand: mainline, offramp: true}",
                                "demand: mainline, offramp: true, share: 0.5}");
  EXPECT_THAT(inputErrorOf([&] { loadNetwork(folder); }),
              HasSubstr("the shares of the mainline off-ramp routes must be given for all 1 of "
                        "them and sum to 1 (got 0.5)"));
}

TEST(NetworkDescriptor, AScenarioNamesANetworkByPathRelativeToItself) {
  TempDir dir;
  us101Copy(dir);
  const auto scen =
      dir.write("scenarios/s.yaml",
                "name: s\nnetwork: ../mine\nseed: 1\nduration_s: 10\nwarmup_s: 0\n"
                "demand: {mainline_vph: 3000, onramp_vph: 100, offramp_share: 0.1}\n");
  const Scenario s = loadScenario(scen);
  EXPECT_EQ(s.network, (dir / "mine").string());
  EXPECT_EQ(network(s.network).name, "mine");
  EXPECT_THAT(toYaml(s), HasSubstr("network: " + (dir / "mine").string()));
  // The routes come from the descriptor.
  const SumoInputs in = writeSumoInputs(s, dir / "sumo");
  const std::string routes = test::readFile(in.routes_file);
  EXPECT_THAT(routes, HasSubstr("<route id=\"main_exit\" edges=\"up study offramp\"/>"));
  EXPECT_THAT(routes, HasSubstr("period=\"exp(0.750000)\""));  // 3000 * 0.9 / 3600
  EXPECT_THAT(routes, HasSubstr("period=\"exp(0.083333)\""));  // 3000 * 0.1 / 3600

  dir.write("scenarios/bad.yaml",
            "name: s\nnetwork: ../nothere\nseed: 1\ndemand: {mainline_vph: 3000}\n");
  const std::string e = inputErrorOf([&] { loadScenario(dir / "scenarios" / "bad.yaml"); });
  EXPECT_THAT(e, HasSubstr("bad.yaml: field 'network': network folder '" +
                           (dir / "nothere").string() + "' does not exist"));
  dir.write("scenarios/bad2.yaml",
            "name: s\nnetwork: weave\nseed: 1\ndemand: {mainline_vph: 3000}\n");
  EXPECT_THAT(inputErrorOf([&] { loadScenario(dir / "scenarios" / "bad2.yaml"); }),
              HasSubstr("unknown network 'weave'; allowed: curve, i80, lane1, lane2, us101, "
                        "us101-weave, or the path "
                        "of a network folder"));
}

TEST(NetworkDescriptor, PlainXmlSourcesAreBuiltOnceIntoTheCache) {
  TempDir dir;
  const char* old = std::getenv("IAKNN_CACHE_DIR");
  const std::string saved = old ? old : "";
  ::setenv("IAKNN_CACHE_DIR", (dir / "cache").c_str(), 1);
  const std::filesystem::path src = network("lane1").dir;
  std::filesystem::create_directories(dir / "road");
  for (const char* f : {"lane1.nod.xml", "lane1.edg.xml"})
    std::filesystem::copy_file(src / f, dir / "road" / f);
  dir.write(
      "road/network.yaml",
      "name: road\nsources: {nodes: lane1.nod.xml, edges: lane1.edg.xml}\nreference_path: [road]\n"
      "origin: {edge: road, offset_m: 1000}\nstudy_area: {start_m: 0, end_m: 640}\n"
      "routes: [{id: main, edges: [road]}]\n");
  const Network a = loadNetwork(dir / "road");
  EXPECT_EQ(a.net_file.parent_path(), dir / "cache" / "networks");
  ASSERT_TRUE(std::filesystem::exists(a.net_file));
  const auto built_at = std::filesystem::last_write_time(a.net_file);
  EXPECT_EQ(loadNetwork(dir / "road").net_file, a.net_file);  // reused, not rebuilt
  EXPECT_EQ(std::filesystem::last_write_time(a.net_file), built_at);
  EXPECT_EQ(a.ngsim_lanes, network("lane1").ngsim_lanes);
  EXPECT_EQ(a.mainline_lanes, 1);
  // An edit to a source builds a new net.
  dir.write("road/lane1.edg.xml",
            test::readFile(src / "lane1.edg.xml")
                .replace(test::readFile(src / "lane1.edg.xml").find("25.00"), 5, "20.00"));
  EXPECT_NE(loadNetwork(dir / "road").net_file, a.net_file);
  // netconvert's own complaint reaches the user.
  dir.write("road/lane1.nod.xml", "<nodes><node id='start' x='0' y='0'/></nodes>");
  const std::string e = inputErrorOf([&] { loadNetwork(dir / "road"); });
  EXPECT_THAT(e, HasSubstr("field 'sources': netconvert failed"));
  if (old) {
    ::setenv("IAKNN_CACHE_DIR", saved.c_str(), 1);
  } else {
    ::unsetenv("IAKNN_CACHE_DIR");
  }
}

// ---- the curved catalogue network ----

// The network point at distance `pos_m` along a lane's SUMO shape.
Point2 alongLane(const NetLane& l, double pos_m) {
  for (std::size_t i = 1; i < l.shape.size(); ++i) {
    const double dx = l.shape[i].x_m - l.shape[i - 1].x_m, dy = l.shape[i].y_m - l.shape[i - 1].y_m;
    const double len = std::hypot(dx, dy);
    if (pos_m <= len)
      return {l.shape[i - 1].x_m + dx * pos_m / len, l.shape[i - 1].y_m + dy * pos_m / len};
    pos_m -= len;
  }
  return l.shape.back();
}

TEST(CurveNetwork, ItsRoadFrameFollowsTheSCurve) {
  const Network& n = network("curve");
  EXPECT_FALSE(n.frame->straight());
  EXPECT_EQ(n.reference_path, (std::vector<std::string>{"up", "acc", "arc_a", "arc_b", "down"}));
  EXPECT_EQ(n.mainline_lanes, 3);
  EXPECT_EQ(n.ngsim_lanes.at("acc"), (std::vector<int>{4, 3, 2, 1}));
  EXPECT_EQ(n.ngsim_lanes.at("onramp"),
            (std::vector<int>{4}));  // it runs into the acceleration lane
  // The road turns left by 1 rad, then back.
  EXPECT_NEAR(n.frame->directionRad(-100), 0.0, 1e-9);
  EXPECT_NEAR(n.frame->directionRad(400), 1.0, 0.02);
  EXPECT_NEAR(n.frame->directionRad(1000), 0.0, 1e-9);
  // 1,600 m along the left edge; as SUMO measures the edges (along their
  // centre lines) the outer and inner arcs nearly cancel.
  EXPECT_NEAR(n.max_x_m - n.min_x_m, 1600.0, 1.0);
  EXPECT_NE(n.max_x_m - n.min_x_m, 1600.0);
  // Every lane of the mainline keeps its lateral place in the road frame
  // along the whole curve: lane k's centre at -(k - 0.5) 3.7 m.
  for (const auto& edge : n.reference_path) {
    const NetEdge& e = *n.net->edge(edge);
    for (const NetLane& l : e.lanes) {
      const int id = n.ngsimLane(edge, l.index);
      for (const auto& p : l.shape) {
        EXPECT_NEAR(n.frame->toRoad(p.x_m, p.y_m).y_m, -(id - 0.5) * 3.7, 0.02) << l.id;
      }
    }
  }
}

TEST(CurveNetwork, TheNeighbourhoodOfAHandPlacedVehicleIsTheExpectedFive) {
  // Vehicles placed on the curve's lanes by position along their SUMO lane
  // shapes, on the arc where the road turns through 57 degrees. In network
  // coordinates the car 15 m ahead in the host's own lane would be 8-13 m
  // off to the side, outside the 5.55 m lateral window; in the road frame it
  // is where it belongs.
  const Network& n = network("curve");
  const NetEdge& arc_a = *n.net->edge("arc_a");
  struct Placed {
    std::int64_t id;
    int lane_index;  // 2 = NGSIM 1 (left), 0 = NGSIM 3
    double pos_m;    // along the SUMO lane
  };
  const std::vector<Placed> placed = {
      {1, 1, 120.0},                                // host, middle lane
      {2, 1, 135.0}, {3, 1, 100.0},                 // ahead and behind in its lane
      {4, 2, 124.0}, {5, 2, 112.0}, {6, 0, 128.0},  // beside it, left and right
      {7, 1, 170.0}, {8, 0, 60.0},  {9, 2, 190.0},  // further away
  };
  WorldSnapshot truth;
  truth.step = 0;
  for (const auto& p : placed) {
    const NetLane& l = arc_a.lanes[p.lane_index];
    const Point2 front = alongLane(l, p.pos_m);
    const Point2 behind = alongLane(l, p.pos_m - 1.0);
    VehicleState v;
    v.id = p.id;
    const RoadPoint r = n.frame->toRoad(front.x_m, front.y_m);
    v.x_m = r.x_m;
    v.y_m = r.y_m;
    v.heading_rad =
        std::atan2(front.y_m - behind.y_m, front.x_m - behind.x_m) - n.frame->directionRad(r.x_m);
    v.speed_mps = 20;
    v.length_m = 4.5;
    v.width_m = 1.8;
    v.lane_id = l.id;
    v.lane_index = p.lane_index;
    v.ngsim_lane = n.ngsimLane("arc_a", p.lane_index);
    v.in_study_area = true;
    truth.vehicles.push_back(v);
  }
  WindowSpec spec;
  spec.history_frames = 1;
  spec.horizon_frames = 1;
  WindowBuilder b(spec);
  b.push(truth, truth);
  const auto w = b.build(1, 0);
  ASSERT_TRUE(w.has_value());
  // Left lane first, then own lane, then right, each by distance along the road.
  EXPECT_EQ(std::vector<std::int64_t>(w->agent_ids.begin(), w->agent_ids.end()),
            (std::vector<std::int64_t>{1, 5, 4, 3, 2, 6}));
  // In the scene frame (x right, y forward) the neighbours sit one lane
  // width to the side, straightened out of the curve.
  EXPECT_NEAR(w->input(0, 1, kPx), -3.7, 0.05);
  EXPECT_NEAR(w->input(0, 2, kPx), -3.7, 0.05);
  EXPECT_NEAR(w->input(0, 3, kPx), 0.0, 0.05);
  EXPECT_NEAR(w->input(0, 5, kPx), 3.7, 0.05);
  EXPECT_GT(w->input(0, 4, kPy), 10.0);  // id 2, about 15 m ahead
}

}  // namespace
}  // namespace iaknn::sim
