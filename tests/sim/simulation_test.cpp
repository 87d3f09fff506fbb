#include "sim/simulation.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "core/build_config.h"
#include "core/error.h"
#include "sim/network.h"
#include "sim/scenario.h"
#include "sim/sumo_inputs.h"
#include "tests/common/sim_helpers.h"
#include "tests/common/temp_dir.h"

namespace iaknn::sim {
namespace {

using test::firstDifference;
using test::inputErrorOf;
using test::SimRun;
using test::runToEnd;
using test::SmallScenario;
using test::TempDir;
using ::testing::HasSubstr;

SimulationOptions optionsIn(const TempDir& dir, Backend b = Backend::kLibsumo) {
  SimulationOptions o;
  o.backend = b;
  o.work_dir = dir.path();
  return o;
}

// Lanes whose centre line runs exactly along +x (the mainline edges; ramps
// are angled): on these, a vehicle's x advances by exactly its distance
// travelled along the lane.
std::set<std::string> lanesAlongX(const LaneGeometry& geo) {
  std::set<std::string> out;
  for (const auto& l : geo.lanes) {
    bool straight = l.shape.size() >= 2;
    for (std::size_t i = 1; i < l.shape.size(); ++i) {
      straight = straight && l.shape[i].y_m == l.shape[0].y_m && l.shape[i].x_m > l.shape[i - 1].x_m;
    }
    if (straight) out.insert(l.lane_id);
  }
  return out;
}

// Lane lengths as the .net.xml declares them. SUMO keeps one length per
// edge (the mean of its lanes), which can differ from a lane's own centre
// line by a few cm; positions along the lane are then mapped onto the shape
// scaled by shape length / lane length (MSLane::myLengthGeometryFactor).
std::map<std::string, double> laneLengths(const std::filesystem::path& net_file) {
  const std::string xml = test::readFile(net_file);
  std::map<std::string, double> out;
  const std::regex lane(R"re(<lane id="([^"]+)"[^>]*?\slength="([0-9.]+)")re");
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), lane); it != std::sregex_iterator(); ++it) {
    out[(*it)[1].str()] = std::stod((*it)[2].str());
  }
  return out;
}

double shapeLength(const LaneShape& l) {
  double s = 0;
  for (std::size_t i = 1; i < l.shape.size(); ++i) {
    s += std::hypot(l.shape[i].x_m - l.shape[i - 1].x_m, l.shape[i].y_m - l.shape[i - 1].y_m);
  }
  return s;
}

const VehicleState* findById(const WorldSnapshot& s, std::int64_t id) {
  const auto it = std::lower_bound(s.vehicles.begin(), s.vehicles.end(), id,
                                   [](const VehicleState& v, std::int64_t x) { return v.id < x; });
  return it != s.vehicles.end() && it->id == id ? &*it : nullptr;
}

// A 100 s run with both ramps busy: long enough for vehicles to cross the
// whole network and arrive, short enough to take well under a second.
SmallScenario busyUs101() {
  SmallScenario sc;
  sc.warmup_s = 40;
  sc.duration_s = 60;
  sc.mainline_vph = 3000;
  sc.onramp_vph = 600;
  sc.offramp_share = 0.2;
  return sc;
}

SmallScenario busyI80() {
  SmallScenario sc;
  sc.network = "i80";
  sc.warmup_s = 40;
  sc.duration_s = 60;
  sc.mainline_vph = 3000;
  sc.onramp_vph = 600;
  sc.hov_share = 0.2;
  return sc;
}

class SimulationKinematics : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    sc_ = GetParam() == "i80" ? busyI80() : busyUs101();
    scenario_ = loadScenario(sc_.write(dir_));
    run_ = runToEnd(scenario_, optionsIn(dir_));
    ASSERT_GT(run_.snapshots.size(), 100u);
  }
  TempDir dir_;
  SmallScenario sc_;
  Scenario scenario_;
  SimRun run_;
};

TEST_P(SimulationKinematics, StepsCoverExactlyWarmupPlusDuration) {
  const auto expected = static_cast<std::size_t>(std::llround(
      (scenario_.warmup_s + scenario_.duration_s) / scenario_.step_length_s));
  ASSERT_EQ(run_.snapshots.size(), expected);
  for (std::size_t i = 0; i < run_.snapshots.size(); ++i) {
    EXPECT_EQ(run_.snapshots[i].step, static_cast<std::int64_t>(i + 1));
    EXPECT_NEAR(run_.snapshots[i].time_s, (i + 1) * scenario_.step_length_s, 1e-9);
  }
}

