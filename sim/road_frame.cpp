#include "sim/road_frame.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace iaknn::sim {
namespace {

double cross(double ax, double ay, double bx, double by) { return ax * by - ay * bx; }

}  // namespace

RoadFrame::RoadFrame(const std::vector<Point2>& line, double origin_arc_m) {
  // Drop repeated points (edges meet at points that can differ by the
  // millimetres of SUMO's rounding, and a stub segment has no direction),
  // then merge runs of collinear segments: a straight road stays one segment
  // whatever the edges it is cut into.
  constexpr double kMinSegmentM = 0.05;
  for (const Point2& p : line) {
    if (!line_.empty() &&
        std::hypot(p.x_m - line_.back().x_m, p.y_m - line_.back().y_m) < kMinSegmentM) {
      continue;
    }
    if (line_.size() >= 2) {
      const Point2& a = line_[line_.size() - 2];
      const Point2& b = line_.back();
      const double e1x = b.x_m - a.x_m, e1y = b.y_m - a.y_m;
      const double e2x = p.x_m - b.x_m, e2y = p.y_m - b.y_m;
      const double c = cross(e1x, e1y, e2x, e2y);
      if (std::abs(c) <= 1e-12 * std::hypot(e1x, e1y) * std::hypot(e2x, e2y) &&
          e1x * e2x + e1y * e2y > 0) {
        line_.back() = p;
        continue;
      }
    }
    line_.push_back(p);
  }
  if (line_.size() < 2) throw InputError("a reference line needs two distinct points");
  // The normals blend over a whole segment, so a long straight next to a
  // finely drawn curve would turn slowly along all its length: cut it where
  // its neighbour's length from the bend, so the blend is as short on both
  // sides of every vertex.
  {
    std::vector<Point2> cut = {line_[0]};
    const auto len = [&](std::size_t i) {
      return std::hypot(line_[i + 1].x_m - line_[i].x_m, line_[i + 1].y_m - line_[i].y_m);
    };
    const auto at = [&](std::size_t i, double d) {  // d along segment i from its start
      const double f = d / len(i);
      return Point2{line_[i].x_m + f * (line_[i + 1].x_m - line_[i].x_m),
                    line_[i].y_m + f * (line_[i + 1].y_m - line_[i].y_m)};
    };
    for (std::size_t i = 0; i + 1 < line_.size(); ++i) {
      const double L = len(i);
      const double before = i > 0 ? len(i - 1) : L;                // neighbour at the start vertex
      const double after = i + 2 < line_.size() ? len(i + 1) : L;  // and at the end vertex
      const double c1 = i > 0 && L > 1.5 * before ? before : 0.0;
      const double c2 = i + 2 < line_.size() && L > 1.5 * after ? L - after : L;
      if (c1 > 0.0) cut.push_back(at(i, c1));
      // Two cuts closer than a quarter of the blend would leave a stub.
      if (c2 < L && c2 - c1 > 0.25 * std::min(before, after)) cut.push_back(at(i, c2));
      cut.push_back(line_[i + 1]);
    }
    line_ = std::move(cut);
  }

  double arc = 0.0;
  for (std::size_t i = 0; i + 1 < line_.size(); ++i) {
    Segment s;
    s.ax = line_[i].x_m;
    s.ay = line_[i].y_m;
    s.ex = line_[i + 1].x_m - s.ax;
    s.ey = line_[i + 1].y_m - s.ay;
    s.length_m = std::hypot(s.ex, s.ey);
    s.ux = s.ex / s.length_m;
    s.uy = s.ey / s.length_m;
    s.x0_m = arc - origin_arc_m;
    s.anchor_x = s.ax - s.x0_m * s.ux;
    s.anchor_y = s.ay - s.x0_m * s.uy;
    arc += s.length_m;
    segments_.push_back(s);
  }
  // Vertex normals: the bisector of the two segments' left normals.
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    Segment& s = segments_[i];
    const double nx = -s.uy, ny = s.ux;
    const auto blend = [&](const Segment& o, double* mx, double* my) {
      const double bx = nx - o.uy, by = ny + o.ux;
      const double len = std::hypot(bx, by);
      *mx = len > 1e-12 ? bx / len : nx;
      *my = len > 1e-12 ? by / len : ny;
    };
    s.m0x = nx;
    s.m0y = ny;
    s.m1x = nx;
    s.m1y = ny;
    if (i > 0) blend(segments_[i - 1], &s.m0x, &s.m0y);
    if (i + 1 < segments_.size()) blend(segments_[i + 1], &s.m1x, &s.m1y);
    s.bent = s.m0x != s.m1x || s.m0y != s.m1y || s.m0x != nx || s.m0y != ny;
  }
  start_x_m_ = -origin_arc_m;
  end_x_m_ = arc - origin_arc_m;
  buildGrid();
}

