// Real NGSIM rows (the US-101 sample) as snapshots and windows.
#include "sim/ngsim_replay.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include <array>

#include "core/ngsim.h"
#include "predictor/predictor.h"

namespace iaknn::sim {
namespace {

const std::filesystem::path kSample = std::filesystem::path(IAKNN_TEST_DATA_DIR) / "ngsim" / "us101-0750am-sample.csv";

std::vector<ngsim::Row> sampleRows() { return ngsim::read(kSample); }

TEST(NgsimReplay, SnapshotsCoverFrames129To158InMetres) {
  const auto rows = sampleRows();
  ASSERT_EQ(rows.size(), 150u);
  const auto snaps = snapshotsFromNgsim(rows);
  ASSERT_EQ(snaps.size(), 30u);
  for (std::size_t i = 0; i < snaps.size(); ++i) {
    EXPECT_EQ(snaps[i].step, 129 + static_cast<std::int64_t>(i));
    EXPECT_NEAR(snaps[i].time_s, 0.1 * (129 + static_cast<double>(i)), 1e-9);
    EXPECT_EQ(snaps[i].vehicles.size(), 5u) << "frame " << snaps[i].step;  // 5 rows in every frame
    for (std::size_t k = 1; k < snaps[i].vehicles.size(); ++k) {
      EXPECT_LT(snaps[i].vehicles[k - 1].id, snaps[i].vehicles[k].id);
    }
  }
  // Vehicle 8, frame 129 (first data row): Local_X 39.973, Local_Y 441.395,
  // v_length 15.5, v_Width 5.4, v_Vel 35.38, v_Acc -4.61, lane 4, class 2.
  const VehicleState* v8 = nullptr;
  for (const auto& v : snaps[0].vehicles) {
    if (v.id == 8) v8 = &v;
  }
  ASSERT_NE(v8, nullptr);
  EXPECT_NEAR(v8->x_m, 441.395 * 0.3048, 1e-9);
  EXPECT_NEAR(v8->y_m, -39.973 * 0.3048, 1e-9);
  EXPECT_NEAR(v8->length_m, 15.5 * 0.3048, 1e-9);
  EXPECT_NEAR(v8->width_m, 5.4 * 0.3048, 1e-9);
  EXPECT_NEAR(v8->speed_mps, 35.38 * 0.3048, 1e-9);
  EXPECT_NEAR(v8->accel_mps2, -4.61 * 0.3048, 1e-9);
  EXPECT_EQ(v8->ngsim_lane, 4);
  EXPECT_EQ(v8->vclass, VehicleClass::kCar);
  EXPECT_EQ(v8->sumo_id, "8");
  EXPECT_TRUE(v8->in_study_area);

  // Everyone drives straight down the road: headings from successive
  // positions are small, and positive x progress every frame.
  std::map<std::int64_t, double> last_x;
  for (const auto& s : snaps) {
    for (const auto& v : s.vehicles) {
      EXPECT_LT(std::abs(v.heading_rad), 0.1) << "vehicle " << v.id << " frame " << s.step;
      const auto it = last_x.find(v.id);
      if (it != last_x.end()) {
        EXPECT_GT(v.x_m, it->second) << "vehicle " << v.id << " frame " << s.step;
      }
      last_x[v.id] = v.x_m;
    }
  }
  // Vehicle 8's heading at frame 130 from its displacement.
  const ngsim::Row *r129 = nullptr, *r130 = nullptr;
  for (const auto& r : rows) {
    if (r.vehicle_id == 8 && r.frame_id == 129) r129 = &r;
    if (r.vehicle_id == 8 && r.frame_id == 130) r130 = &r;
  }
  ASSERT_TRUE(r129 && r130);
  const double expect = std::atan2(-(r130->local_x_ft - r129->local_x_ft), r130->local_y_ft - r129->local_y_ft);
  for (const auto& v : snaps[1].vehicles) {
    if (v.id == 8) {
      EXPECT_NEAR(v.heading_rad, expect, 1e-9);
    }
  }
}

TEST(NgsimReplay, WindowsAreCentredOnTheirHost) {
  const auto rows = sampleRows();
  WindowSpec spec;
  spec.history_frames = 20;
  spec.horizon_frames = 50;
  const auto windows = windowsFromNgsim(rows, spec, 1, "us101-sample");
  // Hosts need 20 consecutive frames: vehicles 8, 20, 21, 25 are in all 30
  // frames (windows ending at 148..158); 18 and 31 have gaps.
  ASSERT_EQ(windows.size(), 44u);
  const std::set<std::int64_t> sample_ids = {8, 18, 20, 21, 25, 31};
  std::map<std::int64_t, int> per_host;
  for (const auto& w : windows) {
    SCOPED_TRACE("host " + std::to_string(w.host_id) + " frame " + std::to_string(w.frame));
    EXPECT_TRUE(sample_ids.count(w.host_id));
    ++per_host[w.host_id];
    EXPECT_EQ(w.scenario, "us101-sample");
    EXPECT_EQ(w.sensor_profile, "ngsim");
    EXPECT_GE(w.frame, 148);
    EXPECT_LE(w.frame, 158);
    EXPECT_EQ(w.agent_ids[0], w.host_id);
    // The origin is the host's centre at the last history frame.
    EXPECT_EQ(w.input(19, 0, kPx), 0.0f);
    EXPECT_EQ(w.input(19, 0, kPy), 0.0f);
    // Neighbours are other sample vehicles, once each.
    std::set<std::int64_t> ids;
    for (int n = 0; n < w.agents; ++n) {
      if (w.agent_ids[n] < 0) continue;
      EXPECT_TRUE(sample_ids.count(w.agent_ids[n]));
      EXPECT_TRUE(ids.insert(w.agent_ids[n]).second);
    }
    // The host's future is known up to frame 158, masked after.
    for (int k = 0; k < spec.horizon_frames; ++k) {
      EXPECT_EQ(w.target_mask[k * w.agents], w.frame + 1 + k <= 158 ? 1 : 0) << "k " << k;
    }
  }
  EXPECT_EQ(per_host, (std::map<std::int64_t, int>{{8, 11}, {20, 11}, {21, 11}, {25, 11}}));

  // The host's target one frame ahead is its centre displacement in scene
  // coordinates: forward = ΔLocal_Y, right = ΔLocal_X, with the centre half
  // a length behind the front bumper along the heading.
  const auto snaps = snapshotsFromNgsim(rows);
  auto centre = [&](std::int64_t frame) {
    for (const auto& v : snaps[frame - 129].vehicles) {
      if (v.id == 8) {
        const double half = 0.5 * 15.5 * 0.3048;  // vehicle 8 is 15.5 ft long
        return std::make_pair(v.x_m - half * std::cos(v.heading_rad), v.y_m - half * std::sin(v.heading_rad));
      }
    }
    ADD_FAILURE() << "vehicle 8 missing in frame " << frame;
    return std::make_pair(0.0, 0.0);
  };
  int checked = 0;
  for (const auto& w : windows) {
    if (w.host_id != 8 || w.frame != 148) continue;
    const auto c148 = centre(148), c149 = centre(149);
    // The origin is the observed centre: the heading there is the sensor's,
    // from the displacement over 4 frames (144 -> 148).
    const VehicleState *v148 = nullptr, *v144 = nullptr;
    for (const auto& v : snaps[148 - 129].vehicles) v148 = v.id == 8 ? &v : v148;
    for (const auto& v : snaps[144 - 129].vehicles) v144 = v.id == 8 ? &v : v144;
    ASSERT_TRUE(v148 && v144);
    const double th = std::atan2(v148->y_m - v144->y_m, v148->x_m - v144->x_m), half = 0.5 * 15.5 * 0.3048;
    const double ox = v148->x_m - half * std::cos(th), oy = v148->y_m - half * std::sin(th);
    EXPECT_NEAR(w.origin_x_m, ox, 1e-9);
    EXPECT_NEAR(w.origin_y_m, oy, 1e-9);
    EXPECT_NEAR(w.origin_y_m, c148.second, 5e-3);  // headings differ by milliradians
    EXPECT_NEAR(w.target(0, 0, 1), c149.first - ox, 1e-4);
    EXPECT_NEAR(w.target(0, 0, 0), -(c149.second - oy), 1e-4);
    // About a frame's travel at v_Vel (35 ft/s): 1 m.
    EXPECT_NEAR(w.target(0, 0, 1), 1.0, 0.3);
    ++checked;
  }
  EXPECT_EQ(checked, 1);
}

TEST(NgsimReplay, CadenceThinsTheWindowsAndNoRowsGiveNothing) {
  EXPECT_TRUE(snapshotsFromNgsim({}).empty());
  EXPECT_TRUE(windowsFromNgsim({}, WindowSpec{}, 1, "x").empty());
  WindowSpec spec;
  const auto windows = windowsFromNgsim(sampleRows(), spec, 5, "s");
  // Frames 150 and 155 only, four hosts each.
  ASSERT_EQ(windows.size(), 8u);
  for (const auto& w : windows) EXPECT_EQ(w.frame % 5, 0);
}

}  // namespace
}  // namespace iaknn::sim