// SUMO's default integration (--step-method.ballistic false) is the Euler
// update: the speed is updated first and the lane position then advances by
// the NEW speed times the step, pos(t+dt) = pos(t) + v(t+dt) dt. The snapshot
// holds the post-step speed. On a lane running along +x the network x is the
// lane position scaled by (shape length / declared lane length), so
//   Delta-x = v(t+dt) dt * shape_length / lane_length   (to rounding, 1e-6 m).
// A ballistic update would give (v(t) + v(t+dt))/2 dt instead, off by
// |a| dt^2 / 2 (5e-4 m already at |a| = 0.1 m/s^2), which this catches.
TEST_P(SimulationKinematics, PositionAdvancesBySpeedTimesStepEuler) {
  const auto straight = lanesAlongX(run_.geometry);
  ASSERT_FALSE(straight.empty());
  const auto declared = laneLengths(network(scenario_.network).netFile());
  std::map<std::string, double> factor;  // shape length / lane length
  for (const auto& l : run_.geometry.lanes) {
    if (!straight.count(l.lane_id)) continue;
    ASSERT_TRUE(declared.count(l.lane_id)) << l.lane_id << " not in the .net.xml";
    factor[l.lane_id] = shapeLength(l) / declared.at(l.lane_id);
    EXPECT_NEAR(factor[l.lane_id], 1.0, 1e-3) << l.lane_id;
  }
  const double dt = scenario_.step_length_s;
  std::size_t checked = 0, accelerating = 0;
  double worst = 0.0;
  for (std::size_t i = 1; i < run_.snapshots.size(); ++i) {
    const WorldSnapshot& prev = run_.snapshots[i - 1];
    const WorldSnapshot& cur = run_.snapshots[i];
    std::set<std::string> skip(cur.teleported.begin(), cur.teleported.end());
    for (const VehicleState& v : cur.vehicles) {
      const VehicleState* p = findById(prev, v.id);
      if (p == nullptr || p->lane_id != v.lane_id || !straight.count(v.lane_id) || skip.count(v.sumo_id)) {
        continue;
      }
      const double err = std::abs((v.x_m - p->x_m) - v.speed_mps * dt * factor.at(v.lane_id));
      worst = std::max(worst, err);
      ASSERT_LT(err, 1e-6) << v.sumo_id << " on " << v.lane_id << " at t=" << cur.time_s
                           << ": dx " << v.x_m - p->x_m << ", v*dt " << v.speed_mps * dt;
      // Speed and acceleration agree: a = (v(t+dt) - v(t)) / dt.
      ASSERT_NEAR(v.accel_mps2, (v.speed_mps - p->speed_mps) / dt, 1e-6) << v.sumo_id;
      ++checked;
      if (std::abs(v.accel_mps2) > 0.1) ++accelerating;
    }
  }
  // The check must have bitten on plenty of states, including accelerating
  // ones (where Euler and ballistic differ).
  EXPECT_GT(checked, 5000u);
  EXPECT_GT(accelerating, 100u);
  RecordProperty("worst_dx_error_m", std::to_string(worst));
}

TEST_P(SimulationKinematics, LateralMotionIsGradualAndLaneChangesHappen) {
  const double dt = scenario_.step_length_s;
  double max_dy = 0.0;
  int lane_changes = 0;
  for (std::size_t i = 1; i < run_.snapshots.size(); ++i) {
    const std::set<std::string> tele(run_.snapshots[i].teleported.begin(),
                                     run_.snapshots[i].teleported.end());
    for (const VehicleState& v : run_.snapshots[i].vehicles) {
      const VehicleState* p = findById(run_.snapshots[i - 1], v.id);
      if (p == nullptr || tele.count(v.sumo_id)) continue;
      const double dy = std::abs(v.y_m - p->y_m);
      max_dy = std::max(max_dy, dy);
      EXPECT_LE(dy, 0.5) << v.sumo_id << " jumped sideways at t=" << run_.snapshots[i].time_s
                         << " from " << p->lane_id << " to " << v.lane_id;
      if (p->ngsim_lane != 0 && v.ngsim_lane != 0 && p->ngsim_lane != v.ngsim_lane) ++lane_changes;
    }
  }
  // Lane changes do happen, so the bound above is not vacuous: an
  // instantaneous change would move y by a whole lane width (3.7 m) at once.
  EXPECT_GT(lane_changes, 5);
  // With lanechange.duration 3 s a 3.7 m change moves ~0.12 m per 0.1 s step;
  // ramps add at most v sin(7 deg) dt ~ 0.25 m.
  EXPECT_GT(max_dy, 3.7 * dt / scenario_.drivers.lane_change_duration_s.mean * 0.5);
}

