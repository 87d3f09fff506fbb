#include "eval/renderer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "core/error.h"
#include "eval/frame_builder.h"
#include "sim/network.h"
#include "sim/scenario.h"
#include "sim/simulation.h"
#include "tests/common/sim_helpers.h"
#include "tests/common/temp_dir.h"

namespace iaknn::eval {
namespace {

using test::inputErrorOf;
using test::TempDir;
using ::testing::HasSubstr;
using Bgr = std::array<std::uint8_t, 3>;

constexpr double kLaneW = 3.7;

// n straight lanes of one edge from x0 to x1, left road edge on y = 0 (as in
// the real networks); SUMO index 0 is the rightmost. lane_y(k) is the centre
// of index k.
double laneY(int n, int k) { return -(n - k - 0.5) * kLaneW; }

sim::LaneGeometry straightRoad(int n, double x0, double x1, bool leftmost_hov = false) {
  sim::LaneGeometry g;
  for (int k = 0; k < n; ++k) {
    sim::LaneShape l;
    l.edge_id = "e";
    l.index = k;
    l.lane_id = "e_" + std::to_string(k);
    l.width_m = kLaneW;
    l.shape = {{x0, laneY(n, k)}, {x1, laneY(n, k)}};
    if (leftmost_hov && k == n - 1) l.allowed = {"hov", "emergency", "authority"};
    g.lanes.push_back(l);
  }
  return g;
}

// A network's real lanes, as SUMO builds them (one short libsumo start).
sim::LaneGeometry builtLanes(const std::string& network) {
  TempDir dir;
  test::SmallScenario sc;
  sc.network = network;
  sc.warmup_s = 0;
  sc.duration_s = 1;
  sim::SimulationOptions o;
  o.work_dir = dir.path();
  auto sim = sim::makeSimulation(o);
  sim->start(sim::loadScenario(sc.write(dir)));
  sim::LaneGeometry g = sim->laneGeometry();
  sim->close();
  return g;
}

const sim::LaneGeometry& us101() {
  static const sim::LaneGeometry geo = builtLanes("us101");
  return geo;
}

RenderVehicle vehicle(std::int64_t id, double x, double y, VehicleClass c = VehicleClass::kCar,
                      bool hov = false) {
  RenderVehicle v;
  v.id = id;
  v.cx_m = x;
  v.cy_m = y;
  v.vclass = c;
  v.hov = hov;
  v.length_m = c == VehicleClass::kTruck ? 13.0 : c == VehicleClass::kMotorcycle ? 2.2 : 4.7;
  v.width_m = c == VehicleClass::kTruck ? 2.5 : c == VehicleClass::kMotorcycle ? 0.8 : 1.85;
  return v;
}

RenderFrame frameWithHost(std::int64_t host_id, std::vector<RenderVehicle> vehicles) {
  RenderFrame f;
  f.time_s = 12.3;
  f.scenario = "test";
  f.sensor = "ngsim-like x1";
  f.vehicles = std::move(vehicles);
  f.has_focus = true;
  f.focus.host_id = host_id;
  return f;
}

struct Image {
  std::vector<std::uint8_t> px;
  int w, h;
  Bgr at(int col, int row) const {
    EXPECT_TRUE(col >= 0 && col < w && row >= 0 && row < h)
        << "pixel (" << col << ", " << row << ") outside";
    col = std::clamp(col, 0, w - 1);
    row = std::clamp(row, 0, h - 1);
    const std::size_t i = (static_cast<std::size_t>(row) * w + col) * 3;
    return {px[i], px[i + 1], px[i + 2]};
  }
  Bgr at(const std::array<int, 2>& p) const { return at(p[0], p[1]); }
  // Smallest per-channel max difference to c within the 3x3 block around p.
  int nearest(const std::array<int, 2>& p, const Bgr& c) const {
    int best = 999;
    for (int dr = -1; dr <= 1; ++dr) {
      for (int dc = -1; dc <= 1; ++dc) {
        const Bgr q = at(p[0] + dc, p[1] + dr);
        int d = 0;
        for (int ch = 0; ch < 3; ++ch) d = std::max(d, std::abs(int(q[ch]) - int(c[ch])));
        best = std::min(best, d);
      }
    }
    return best;
  }
};

Image renderOf(Renderer& r, const RenderFrame& f) {
  return {r.render(f), r.options().width_px, r.options().height_px};
}

std::string str(const Bgr& c) {
  return "(" + std::to_string(c[0]) + "," + std::to_string(c[1]) + "," + std::to_string(c[2]) + ")";
}

#define EXPECT_COLOUR(actual, expected) EXPECT_EQ(str(actual), str(expected))

// A snapshot's host is inside the view. Host A (upstream, so chosen) runs
// out of the fixed view 0-100 m while the vehicles fed still reach past it;
// the focus then moves to the newest predictions' host that is in view (B),
// and at the next prediction step to that step's most upstream host (C).
// With the view unbounded (the follow view) A stays the focus.
TEST(FrameBuilderTest, TheAutomaticFocusIsAHostInsideTheFixedView) {
  const auto window = [](std::int64_t step, std::int64_t host, double x) {
    eval::ScoredWindow w;
    w.frame = step;
    w.time_s = step * 0.1;
    w.host_id = host;
    w.origin_x_m = x;
    w.agent_ids = {host};
    w.mean = {std::vector<float>(50 * 2, 0.0f)};
    w.cov = {{}};
    return w;
  };
  // A at 10 m + 5 m per step, B at 40 m + 1 m, C at 5 m from step 30 on.
  const auto x = [](char id, std::int64_t step) {
    return id == 'A'   ? 10.0 + 5.0 * (step - 10)
           : id == 'B' ? 40.0 + (step - 10)
                       : 5.0 + (step - 30);
  };
  for (const bool bounded : {true, false}) {
    SCOPED_TRACE(bounded ? "fixed view 0-100 m" : "unbounded");
    eval::FrameBuilderOptions o;
    o.models = {"cv"};
    if (bounded) {
      o.view_start_m = 0.0;
      o.view_end_m = 100.0;
    }
    eval::FrameBuilder frames(o);
    for (std::int64_t step = 10; step <= 30; ++step) {
      std::vector<eval::RenderVehicle> vs = {{1, x('A', step), 0.0, 0.0, 4.5, 1.8},
                                             {2, x('B', step), 3.7, 0.0, 4.5, 1.8}};
      if (step >= 30) vs.push_back({3, x('C', step), 0.0, 0.0, 4.5, 1.8});
      frames.beginStep(step, step * 0.1, vs, {});
      if (step == 10) {
        frames.addPrediction(window(10, 1, x('A', 10)));
        frames.addPrediction(window(10, 2, x('B', 10)));
      }
      if (step == 30) {
        frames.addPrediction(window(30, 2, x('B', 30)));
        frames.addPrediction(window(30, 3, x('C', 30)));
      }
      const eval::RenderFrame f = frames.frame();
      ASSERT_TRUE(f.has_focus) << "step " << step;
      const std::int64_t want = !bounded ? 1 : step <= 28 ? 1 : step == 29 ? 2 : 3;
      EXPECT_EQ(f.focus.host_id, want) << "step " << step;
      if (bounded) {
        for (const auto& v : f.vehicles) {
          if (v.id == f.focus.host_id) {
            EXPECT_LE(v.cx_m, 100.0) << "step " << step;
          }
        }
      }
    }
  }
}

TEST(RendererTest, FixedSingleStripMapsXLinearlyAndPaintsHostRoadAndClasses) {
  // 200 m of three lanes at 1280x260 fit one strip across the full width, so
  // a network x maps to column x / 200 m * 1280 px and the scale is 6.4 px/m
  // in both directions.
  RenderOptions o;
  o.width_px = 1280;
  o.height_px = 260;
  o.view_start_m = 0;
  o.view_end_m = 200;
  Renderer r(straightRoad(3, 0, 200), o);
  const double y_mid = laneY(3, 1), y_left = laneY(3, 2), y_right = laneY(3, 0);
  RenderFrame f = frameWithHost(7, {vehicle(7, 100, y_mid), vehicle(8, 150, y_left),
                                    vehicle(9, 50, y_right, VehicleClass::kTruck),
                                    vehicle(10, 170, y_right, VehicleClass::kCar, true),
                                    vehicle(11, 20, y_mid, VehicleClass::kMotorcycle)});
  for (double x : {0.0, 20.0, 50.0, 100.0, 150.0, 199.0}) {
    EXPECT_NEAR(r.toPixel(f, x, y_mid)[0], x / 200.0 * 1280.0, 1.0) << "x " << x;
  }
  // Left of travel is up: one lane to the left is 3.7 m * 6.4 px/m higher.
  EXPECT_NEAR(r.toPixel(f, 100, y_left)[1] - r.toPixel(f, 100, y_mid)[1], -kLaneW * 6.4, 1.0);
  EXPECT_NEAR(r.toPixel(f, 100, y_right)[1] - r.toPixel(f, 100, y_mid)[1], kLaneW * 6.4, 1.0);

  const Image img = renderOf(r, f);
  EXPECT_COLOUR(img.at(r.toPixel(f, 100, y_mid)), Renderer::hostColour());
  EXPECT_COLOUR(img.at(r.toPixel(f, 150, y_left)),
                Renderer::classColour(VehicleClass::kCar, false));
  EXPECT_COLOUR(img.at(r.toPixel(f, 50, y_right)),
                Renderer::classColour(VehicleClass::kTruck, false));
  EXPECT_COLOUR(img.at(r.toPixel(f, 170, y_right)),
                Renderer::classColour(VehicleClass::kCar, true));
  EXPECT_COLOUR(img.at(r.toPixel(f, 20, y_mid)),
                Renderer::classColour(VehicleClass::kMotorcycle, false));
  // The truck is 13 m long: 5 m ahead of its centre is still truck, 8 m is road.
  EXPECT_COLOUR(img.at(r.toPixel(f, 55, y_right)),
                Renderer::classColour(VehicleClass::kTruck, false));
  EXPECT_COLOUR(img.at(r.toPixel(f, 58, y_right)), Renderer::roadColour());
  EXPECT_COLOUR(img.at(r.toPixel(f, 75, y_left)), Renderer::roadColour());
  // 2 m beyond the left edge is verge, not road.
  EXPECT_NE(str(img.at(r.toPixel(f, 75, 2.0))), str(Renderer::roadColour()));

  // Lane line between the middle and left lane (y = -3.7): dashes 3 m long
  // every 12 m from x = 0, so x = 97.5 is painted and x = 103.5 is not.
  const auto brightest = [&](double x, double y) {
    const auto p = r.toPixel(f, x, y);
    int best = 0;
    for (int dr = -1; dr <= 1; ++dr) best = std::max(best, int(img.at(p[0], p[1] + dr)[1]));
    return best;
  };
  EXPECT_GT(brightest(97.5, -kLaneW), 150);
  EXPECT_EQ(brightest(103.5, -kLaneW), Renderer::roadColour()[1]);
  // Solid edge lines on both sides.
  EXPECT_GT(brightest(103.5, 0.0), 150);
  EXPECT_GT(brightest(103.5, -3 * kLaneW), 150);
}

TEST(RendererTest, NeighboursAreOutlined) {
  RenderOptions o;
  o.height_px = 260;
  o.view_end_m = 200;
  Renderer r(straightRoad(3, 0, 200), o);
  RenderFrame f = frameWithHost(1, {vehicle(1, 100, laneY(3, 1)), vehicle(2, 130, laneY(3, 1))});
  const Image plain = renderOf(r, f);
  f.focus.neighbour_ids = {2};
  const Image outlined = renderOf(r, f);
  // The front edge of the neighbour (x + 2.35 m) changes colour, its centre does not.
  const auto front = r.toPixel(f, 130 + 2.35, laneY(3, 1));
  int changed = 0;
  for (int dc = -1; dc <= 1; ++dc) {
    changed += plain.at(front[0] + dc, front[1]) != outlined.at(front[0] + dc, front[1]);
  }
  EXPECT_GT(changed, 0);
  EXPECT_COLOUR(outlined.at(r.toPixel(f, 130, laneY(3, 1))),
                Renderer::classColour(VehicleClass::kCar, false));
}

TEST(RendererTest, FixedViewOfUs101StacksStripsAtOneToOneScale) {
  const sim::LaneGeometry& geo = us101();
  ASSERT_FALSE(geo.lanes.empty());
  RenderOptions o;  // 1280x720, x 0..640
  Renderer r(geo, o);
  // NGSIM lane centres: i = 1..6 at y = -(i - 0.5) * 3.7 (README).
  const auto ly = [](int i) { return -(i - 0.5) * kLaneW; };
  RenderFrame f =
      frameWithHost(1, {vehicle(1, 320, ly(3)), vehicle(2, 500, ly(5)), vehicle(3, 610, ly(6))});
  // 1:1 aspect.
  const double sx = (r.toPixel(f, 110, ly(1))[0] - r.toPixel(f, 10, ly(1))[0]) / 100.0;
  const double sy = (r.toPixel(f, 10, -20.0)[1] - r.toPixel(f, 10, 0.0)[1]) / 20.0;
  EXPECT_NEAR(sx, sy, 0.05);
  // A single strip would be 2 px/m; stacking 2..4 strips makes it bigger.
  EXPECT_GE(sx, 2 * 2.0 * 0.95);
  const int strips = static_cast<int>(std::lround(640.0 * sx / 1280.0));
  EXPECT_GE(strips, 2);
  EXPECT_LE(strips, 4);
  // Strips are stacked in x order; each starts at the left of the frame.
  const double strip_m = 640.0 / strips;
  for (int k = 0; k + 1 < strips; ++k) {
    const auto end = r.toPixel(f, (k + 1) * strip_m - 0.5, ly(1));
    const auto next = r.toPixel(f, (k + 1) * strip_m + 0.5, ly(1));
    EXPECT_NEAR(end[0], 1280 - 0.5 * sx, 2.0);
    EXPECT_NEAR(next[0], 0.5 * sx, 2.0);
    EXPECT_GT(next[1], end[1] + 22.2 * sx);
  }
  const Image img = renderOf(r, f);
  EXPECT_COLOUR(img.at(r.toPixel(f, 320, ly(3))), Renderer::hostColour());
  EXPECT_COLOUR(img.at(r.toPixel(f, 500, ly(5))), Renderer::classColour(VehicleClass::kCar, false));
  EXPECT_COLOUR(img.at(r.toPixel(f, 610, ly(6))), Renderer::classColour(VehicleClass::kCar, false));
  EXPECT_COLOUR(img.at(r.toPixel(f, 200, ly(4))), Renderer::roadColour());
  EXPECT_COLOUR(img.at(r.toPixel(f, 400, ly(6))), Renderer::roadColour());  // auxiliary lane
  EXPECT_COLOUR(img.at(r.toPixel(f, 0.2, ly(2))),
                Renderer::roadColour());  // merge junction is bridged
  EXPECT_NE(str(img.at(r.toPixel(f, 400, ly(6) - kLaneW))),
            str(Renderer::roadColour()));  // right verge
}

TEST(RendererTest, FixedViewOfTheCurveFollowsTheRoad) {
  // The S-curve turns through a radian and back across its 800 m study area.
  // Drawn in the road frame, its lanes are straight strips and every lane
  // centre of the study area lands on road, the acceleration lane included.
  const sim::LaneGeometry geo = builtLanes("curve");
  bool curved = false;
  for (const auto& l : geo.lanes) {
    for (std::size_t i = 1; i < l.shape.size(); ++i)
      curved = curved || l.shape[i].y_m > 100.0;  // network frame
  }
  ASSERT_TRUE(curved);
  RenderOptions o;
  o.view_start_m = 0;
  o.view_end_m = 800;
  Renderer r(geo, o);
  const auto ly = [](int i) { return -(i - 0.5) * kLaneW; };
  RenderFrame f = frameWithHost(1, {vehicle(1, 400, ly(2)), vehicle(2, 600, ly(1))});
  const Image img = renderOf(r, f);
  for (double x = 10; x < 795; x += 15) {
    for (int lane = 1; lane <= 3; ++lane) {
      if (std::abs(x - 400) < 5 || std::abs(x - 600) < 5) continue;  // the cars
      EXPECT_COLOUR(img.at(r.toPixel(f, x, ly(lane))), Renderer::roadColour())
          << "x " << x << " lane " << lane;
    }
    // The verge right of the road: beyond the acceleration lane until it
    // has ended (x = 146 m, its junction to 154 m).
    EXPECT_NE(str(img.at(r.toPixel(f, x, x < 160 ? ly(5) : ly(4)))), str(Renderer::roadColour()))
        << "verge at x " << x;
  }
  EXPECT_COLOUR(img.at(r.toPixel(f, 100, ly(4))), Renderer::roadColour());  // acceleration lane
  EXPECT_COLOUR(img.at(r.toPixel(f, 400, ly(2))), Renderer::hostColour());
}

// The map view of the S-curve: the road as it lies. Every lane centre point
// that SUMO reports (network frame), drawn from its road-frame point, lands
// where one affine map (one scale, north up) of SUMO's coordinates puts it,
// on road; a prediction's ellipse, long along the road, turns with it.
TEST(RendererTest, MapViewOfTheCurveFollowsSumosLaneShapes) {
  const sim::LaneGeometry geo = builtLanes("curve");
  const sim::Network& net = sim::network("curve");
  RenderOptions o;
  o.view = RenderView::kMap;
  o.view_start_m = 0;
  o.view_end_m = 800;
  o.road_frame = net.frame;
  Renderer r(geo, o);
  RenderFrame f = frameWithHost(1, {});
  const Image img = renderOf(r, f);
  // The affine map from two far-apart lane points.
  const sim::LaneShape* lane = nullptr;
  for (const auto& l : geo.lanes) {
    if (!lane || l.shape.size() > lane->shape.size()) lane = &l;
  }
  ASSERT_GE(lane->shape.size(), 3u);
  std::vector<std::pair<sim::Point2, std::array<int, 2>>> pts;  // SUMO point, pixel
  for (const auto& l : geo.lanes) {
    ASSERT_EQ(l.shape.size(), l.road_shape.size()) << l.lane_id;
    for (std::size_t i = 0; i < l.shape.size(); ++i) {
      const auto& q = l.road_shape[i];
      if (q.x_m < 1 || q.x_m > 799) continue;
      pts.push_back({l.shape[i], r.toPixel(f, q.x_m, q.y_m)});
    }
  }
  ASSERT_GT(pts.size(), 20u);
  const auto& [a, pa] = pts.front();
  const auto far = std::max_element(pts.begin(), pts.end(), [&](const auto& p, const auto& q) {
    return std::hypot(p.first.x_m - a.x_m, p.first.y_m - a.y_m) <
           std::hypot(q.first.x_m - a.x_m, q.first.y_m - a.y_m);
  });
  const double scale = std::hypot(far->second[0] - pa[0], far->second[1] - pa[1]) /
                       std::hypot(far->first.x_m - a.x_m, far->first.y_m - a.y_m);
  ASSERT_GT(scale, 0.5);
  double y_span = 0;
  for (const auto& [q, px] : pts) {
    const double u = pa[0] + scale * (q.x_m - a.x_m), v = pa[1] - scale * (q.y_m - a.y_m);
    EXPECT_NEAR(px[0], u, 2.0) << q.x_m << ", " << q.y_m;
    EXPECT_NEAR(px[1], v, 2.0) << q.x_m << ", " << q.y_m;
    EXPECT_NE(str(img.at(px)), str(Bgr{38, 52, 38})) << "off road at " << q.x_m << ", " << q.y_m;
    y_span = std::max(y_span, std::abs(q.y_m - a.y_m));
  }
  EXPECT_GT(y_span, 100.0) << "the map shows the curve's bends, not a strip";
  // An ellipse four times longer along the road than across it points along
  // the road: its major axis turns with the road's direction.
  for (const double x : {100.0, 400.0, 700.0}) {
    const std::array<double, 3> m = mapCovariance(*net.frame, {x, -5.0}, {16.0, 0.0, 1.0});
    const double theta = 0.5 * std::atan2(2 * m[1], m[0] - m[2]);
    const double dir = net.frame->directionRad(x);
    EXPECT_NEAR(std::remainder(theta - dir, M_PI), 0.0, 1e-9) << "x " << x;
    EXPECT_NEAR(m[0] + m[2], 17.0, 1e-9);  // a rotation keeps the trace
  }
  EXPECT_GT(std::abs(net.frame->directionRad(100) - net.frame->directionRad(400)), 0.3)
      << "the test points lie on different bends";
  // The map view needs the road frame.
  RenderOptions bad = o;
  bad.road_frame = nullptr;
  EXPECT_THROW(Renderer(geo, bad), InputError);
}

TEST(RendererTest, FollowViewKeepsHostAtImageCentre) {
  RenderOptions o;  // 1280x720
  o.view = RenderView::kFollow;
  o.follow_span_m = 120;
  Renderer r(straightRoad(3, 0, 400), o);
  const double s = 1280.0 / 120.0;
  for (double hx : {200.3, 251.77}) {
    RenderFrame f =
        frameWithHost(5, {vehicle(5, hx, laneY(3, 1)), vehicle(6, hx + 20, laneY(3, 2))});
    const auto c = r.toPixel(f, hx, laneY(3, 1));
    EXPECT_NEAR(c[0], 640, 1);
    EXPECT_NEAR(c[1], 360, 1);
    const auto ahead = r.toPixel(f, hx + 20, laneY(3, 2));
    EXPECT_NEAR(ahead[0], 640 + 20 * s, 1);
    EXPECT_NEAR(ahead[1], 360 - kLaneW * s, 1);
    const Image img = renderOf(r, f);
    EXPECT_COLOUR(img.at(640, 360), Renderer::hostColour());
    EXPECT_COLOUR(img.at(ahead), Renderer::classColour(VehicleClass::kCar, false));
    EXPECT_COLOUR(img.at(r.toPixel(f, hx - 15, laneY(3, 0))), Renderer::roadColour());
  }
  // Without the host in the frame the camera falls back to the fixed view.
  RenderFrame lost = frameWithHost(99, {vehicle(6, 220, laneY(3, 2))});
  RenderOptions fo = o;
  fo.view = RenderView::kFixed;
  Renderer fixed(straightRoad(3, 0, 400), fo);
  EXPECT_EQ(r.toPixel(lost, 220, laneY(3, 2)), fixed.toPixel(lost, 220, laneY(3, 2)));
  EXPECT_TRUE(r.render(lost) == fixed.render(lost));
}

// Pixels whose channels differ a lot: the road, its white markings (and
// their antialiased edges) and the verge are all (near) grey.
int chromaticPixels(const Image& img, int row0, int row1) {
  int n = 0;
  for (int row = row0; row <= row1; ++row) {
    for (int col = 0; col < img.w; ++col) {
      const Bgr c = img.at(col, row);
      n += std::max({c[0], c[1], c[2]}) - std::min({c[0], c[1], c[2]}) > 60;
    }
  }
  return n;
}

// Closed loop: the ego is drawn in its own colour, with its planned path,
// and the legend names both instead of the host.
TEST(RendererTest, EgoAndItsPlannedPathAreDrawnAndInTheLegend) {
  RenderOptions o;
  o.height_px = 300;
  o.view_end_m = 200;
  Renderer host_view(straightRoad(3, 0, 200), o);
  o.closed_loop = true;
  Renderer ego_view(straightRoad(3, 0, 200), o);
  RenderFrame f = frameWithHost(1, {vehicle(1, 100, laneY(3, 1))});
  const auto egoPixels = [&](const Image& img, int row0, int row1) {
    int n = 0;
    for (int row = row0; row < row1; ++row) {
      for (int col = 0; col < img.w; ++col) n += img.at(col, row) == Renderer::egoColour();
    }
    return n;
  };
  const int legend_top = o.height_px - 46;
  const Image host_img = renderOf(host_view, f);
  EXPECT_EQ(egoPixels(host_img, legend_top, o.height_px), 0);
  EXPECT_COLOUR(host_img.at(host_view.toPixel(f, 100, laneY(3, 1))), Renderer::hostColour());
  f.focus.ego = true;
  f.focus.planned_path = {{100, laneY(3, 1)}, {130, laneY(3, 2)}, {160, laneY(3, 2)}};
  const Image ego_img = renderOf(ego_view, f);
  // The legend's ego box (20 x 10 px) and path line.
  EXPECT_GT(egoPixels(ego_img, legend_top, o.height_px), 200);
  EXPECT_COLOUR(ego_img.at(ego_view.toPixel(f, 100, laneY(3, 1))), Renderer::egoColour());
  // The path, in the left lane 45 m ahead where no vehicle is.
  EXPECT_LT(ego_img.nearest(ego_view.toPixel(f, 145, laneY(3, 2)), Renderer::egoColour()), 40);
  EXPECT_GT(host_img.nearest(host_view.toPixel(f, 145, laneY(3, 2)), Renderer::egoColour()), 40);
}

TEST(RendererTest, HovLaneGetsItsOwnMarking) {
  RenderOptions o;
  o.height_px = 300;
  o.view_end_m = 300;
  Renderer hov(straightRoad(4, 0, 300, true), o);
  Renderer plain(straightRoad(4, 0, 300, false), o);
  RenderFrame f;  // no vehicles
  const Image a = renderOf(hov, f), b = renderOf(plain, f);
  // Rows of the HOV lane (y in [-3.7, 0]) plus the boundary below it, and the rest of the road.
  const int hov_top = hov.toPixel(f, 0, 0.0)[1], hov_bottom = hov.toPixel(f, 0, -kLaneW - 0.6)[1];
  const int road_bottom = hov.toPixel(f, 0, -4 * kLaneW)[1];
  EXPECT_GT(chromaticPixels(a, hov_top, hov_bottom), 100);
  EXPECT_EQ(chromaticPixels(a, hov_bottom + 2, road_bottom), 0);
  EXPECT_EQ(chromaticPixels(b, hov_top, road_bottom), 0);
}

TEST(RendererTest, PredictionsAndEllipsesFollowTheCovariance) {
  RenderOptions o;
  o.height_px = 260;
  o.view_end_m = 200;  // 6.4 px/m, one strip
  Renderer r(straightRoad(3, 0, 200), o);
  const double y = laneY(3, 1);
  RenderFrame f = frameWithHost(1, {vehicle(1, 50, y)});
  f.models = {"other", "m0"};
  RenderPrediction p;
  p.model = "m0";  // legend index 1: its colour comes from the name, not the position
  // Covariance R(30°) diag(9, 1) R^T: 1σ semi-axes 3 m along 30° and 1 m across.
  const double th = M_PI / 6, c = std::cos(th), s = std::sin(th);
  const std::array<double, 3> cov = {9 * c * c + s * s, 8 * s * c, 9 * s * s + c * c};
  for (int k = 0; k < 50; ++k) {
    p.mean.push_back({50 + 2.0 * (k + 1), y});
    p.cov.push_back(cov);
    f.focus.truth_future.push_back({50 + 2.0 * (k + 1), laneY(3, 0)});
  }
  f.focus.predictions = {p};
  f.focus.predicted_at_s = 12.0;
  const Image img = renderOf(r, f);
  const Bgr m0 = Renderer::modelColour(1);
  const int tol = 70;  // antialiased 1 px ellipse
  // Mean line.
  EXPECT_LE(img.nearest(r.toPixel(f, 111, y), m0), 40);
  // Ellipses at the 10th future point (x = 70): 1σ and 2σ major-axis ends,
  // 1σ minor-axis end.
  EXPECT_LE(img.nearest(r.toPixel(f, 70 + 3 * c, y + 3 * s), m0), tol);
  EXPECT_LE(img.nearest(r.toPixel(f, 70 - 3 * c, y - 3 * s), m0), tol);
  EXPECT_LE(img.nearest(r.toPixel(f, 70 + 6 * c, y + 6 * s), m0), tol);
  EXPECT_LE(img.nearest(r.toPixel(f, 70 - 1 * s, y + 1 * c), m0), tol);
  // Mirrored orientation (y flip done twice) would put the major axis at -30°.
  EXPECT_GT(img.nearest(r.toPixel(f, 70 + 3 * c, y - 3 * s), m0), tol);
  // Only every 10th point: none at the 5th (x = 60).
  EXPECT_GT(img.nearest(r.toPixel(f, 60 + 3 * c, y + 3 * s), m0), tol);
  // Ground truth: a green line along the right lane.
  const Bgr t = img.at(r.toPixel(f, 100, laneY(3, 0)));
  EXPECT_GT(int(t[1]), int(t[0]) + 60) << str(t);
  EXPECT_GT(int(t[1]), int(t[2]) + 60) << str(t);
  // The host stays on top of its own prediction.
  EXPECT_COLOUR(img.at(r.toPixel(f, 50, y)), Renderer::hostColour());
}

TEST(RendererTest, HudShowsRunningRmseAndSurvivesNaN) {
  RenderOptions o;
  o.height_px = 260;
  o.view_end_m = 200;
  Renderer r(straightRoad(3, 0, 200), o);
  RenderFrame f = frameWithHost(1, {vehicle(1, 50, laneY(3, 1))});
  f.models = {"iaknn", "cv"};
  f.rmse = {{"iaknn", 1.23}, {"cv", std::nan("")}};
  const Image img = renderOf(r, f);
  // RMSE labels are written in the model's colour in the top band.
  const auto close = [](const Bgr& a, const Bgr& b) {
    int d = 0;
    for (int ch = 0; ch < 3; ++ch) d = std::max(d, std::abs(int(a[ch]) - int(b[ch])));
    return d <= 40;
  };
  int coloured0 = 0, coloured1 = 0;
  for (int row = 0; row < 46; ++row) {
    for (int col = 0; col < img.w; ++col) {
      coloured0 += close(img.at(col, row), Renderer::modelColour(0));
      coloured1 += close(img.at(col, row), Renderer::modelColour(1));
    }
  }
  EXPECT_GT(coloured0, 20);
  EXPECT_GT(coloured1, 10);  // "cv --" is short
}

TEST(RendererTest, WritesPngThatDecodesToTheRenderedFrame) {
  TempDir dir;
  RenderOptions o;
  o.height_px = 260;
  o.view_end_m = 200;
  Renderer r(straightRoad(3, 0, 200), o);
  const RenderFrame f = frameWithHost(1, {vehicle(1, 50, laneY(3, 1))});
  r.writePng(f, dir / "frame.png");
  const cv::Mat png = cv::imread((dir / "frame.png").string(), cv::IMREAD_COLOR);
  ASSERT_EQ(png.cols, 1280);
  ASSERT_EQ(png.rows, 260);
  const std::vector<std::uint8_t> expected = r.render(f);
  EXPECT_TRUE(std::equal(expected.begin(), expected.end(), png.data));
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path()))
    files += e.is_regular_file();
  EXPECT_EQ(files, 1);  // no temporary left behind
}

