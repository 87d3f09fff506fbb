// Bringing one's own road: a network folder outside the repository, named by
// path from a scenario, run by `simulate` and `run` with no rebuild.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/build_config.h"
#include "core/ngsim.h"
#include "core/units.h"
#include "sim/net_file.h"
#include "sim/network.h"
#include "tests/common/cli.h"
#include "tests/common/temp_dir.h"

namespace iaknn {
namespace {

using test::iaknn;
using test::quote;
using test::readFile;
using test::TempDir;
using ::testing::HasSubstr;

// One edge (no junction, whose internal lanes would cut the corner by
// millimetres), one 3.7 m lane drawn along its centre (spreadType center):
// 1000 m straight, a left and a right arc of 400 m radius (1 rad each),
// 300 m straight. The reference line is the lane's centre line.
std::string sCurveEdges() {
  const double R = 400.0;
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(3);
  s << "-1000,0";
  const int n = 80;  // 5 m chords
  for (int k = 0; k <= n; ++k) {
    const double phi = 1.0 * k / n;
    s << " " << R * std::sin(phi) << "," << R - R * std::cos(phi);
  }
  const double p1x = R * std::sin(1.0), p1y = R - R * std::cos(1.0);
  const double cx = p1x + R * std::sin(1.0), cy = p1y - R * std::cos(1.0);
  for (int k = 1; k <= n; ++k) {
    const double psi = 1.0 - 1.0 * k / n;
    s << " " << cx - R * std::sin(psi) << "," << cy + R * std::cos(psi);
  }
  s << " " << cx + 300 << "," << cy + R;
  return "<edges>\n  <edge id=\"road\" from=\"a\" to=\"b\" priority=\"3\" numLanes=\"1\" "
         "speed=\"25.00\" "
         "width=\"3.70\" spreadType=\"center\" shape=\"" +
         s.str() + "\"/>\n</edges>\n";
}

std::string sCurveNodes() {
  const double R = 400.0;
  const double cx = 2 * R * std::sin(1.0), cy = R - R * std::cos(1.0) - R * std::cos(1.0);
  std::ostringstream s;
  s << "<nodes>\n  <node id=\"a\" x=\"-1000\" y=\"0\"/>\n  <node id=\"b\" x=\"" << cx + 300
    << "\" y=\"" << cy + R << "\"/>\n</nodes>\n";
  return s.str();
}

void writeRoad(const TempDir& dir) {
  dir.write("roads/scurve/scurve.nod.xml", sCurveNodes());
  dir.write("roads/scurve/scurve.edg.xml", sCurveEdges());
  dir.write("roads/scurve/network.yaml",
            "name: scurve\n"
            "description: one lane through an S-curve\n"
            "sources: {nodes: scurve.nod.xml, edges: scurve.edg.xml}\n"
            "reference_path: [road]\n"
            "origin: {edge: road, offset_m: 1000}   # road x = 0 where the curve begins\n"
            "study_area: {start_m: 0, end_m: 800}   # both arcs\n"
            "routes: [{id: main, edges: [road], demand: mainline}]\n");
  // The constant-speed traffic of the lane1 fixture, on this road.
  std::string s =
      readFile(std::filesystem::path(kSourceDir) / "tests" / "fixtures" / "lane1-constant.yaml");
  s.replace(s.find("network: lane1"), 14, "network: ../roads/scurve");
  s.replace(s.find("name: lane1-constant"), 20, "name: scurve-constant");
  dir.write("scenarios/scurve-constant.yaml", s);
}

TEST(OwnNetworkTest, ACurvedRoadFromATemporaryFolderRunsAndCvIsExactInTheRoadFrame) {
  TempDir dir;
  writeRoad(dir);
  const std::string env = "IAKNN_CACHE_DIR=" + quote((dir / "cache").string());

  const auto info = iaknn(dir, "networks roads/scurve", env);
  ASSERT_EQ(info.code, 0) << info.err;
  EXPECT_THAT(info.out, HasSubstr("reference    road (road x -1000.0 .. 1100.0 m, curved)"));
  EXPECT_THAT(info.out, HasSubstr("study area   x 0.0 .. 800.0 m"));

  const auto sim =
      iaknn(dir, "simulate --scenario scenarios/scurve-constant.yaml --duration 40 --out sim", env);
  ASSERT_EQ(sim.code, 0) << sim.err;
  const auto rows = ngsim::read((dir / "sim" / "trajectories.csv").string());
  ASSERT_GT(rows.size(), 1000u);
  // In the road frame the lane is straight: Local_X is half a lane from the
  // left edge everywhere, Local_Y runs over the 800 m study area. In SUMO's
  // frame the same cars turn through a full radian and back.
  std::map<std::int64_t, std::vector<const ngsim::Row*>> by_vehicle;
  double ymin = 1e9, ymax = -1e9, turn = 0.0;
  for (const auto& r : rows) {
    EXPECT_NEAR(units::feetToMetres(r.local_x_ft), 1.85, 0.01);
    ymin = std::min(ymin, r.local_y_ft);
    ymax = std::max(ymax, r.local_y_ft);
    by_vehicle[r.vehicle_id].push_back(&r);
  }
  EXPECT_LT(units::feetToMetres(ymin), 5.0);
  EXPECT_GT(units::feetToMetres(ymax), 795.0);
  for (const auto& [id, vs] : by_vehicle) {
    for (std::size_t i = 10; i < vs.size(); i += 10) {
      turn = std::max(turn, std::atan2(vs[i]->global_y_ft - vs[i - 10]->global_y_ft,
                                       vs[i]->global_x_ft - vs[i - 10]->global_x_ft));
    }
  }
  EXPECT_GT(turn, 0.95);

  const auto run =
      iaknn(dir, "run --scenario scenarios/scurve-constant.yaml --model cv --out run --quiet", env);
  ASSERT_EQ(run.code, 0) << run.err;
  const auto m = nlohmann::json::parse(readFile(dir / "run" / "metrics.json"));
  const auto& host = m["models"]["cv"]["host"];
  EXPECT_GT(host["predictions"].get<int>(), 100);
  for (int t = 1; t <= 5; ++t) {
    EXPECT_LT(host["rmse_m"][std::to_string(t)].get<double>(), 1e-3) << t << " s";
  }
  // The run records the network by its absolute path, so it can be rerun.
  EXPECT_THAT(readFile(dir / "run" / "scenario.resolved.yaml"),
              HasSubstr("network: " + (dir / "roads" / "scurve").string()));
  // render re-draws a frame of it from predictions.h5.
  const auto png =
      iaknn(dir, "render --run run --snapshot 70 --width 640 --height 360 --out frame.png", env);
  ASSERT_EQ(png.code, 0) << png.err;
  EXPECT_TRUE(std::filesystem::exists(dir / "frame.png"));

  // generate and suite take it through a suite file that names the scenario.
  dir.write("suites/s.yaml",
            "name: s\nscenarios: [../scenarios/scurve-constant.yaml]\nseeds: [1, 2, "
            "3]\nsensor_profiles: [gps]\n"
            "noise_scales: [1]\nmodels: [cv]\nwarmup_s: 45\nduration_s: 20\ncadence_s: 1.0\n");
  const auto gen = iaknn(dir, "generate --suite suites/s.yaml --out data", env);
  ASSERT_EQ(gen.code, 0) << gen.err;
  for (const char* split : {"train.h5", "val.h5", "test.h5"})
    EXPECT_TRUE(std::filesystem::exists(dir / "data" / split));
  const auto suite = iaknn(dir, "suite --suite suites/s.yaml --out suite", env);
  ASSERT_EQ(suite.code, 0) << suite.err;
  EXPECT_THAT(readFile(dir / "suite" / "results.csv"), HasSubstr("scurve-constant"));
}

// scripts/make-corridor.py (the scale benchmark's roads) writes a folder
// that `iaknn networks` accepts, and the road frame runs continuously along
// its 3 km of winding 500 m edges: every lane keeps its lateral place, and
// road x grows along each lane and across the junctions without a jump.
TEST(OwnNetworkTest, TheCorridorGeneratorWritesAFolderWithAContinuousRoadFrame) {
  TempDir dir;
  const std::string script = std::string(kSourceDir) + "/scripts/make-corridor.py";
  const auto folder = dir / "c3";
  ASSERT_EQ(std::system(("python3 " + quote(script) + " --length-km 3 --out " +
                         quote(folder.string()) + " > /dev/null")
                            .c_str()),
            0);
  const auto r = iaknn(dir, "networks " + quote(folder.string()));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("curved"));
  const sim::Network n = sim::loadNetwork(folder);
  ASSERT_EQ(n.reference_path.size(), 6u);
  EXPECT_FALSE(n.frame->straight());
  EXPECT_GT(n.frame->line().size(), 100u);  // drawn every 5 m
  EXPECT_NEAR(n.max_x_m - n.min_x_m, 3000.0, 15.0);
  for (int id = 1; id <= 5; ++id) {
    double last_x = -1e300;
    for (const auto& edge : n.reference_path) {
      for (const auto& l : n.net->edge(edge)->lanes) {
        if (n.ngsimLane(edge, l.index) != id) continue;
        for (const auto& p : l.shape) {
          const auto rp = n.frame->toRoad(p.x_m, p.y_m);
          EXPECT_NEAR(rp.y_m, -(id - 0.5) * 3.7, 0.05) << l.id;
          if (last_x > -1e300) {
            EXPECT_GT(rp.x_m, last_x - 0.5) << l.id;  // junctions overlap by centimetres
            EXPECT_LT(rp.x_m - last_x, 6.0) << l.id;  // no gap beyond the 5 m drawing step
          }
          last_x = rp.x_m;
        }
      }
    }
    EXPECT_NEAR(last_x, 3000.0, 15.0) << "lane " << id;
  }
  // Bad arguments are refused with the allowed range.
  const int bad = std::system(("python3 " + quote(script) + " --length-km 0.1 --out " +
                               quote((dir / "x").string()) + " 2> " + quote((dir / "err").string()))
                                  .c_str());
  EXPECT_NE(bad, 0);
  EXPECT_THAT(readFile(dir / "err"), HasSubstr("--length-km must be 0.5 to 100"));
}

TEST(OwnNetworkTest, AMissingNetworkFolderIsAClearError) {
  TempDir dir;
  writeRoad(dir);
  std::string s = readFile(dir / "scenarios" / "scurve-constant.yaml");
  s.replace(s.find("../roads/scurve"), 15, "../roads/nowhere");
  dir.write("scenarios/bad.yaml", s);
  const auto r = iaknn(dir, "simulate --scenario scenarios/bad.yaml --out sim");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("bad.yaml: field 'network': network folder '" +
                               (dir / "roads" / "nowhere").string() + "' does not exist"));
  EXPECT_FALSE(std::filesystem::exists(dir / "sim" / "trajectories.csv"));
  const auto n = iaknn(dir, "networks roads/nowhere");
  EXPECT_EQ(n.code, 2);
  EXPECT_THAT(n.err, HasSubstr("does not exist"));
}

// The catalogue lists one line a network, its descriptions in one column
// whatever the length of the names (us101-weave is longer than the rest).
TEST(NetworkCatalogueTest, TheListingAlignsTheDescriptionsAfterTheLongestName) {
  TempDir dir;
  const auto r = iaknn(dir, "networks");
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream lines(r.out);
  std::string line;
  std::size_t column = 0, listed = 0;
  for (const std::string& name : sim::networkNames()) {
    ASSERT_TRUE(std::getline(lines, line));
    ASSERT_EQ(line.rfind(name + " ", 0), 0u) << line;
    const std::size_t description = line.find_first_not_of(' ', name.size());
    if (listed++ == 0) column = description;
    EXPECT_EQ(description, column) << line;
    EXPECT_EQ(line.substr(description), sim::network(name).description);
  }
  EXPECT_EQ(column, std::string("us101-weave").size() + 1);
}

}  // namespace
}  // namespace iaknn