TEST_P(SimulationKinematics, StableIdsAreUniqueSortedAndNeverReused) {
  std::map<std::int64_t, std::string> sumo_of;
  std::map<std::string, std::int64_t> id_of;
  std::set<std::int64_t> gone;  // ids whose vehicle has arrived
  std::int64_t max_id = 0;
  for (const WorldSnapshot& s : run_.snapshots) {
    for (std::size_t k = 0; k < s.vehicles.size(); ++k) {
      const VehicleState& v = s.vehicles[k];
      if (k > 0) {
        ASSERT_LT(s.vehicles[k - 1].id, v.id) << "not sorted by id at step " << s.step;
      }
      ASSERT_GE(v.id, 1);
      EXPECT_FALSE(gone.count(v.id)) << "id " << v.id << " reused after arrival";
      const auto it = sumo_of.find(v.id);
      if (it == sumo_of.end()) {
        // A new id is larger than every earlier one: assigned in order of
        // first appearance.
        EXPECT_GT(v.id, max_id);
        max_id = v.id;
        EXPECT_FALSE(id_of.count(v.sumo_id)) << v.sumo_id << " got a second id";
        sumo_of[v.id] = v.sumo_id;
        id_of[v.sumo_id] = v.id;
      } else {
        EXPECT_EQ(it->second, v.sumo_id) << "id " << v.id << " changed vehicle";
      }
    }
    for (const auto& a : s.arrived) {
      const auto it = id_of.find(a);
      if (it != id_of.end()) gone.insert(it->second);
    }
  }
  EXPECT_GT(sumo_of.size(), 50u);
}

TEST_P(SimulationKinematics, StudyAreaFlagAndLaneNumbersFollowPositionAndLane) {
  const Network& net = network(scenario_.network);
  std::size_t inside = 0, outside = 0;
  for (const WorldSnapshot& s : run_.snapshots) {
    for (const VehicleState& v : s.vehicles) {
      ASSERT_FALSE(v.lane_id.empty());
      std::string edge;
      int index = -1;
      if (v.lane_id[0] != ':') {
        ASSERT_TRUE(splitLaneId(v.lane_id, &edge, &index)) << v.lane_id;
        EXPECT_EQ(index, v.lane_index) << v.lane_id;
        EXPECT_EQ(v.ngsim_lane, net.ngsimLane(edge, index)) << v.lane_id;
      }
      // Junction-internal lanes keep the lane the vehicle came from.
      EXPECT_NE(v.ngsim_lane, 0) << v.sumo_id << " on " << v.lane_id;
      const bool within = v.x_m >= scenario_.study_area.start_m && v.x_m <= scenario_.study_area.end_m;
      EXPECT_EQ(v.in_study_area, within) << v.sumo_id << " at x=" << v.x_m;
      (within ? inside : outside)++;
      EXPECT_GT(v.length_m, 0.0);
      EXPECT_GT(v.width_m, 0.0);
      EXPECT_GE(v.speed_mps, 0.0);
    }
  }
  EXPECT_GT(inside, 1000u);
  EXPECT_GT(outside, 1000u);
}