TEST(RendererTest, UnwritablePathsThrowInputErrorNamingThePath) {
  RenderOptions o;
  o.height_px = 260;
  o.view_end_m = 200;
  Renderer r(straightRoad(3, 0, 200), o);
  const RenderFrame f;
  EXPECT_THAT(inputErrorOf([&] { r.writePng(f, "/nonexistent-dir/x.png"); }),
              HasSubstr("/nonexistent-dir/x.png"));
  EXPECT_THAT(inputErrorOf([&] { VideoWriter w("/nonexistent-dir/x.mp4", 10, 320, 240); }),
              HasSubstr("/nonexistent-dir/x.mp4"));
  EXPECT_THAT(inputErrorOf([&] { VideoWriter w("/proc/iaknn-nonexistent/x.mp4", 10, 320, 240); }),
              HasSubstr("/proc/iaknn-nonexistent/x.mp4"));
  TempDir dir;
  const auto file = dir.write("plain-file", "x");  // a file where a directory should be
  EXPECT_THAT(inputErrorOf([&] { VideoWriter w(file / "x.mp4", 10, 320, 240); }),
              HasSubstr((file / "x.mp4").string()));
  EXPECT_THAT(inputErrorOf([&] { r.writePng(f, file / "x.png"); }),
              HasSubstr((file / "x.png").string()));
  // A frame of the wrong size is refused.
  VideoWriter w(dir / "v.mp4", 10, 320, 240);
  EXPECT_THAT(inputErrorOf([&] { w.write(std::vector<std::uint8_t>(320 * 240 * 3 - 1)); }),
              HasSubstr("320x240"));
}