double RoadFrame::solveT(const Segment& s, double px, double py) const {
  const double qx = px - s.ax, qy = py - s.ay;
  if (!s.bent) return (qx * s.ux + qy * s.uy) / s.length_m;
  // p - P(t) parallel to N(t), P(t) = A + t e, N(t) = m0 + t (m1 - m0):
  // cross(N(t), q - t e) = 0 is quadratic in t.
  const double bx = s.m1x - s.m0x, by = s.m1y - s.m0y;
  const double a2 = -cross(bx, by, s.ex, s.ey);
  const double b1 = cross(bx, by, qx, qy) - cross(s.m0x, s.m0y, s.ex, s.ey);
  const double c0 = cross(s.m0x, s.m0y, qx, qy);
  const double linear = b1 != 0.0 ? -c0 / b1 : 0.0;
  if (std::abs(a2) < 1e-12 * std::max(1.0, std::abs(b1))) return linear;
  const double disc = b1 * b1 - 4 * a2 * c0;
  if (disc < 0) return linear;
  const double sq = std::sqrt(disc);
  // Numerically stable roots; the one near the segment is the projection
  // (the other lies where the blended normals cross, a curvature radius away).
  const double qq = -0.5 * (b1 + std::copysign(sq, b1));
  const double r1 = qq / a2;
  const double r2 = qq != 0.0 ? c0 / qq : r1;
  return std::abs(r1 - 0.5) < std::abs(r2 - 0.5) ? r1 : r2;
}

RoadPoint RoadFrame::onSegment(const Segment& s, double px, double py, double* t_out) const {
  if (!s.bent) {
    const double dx = px - s.anchor_x, dy = py - s.anchor_y;
    if (t_out) *t_out = ((px - s.ax) * s.ux + (py - s.ay) * s.uy) / s.length_m;
    return {dx * s.ux + dy * s.uy, s.ux * dy - s.uy * dx};
  }
  const double t = solveT(s, px, py);
  if (t_out) *t_out = t;
  const double nx = s.m0x + t * (s.m1x - s.m0x), ny = s.m0y + t * (s.m1y - s.m0y);
  const double len = std::hypot(nx, ny);
  const double cx = s.ax + t * s.ex, cy = s.ay + t * s.ey;
  return {s.x0_m + t * s.length_m, ((px - cx) * nx + (py - cy) * ny) / len};
}

std::size_t RoadFrame::segmentAt(double arc_x) const {
  if (segments_.size() == 1) return 0;
  const auto it = std::upper_bound(segments_.begin(), segments_.end(), arc_x,
                                   [](double x, const Segment& s) { return x < s.x0_m; });
  return it == segments_.begin() ? 0 : static_cast<std::size_t>(it - segments_.begin()) - 1;
}

RoadPoint RoadFrame::toRoad(double x_m, double y_m) const {
  RoadPoint r = toRoadArc(x_m, y_m, false);
  if (!knots_.empty()) r.x_m = toDistance(r.x_m);
  return r;
}

RoadPoint RoadFrame::toRoadByScan(double x_m, double y_m) const {
  RoadPoint r = toRoadArc(x_m, y_m, true);
  if (!knots_.empty()) r.x_m = toDistance(r.x_m);
  return r;
}

double RoadFrame::distance2(std::size_t i, double px, double py) const {
  const Segment& s = segments_[i];
  const double qx = px - s.ax, qy = py - s.ay;
  const double t = std::clamp((qx * s.ux + qy * s.uy) / s.length_m, 0.0, 1.0);
  const double dx = qx - t * s.ex, dy = qy - t * s.ey;
  return dx * dx + dy * dy;
}

std::size_t RoadFrame::nearestByScan(double px, double py) const {
  std::size_t best = 0;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    const double d2 = distance2(i, px, py);
    if (d2 < best_d2) {
      best_d2 = d2;
      best = i;
    }
  }
  return best;
}