TEST_P(SimulationKinematics, DepartedAndArrivedEventsMatchTheVehicleSets) {
  std::set<std::string> seen, arrived_ids;
  std::size_t departed = 0, arrived = 0;
  for (std::size_t i = 0; i < run_.snapshots.size(); ++i) {
    const WorldSnapshot& s = run_.snapshots[i];
    std::set<std::string> now;
    for (const auto& v : s.vehicles) now.insert(v.sumo_id);
    for (const auto& d : s.departed) {
      ++departed;
      EXPECT_FALSE(seen.count(d)) << d << " departed twice";
      EXPECT_TRUE(now.count(d)) << d << " departed at step " << s.step << " but is not in its snapshot";
    }
    for (const auto& a : s.arrived) {
      ++arrived;
      EXPECT_TRUE(seen.count(a)) << a << " arrived without having been seen";
      EXPECT_FALSE(now.count(a)) << a << " still in the snapshot after arriving";
      arrived_ids.insert(a);
    }
    for (const auto& id : now) {
      EXPECT_FALSE(arrived_ids.count(id)) << id << " reappeared after arriving";
      if (!seen.count(id)) {
        // Appears exactly when it departs.
        EXPECT_NE(std::find(s.departed.begin(), s.departed.end(), id), s.departed.end())
            << id << " appeared at step " << s.step << " without a departure event";
      }
    }
    seen.insert(now.begin(), now.end());
  }
  EXPECT_GT(departed, 50u);
  EXPECT_GT(arrived, 0u) << "no vehicle arrived in a run long enough to cross the network";
  EXPECT_LT(arrived, departed);
}

INSTANTIATE_TEST_SUITE_P(Networks, SimulationKinematics, ::testing::Values("us101", "i80"));

// ---- the shipped presets' traffic ----

// The real 7:50 am vehicles crawl at about 11 m/s over the first 300 m of
// the study area and leave at 19 m/s (the shared subset: 10.1-11.5 m/s in
// every 80 m up to 320 m, 17.8-19.4 beyond 480 m). With its bottleneck
// downstream, us101-0750 had the opposite shape (17-18 m/s at 160-320 m,
// 11.5 at the end); on us101-weave it has the real one. The preset's whole
// 300 s: how far upstream the queue reaches grows over the run (with its
// seed 104 the first 60 s run at 16 m/s before x = 300 m, the 300 s at 12.5).
TEST(SimulationPresets, Us101_0750QueuesOverTheFirstHalfAndSpeedsUpAfterItsBottleneck) {
  TempDir dir;
  const Scenario s = loadScenario(resolveScenarioPath("us101-0750"));
  ASSERT_EQ(s.network, "us101-weave");
  ASSERT_EQ(s.duration_s, 300);
  auto sim = makeSimulation(optionsIn(dir));
  sim->start(s);
  double queue_sum = 0, queue_n = 0, exit_sum = 0, exit_n = 0;
  while (sim->step()) {
    const WorldSnapshot& snap = sim->snapshot();
    if (snap.time_s <= s.warmup_s) continue;
    for (const VehicleState& v : snap.vehicles) {
      if (!v.in_study_area || v.ngsim_lane < 1 || v.ngsim_lane > 5) continue;
      if (v.x_m < 300.0) {
        queue_sum += v.speed_mps;
        ++queue_n;
      } else if (v.x_m >= 480.0) {
        exit_sum += v.speed_mps;
        ++exit_n;
      }
    }
  }
  sim->close();
  ASSERT_GT(queue_n, 10000);
  ASSERT_GT(exit_n, 3000);
  const double queue_mps = queue_sum / queue_n, exit_mps = exit_sum / exit_n;
  EXPECT_LT(queue_mps, 13.0);
  EXPECT_GT(exit_mps, queue_mps + 5.0) << "queue " << queue_mps << " m/s";
}

// ---- determinism ----

TEST(SimulationDeterminism, SameSeedGivesIdenticalSnapshotsInOneProcess) {
  // Also shows that libsumo can be loaded and closed repeatedly in one
  // process (three sequential simulations here).
  TempDir dir;
  SmallScenario sc;
  sc.seed = 5;
  const Scenario s = loadScenario(sc.write(dir));
  const SimRun a = runToEnd(s, optionsIn(dir));
  const SimRun b = runToEnd(s, optionsIn(dir));
  ASSERT_FALSE(a.snapshots.empty());
  std::size_t vehicles = 0;
  for (const auto& snap : a.snapshots) vehicles += snap.vehicles.size();
  ASSERT_GT(vehicles, 1000u);
  EXPECT_EQ(firstDifference(a.snapshots, b.snapshots), "");

  SmallScenario other = sc;
  other.seed = 6;
  const Scenario s2 = loadScenario(other.write(dir, "other.yaml"));
  const SimRun c = runToEnd(s2, optionsIn(dir));
  EXPECT_NE(firstDifference(a.snapshots, c.snapshots), "") << "a different seed gave the same run";
}

