#pragma once
#include <cstdint>
#include <utility>
#include <vector>

namespace iaknn::sim {

struct Point2 {
  double x_m = 0.0;
  double y_m = 0.0;
};

// A point, or a vehicle state, in the road-aligned frame: x is the arc length
// along the reference line (NGSIM's Local_Y direction), y the signed offset
// from it, + to the left of travel; heading is relative to the road.
struct RoadPoint {
  double x_m = 0.0;
  double y_m = 0.0;
};

// The road-aligned frame of one reference line: the geometry of a network's
// mainline edges, joined in order. A Frenet frame with the normals blended
// linearly along each segment, so that x and y are continuous across the
// polyline's vertices (projecting on the nearest segment would make x jump by
// about d·θ at each vertex: 0.1 m at 10 m off a 400 m-radius curve drawn
// every 5 m).
//
// On a straight reference line the frame is a rigid motion of the network
// frame; where that line is the x axis (the shipped networks) the two are
// equal to the last bit: collinear segments are merged, and each segment
// keeps the network point where the road x is 0 as its anchor.
class RoadFrame {
 public:
  RoadFrame() = default;
  // `line`: the reference polyline in network coordinates (at least two
  // distinct points); `origin_arc_m`: the arc length along it where road x = 0.
  RoadFrame(const std::vector<Point2>& line, double origin_arc_m);

  // Measures x as SUMO measures distance along the road instead of as arc
  // length along the reference line: SUMO gives every lane of an edge the
  // edge's length, taken along its centre line, and moves a car along its
  // lane by that length, so on a curve the distance a car covers differs
  // from the reference line's arc length by the edge's factor (1.4 % on the
  // curve network's arcs). `knots` are (arc x, distance) pairs, increasing,
  // mapped piecewise linearly, slope 1 beyond them; the distance at arc x 0
  // must be 0. Without knots (or all slopes 1) x is the arc length.
  void setDistance(std::vector<std::pair<double, double>> knots);

  // Network -> road. Points beyond the ends continue the end segments.
  // The nearest segment comes from a uniform grid over the segments: O(1)
  // per point near the road whatever the path's length (an imported road
  // has thousands of points), the same answer as a scan of every segment.
  RoadPoint toRoad(double x_m, double y_m) const;
  // toRoad() with the nearest segment found by scanning them all: the
  // reference the grid is tested and benchmarked against.
  RoadPoint toRoadByScan(double x_m, double y_m) const;
  // Road -> network: the inverse of toRoad() on the road.
  Point2 toNetwork(double x_m, double y_m) const;
  // Direction of the reference line's chord at road x, CCW from the
  // network's +x axis: what a car keeping its lane is heading (SUMO's lanes
  // are offsets of these chords).
  double directionRad(double x_m) const;

  // Direction of the reference line's chord from road x0 to x1 (x0 < x1),
  // CCW from the network's +x axis: the road's direction under a car body
  // that spans them.
  double chordDirectionRad(double x0_m, double x1_m) const;

  double startX() const { return start_x_m_; }  // road x of the line's first point
  double endX() const { return end_x_m_; }      // and of its last
  bool straight() const { return segments_.size() == 1; }
  const std::vector<Point2>& line() const { return line_; }

 private:
  struct Segment {
    double ax = 0, ay = 0;  // start point
    double ex = 0, ey = 0;  // end - start
    double length_m = 0;
    double ux = 0, uy = 0;    // unit tangent
    double x0_m = 0;          // road x of the start point
    double m0x = 0, m0y = 0;  // unit normals (left) at the start and end vertices
    double m1x = 0, m1y = 0;
    double anchor_x = 0, anchor_y = 0;  // network point at road x = 0 on this line
    bool bent = false;                  // m0 != m1
  };
  // Parameter t in [0, 1] (unclamped) of the point on segment s whose
  // blended normal passes through p.
  double solveT(const Segment& s, double px, double py) const;
  RoadPoint onSegment(const Segment& s, double px, double py, double* t) const;
  RoadPoint toRoadArc(double x_m, double y_m, bool scan) const;  // x as arc length
  // The segment nearest p (least squared distance, the lowest index among
  // equals), by the grid or by the scan.
  std::size_t nearestByScan(double px, double py) const;
  std::size_t nearestByGrid(double px, double py) const;
  double distance2(std::size_t i, double px, double py) const;
  void buildGrid();
  std::size_t segmentAt(double arc_x) const;  // the segment holding arc x

  double toDistance(double arc_x) const;
  double toArc(double x) const;

  std::vector<std::pair<double, double>> knots_;  // (arc x, distance); empty = identity
  std::vector<Point2> line_;
  std::vector<Segment> segments_;
  // Segment indices per grid cell (cells row-major, each listing every
  // segment whose bounding box touches it); empty for short lines.
  struct Grid {
    double x0 = 0, y0 = 0, cell_m = 1;
    long nx = 0, ny = 0;
    std::vector<std::uint32_t> first;  // [nx*ny + 1] offsets into items
    std::vector<std::uint32_t> items;
  } grid_;
  double start_x_m_ = 0.0, end_x_m_ = 0.0;
};

}  // namespace iaknn::sim