std::size_t RoadFrame::nearestByGrid(double px, double py) const {
  const Grid& g = grid_;
  const auto cellOf = [&](double v, double v0, long n) {
    const double c = std::floor((v - v0) / g.cell_m);
    return static_cast<long>(std::clamp(c, 0.0, static_cast<double>(n - 1)));
  };
  const long cx = cellOf(px, g.x0, g.nx), cy = cellOf(py, g.y0, g.ny);
  std::size_t best = segments_.size();
  double best_d2 = std::numeric_limits<double>::infinity();
  const auto visit = [&](long ix, long iy) {
    if (ix < 0 || iy < 0 || ix >= g.nx || iy >= g.ny) return;
    const std::size_t c = static_cast<std::size_t>(iy * g.nx + ix);
    for (std::uint32_t k = g.first[c]; k < g.first[c + 1]; ++k) {
      const std::size_t i = g.items[k];
      const double d2 = distance2(i, px, py);
      if (d2 < best_d2 || (d2 == best_d2 && i < best)) {
        best_d2 = d2;
        best = i;
      }
    }
  };
  // Rings of cells around the point's (clamped) cell: every cell of ring
  // r + 1 lies at least r cells away, so once the best distance is below
  // that no segment outside can be nearer (or as near: ties go to the
  // lowest index, as in the scan).
  const long max_r = std::max({cx, cy, g.nx - 1 - cx, g.ny - 1 - cy});
  for (long r = 0; r <= max_r; ++r) {
    if (r > 0 && best < segments_.size()) {
      const double reach = static_cast<double>(r - 1) * g.cell_m;
      if (reach * reach > best_d2) break;
    }
    if (r == 0) {
      visit(cx, cy);
      continue;
    }
    for (long ix = cx - r; ix <= cx + r; ++ix) {
      visit(ix, cy - r);
      visit(ix, cy + r);
    }
    for (long iy = cy - r + 1; iy <= cy + r - 1; ++iy) {
      visit(cx - r, iy);
      visit(cx + r, iy);
    }
  }
  return best;
}

void RoadFrame::buildGrid() {
  grid_ = Grid{};
  constexpr std::size_t kScanBelow = 16;  // a scan of a few segments is as fast
  if (segments_.size() < kScanBelow) return;
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  double total_m = 0.0;
  for (const Segment& s : segments_) {
    x0 = std::min({x0, s.ax, s.ax + s.ex});
    x1 = std::max({x1, s.ax, s.ax + s.ex});
    y0 = std::min({y0, s.ay, s.ay + s.ey});
    y1 = std::max({y1, s.ay, s.ay + s.ey});
    total_m += s.length_m;
  }
  // Cells about a segment long, fewer than 16 per segment over the box.
  const double n = static_cast<double>(segments_.size());
  double cell = std::max(total_m / n, 1e-3);
  while (std::ceil((x1 - x0) / cell + 1) * std::ceil((y1 - y0) / cell + 1) > 16 * n) cell *= 2;
  Grid& g = grid_;
  g.x0 = x0;
  g.y0 = y0;
  g.cell_m = cell;
  g.nx = static_cast<long>(std::floor((x1 - x0) / cell)) + 1;
  g.ny = static_cast<long>(std::floor((y1 - y0) / cell)) + 1;
  const auto range = [&](const Segment& s, long* ix0, long* ix1, long* iy0, long* iy1) {
    const auto c = [&](double v, double v0, long nn) {
      return std::clamp(static_cast<long>(std::floor((v - v0) / cell)), 0L, nn - 1);
    };
    *ix0 = c(std::min(s.ax, s.ax + s.ex), x0, g.nx);
    *ix1 = c(std::max(s.ax, s.ax + s.ex), x0, g.nx);
    *iy0 = c(std::min(s.ay, s.ay + s.ey), y0, g.ny);
    *iy1 = c(std::max(s.ay, s.ay + s.ey), y0, g.ny);
  };
  std::vector<std::uint32_t> count(static_cast<std::size_t>(g.nx * g.ny) + 1, 0);
  for (const Segment& s : segments_) {
    long a, b, c, d;
    range(s, &a, &b, &c, &d);
    for (long iy = c; iy <= d; ++iy)
      for (long ix = a; ix <= b; ++ix) ++count[static_cast<std::size_t>(iy * g.nx + ix) + 1];
  }
  for (std::size_t i = 1; i < count.size(); ++i) count[i] += count[i - 1];
  g.first = count;
  g.items.resize(count.back());
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    long a, b, c, d;
    range(segments_[i], &a, &b, &c, &d);
    for (long iy = c; iy <= d; ++iy)
      for (long ix = a; ix <= b; ++ix)
        g.items[count[static_cast<std::size_t>(iy * g.nx + ix)]++] = static_cast<std::uint32_t>(i);
  }
}