TEST(SimulationDeterminism, AnotherNetworkAfterCloseInTheSameProcess) {
  TempDir dir;
  SmallScenario us;
  us.duration_s = 5;
  SmallScenario i80 = us;
  i80.network = "i80";
  const SimRun a = runToEnd(loadScenario(us.write(dir, "us.yaml")), optionsIn(dir));
  const SimRun b = runToEnd(loadScenario(i80.write(dir, "i80.yaml")), optionsIn(dir));
  const SimRun c = runToEnd(loadScenario(us.write(dir, "us.yaml")), optionsIn(dir));
  auto hasEdge = [](const SimRun& r, const std::string& e) {
    for (const auto& l : r.geometry.lanes) {
      if (l.edge_id == e) return true;
    }
    return false;
  };
  EXPECT_FALSE(hasEdge(a, "study_merge"));
  EXPECT_TRUE(hasEdge(b, "study_merge"));
  EXPECT_FALSE(hasEdge(c, "study_merge"));
  EXPECT_EQ(firstDifference(a.snapshots, c.snapshots), "");
}

TEST(SimulationLifecycle, StepBeforeStartFailsAndStepAfterEndReturnsFalse) {
  TempDir dir;
  auto sim = makeSimulation(optionsIn(dir));
  EXPECT_THROW(sim->step(), RuntimeFailure);
  SmallScenario sc;
  sc.warmup_s = 0;
  sc.duration_s = 0.5;
  sim->start(loadScenario(sc.write(dir)));
  int steps = 0;
  while (sim->step()) ++steps;
  EXPECT_EQ(steps, 5);
  EXPECT_FALSE(sim->step());
  EXPECT_EQ(sim->snapshot().step, 5);
  sim->close();
  sim->close();  // idempotent
}

// ---- backends ----

TEST(SimulationBackends, LibsumoAndTraciGiveIdenticalSnapshots) {
  TempDir dir;
  SmallScenario sc;
  sc.warmup_s = 30;
  sc.duration_s = 20;
  sc.offramp_share = 0.1;
  const Scenario s = loadScenario(sc.write(dir));
  TempDir lib_dir, traci_dir;
  const SimRun a = runToEnd(s, optionsIn(lib_dir, Backend::kLibsumo));
  const SimRun b = runToEnd(s, optionsIn(traci_dir, Backend::kTraci));
  ASSERT_EQ(a.snapshots.size(), 500u);
  EXPECT_EQ(firstDifference(a.snapshots, b.snapshots), "");
  ASSERT_EQ(a.geometry.lanes.size(), b.geometry.lanes.size());
  EXPECT_EQ(a.geometry.left_edge_y_m, b.geometry.left_edge_y_m);
  for (std::size_t i = 0; i < a.geometry.lanes.size(); ++i) {
    EXPECT_EQ(a.geometry.lanes[i].lane_id, b.geometry.lanes[i].lane_id);
    EXPECT_EQ(a.geometry.lanes[i].allowed, b.geometry.lanes[i].allowed);
    EXPECT_EQ(a.geometry.lanes[i].shape.size(), b.geometry.lanes[i].shape.size());
  }
}

TEST(SimulationBackends, ParseBackendNames) {
  EXPECT_EQ(parseBackend("libsumo"), Backend::kLibsumo);
  EXPECT_EQ(parseBackend("traci"), Backend::kTraci);
  EXPECT_STREQ(toString(Backend::kTraci), "traci");
  const std::string msg = inputErrorOf([] { parseBackend("Libsumo"); });
  EXPECT_THAT(msg, HasSubstr("libsumo, traci"));
}

int freePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return -1;
  }
  socklen_t len = sizeof addr;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ::close(fd);
  return ntohs(addr.sin_port);
}

// Whether some process listens on the local TCP port (from /proc, without
// connecting: a sumo server accepts exactly one client).
bool listening(int port) {
  char hex[8];
  std::snprintf(hex, sizeof hex, ":%04X", port);
  for (const char* table : {"/proc/net/tcp", "/proc/net/tcp6"}) {
    std::ifstream in(table);
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::istringstream f(line);
      std::string slot, local, remote, state;
      f >> slot >> local >> remote >> state;
      if (local.size() > 5 && local.substr(local.size() - 5) == hex && state == "0A") return true;
    }
  }
  return false;
}