namespace iaknn::sim {
namespace {

const std::filesystem::path kSlice =
    std::filesystem::path(IAKNN_TEST_DATA_DIR) / "ngsim" / "us101-0750am-frames1200-1799.csv";

TEST(NgsimReplay, FullHorizonWindowsNeedSeventyConsecutiveHostFramesAndCvMatchesAHandComputation) {
  const auto rows = ngsim::read(kSlice);
  const WindowSpec spec;  // 20 history + 50 horizon frames
  const auto windows = windowsFromNgsim(rows, spec, 10, "slice", true);
  // Expected by hand: every (host, frame) with frame % 10 == 0 whose host
  // has all 70 frames frame-19 ... frame+50 in the file.
  std::map<std::int64_t, std::set<std::int64_t>> frames;
  std::map<std::pair<std::int64_t, std::int64_t>, const ngsim::Row*> at;
  for (const auto& r : rows) {
    frames[r.vehicle_id].insert(r.frame_id);
    at[{r.vehicle_id, r.frame_id}] = &r;
  }
  std::set<std::pair<std::int64_t, std::int64_t>> expected;
  for (const auto& [id, fs] : frames) {
    for (std::int64_t f : fs) {
      if (f % 10 != 0) continue;
      bool full = true;
      for (std::int64_t g = f - 19; full && g <= f + 50; ++g) full = fs.count(g) > 0;
      if (full) expected.insert({id, f});
    }
  }
  ASSERT_GT(expected.size(), 300u);
  std::set<std::pair<std::int64_t, std::int64_t>> got;
  for (const auto& w : windows) {
    got.insert({w.host_id, w.frame});
    for (int k = 0; k < spec.horizon_frames; ++k) ASSERT_EQ(w.target_mask[k * spec.agents], 1);
    for (int h = 0; h < spec.history_frames; ++h) ASSERT_EQ(w.input_mask[h * spec.agents], 1);
    // Absent neighbours are masked, never filled.
    for (int n = 0; n < spec.agents; ++n) {
      if (w.agent_ids[n] < 0) {
        for (int h = 0; h < spec.history_frames; ++h) ASSERT_EQ(w.input_mask[h * spec.agents + n], 0);
      }
    }
  }
  EXPECT_EQ(got, expected);

  // CV on the first window, by hand from the raw rows: as the online sensor
  // sees it, speed and heading from the host's displacement over the last 4
  // frames; its centre (front minus half its length along that heading)
  // carried at that speed for 5 s, against its recorded centre 50 frames
  // on (whose heading is its last 1-frame step, as the truth path takes it).
  const SceneWindow& w = windows.front();
  const auto xy = [&](std::int64_t f) {
    const ngsim::Row& r = *at.at({w.host_id, f});
    return std::array<double, 3>{0.3048 * r.local_y_ft, -0.3048 * r.local_x_ft, 0.3048 * r.length_ft};
  };
  const auto centre = [&](std::int64_t f, int back) {
    const auto p = xy(f), q = xy(f - back);
    const double th = std::atan2(p[1] - q[1], p[0] - q[0]);
    return std::array<double, 4>{p[0] - 0.5 * p[2] * std::cos(th), p[1] - 0.5 * p[2] * std::sin(th), th,
                                 std::hypot(p[0] - q[0], p[1] - q[1]) / (0.1 * back)};
  };
  const auto now = centre(w.frame, 4), later = centre(w.frame + 50, 1);
  const double px = now[0] + 5.0 * now[3] * std::cos(now[2]), py = now[1] + 5.0 * now[3] * std::sin(now[2]);
  const double hand_error = std::hypot(px - later[0], py - later[1]);
  // The window's speed is the 4-frame difference, not the file's v_Vel.
  EXPECT_NEAR(std::hypot(w.input(spec.history_frames - 1, 0, kVx), w.input(spec.history_frames - 1, 0, kVy)),
              now[3], 1e-4);
  auto cv = predictor::makePredictor("cv");
  const auto pred = cv->predict({&w});
  const int L = spec.horizon_frames - 1;
  const double model_error = std::hypot(pred.meanAt(0, L, 0, 0) - w.target(L, 0, 0),
                                        pred.meanAt(0, L, 0, 1) - w.target(L, 0, 1));
  EXPECT_GT(hand_error, 0.01);
  EXPECT_NEAR(model_error, hand_error, 2e-3);  // scene coordinates are float
}

}  // namespace
}  // namespace iaknn::sim