TEST(RendererTest, RejectsBadOptions) {
  RenderOptions o;
  o.width_px = 10;
  EXPECT_THAT(inputErrorOf([&] { Renderer r(straightRoad(3, 0, 200), o); }), HasSubstr("10x720"));
  o = RenderOptions{};
  o.view_end_m = o.view_start_m;
  inputErrorOf([&] { Renderer r(straightRoad(3, 0, 200), o); });
  o = RenderOptions{};
  o.follow_span_m = 0;
  inputErrorOf([&] { Renderer r(straightRoad(3, 0, 200), o); });
}

TEST(RendererTest, VideoWithoutDisplayHasDurationTimesFpsFrames) {
  ::unsetenv("DISPLAY");
  ::unsetenv("WAYLAND_DISPLAY");
  TempDir dir;
  RenderOptions o;
  o.width_px = 640;
  o.height_px = 360;
  o.fps = 10;
  Renderer r(us101(), o);
  const double duration_s = 2.0;
  const int frames = static_cast<int>(std::lround(duration_s * o.fps));
  std::vector<std::uint8_t> first;
  std::filesystem::path path;
  {
    VideoWriter w(dir / "run.mp4", o.fps, o.width_px, o.height_px);
    std::cout << "[ video    ] " << (w.fallbackUsed() ? "MJPG AVI fallback" : "H.264 (avc1) MP4")
              << " -> " << w.path() << "\n";
    ::testing::Test::RecordProperty("codec", w.fallbackUsed() ? "mjpg" : "avc1");
    EXPECT_EQ(w.path().extension(), w.fallbackUsed() ? ".avi" : ".mp4");
    for (int i = 0; i < frames; ++i) {
      RenderFrame f =
          frameWithHost(1, {vehicle(1, 100 + 2.5 * i, -9.25), vehicle(2, 300 - i, -5.55)});
      f.time_s = i / o.fps;
      auto px = r.render(f);
      if (i == 0) first = px;
      w.write(px);
    }
    EXPECT_EQ(w.frames(), frames);
    w.close();
    path = w.path();
  }
  ASSERT_TRUE(std::filesystem::exists(path));
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path()))
    files += e.is_regular_file();
  EXPECT_EQ(files, 1);  // the temporary was renamed, not copied

  cv::VideoCapture cap(path.string());
  ASSERT_TRUE(cap.isOpened());
  EXPECT_EQ(cap.get(cv::CAP_PROP_FRAME_COUNT), frames);
  EXPECT_NEAR(cap.get(cv::CAP_PROP_FPS), o.fps, 1e-6);
  int read = 0;
  cv::Mat m;
  while (cap.read(m)) {
    ASSERT_EQ(m.cols, o.width_px);
    ASSERT_EQ(m.rows, o.height_px);
    if (read == 0) {
      // Lossy, but the decoded picture is the rendered one.
      const cv::Mat src(o.height_px, o.width_px, CV_8UC3, first.data());
      EXPECT_LT(cv::norm(m, src, cv::NORM_L1) / m.total() / 3, 6.0);
    }
    ++read;
  }
  EXPECT_EQ(read, frames);
}

TEST(RendererTest, UnclosedVideoLeavesNoFile) {
  TempDir dir;
  RenderOptions o;
  o.width_px = 320;
  o.height_px = 240;
  Renderer r(straightRoad(3, 0, 200), o);
  {
    VideoWriter w(dir / "partial.mp4", 10, 320, 240);
    for (int i = 0; i < 3; ++i) w.write(r.render(RenderFrame{}));
  }
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

}  // namespace
}  // namespace iaknn::eval
