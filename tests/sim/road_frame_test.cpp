#include "sim/road_frame.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/error.h"

namespace iaknn::sim {
namespace {

TEST(RoadFrame, StraightLineAlongXIsTheNetworkFrameToTheLastBit) {
  // US-101's reference path: five collinear edges, origin 1000 m in.
  const RoadFrame f({{-1000, 0}, {0, 0}, {640, 0}, {1240, 0}, {1540, 0}, {1740, 0}}, 1000.0);
  EXPECT_TRUE(f.straight());
  EXPECT_EQ(f.startX(), -1000.0);
  EXPECT_EQ(f.endX(), 1740.0);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> x(-1200, 1900), y(-50, 10);
  for (int i = 0; i < 10000; ++i) {
    const double px = x(rng), py = y(rng);
    const RoadPoint r = f.toRoad(px, py);
    ASSERT_EQ(r.x_m, px);
    ASSERT_EQ(r.y_m, py);
    const Point2 g = f.toNetwork(px, py);
    ASSERT_EQ(g.x_m, px);
    ASSERT_EQ(g.y_m, py);
    ASSERT_EQ(f.directionRad(px), 0.0);
  }
}

TEST(RoadFrame, RotatedStraightLineIsARigidMotion) {
  const double a = 0.7;  // rad
  const RoadFrame f({{10, 20}, {10 + 500 * std::cos(a), 20 + 500 * std::sin(a)}}, 100.0);
  const RoadPoint r =
      f.toRoad(10 + 300 * std::cos(a) - 4 * std::sin(a), 20 + 300 * std::sin(a) + 4 * std::cos(a));
  EXPECT_NEAR(r.x_m, 200.0, 1e-9);
  EXPECT_NEAR(r.y_m, 4.0, 1e-9);
  EXPECT_NEAR(f.directionRad(50), a, 1e-12);
}

// A left arc of radius R drawn every 5 m, as the curve network's edges are.
std::vector<Point2> arc(double radius_m, double angle_rad, double step_m) {
  std::vector<Point2> pts;
  const int n = static_cast<int>(std::lround(radius_m * angle_rad / step_m));
  for (int k = 0; k <= n; ++k) {
    const double phi = angle_rad * k / n;
    pts.push_back({radius_m * std::sin(phi), radius_m - radius_m * std::cos(phi)});
  }
  return pts;
}

TEST(RoadFrame, ArcMapsArcLengthAndOffsetWithinTheChordSagitta) {
  const double R = 400.0;
  const RoadFrame f(arc(R, 1.0, 5.0), 0.0);
  EXPECT_FALSE(f.straight());
  // True arc coordinates (s, d) -> the point on the circle of radius R - d.
  // The polyline's chords sit inside the circle by at most the sagitta
  // R (1 - cos(θ/2)) = 7.8 mm, which bounds the error in y; x is arc length
  // along the chords, shorter than the circle's by the factor
  // 2 sin(θ/2) / θ (as SUMO's lane lengths are). The first and last segment
  // have no neighbour to blend their end normals with, so they are left out.
  const double theta = 5.0 / R;
  const double chord = 2 * std::sin(theta / 2) / theta;
  for (double d : {-12.0, -5.55, 0.0, 1.85, 8.0}) {
    for (double s = 6.0; s < 394.0; s += 7.3) {
      const double phi = s / R;
      const double px = (R - d) * std::sin(phi), py = R - (R - d) * std::cos(phi);
      const RoadPoint r = f.toRoad(px, py);
      EXPECT_NEAR(r.x_m, s * chord, 2e-3) << "s " << s << " d " << d;
      EXPECT_NEAR(r.y_m, d, 1e-2) << "s " << s << " d " << d;
      EXPECT_NEAR(f.directionRad(r.x_m), phi, 0.5 * theta + 1e-9);  // a chord's direction
      // toNetwork inverts toRoad.
      const Point2 g = f.toNetwork(r.x_m, r.y_m);
      EXPECT_NEAR(g.x_m, px, 1e-9);
      EXPECT_NEAR(g.y_m, py, 1e-9);
    }
  }
}

TEST(RoadFrame, XIsContinuousAcrossVertices) {
  // Projection on the nearest chord would jump by about d θ at each vertex
  // (0.15 m at 12 m off this arc); the blended normals must not.
  const double R = 400.0, d = -12.0;
  const RoadFrame f(arc(R, 1.0, 5.0), 0.0);
  double last = f.toRoad((R - d) * std::sin(0.01), R - (R - d) * std::cos(0.01)).x_m;
  const double ds_expected = 0.01 * R / (R - d);  // per 0.01 m of travel at radius R - d
  for (double t = 0.01 + 0.01 / (R - d); t < 0.99; t += 0.01 / (R - d)) {
    const double x = f.toRoad((R - d) * std::sin(t), R - (R - d) * std::cos(t)).x_m;
    ASSERT_NEAR(x - last, ds_expected, 2e-4) << "at angle " << t;
    last = x;
  }
}

TEST(RoadFrame, PointsBeyondTheEndsContinueTheEndSegments) {
  const RoadFrame f(arc(400.0, 1.0, 5.0), 50.0);
  EXPECT_EQ(f.startX(), -50.0);
  // The first chord leaves the origin at half its turn, 2.5 m / 400 m.
  const double a = 2.5 / 400.0;
  const RoadPoint r = f.toRoad(-30.0, 2.0);
  EXPECT_NEAR(r.x_m, -50.0 - 30.0 * std::cos(a) + 2.0 * std::sin(a), 1e-6);
  EXPECT_NEAR(r.y_m, 2.0 * std::cos(a) + 30.0 * std::sin(a), 1e-6);
  const Point2 g = f.toNetwork(r.x_m, r.y_m);
  EXPECT_NEAR(g.x_m, -30.0, 1e-9);
  EXPECT_NEAR(g.y_m, 2.0, 1e-9);
}

TEST(RoadFrame, DistanceKnotsStretchXAndInvert) {
  // A straight line whose middle 100 m SUMO counts as 102 m.
  RoadFrame f({{0, 0}, {300, 0}}, 50.0);
  f.setDistance({{0.0, 0.0}, {100.0, 100.0}, {200.0, 202.0}});
  EXPECT_DOUBLE_EQ(f.toRoad(50.0, 1.0).x_m, 0.0);    // the origin stays 0
  EXPECT_DOUBLE_EQ(f.toRoad(100.0, 1.0).x_m, 50.0);  // slope 1 before the stretch
  EXPECT_DOUBLE_EQ(f.toRoad(200.0, 1.0).x_m, 151.0);
  EXPECT_DOUBLE_EQ(f.toRoad(280.0, 1.0).x_m, 232.0);  // slope 1 after it
  EXPECT_DOUBLE_EQ(f.toRoad(280.0, 1.0).y_m, 1.0);
  EXPECT_DOUBLE_EQ(f.endX(), 252.0);
  for (double x = -40; x < 240; x += 13.7) {
    const Point2 g = f.toNetwork(x, -3.0);
    EXPECT_NEAR(f.toRoad(g.x_m, g.y_m).x_m, x, 1e-9);
  }
  // Slopes of 1 throughout are no remap at all.
  RoadFrame id({{0, 0}, {300, 0}}, 50.0);
  id.setDistance({{0.0, 7.0}, {100.0, 107.0}});
  EXPECT_EQ(id.toRoad(123.456, 2.0).x_m, 123.456 - 50.0);
  EXPECT_THROW(id.setDistance({{0.0, 0.0}, {0.0, 1.0}}), InputError);
}

// A 5,000-point road that winds (an S of arcs of varying radius, drawn every
// 2 m, like an imported OpenStreetMap way): the grid's nearest segment is
// the scan's, so toRoad() equals the scan to the bit at 10,000 random points
// on and around the road, beyond its ends and far off it.
TEST(RoadFrame, TheGridIndexAnswersAsTheScanOnALongCurvedPath) {
  std::vector<Point2> line;
  double x = 0, y = 0, heading = 0;
  for (int i = 0; i < 5000; ++i) {
    line.push_back({x, y});
    const double curvature = 1.0 / 300.0 * std::sin(i / 400.0);  // radius >= 300 m
    heading += 2.0 * curvature;
    x += 2.0 * std::cos(heading);
    y += 2.0 * std::sin(heading);
  }
  const RoadFrame f(line, 100.0);
  ASSERT_FALSE(f.straight());
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<std::size_t> vertex(0, line.size() - 1);
  std::uniform_real_distribution<double> off(-25, 25), far(-3000, 12000), u(0, 1);
  for (int i = 0; i < 10000; ++i) {
    double px, py;
    if (u(rng) < 0.8) {  // near the road, where vehicles are
      const Point2& v = line[vertex(rng)];
      px = v.x_m + off(rng);
      py = v.y_m + off(rng);
    } else {  // anywhere in and around the road's box
      px = far(rng);
      py = far(rng) / 2;
    }
    const RoadPoint a = f.toRoad(px, py), b = f.toRoadByScan(px, py);
    ASSERT_EQ(a.x_m, b.x_m) << px << ", " << py;
    ASSERT_EQ(a.y_m, b.y_m) << px << ", " << py;
  }
  // And the frame is continuous along it: road x grows with the vertices.
  double last = -1e300;
  for (const Point2& p : f.line()) {
    const double rx = f.toRoad(p.x_m, p.y_m).x_m;
    ASSERT_GT(rx, last);
    last = rx;
  }
}

}  // namespace
}  // namespace iaknn::sim