TEST(SimulationBackends, TraciConnectsToAServerStartedByTheUser) {
  TempDir dir;
  SmallScenario sc;
  sc.warmup_s = 0;
  sc.duration_s = 5;
  const Scenario s = loadScenario(sc.write(dir));
  const SumoInputs inputs = writeSumoInputs(s, dir / "sumo");
  ASSERT_TRUE(std::filesystem::exists(inputs.config_file));
  const int port = freePort();
  ASSERT_GT(port, 0);
  const std::string log = (dir / "server.log").string();
  const std::string cfg = inputs.config_file.string();
  const std::string port_s = std::to_string(port);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, STDOUT_FILENO);
      ::dup2(fd, STDERR_FILENO);
    }
    ::execl(kSumoBinary, kSumoBinary, "-c", cfg.c_str(), "--remote-port", port_s.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  for (int i = 0; i < 3000 && !listening(port); ++i) {
    if (::waitpid(pid, nullptr, WNOHANG) == pid) FAIL() << "sumo exited:\n" << test::readFile(log);
    ::usleep(10000);
  }
  SimulationOptions opts = optionsIn(dir, Backend::kTraci);
  opts.traci_host = "localhost";
  opts.traci_port = port;
  std::vector<WorldSnapshot> snaps;
  try {
    auto sim = makeSimulation(opts);
    sim->start(s);  // libtraci retries the connection while sumo starts up
    EXPECT_EQ(sim->backend(), Backend::kTraci);
    EXPECT_FALSE(sim->laneGeometry().lanes.empty());
    while (sim->step()) snaps.push_back(sim->snapshot());
    sim->close();
  } catch (const std::exception& e) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
    FAIL() << "TraCI connect mode failed: " << e.what() << "\n" << test::readFile(log);
  }
  // The server exits after the client's close.
  int status = 0;
  for (int i = 0; i < 500 && ::waitpid(pid, &status, WNOHANG) == 0; ++i) ::usleep(10000);
  if (::waitpid(pid, &status, WNOHANG) == 0) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    ADD_FAILURE() << "sumo server did not exit after close";
  }
  ASSERT_EQ(snaps.size(), 50u);
  EXPECT_NEAR(snaps.back().time_s, 5.0, 1e-9);
  std::size_t vehicles = 0;
  for (const auto& snap : snaps) vehicles += snap.vehicles.size();
  EXPECT_GT(vehicles, 0u);

  // Same inputs, same seed: the user's server ran exactly what libsumo runs.
  TempDir lib_dir;
  const SimRun ref = runToEnd(s, optionsIn(lib_dir));
  EXPECT_EQ(firstDifference(ref.snapshots, snaps), "");
}

// ---- errors ----

TEST(SimulationErrors, MissingNetworkFileIsAnInputErrorNamingTheFile) {
  // A network whose net file disappears after the scenario was loaded.
  TempDir dir;
  std::filesystem::create_directories(dir / "mine");
  std::filesystem::copy_file(network("lane1").netFile(), dir / "mine" / "road.net.xml");
  dir.write("mine/network.yaml",
            "name: mine\nnet_file: road.net.xml\nreference_path: [road]\norigin: {edge: road, offset_m: 1000}\n"
            "study_area: {start_m: 0, end_m: 640}\nroutes: [{id: main, edges: [road]}]\n");
  SmallScenario sc;
  sc.network = "./mine";
  sc.onramp_vph = 0;
  sc.mainline_vph = 500;
  const Scenario s = loadScenario(sc.write(dir));
  std::filesystem::remove(dir / "mine" / "road.net.xml");
  for (Backend b : {Backend::kLibsumo, Backend::kTraci}) {
    auto sim = makeSimulation(optionsIn(dir, b));
    const std::string msg = inputErrorOf([&] { sim->start(s); });
    EXPECT_THAT(msg, HasSubstr((dir / "mine" / "road.net.xml").string())) << toString(b);
    EXPECT_THAT(msg, HasSubstr("network 'mine'")) << toString(b);
  }
  // With the file back it starts again in this process.
  std::filesystem::copy_file(network("lane1").netFile(), dir / "mine" / "road.net.xml");
  auto sim = makeSimulation(optionsIn(dir));
  EXPECT_NO_THROW(sim->start(s));
  EXPECT_TRUE(sim->step());
  sim->close();
}

}  // namespace
}  // namespace iaknn::sim
