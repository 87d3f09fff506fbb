// WindowBuilder on hand-built snapshots: neighbour selection, eligibility,
// and every feature against numbers worked out by hand.
#include "sim/window_builder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

namespace iaknn::sim {
namespace {

// A vehicle by its front-bumper position (network frame: x forward, y left).
VehicleState veh(std::int64_t id, double x, double y, double speed = 20.0, double heading = 0.0,
                 double length = 4.0, double width = 2.0) {
  VehicleState v;
  v.id = id;
  v.sumo_id = "v" + std::to_string(id);
  v.x_m = x;
  v.y_m = y;
  v.speed_mps = speed;
  v.heading_rad = heading;
  v.length_m = length;
  v.width_m = width;
  v.in_study_area = true;
  return v;
}

WorldSnapshot snap(std::int64_t step, std::vector<VehicleState> vs) {
  WorldSnapshot s;
  s.step = step;
  s.time_s = 0.1 * static_cast<double>(step);
  std::sort(vs.begin(), vs.end(), [](const VehicleState& a, const VehicleState& b) { return a.id < b.id; });
  s.vehicles = std::move(vs);
  return s;
}

WindowSpec smallSpec(int history = 3, int horizon = 2, int agents = 6) {
  WindowSpec s;
  s.history_frames = history;
  s.horizon_frames = horizon;
  s.agents = agents;
  return s;
}

// Pushes the same static scene `frames` times (steps 0..frames-1), truth = observed.
WindowBuilder staticScene(const std::vector<VehicleState>& vs, int frames = 3, WindowSpec spec = smallSpec()) {
  WindowBuilder b(spec);
  for (int k = 0; k < frames; ++k) {
    const WorldSnapshot s = snap(k, vs);
    b.push(s, s);
  }
  return b;
}

std::vector<std::int64_t> idsOf(const SceneWindow& w) { return w.agent_ids; }

void centre() {
  const auto [x, y] = centreOf(veh(1, 10.0, 2.0, 0.0, std::atan2(3.0, 4.0), 10.0));
  EXPECT_NEAR(x, 10.0 - 5.0 * 0.8, 1e-12);
  EXPECT_NEAR(y, 2.0 - 5.0 * 0.6, 1e-12);
}

TEST(WindowBuilder, FewerThanFiveNeighboursArePadded) {
  const auto b = staticScene({veh(1, 100, 0), veh(2, 120, 0), veh(3, 90, 3.7)});
  const auto w = b.build(1, 2);
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(w->agent_ids, (std::vector<std::int64_t>{1, 3, 2, -1, -1, -1}));
  EXPECT_EQ(w->agent_mask, (std::vector<std::uint8_t>{1, 1, 1, 0, 0, 0}));
  ASSERT_EQ(w->features, 8 + 2 * 5);
  for (int h = 0; h < 3; ++h) {
    for (int n = 0; n < 6; ++n) {
      EXPECT_EQ(w->input_mask[h * 6 + n], n < 3 ? 1 : 0) << h << "," << n;
      if (n >= 3) {
        for (int f = 0; f < w->features; ++f) EXPECT_EQ(w->input(h, n, f), 0.0f);
      }
    }
  }
  // The host's distance/repulsion slots for the padding are 0 too.
  for (int slot = 2; slot < 5; ++slot) {
    EXPECT_EQ(w->input(2, 0, kFirstDistance + slot), 0.0f);
    EXPECT_EQ(w->input(2, 0, kFirstDistance + 5 + slot), 0.0f);
  }
}

// Coverage: a neighbour whose draw is at or above the host's level is left
// out, and the next closest covered vehicle takes its slot; the host is in
// its own window whatever its draw.
TEST(WindowBuilder, CoverageLeavesOutUncoveredNeighboursButNeverTheHost) {
  auto covered = [](VehicleState v, double draw, double level) {
    v.coverage_draw = draw;
    v.coverage_level = level;
    return v;
  };
  const auto b = staticScene({
      covered(veh(1, 100, 0), 0.9, 0.5),   // host, itself uncovered for others
      covered(veh(2, 110, 0), 0.7, 0.5),   // closest ahead, uncovered
      covered(veh(3, 130, 0), 0.2, 0.5),   // covered
      covered(veh(4, 95, 3.7), 0.49, 0.5), // covered, just
      covered(veh(5, 90, -3.7), 0.5, 0.5), // draw == level: uncovered
  });
  const auto w = b.build(1, 2);
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(w->agent_ids, (std::vector<std::int64_t>{1, 4, 3, -1, -1, -1}));
  // Host 3 (level 0.5) does not see host 1 (draw 0.9) either.
  const auto w3 = b.build(3, 2);
  ASSERT_TRUE(w3.has_value());
  EXPECT_EQ(std::count(w3->agent_ids.begin(), w3->agent_ids.end(), 1), 0);
  // A host with level 1 sees everyone.
  const auto all = staticScene({covered(veh(1, 100, 0), 0.9, 1.0), covered(veh(2, 110, 0), 0.7, 0.5),
                                covered(veh(5, 90, -3.7), 0.99, 0.5)});
  EXPECT_EQ(all.build(1, 2)->agent_ids, (std::vector<std::int64_t>{1, 2, 5, -1, -1, -1}));
}

void limits() {
  // Same length everywhere, heading 0: centre offsets = bumper offsets.
  const auto b = staticScene({
      veh(1, 200, 0),
      veh(2, 210, -7.4),    // two lanes right: excluded
      veh(3, 210, 7.4),     // two lanes left: excluded
      veh(4, 220, -5.5),    // 5.5 m right: inside 5.55
      veh(5, 301, 0),       // 101 m ahead: excluded
      veh(6, 99, 0),        // 101 m behind: excluded
      veh(7, 299.5, 0),     // 99.5 m ahead: inside
      veh(8, 100.5, 5.5),   // 99.5 m behind, 5.5 m left: inside
      veh(9, 205, 5.6),     // 5.6 m left: excluded
  });
  const auto w = b.build(1, 2);
  ASSERT_TRUE(w.has_value());
  // Left (8) first, then own lane (7), then right (4: 5.5/3.7 rounds to 1).
  EXPECT_EQ(idsOf(*w), (std::vector<std::int64_t>{1, 8, 7, 4, -1, -1}));
}

void ordering() {
  const auto b = staticScene({
      veh(10, 500, 0),      // host
      veh(11, 520, 3.7),    // left, +20
      veh(12, 490, 3.7),    // left, -10
      veh(13, 530, 0),      // same, +30
      veh(14, 485, 0),      // same, -15
      veh(15, 505, -3.7),   // right, +5
  });
  const auto w = b.build(10, 2);
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(idsOf(*w), (std::vector<std::int64_t>{10, 12, 11, 14, 13, 15}));
}

void closestFive() {
  const auto b = staticScene({
      veh(1, 500, 0),       // host
      veh(2, 510, -1.8),    // 1.8 m right: 0.49 lanes -> own lane
      veh(3, 450, -1.9),    // 1.9 m right: 0.51 lanes -> right lane, |dlong| 50
      veh(4, 520, 1.9),     // left, +20
      veh(5, 470, 0),       // own, -30
      veh(6, 540, 0),       // own, +40
      veh(7, 550, 3.7),     // left, |dlong| 50: ties with 3, id 3 wins
      veh(8, 560, 0),       // own, +60: sixth closest, dropped
  });
  const auto w = b.build(1, 2);
  ASSERT_TRUE(w.has_value());
  // Kept: 2(10) 4(20) 5(30) 6(40) 3(50, id 3 < 7). Left: 4; own: 5(-30) 2(+10) 6(+40); right: 3.
  EXPECT_EQ(idsOf(*w), (std::vector<std::int64_t>{1, 4, 5, 2, 6, 3}));
}

void auxiliaryLane() {
  // Host on the auxiliary lane 6 (y = -20.35), a neighbour on lane 5 and
  // one on the on-ramp lane 7 beside it, and one on lane 4 (two lanes away).
  auto host = veh(1, 300, -20.35);
  host.ngsim_lane = 6;
  auto l5 = veh(2, 310, -16.65);
  l5.ngsim_lane = 5;
  auto ramp = veh(3, 295, -24.05);
  ramp.ngsim_lane = 0;  // unmapped on-ramp lane
  ramp.lane_id = "onramp_0";
  auto l4 = veh(4, 302, -12.95);
  l4.ngsim_lane = 4;
  const auto b = staticScene({host, l5, ramp, l4});
  const auto w = b.build(1, 2);
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(idsOf(*w), (std::vector<std::int64_t>{1, 2, 3, -1, -1, -1}));
  // Scene x of the ramp vehicle: 3.7 m right; of lane 5: 3.7 m left.
  EXPECT_NEAR(w->input(2, 1, kPx), -3.7, 1e-5);
  EXPECT_NEAR(w->input(2, 2, kPx), 3.7, 1e-5);
}

void laneChangers() {
  // Vehicle 2 moves in from two lanes right (-7.4) to one lane right (-3.7);
  // vehicle 3 moves out from one lane left (3.7) to two lanes left (7.4).
  WindowBuilder b(smallSpec());
  const double y2[] = {-7.4, -5.6, -3.7}, y3[] = {3.7, 5.5, 7.4};
  for (int k = 0; k < 3; ++k) {
    const auto s = snap(k, {veh(1, 100 + 2 * k, 0), veh(2, 110 + 2 * k, y2[k]), veh(3, 90 + 2 * k, y3[k])});
    b.push(s, s);
  }
  const auto w = b.build(1, 2);
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(idsOf(*w), (std::vector<std::int64_t>{1, 2, -1, -1, -1, -1}));
  // The lane changer is in every history frame, at its true lateral offset.
  for (int h = 0; h < 3; ++h) {
    EXPECT_EQ(w->input_mask[h * 6 + 1], 1);
    EXPECT_NEAR(w->input(h, 1, kPx), -y2[h], 1e-5);
  }
}

TEST(WindowBuilder, EligibilityNeedsEveryHistoryFrameInTheStudyArea) {
  const int H = 3;
  auto run = [&](int drop_step, int outside_step) {
    WindowBuilder b(smallSpec(H));
    for (int k = 0; k < 5; ++k) {
      auto host = veh(1, 100 + 2 * k, 0);
      host.in_study_area = k != outside_step;
      const auto truth = snap(k, {host, veh(2, 120 + 2 * k, 0)});
      auto obs = truth;
      if (k == drop_step) obs.vehicles.erase(obs.vehicles.begin());
      b.push(truth, obs);
    }
    const auto hosts = b.eligibleHosts(4);
    return std::find(hosts.begin(), hosts.end(), 1) != hosts.end();
  };
  EXPECT_TRUE(run(-1, -1));
  EXPECT_TRUE(run(1, -1));   // step 1 is before the history 2..4
  EXPECT_FALSE(run(2, -1));  // first history frame missing
  EXPECT_FALSE(run(3, -1));  // mid-window
  EXPECT_FALSE(run(4, -1));  // last frame
  EXPECT_TRUE(run(-1, 1));
  EXPECT_FALSE(run(-1, 2));  // left the study area in the history
  EXPECT_FALSE(run(-1, 4));

  // Too few frames buffered.
  WindowBuilder b(smallSpec(H));
  for (int k = 0; k < 2; ++k) {
    const auto s = snap(k, {veh(1, 100, 0)});
    b.push(s, s);
  }
  EXPECT_TRUE(b.eligibleHosts(1).empty());
  EXPECT_TRUE(b.eligibleHosts(7).empty());  // a step not buffered
  const auto s = snap(2, {veh(1, 100, 0)});
  b.push(s, s);
  EXPECT_EQ(b.eligibleHosts(2), (std::vector<std::int64_t>{1}));
}

void buffer() {
  WindowBuilder b(smallSpec(3, 2));
  EXPECT_EQ(b.latestStep(), -1);
  for (int k = 0; k < 10; ++k) {
    const auto s = snap(k, {veh(1, 100, 0)});
    b.push(s, s);
  }
  EXPECT_EQ(b.frames(), 6u);
  EXPECT_EQ(b.latestStep(), 9);
  EXPECT_FALSE(b.build(1, 3).has_value());  // dropped
  EXPECT_TRUE(b.build(1, 9).has_value());
}

// A three-agent scene over two history frames (steps 0, 1) and two future
// frames (2, 3), with observations that differ from the truth.
class TinyScene : public ::testing::Test {
 protected:
  static constexpr double kH2 = 0.1;  // heading of vehicle 2
  WindowSpec spec = smallSpec(2, 2, 3);

