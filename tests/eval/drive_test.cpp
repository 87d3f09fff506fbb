// The closed loop in SUMO: egos driven by the planners through libsumo, on
// the test roads, against what must happen (a stop without a collision, a
// collision when the predictor is wrong, a pass on a free lane).
#include "eval/drive.h"

#include <gtest/gtest.h>

#include <cmath>
#include <optional>

#include "core/build_config.h"
#include "core/error.h"
#include "predictor/predictor.h"
#include "sim/scenario.h"
#include "tests/common/temp_dir.h"

namespace iaknn {
namespace {

using test::TempDir;

std::filesystem::path fixture(const std::string& name) {
  return std::filesystem::path(kSourceDir) / "tests" / "fixtures" / name;
}

// Once the ego is past x_m, the nearest vehicle ahead of it is told to go
// at target_mps (SUMO brakes it within its own limits, 4.5 m/s²) and, on
// two lanes, to move into the ego's lane if it is not there.
struct SlowTheLeader {
  SlowTheLeader(double x, double target) : x_m(x), target_mps(target) {}
  double x_m, target_mps;
  std::optional<std::string> leader;
  double leader_x_m = NAN, ego_x_m = NAN, ego_speed_mps = NAN, leader_length_m = 0.0;
  void operator()(sim::Simulation& sim, const WorldSnapshot& w) {
    const VehicleState* ego = nullptr;
    for (const auto& v : w.vehicles) {
      if (v.sumo_id == "ego.0") ego = &v;
    }
    if (ego == nullptr) return;
    if (!leader && ego->x_m > x_m) {
      const VehicleState* best = nullptr;
      for (const auto& v : w.vehicles) {
        if (v.x_m > ego->x_m + 30.0 && (!best || v.x_m < best->x_m)) best = &v;
      }
      if (best == nullptr) return;
      leader = best->sumo_id;
      sim.commandSpeed(*leader, target_mps);
      if (best->lane_index != ego->lane_index) sim.commandLaneChange(*leader, ego->lane_index, 300.0);
    }
    if (leader) {
      for (const auto& v : w.vehicles) {
        if (v.sumo_id == *leader) {
          leader_x_m = v.x_m;
          leader_length_m = v.length_m;
        }
      }
      ego_x_m = ego->x_m;
      ego_speed_mps = ego->speed_mps;
    }
  }
};

eval::DriveOptions quiet(const TempDir& dir, const std::string& name) {
  eval::DriveOptions o;
  o.sensor_profile = "none";
  o.progress = false;
  o.sim.work_dir = dir / name;
  return o;
}

const eval::EgoMetrics& onlyEgo(const eval::DriveEpisode& ep) {
  EXPECT_EQ(ep.egos.size(), 1u);
  return ep.egos.at(0);
}

TEST(DriveTest, PredictiveAccStopsBehindAStoppingLeaderAndCollidesWhenTheLeaderVanishes) {
  TempDir dir;
  const sim::Scenario s = sim::loadScenario(fixture("lane1-ego.yaml"));
  auto cv = predictor::makePredictor("cv");
  SlowTheLeader stop{150.0, 0.0};
  eval::DriveOptions o = quiet(dir, "cv");
  o.on_step = std::ref(stop);
  const eval::DriveEpisode ep = eval::runDriveEpisode(s, cv.get(), "cv", o);
  const eval::EgoMetrics& e = onlyEgo(ep);
  ASSERT_TRUE(stop.leader) << "the ego never passed x = 150 m";
  ASSERT_TRUE(e.driven);
  EXPECT_EQ(e.collisions, 0);
  // At the end it stands behind the stopped leader, at least the margin
  // (2 m) apart less the sensor-free CV's rounding, and not far back.
  EXPECT_LT(stop.ego_speed_mps, 0.05);
  const double gap = stop.leader_x_m - stop.leader_length_m - stop.ego_x_m;
  EXPECT_GT(gap, s.ego.params.margin_m - 0.5);
  EXPECT_LT(gap, 20.0);
  EXPECT_GT(e.min_gap_m, 0.5);
  EXPECT_GT(ep.predictions, 100);

  // The same leader, a predictor that says the neighbours vanish: the ego
  // drives on into it, and SUMO's collision is counted.
  auto vanishing = predictor::makePredictor(fixture("torchscript/vanishing.ts").string());
  SlowTheLeader stop2{150.0, 0.0};
  eval::DriveOptions o2 = quiet(dir, "vanishing");
  o2.on_step = std::ref(stop2);
  const eval::DriveEpisode bad = eval::runDriveEpisode(s, vanishing.get(), "vanishing", o2);
  EXPECT_EQ(*stop2.leader, *stop.leader);
  EXPECT_GE(onlyEgo(bad).collisions, 1);

  // SUMO's own model stops too: the reference planner.
  SlowTheLeader stop3{150.0, 0.0};
  eval::DriveOptions o3 = quiet(dir, "sumo");
  o3.on_step = std::ref(stop3);
  o3.planner = "sumo";
  const eval::DriveEpisode ref = eval::runDriveEpisode(s, nullptr, "sumo", o3);
  EXPECT_TRUE(onlyEgo(ref).driven);
  EXPECT_EQ(onlyEgo(ref).collisions, 0);
}

TEST(DriveTest, RerunsAreBitIdentical) {
  TempDir dir;
  sim::Scenario s = sim::loadScenario(fixture("lane1-ego.yaml"));
  s.ego.count = 3;
  s.ego.interval_s = 6.0;
  auto cv = predictor::makePredictor("cv");
  eval::DriveOptions o = quiet(dir, "a");
  o.sensor_profile = "ngsim-like";
  const eval::DriveEpisode a = eval::runDriveEpisode(s, cv.get(), "cv", o);
  o.sim.work_dir = dir / "b";
  const eval::DriveEpisode b = eval::runDriveEpisode(s, cv.get(), "cv", o);
  ASSERT_EQ(a.egos.size(), 3u);
  ASSERT_EQ(b.egos.size(), 3u);
  int driven = 0;
  for (std::size_t i = 0; i < a.egos.size(); ++i) {
    driven += a.egos[i].driven;
    EXPECT_EQ(a.egos[i].distance_m, b.egos[i].distance_m);
    EXPECT_EQ(a.egos[i].sum_jerk2, b.egos[i].sum_jerk2);
    EXPECT_EQ(a.egos[i].min_gap_m, b.egos[i].min_gap_m);
    EXPECT_EQ(a.egos[i].start_s, b.egos[i].start_s);
  }
  EXPECT_EQ(driven, 3);
  EXPECT_EQ(a.ttc_samples_s, b.ttc_samples_s);
  EXPECT_EQ(a.neighbours.sum_sq, b.neighbours.sum_sq);
  EXPECT_GT(a.neighbours.n[0], 0.0);
}

TEST(DriveTest, PredictiveLcPassesASlowLeaderOnTheFreeLane) {
  TempDir dir;
  const sim::Scenario s = sim::loadScenario(fixture("lane2-ego.yaml"));
  auto cv = predictor::makePredictor("cv");
  SlowTheLeader slow{100.0, 12.0};
  eval::DriveOptions o = quiet(dir, "lc");
  o.on_step = std::ref(slow);
  const eval::DriveEpisode ep = eval::runDriveEpisode(s, cv.get(), "cv", o);
  const eval::EgoMetrics& e = onlyEgo(ep);
  ASSERT_TRUE(slow.leader);
  EXPECT_GE(e.lane_changes, 1);
  EXPECT_EQ(e.collisions, 0);
  EXPECT_GT(e.progressMps(), 14.0);  // it did not stay behind at 12 m/s
  // predictive-acc alone stays behind it.
  SlowTheLeader slow2{100.0, 12.0};
  eval::DriveOptions o2 = quiet(dir, "acc");
  o2.on_step = std::ref(slow2);
  o2.planner = "predictive-acc";
  const eval::DriveEpisode acc = eval::runDriveEpisode(s, cv.get(), "cv", o2);
  EXPECT_EQ(onlyEgo(acc).lane_changes, 0);
  EXPECT_EQ(onlyEgo(acc).collisions, 0);
  EXPECT_LT(onlyEgo(acc).progressMps(), e.progressMps());
}

TEST(DriveTest, MoreEgosThanTheEntryCanTakeIsAnInputErrorNamingTheField) {
  TempDir dir;
  sim::Scenario s = sim::loadScenario(fixture("lane1-ego.yaml"));
  s.ego.count = 60;
  s.ego.interval_s = 0.1;  // 60 egos into one lane within 6 s
  auto cv = predictor::makePredictor("cv");
  try {
    eval::runDriveEpisode(s, cv.get(), "cv", quiet(dir, "full"));
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("lane1-ego.yaml"), std::string::npos) << m;
    EXPECT_NE(m.find("could not be inserted"), std::string::npos) << m;
    EXPECT_NE(m.find("ego.count"), std::string::npos) << m;
  }
}

TEST(DriveTest, APlannerNeedsAPredictorAndAnUnknownPlannerIsRefused) {
  TempDir dir;
  const sim::Scenario s = sim::loadScenario(fixture("lane1-ego.yaml"));
  EXPECT_THROW(eval::runDriveEpisode(s, nullptr, "none", quiet(dir, "x")), InputError);
  eval::DriveOptions o = quiet(dir, "y");
  o.planner = "teleport";
  auto cv = predictor::makePredictor("cv");
  try {
    eval::runDriveEpisode(s, cv.get(), "cv", o);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("predictive-acc, predictive-lc, sumo"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace iaknn