RoadPoint RoadFrame::toRoadArc(double x_m, double y_m, bool scan) const {
  if (segments_.size() == 1) return onSegment(segments_[0], x_m, y_m, nullptr);
  // The segment nearest the point, then its neighbours while the projection
  // falls off its ends.
  std::size_t best =
      scan || grid_.first.empty() ? nearestByScan(x_m, y_m) : nearestByGrid(x_m, y_m);
  double t = 0.0;
  RoadPoint r = onSegment(segments_[best], x_m, y_m, &t);
  const auto beyondEnds = [&] {
    return (best == 0 && t < 0.0) || (best + 1 == segments_.size() && t > 1.0);
  };
  for (int moves = 0; moves < 4; ++moves) {
    if (t < 0.0 && best > 0) {
      --best;
    } else if (t > 1.0 && best + 1 < segments_.size()) {
      ++best;
    } else {
      break;
    }
    double t2 = 0.0;
    const RoadPoint r2 = onSegment(segments_[best], x_m, y_m, &t2);
    // Between two segments that both disown the point (the outside of a
    // corner is covered by blended normals, so this is the far inside of a
    // sharp one): keep the first answer.
    if ((t < 0.0 && t2 > 1.0) || (t > 1.0 && t2 < 0.0)) break;
    r = r2;
    t = t2;
  }
  // Beyond the ends the line continues straight, with the end's own normal.
  if (beyondEnds()) {
    const Segment& s = segments_[best];
    const double dx = x_m - s.anchor_x, dy = y_m - s.anchor_y;
    return {dx * s.ux + dy * s.uy, s.ux * dy - s.uy * dx};
  }
  return r;
}

Point2 RoadFrame::toNetwork(double x_road_m, double y_m) const {
  const double x_m = knots_.empty() ? x_road_m : toArc(x_road_m);
  const std::size_t i = segmentAt(x_m);
  const Segment& s = segments_[i];
  const bool beyond =
      (i == 0 && x_m < s.x0_m) || (i + 1 == segments_.size() && x_m > s.x0_m + s.length_m);
  if (!s.bent || beyond) {
    return {s.anchor_x + x_m * s.ux - y_m * s.uy, s.anchor_y + x_m * s.uy + y_m * s.ux};
  }
  const double t = (x_m - s.x0_m) / s.length_m;
  const double nx = s.m0x + t * (s.m1x - s.m0x), ny = s.m0y + t * (s.m1y - s.m0y);
  const double len = std::hypot(nx, ny);
  return {s.ax + t * s.ex + y_m * nx / len, s.ay + t * s.ey + y_m * ny / len};
}

double RoadFrame::directionRad(double x_road_m) const {
  const double x_m = knots_.empty() ? x_road_m : toArc(x_road_m);
  const std::size_t i = segmentAt(x_m);
  // The chord's direction, not the blended normal's: SUMO gives a vehicle
  // the direction of the lane segment it is on, and lanes are offsets of
  // these chords, so a car keeping its lane has heading 0 relative to the
  // road (and a lateral speed of 0), as it must.
  const Segment& s = segments_[i];
  return std::atan2(s.uy, s.ux);
}

double RoadFrame::chordDirectionRad(double x0_m, double x1_m) const {
  if (segments_.size() == 1) return std::atan2(segments_[0].uy, segments_[0].ux);
  const Point2 a = toNetwork(x0_m, 0.0), b = toNetwork(x1_m, 0.0);
  if (std::hypot(b.x_m - a.x_m, b.y_m - a.y_m) < 1e-9) return directionRad(x1_m);
  return std::atan2(b.y_m - a.y_m, b.x_m - a.x_m);
}

void RoadFrame::setDistance(std::vector<std::pair<double, double>> knots) {
  bool identity = true;
  for (std::size_t i = 1; i < knots.size(); ++i) {
    if (!(knots[i].first > knots[i - 1].first) || !(knots[i].second > knots[i - 1].second)) {
      throw InputError("road distance knots must increase");
    }
    identity =
        identity && knots[i].second - knots[i - 1].second == knots[i].first - knots[i - 1].first;
  }
  if (identity) {
    knots_.clear();
    return;
  }
  knots_ = std::move(knots);
  const double shift = toDistance(0.0);
  for (auto& k : knots_) k.second -= shift;
  start_x_m_ = toDistance(start_x_m_);
  end_x_m_ = toDistance(end_x_m_);
}

namespace {

// Piecewise-linear map through (from, to) knots, slope 1 beyond the ends.
template <class From, class To>
double remap(const std::vector<std::pair<double, double>>& k, double v, From from, To to) {
  if (v <= from(k.front())) return to(k.front()) + (v - from(k.front()));
  if (v >= from(k.back())) return to(k.back()) + (v - from(k.back()));
  const auto it =
      std::upper_bound(k.begin(), k.end(), v, [&](double x, const auto& p) { return x < from(p); });
  const auto& b = *it;
  const auto& a = *(it - 1);
  return to(a) + (v - from(a)) * (to(b) - to(a)) / (from(b) - from(a));
}

}  // namespace

double RoadFrame::toDistance(double arc_x) const {
  return remap(
      knots_, arc_x, [](const auto& p) { return p.first; }, [](const auto& p) { return p.second; });
}

double RoadFrame::toArc(double x) const {
  return remap(
      knots_, x, [](const auto& p) { return p.second; }, [](const auto& p) { return p.first; });
}

}  // namespace iaknn::sim