  // Observed, step 1: host 1 front (102, 0), len 4, wid 2, v 20.1, a 1.0.
  //   centre (100, 0) = origin.
  // Vehicle 2 front (110, 3.7), heading 0.1, len 5, wid 1.8, v 15, a -2.
  // Vehicle 3 front (90, -3.7), heading 0, len 4.4, wid 1.9, v 25, a 0.
  std::vector<WorldSnapshot> observed() const {
    auto h0 = veh(1, 100, 0, 20.0, 0, 4, 2);
    h0.accel_mps2 = 1.0;
    auto h1 = veh(1, 102, 0, 20.1, 0, 4, 2);
    h1.accel_mps2 = 1.0;
    auto a0 = veh(2, 108.5, 3.55, 15, kH2, 5, 1.8);
    a0.accel_mps2 = -2.0;
    auto a1 = veh(2, 110, 3.7, 15, kH2, 5, 1.8);
    a1.accel_mps2 = -2.0;
    auto c1 = veh(3, 90, -3.7, 25, 0, 4.4, 1.9);
    // Vehicle 3 is missed at step 0.
    return {snap(0, {h0, a0}), snap(1, {h1, a1, c1})};
  }
  // Truth: the observed positions shifted 0.5 m forward (a sensor bias), and
  // the future: host at 104/106, vehicle 2 at 111.5 (then gone), 3 at 92.5/95.
  std::vector<WorldSnapshot> truth() const {
    std::vector<WorldSnapshot> t = observed();
    t[0].vehicles.push_back(veh(3, 87.5, -3.7, 25, 0, 4.4, 1.9));
    t[0] = snap(0, t[0].vehicles);
    for (auto& s : t) {
      for (auto& v : s.vehicles) v.x_m += 0.5;
    }
    t.push_back(snap(2, {veh(1, 104, 0, 20, 0, 4, 2), veh(2, 111.5, 3.8, 15, kH2, 5, 1.8),
                         veh(3, 92.5, -3.7, 25, 0, 4.4, 1.9)}));
    t.push_back(snap(3, {veh(1, 106, 0.2, 20, 0, 4, 2), veh(3, 95, -3.7, 25, 0, 4.4, 1.9)}));
    return t;
  }
  WindowBuilder pushed(int frames) const {
    WindowBuilder b(spec);
    const auto t = truth();
    const auto o = observed();
    for (int k = 0; k < frames; ++k) b.push(t[k], k < 2 ? o[k] : t[k]);
    return b;
  }
};

TEST_F(TinyScene, FeaturesMatchHandComputedValuesAndRepulsionIsClamped) {
  const auto b = pushed(4);
  const auto w = b.build(1, 1);
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(w->frame, 1);
  EXPECT_DOUBLE_EQ(w->time_s, 0.1);
  EXPECT_EQ(w->host_id, 1);
  EXPECT_DOUBLE_EQ(w->origin_x_m, 100.0);
  EXPECT_DOUBLE_EQ(w->origin_y_m, 0.0);
  ASSERT_EQ(w->features, 12);  // px py vx vy ax ay w l d1 d2 e1 e2
  // Vehicle 2 (scene x -3.45: left) before vehicle 3 (right).
  EXPECT_EQ(w->agent_ids, (std::vector<std::int64_t>{1, 2, 3}));
  EXPECT_EQ(w->agent_mask, (std::vector<std::uint8_t>{1, 1, 1}));

  const double c = std::cos(kH2), s = std::sin(kH2);
  struct Expect {
    double px, py, vx, vy, ax, ay, w, l;
  };
  // Last frame (h = 1).
  const Expect e1[3] = {
      {0.0, 0.0, 0.0, 20.1, 0.0, 1.0, 2.0, 4.0},
      {-(3.7 - 2.5 * s), 110 - 2.5 * c - 100, -15 * s, 15 * c, 2 * s, -2 * c, 1.8, 5.0},
      {3.7, 90 - 2.2 - 100, 0.0, 25.0, 0.0, 0.0, 1.9, 4.4},
  };
  // First frame (h = 0): host centre (98, 0), vehicle 2 front (108.5, 3.55).
  const Expect e0[2] = {
      {0.0, -2.0, 0.0, 20.0, 0.0, 1.0, 2.0, 4.0},
      {-(3.55 - 2.5 * s), 108.5 - 2.5 * c - 100, -15 * s, 15 * c, 2 * s, -2 * c, 1.8, 5.0},
  };
  auto check = [&](int h, int n, const Expect& e) {
    SCOPED_TRACE("h " + std::to_string(h) + " agent " + std::to_string(n));
    EXPECT_EQ(w->input_mask[h * 3 + n], 1);
    EXPECT_NEAR(w->input(h, n, kPx), e.px, 1e-5);
    EXPECT_NEAR(w->input(h, n, kPy), e.py, 1e-5);
    EXPECT_NEAR(w->input(h, n, kVx), e.vx, 1e-5);
    EXPECT_NEAR(w->input(h, n, kVy), e.vy, 1e-5);
    EXPECT_NEAR(w->input(h, n, kAx), e.ax, 1e-5);
    EXPECT_NEAR(w->input(h, n, kAy), e.ay, 1e-5);
    EXPECT_NEAR(w->input(h, n, kWidth), e.w, 1e-6);
    EXPECT_NEAR(w->input(h, n, kLength), e.l, 1e-6);
  };
  for (int n = 0; n < 3; ++n) check(1, n, e1[n]);
  for (int n = 0; n < 2; ++n) check(0, n, e0[n]);

  // Distances and repulsion, last frame. Speeds: 20.1, 15, 25.
  const double sp[3] = {20.1, 15.0, 25.0};
  auto dist = [&](const Expect& a, const Expect& b) { return std::hypot(a.px - b.px, a.py - b.py); };
  auto rep = [&](double d, double vi, double vj) { return std::exp(std::min((vi + vj) * 0.1 - d, 10.0)); };
  const double d01 = dist(e1[0], e1[1]), d02 = dist(e1[0], e1[2]), d12 = dist(e1[1], e1[2]);
  // By hand: d01 = |(-3.4504, 7.5125)| = 8.2670, d02 = |(3.7, -12.2)| = 12.7487.
  EXPECT_NEAR(d01, 8.26698, 1e-4);
  EXPECT_NEAR(d02, 12.74872, 1e-4);
  const double d[3][2] = {{d01, d02}, {d01, d12}, {d02, d12}};
  const int other[3][2] = {{1, 2}, {0, 2}, {0, 1}};
  for (int i = 0; i < 3; ++i) {
    for (int slot = 0; slot < 2; ++slot) {
      SCOPED_TRACE("agent " + std::to_string(i) + " slot " + std::to_string(slot));
      const double e = rep(d[i][slot], sp[i], sp[other[i][slot]]);
      EXPECT_NEAR(w->input(1, i, kFirstDistance + slot), d[i][slot], 1e-4);
      EXPECT_NEAR(w->input(1, i, kFirstDistance + 2 + slot), e, 1e-4 * e);
    }
  }
  // e(host, 2) = exp(3.51 - 8.26698).
  EXPECT_NEAR(w->input(1, 0, kFirstDistance + 2), std::exp(3.51 - 8.26698), 1e-6);

  // First frame: vehicle 3 missed -> its row is masked and zero, and the
  // slots pointing at it are zero.
  EXPECT_EQ(w->input_mask[0 * 3 + 2], 0);
  for (int f = 0; f < 12; ++f) EXPECT_EQ(w->input(0, 2, f), 0.0f);
  EXPECT_EQ(w->input(0, 0, kFirstDistance + 1), 0.0f);  // host -> 3
  EXPECT_EQ(w->input(0, 0, kFirstDistance + 3), 0.0f);
  EXPECT_EQ(w->input(0, 1, kFirstDistance + 1), 0.0f);  // 2 -> 3
  const double d01_0 = dist(e0[0], e0[1]);
  EXPECT_NEAR(w->input(0, 0, kFirstDistance + 0), d01_0, 1e-4);
  EXPECT_NEAR(w->input(0, 1, kFirstDistance + 0), d01_0, 1e-4);
  EXPECT_NEAR(w->input(0, 0, kFirstDistance + 2), rep(d01_0, 20.0, 15.0), 1e-6);

  // Repulsion clamp: with dt 1 s, (20.1 + 15) * 1 - 8.27 = 26.8 > 10.
  spec.dt_s = 1.0;
  const auto wc = pushed(2).build(1, 1);
  ASSERT_TRUE(wc.has_value());
  EXPECT_FLOAT_EQ(wc->input(1, 0, kFirstDistance + 2), static_cast<float>(std::exp(10.0)));
  // host-3: (20.1 + 25) - 12.75 = 32.4 -> clamped too.
  EXPECT_FLOAT_EQ(wc->input(1, 0, kFirstDistance + 3), static_cast<float>(std::exp(10.0)));
}

TEST_F(TinyScene, HistoryTruthAndTargetsComeFromTheTruthInTheObservedOriginsFrame) {
  {
    const auto b = pushed(4);
    EXPECT_FALSE(b.build(99, 1).has_value());  // unknown host
    EXPECT_FALSE(b.build(1, 17).has_value());  // step not buffered
    EXPECT_FALSE(b.build(2, 3).has_value());   // vehicle 2 is not in step 3's observation
  }
  const auto b = pushed(4);
  const auto w = b.build(1, 1);
  ASSERT_TRUE(w.has_value());
  // Truth is 0.5 m ahead of the observation; the origin is the observed host centre (100, 0).
  auto ht = [&](int h, int n, int a) { return w->history_truth[(h * 3 + n) * 2 + a]; };
  EXPECT_NEAR(ht(1, 0, 0), 0.0, 1e-6);
  EXPECT_NEAR(ht(1, 0, 1), 0.5, 1e-6);
  EXPECT_NEAR(ht(0, 0, 1), -1.5, 1e-6);
  // Vehicle 3 was missed at step 0 but is in the truth there.
  EXPECT_NEAR(ht(0, 2, 0), 3.7, 1e-5);
  EXPECT_NEAR(ht(0, 2, 1), 88.0 - 2.2 - 100, 1e-5);

  // Targets: step 2 = k 0, step 3 = k 1.
  EXPECT_NEAR(w->target(0, 0, 0), 0.0, 1e-6);
  EXPECT_NEAR(w->target(0, 0, 1), 2.0, 1e-6);   // centre 102
  EXPECT_NEAR(w->target(1, 0, 0), -0.2, 1e-6);  // moved 0.2 m left
  EXPECT_NEAR(w->target(1, 0, 1), 4.0, 1e-6);
  EXPECT_NEAR(w->target(0, 1, 0), -(3.8 - 2.5 * std::sin(kH2)), 1e-5);
  EXPECT_NEAR(w->target(0, 1, 1), 111.5 - 2.5 * std::cos(kH2) - 100, 1e-5);
  EXPECT_NEAR(w->target(0, 2, 1), 92.5 - 2.2 - 100, 1e-5);
  EXPECT_NEAR(w->target(1, 2, 1), 95 - 2.2 - 100, 1e-5);
  // Vehicle 2 vanished at step 3.
  EXPECT_EQ(w->target_mask, (std::vector<std::uint8_t>{1, 1, 1, 1, 0, 1}));
  EXPECT_EQ(w->target(1, 1, 0), 0.0f);
  EXPECT_EQ(w->target(1, 1, 1), 0.0f);

  const auto p = b.truthInScene(*w, 3, 3);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(p->second, 95 - 2.2 - 100, 1e-5);
  EXPECT_FALSE(b.truthInScene(*w, 2, 3).has_value());
  EXPECT_FALSE(b.truthInScene(*w, 1, 4).has_value());
}

TEST_F(TinyScene, ObservedTargetsAreWhatTheSensorReportsAndTheTruthWhereItReportsNothing) {
  // The sensor reports the future 0.5 m behind and 0.25 m left of the
  // truth (network frame), and misses vehicle 3 at step 3.
  const auto t = truth();
  const auto o = observed();
  auto seen = [&](int k, bool drop3) {
    std::vector<VehicleState> vs;
    for (VehicleState v : t[k].vehicles) {
      if (drop3 && v.id == 3) continue;
      v.x_m -= 0.5;
      v.y_m += 0.25;
      vs.push_back(v);
    }
    return snap(k, vs);
  };
  WindowBuilder b(spec);
  b.push(t[0], o[0]);
  b.push(t[1], o[1]);
  b.push(t[2], seen(2, false));
  b.push(t[3], seen(3, true));
  const auto w = b.build(1, 1);
  ASSERT_TRUE(w.has_value());
  ASSERT_EQ(w->targets_observed.size(), w->targets.size());
  auto obs = [&](int k, int n, int a) { return w->targets_observed[(k * 3 + n) * 2 + a]; };
  // Scene x is to the right of travel (network −y), scene y along it.
  for (int n = 0; n < 3; ++n) {
    EXPECT_NEAR(obs(0, n, 0), w->target(0, n, 0) - 0.25, 1e-5) << n;
    EXPECT_NEAR(obs(0, n, 1), w->target(0, n, 1) - 0.5, 1e-5) << n;
  }
  EXPECT_NEAR(obs(1, 0, 0), -0.2 - 0.25, 1e-5);
  EXPECT_NEAR(obs(1, 0, 1), 4.0 - 0.5, 1e-5);
  EXPECT_EQ(obs(1, 2, 0), w->target(1, 2, 0));  // missed: the truth
  EXPECT_EQ(obs(1, 2, 1), w->target(1, 2, 1));
  EXPECT_EQ(obs(1, 1, 0), 0.0f);  // vanished: masked in both
  EXPECT_EQ(obs(1, 1, 1), 0.0f);
  // With the truth as the observation, both are one and the same.
  const auto same = pushed(4).build(1, 1);
  ASSERT_TRUE(same.has_value());
  EXPECT_EQ(same->targets_observed, same->targets);
}

TEST_F(TinyScene, OnlineWindowHasNoTargetsYetButTheSameInputs) {
  const auto online = pushed(2).build(1, 1);
  const auto exported = pushed(4).build(1, 1);
  ASSERT_TRUE(online && exported);
  EXPECT_EQ(online->target_mask, std::vector<std::uint8_t>(6, 0));
  EXPECT_EQ(online->inputs, exported->inputs);
  EXPECT_EQ(online->input_mask, exported->input_mask);
  EXPECT_EQ(online->agent_ids, exported->agent_ids);
  EXPECT_EQ(online->history_truth, exported->history_truth);
}

#define IAKNN_PART(f)  \
  do {                 \
    SCOPED_TRACE(#f);  \
    f();               \
  } while (0)

// Grouped: each ctest process of this binary costs about a second to start.
TEST(WindowBuilder, CentreAndFrameBuffer) {
  IAKNN_PART(centre);
  IAKNN_PART(buffer);
}

TEST(WindowBuilder, NeighboursWithinLimitsOrderedByLaneThenOffset) {
  IAKNN_PART(limits);
  IAKNN_PART(ordering);
  IAKNN_PART(closestFive);
}

// mirrorLateral on a built window is the window the builder makes of the
// mirrored scene (every y and heading negated about the host's line):
// the neighbours re-ordered by lane from the other side, their distance
// and repulsion slots with them, lateral quantities negated, padding last.
TEST(WindowBuilder, AMirroredWindowIsTheWindowOfTheMirroredScene) {
  const auto scene = [](double sign) {
    WindowBuilder b(smallSpec(3, 2, 6));
    for (int k = 0; k < 5; ++k) {
      const double t = 0.1 * k;
      std::vector<VehicleState> vs = {
          veh(10, 500 + 20 * t, sign * 0.3 * t, 20, sign * 0.015, 4.5, 1.8),  // host, drifting
          veh(11, 520 + 22 * t, sign * 3.7, 22),                              // left, ahead
          veh(12, 490 + 18 * t, sign * (3.6 - 0.5 * t), 18, sign * -0.03),    // left, behind
          veh(13, 530 + 19 * t, sign * 0.1, 19, 0, 5.0),                      // own lane, ahead
          veh(15, 505 + 21 * t, sign * -3.8, 21, sign * 0.02, 12.0, 2.5),     // right, a truck
      };
      for (auto& v : vs) v.accel_mps2 = 0.1 * static_cast<double>(v.id - 12);
      const WorldSnapshot s = snap(k, vs);
      b.push(s, s);
    }
    return b;
  };
  const auto w = scene(1.0).build(10, 2), m = scene(-1.0).build(10, 2);
  ASSERT_TRUE(w.has_value() && m.has_value());
  ASSERT_EQ(idsOf(*w), (std::vector<std::int64_t>{10, 12, 11, 13, 15, -1}));
  ASSERT_EQ(idsOf(*m), (std::vector<std::int64_t>{10, 15, 13, 12, 11, -1}));
  SceneWindow r = *w;
  mirrorLateral(r);
  EXPECT_EQ(r.agent_ids, m->agent_ids);
  EXPECT_EQ(r.agent_mask, m->agent_mask);
  EXPECT_EQ(r.input_mask, m->input_mask);
  EXPECT_EQ(r.target_mask, m->target_mask);
  const auto near = [](const std::vector<float>& a, const std::vector<float>& b, const char* what) {
    ASSERT_EQ(a.size(), b.size()) << what;
    for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-4) << what << " " << i;
  };
  near(r.inputs, m->inputs, "inputs");
  near(r.history_truth, m->history_truth, "history_truth");
  near(r.targets, m->targets, "targets");
  near(r.targets_observed, m->targets_observed, "targets_observed");
  // Twice is the window itself.
  mirrorLateral(r);
  EXPECT_EQ(r.agent_ids, w->agent_ids);
  near(r.inputs, w->inputs, "inputs, mirrored twice");
}

TEST(WindowBuilder, ThePlanningRuleKeepsTheOwnLaneLeaderThatTheClosestFiveLeaveOut) {
  // A queue of six in the lane to the right (y = -3.7), within 15 m; the
  // host's own leader 60 m ahead, one more 40 m ahead on the left.
  std::vector<VehicleState> vs = {veh(1, 0.0, 0.0)};
  for (int k = 0; k < 6; ++k) vs.push_back(veh(10 + k, -15.0 + 6.0 * k, -3.7, 5.0));
  vs.push_back(veh(30, 60.0, 0.0));
  vs.push_back(veh(40, 40.0, 3.7));
  WindowBuilder nearest = staticScene(vs);
  const auto a = nearest.build(1, 2);
  ASSERT_TRUE(a);
  const auto& ids_a = a->agent_ids;
  EXPECT_EQ(std::count(ids_a.begin(), ids_a.end(), 30), 0);  // the closest five: all in the queue
  EXPECT_EQ(std::count(ids_a.begin(), ids_a.end(), 40), 0);
  WindowBuilder planning = staticScene(vs);
  planning.setNeighbours(WindowBuilder::Neighbours::kPlanning);
  const auto b = planning.build(1, 2);
  ASSERT_TRUE(b);
  const auto& ids = b->agent_ids;
  EXPECT_EQ(std::count(ids.begin(), ids.end(), 30), 1);  // own-lane leader
  EXPECT_EQ(std::count(ids.begin(), ids.end(), 40), 1);  // left leader
  // The right lane's leader and follower: the closest ahead (+3 m, id 13)
  // and behind (-3 m, id 12); the fifth slot is the closest of the rest.
  EXPECT_EQ(std::count(ids.begin(), ids.end(), 13), 1);
  EXPECT_EQ(std::count(ids.begin(), ids.end(), 12), 1);
  EXPECT_EQ(std::count_if(ids.begin() + 1, ids.end(), [](std::int64_t i) { return i >= 10 && i < 16; }), 3);
  // Slots keep their order: by lane offset (left first), then along the road.
  EXPECT_EQ(ids[1], 40);
}

TEST(WindowBuilder, NeighboursBySceneGeometryNotLaneIds) {
  IAKNN_PART(auxiliaryLane);
  IAKNN_PART(laneChangers);
}

}  // namespace
}  // namespace iaknn::sim
