#include "eval/renderer.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/write_failure.h"

namespace iaknn::eval {
namespace {

using Bgr = std::array<std::uint8_t, 3>;

cv::Scalar scalar(const Bgr& c) { return cv::Scalar(c[0], c[1], c[2]); }

// Vertices are passed to OpenCV in fixed point (1/8 px) so that vehicles and
// lines move smoothly between frames instead of snapping to whole pixels.
constexpr int kShift = 3;
constexpr double kOne = 1 << kShift;

const cv::Scalar kBackground(38, 52, 38);  // verge: dark green-grey, unlike the road
const cv::Scalar kMarking(235, 235, 235);
const cv::Scalar kHovMarking(255, 170, 0);  // azure diamonds and double line
const cv::Scalar kNeighbour(255, 255, 0);   // cyan outline and observed dots
const cv::Scalar kObserved(255, 255, 255);
const cv::Scalar kTruth(60, 230, 60);  // green; no model colour is green
const cv::Scalar kText(230, 230, 230);
const cv::Scalar kDimText(150, 150, 150);

// Model palette: no green (truth), yellow (host), cyan (neighbours) or white
// (observations), so every line on screen reads unambiguously.
const Bgr kModelPalette[] = {{255, 144, 30},  {0, 128, 255}, {60, 60, 255},   {255, 90, 200},
                             {180, 105, 255}, {0, 90, 160},  {200, 200, 120}, {160, 160, 160}};

constexpr double kMarkingWidthM = 0.15;
constexpr double kDashM = 3.0, kDashPeriodM = 12.0;  // US freeway: 10 ft stripe, 40 ft cycle
constexpr double kHovLineOffsetM = 0.3;              // half the gap of the HOV double line
constexpr double kDiamondSpacingM = 60.0;
constexpr double kJunctionGapM = 10.0;  // lane end to next lane start: I-80 lane drop is 8 m
constexpr int kEllipseEvery = 10;       // 1σ/2σ ellipses every 10th future frame (1 s at 10 Hz)

// Layout: HUD band on top, legend band at the bottom, road in between.
constexpr int kHudPx = 46;
constexpr int kLegendPx = 46;
constexpr int kTileGapPx = 10;
constexpr double kBandPadM = 3.0;  // verge above and below the road in a strip
constexpr int kMaxTiles = 4;
constexpr int kMinWidthPx = 160, kMinHeightPx = 120;

const auto kFont = cv::FONT_HERSHEY_SIMPLEX;

// A world polyline (or polygon) with its x extent, for culling.
struct WorldPoly {
  std::vector<cv::Point2d> pts;
  double xmin = 0.0, xmax = 0.0;
};

WorldPoly makePoly(std::vector<cv::Point2d> pts) {
  WorldPoly p;
  p.pts = std::move(pts);
  p.xmin = 1e300;
  p.xmax = -1e300;
  for (const auto& q : p.pts) {
    p.xmin = std::min(p.xmin, q.x);
    p.xmax = std::max(p.xmax, q.x);
  }
  return p;
}

// The static road in world coordinates, built once from the lane geometry.
struct Road {
  std::vector<WorldPoly> surface;       // lane polygons and junction bridges
  std::vector<WorldPoly> white_lines;   // dashes and edge lines (open)
  std::vector<WorldPoly> hov_lines;     // HOV double line (open)
  std::vector<WorldPoly> hov_diamonds;  // closed
  bool any_hov = false;
};

bool isHovLane(const sim::LaneShape& l) {
  const auto has = [&](const char* c) {
    return std::find(l.allowed.begin(), l.allowed.end(), c) != l.allowed.end();
  };
  return has("hov") && !has("passenger");
}

// The renderer draws in the road frame: a curved road is drawn straightened
// along its reference line, so the strips of the fixed view follow the road.
const std::vector<sim::Point2>& roadShape(const sim::LaneShape& l) {
  return l.road_shape.empty() ? l.shape : l.road_shape;
}

std::vector<cv::Point2d> centreLine(const sim::LaneShape& l) {
  std::vector<cv::Point2d> c;
  for (const auto& p : roadShape(l)) {
    const cv::Point2d q(p.x_m, p.y_m);
    if (c.empty() || cv::norm(q - c.back()) > 1e-6) c.push_back(q);
  }
  return c;
}

cv::Point2d leftNormal(const cv::Point2d& a, const cv::Point2d& b) {
  const cv::Point2d t = b - a;
  const double len = cv::norm(t);
  return len > 0 ? cv::Point2d(-t.y / len, t.x / len) : cv::Point2d(0, 1);
}

// Polyline offset by d to the left (d < 0: right), mitred at the vertices.
std::vector<cv::Point2d> offsetLine(const std::vector<cv::Point2d>& c, double d) {
  std::vector<cv::Point2d> out;
  const std::size_t n = c.size();
  for (std::size_t i = 0; i < n; ++i) {
    cv::Point2d nn;
    if (i == 0) {
      nn = leftNormal(c[0], c[1]);
    } else if (i + 1 == n) {
      nn = leftNormal(c[n - 2], c[n - 1]);
    } else {
      const cv::Point2d a = leftNormal(c[i - 1], c[i]), b = leftNormal(c[i], c[i + 1]);
      cv::Point2d m = a + b;
      const double len = cv::norm(m);
      m = len > 1e-9 ? m / len : b;
      nn = m / std::max(0.5, m.dot(a));
    }
    out.push_back(c[i] + nn * d);
  }
  return out;
}

// Dashes world-anchored by x (phase0 = x of the line start) so that they do
// not crawl when the follow camera moves, and continue across edges.
void addDashes(const std::vector<cv::Point2d>& line, double phase0, std::vector<WorldPoly>* out) {
  double s = phase0;
  for (std::size_t i = 1; i < line.size(); ++i) {
    const cv::Point2d a = line[i - 1], b = line[i];
    const double len = cv::norm(b - a);
    const double sa = s, sb = s + len;
    for (double k = std::floor(sa / kDashPeriodM); k * kDashPeriodM < sb; k += 1.0) {
      const double d0 = std::max(sa, k * kDashPeriodM),
                   d1 = std::min(sb, k * kDashPeriodM + kDashM);
      if (d1 <= d0) continue;
      out->push_back(makePoly({a + (b - a) * ((d0 - sa) / len), a + (b - a) * ((d1 - sa) / len)}));
    }
    s = sb;
  }
}

// Point and direction at arc length s along a polyline.
bool pointAt(const std::vector<cv::Point2d>& c, double s, cv::Point2d* p, cv::Point2d* dir) {
  for (std::size_t i = 1; i < c.size(); ++i) {
    const double len = cv::norm(c[i] - c[i - 1]);
    if (s <= len) {
      *dir = (c[i] - c[i - 1]) / len;
      *p = c[i - 1] + *dir * s;
      return true;
    }
    s -= len;
  }
  return false;
}

double polyLength(const std::vector<cv::Point2d>& c) {
  double s = 0;
  for (std::size_t i = 1; i < c.size(); ++i) s += cv::norm(c[i] - c[i - 1]);
  return s;
}

Road buildRoad(const sim::LaneGeometry& geo) {
  Road road;
  struct Lane {
    const sim::LaneShape* shape;
    std::vector<cv::Point2d> c;
    bool hov;
    bool leftmost = false, rightmost = false;
  };
  std::vector<Lane> lanes;
  for (const auto& l : geo.lanes) {
    Lane lane{&l, centreLine(l), isHovLane(l)};
    if (lane.c.size() < 2 || !(l.width_m > 0)) continue;
    road.any_hov = road.any_hov || lane.hov;
    lanes.push_back(std::move(lane));
  }
  std::map<std::string, std::vector<Lane*>> by_edge;
  for (auto& l : lanes) by_edge[l.shape->edge_id].push_back(&l);
  for (auto& [edge, ls] : by_edge) {
    std::sort(ls.begin(), ls.end(),
              [](const Lane* a, const Lane* b) { return a->shape->index < b->shape->index; });
    ls.front()->rightmost = true;
    ls.back()->leftmost = true;
    // Lane surfaces.
    for (const Lane* l : ls) {
      const double hw = l->shape->width_m / 2;
      std::vector<cv::Point2d> poly = offsetLine(l->c, hw);
      const auto right = offsetLine(l->c, -hw);
      poly.insert(poly.end(), right.rbegin(), right.rend());
      road.surface.push_back(makePoly(std::move(poly)));
    }
    // Boundaries between adjacent lanes: dashed, or the HOV double line.
    for (std::size_t k = 0; k + 1 < ls.size(); ++k) {
      const Lane& r = *ls[k];
      const Lane& l = *ls[k + 1];
      if (r.hov != l.hov) {
        const double b = r.shape->width_m / 2;
        road.hov_lines.push_back(makePoly(offsetLine(r.c, b + kHovLineOffsetM)));
        road.hov_lines.push_back(makePoly(offsetLine(r.c, b - kHovLineOffsetM)));
      } else {
        addDashes(offsetLine(r.c, r.shape->width_m / 2), r.c.front().x, &road.white_lines);
      }
    }
    road.white_lines.push_back(
        makePoly(offsetLine(ls.front()->c, -ls.front()->shape->width_m / 2)));
    road.white_lines.push_back(makePoly(offsetLine(ls.back()->c, ls.back()->shape->width_m / 2)));
  }
  // HOV diamonds along the lane centre.
  for (const Lane& l : lanes) {
    if (!l.hov) continue;
    const double len = polyLength(l.c);
    for (double s = kDiamondSpacingM / 2; s + 5 < len; s += kDiamondSpacingM) {
      cv::Point2d p, d;
      if (!pointAt(l.c, s, &p, &d)) break;
      const cv::Point2d n(-d.y, d.x);
      road.hov_diamonds.push_back(makePoly({p + d * 2.5, p + n * 0.7, p - d * 2.5, p - n * 0.7}));
    }
  }
  // The geometry has no junction-internal lanes, so there is a gap of a few
  // metres where edges meet (merge, diverge). Bridge each lane end to a lane
  // start just ahead of it and in line with it.
  for (const Lane& a : lanes) {
    const cv::Point2d e = a.c.back();
    const cv::Point2d de =
        (a.c.back() - a.c[a.c.size() - 2]) / cv::norm(a.c.back() - a.c[a.c.size() - 2]);
    const cv::Point2d ne(-de.y, de.x);
    for (const Lane& b : lanes) {
      if (&a == &b) continue;
      const cv::Point2d s = b.c.front();
      const double ahead = (s - e).dot(de), side = (s - e).dot(ne);
      if (ahead <= 1e-6 || ahead > kJunctionGapM || std::abs(side) > a.shape->width_m / 2) continue;
      const cv::Point2d ns = leftNormal(b.c[0], b.c[1]);
      const double ha = a.shape->width_m / 2, hb = b.shape->width_m / 2;
      road.surface.push_back(makePoly({e + ne * ha, s + ns * hb, s - ns * hb, e - ne * ha}));
      if (a.leftmost && b.leftmost)
        road.white_lines.push_back(makePoly({e + ne * ha, s + ns * hb}));
      if (a.rightmost && b.rightmost)
        road.white_lines.push_back(makePoly({e - ne * ha, s - ns * hb}));
    }
  }
  return road;
}

// y extent of the road within x in [x0, x1] (segments clipped to the range).
bool roadYRange(const sim::LaneGeometry& geo, double x0, double x1, double* ymin, double* ymax) {
  bool any = false;
  *ymin = 1e300;
  *ymax = -1e300;
  for (const auto& l : geo.lanes) {
    const auto& shape = roadShape(l);
    for (std::size_t i = 1; i < shape.size(); ++i) {
      const auto& a = shape[i - 1];
      const auto& b = shape[i];
      const double lo = std::max(x0, std::min(a.x_m, b.x_m)),
                   hi = std::min(x1, std::max(a.x_m, b.x_m));
      if (lo > hi) continue;
      const auto yAt = [&](double x) {
        return b.x_m == a.x_m ? a.y_m : a.y_m + (b.y_m - a.y_m) * (x - a.x_m) / (b.x_m - a.x_m);
      };
      for (double x : {lo, hi}) {
        *ymin = std::min(*ymin, yAt(x) - l.width_m / 2);
        *ymax = std::max(*ymax, yAt(x) + l.width_m / 2);
      }
      any = true;
    }
  }
  return any;
}

// One camera: a rectangle of the image showing network x from x0_m at a
// scale of px_per_m, y flipped (left of travel is up), y = yc_m mid-height.
//
// The map view's camera instead maps road points through the road frame to
// SUMO's coordinates (north up), centred on (mx0, my0): the road as it lies.
struct Tile {
  cv::Rect rect;
  double x0_m = 0.0;
  double yc_m = 0.0;
  double px_per_m = 1.0;
  const sim::RoadFrame* map = nullptr;
  double mx0 = 0.0, my0 = 0.0, x1_m = 0.0;  // map view: centre, road x range end

  double u(double x) const { return (x - x0_m) * px_per_m; }
  double v(double y) const { return rect.height * 0.5 - (y - yc_m) * px_per_m; }
  double xEnd() const { return map ? x1_m : x0_m + rect.width / px_per_m; }
  // Pixel (fractional) of a road point.
  cv::Point2d px(double x, double y) const {
    if (!map) return {u(x), v(y)};
    const sim::Point2 q = map->toNetwork(x, y);
    return {rect.width * 0.5 + (q.x_m - mx0) * px_per_m,
            rect.height * 0.5 - (q.y_m - my0) * px_per_m};
  }
  cv::Point fixed(double x, double y) const {
    const cv::Point2d q = px(x, y);
    return {static_cast<int>(std::lround(q.x * kOne)), static_cast<int>(std::lround(q.y * kOne))};
  }
  cv::Point fixed(const cv::Point2d& p) const { return fixed(p.x, p.y); }
  cv::Point fixed(const sim::Point2& p) const { return fixed(p.x_m, p.y_m); }
};

int markingPx(double px_per_m) {
  return std::max(1, static_cast<int>(std::lround(kMarkingWidthM * px_per_m)));
}

void drawRoad(cv::Mat& img, const Tile& t, const Road& road) {
  const double margin = 1.0;
  const double x0 = t.x0_m - margin, x1 = t.xEnd() + margin;
  const auto visible = [&](const WorldPoly& p) { return p.xmax >= x0 && p.xmin <= x1; };
  std::vector<cv::Point> px;
  const auto map = [&](const WorldPoly& p) {
    px.clear();
    for (const auto& q : p.pts) px.push_back(t.fixed(q));
    return &px;
  };
  const int thick = markingPx(t.px_per_m);
  const cv::Scalar road_colour = scalar(Renderer::roadColour());
  for (const auto& p : road.surface) {
    if (!visible(p)) continue;
    const cv::Point* pts = map(p)->data();
    const int n = static_cast<int>(px.size());
    cv::fillPoly(img, &pts, &n, 1, road_colour, cv::LINE_8, kShift);
  }
  for (const auto& p : road.white_lines) {
    if (visible(p)) cv::polylines(img, *map(p), false, kMarking, thick, cv::LINE_AA, kShift);
  }
  for (const auto& p : road.hov_lines) {
    if (visible(p)) cv::polylines(img, *map(p), false, kHovMarking, thick, cv::LINE_AA, kShift);
  }
  for (const auto& p : road.hov_diamonds) {
    if (visible(p)) cv::polylines(img, *map(p), true, kHovMarking, thick, cv::LINE_AA, kShift);
  }
}

void vehicleCorners(const Tile& t, const RenderVehicle& v, cv::Point out[4]) {
  const double c = std::cos(v.heading_rad), s = std::sin(v.heading_rad);
  const double hl = v.length_m / 2, hw = v.width_m / 2;
  const double dl[4] = {hl, hl, -hl, -hl}, dw[4] = {hw, -hw, -hw, hw};
  for (int i = 0; i < 4; ++i) {
    out[i] = t.fixed(v.cx_m + dl[i] * c - dw[i] * s, v.cy_m + dl[i] * s + dw[i] * c);
  }
}

}  // namespace

std::array<double, 3> mapCovariance(const sim::RoadFrame& frame, const sim::Point2& p,
                                    const std::array<double, 3>& cov) {
  // R Σ Rᵀ, R the rotation by the road's direction at p.
  const double th = frame.directionRad(p.x_m), c = std::cos(th), s = std::sin(th);
  const double a = cov[0], b = cov[1], d = cov[2];
  return {c * c * a - 2 * c * s * b + s * s * d, c * s * (a - d) + (c * c - s * s) * b,
          s * s * a + 2 * c * s * b + c * c * d};
}

namespace {

int modelIndex(const RenderFrame& f, const std::string& model, int fallback) {
  const auto it = std::find(f.models.begin(), f.models.end(), model);
  return it == f.models.end() ? fallback : static_cast<int>(it - f.models.begin());
}

// 1σ and 2σ ellipses of a 2x2 covariance (σxx, σxy, σyy) at p.
void drawEllipses(cv::Mat& img, const Tile& t, const sim::Point2& p,
                  const std::array<double, 3>& cov, const cv::Scalar& colour) {
  const std::array<double, 3> m = t.map ? mapCovariance(*t.map, p, cov) : cov;
  const double a = m[0], b = m[1], c = m[2];
  if (!std::isfinite(a) || !std::isfinite(b) || !std::isfinite(c)) return;
  const double mid = (a + c) / 2, r = std::hypot((a - c) / 2, b);
  const double l1 = std::max(0.0, mid + r), l2 = std::max(0.0, mid - r);
  const double theta = 0.5 * std::atan2(2 * b, a - c);  // major axis, CCW from +x
  // The image y axis points down, so a CCW world angle is a negative image angle.
  const double angle_deg = -theta * 180.0 / M_PI;
  for (int k = 1; k <= 2; ++k) {
    const int ax =
        static_cast<int>(std::lround(std::max(1.0, k * std::sqrt(l1) * t.px_per_m) * kOne));
    const int ay =
        static_cast<int>(std::lround(std::max(1.0, k * std::sqrt(l2) * t.px_per_m) * kOne));
    cv::ellipse(img, t.fixed(p), {ax, ay}, angle_deg, 0, 360, colour, 1, cv::LINE_AA, kShift);
  }
}

// Everything that changes per frame and lives in the world.
void drawDynamic(cv::Mat& img, const Tile& t, const RenderFrame& f) {
  const double x0 = t.x0_m, x1 = t.xEnd();
  const auto visible = [&](const RenderVehicle& v) {
    const double r = 0.5 * std::hypot(v.length_m, v.width_m) + 1.0;
    return v.cx_m + r >= x0 && v.cx_m - r <= x1;
  };
  cv::Point q[4];
  const RenderVehicle* host = nullptr;
  for (const auto& v : f.vehicles) {
    if (f.has_focus && v.id == f.focus.host_id) {
      host = &v;
      continue;
    }
    if (!visible(v)) continue;
    vehicleCorners(t, v, q);
    cv::fillConvexPoly(img, q, 4, scalar(Renderer::classColour(v.vclass, v.hov)), cv::LINE_8,
                       kShift);
  }
  if (!f.has_focus) return;
  const RenderFocus& focus = f.focus;
  for (const auto& v : f.vehicles) {
    if (!visible(v) || std::find(focus.neighbour_ids.begin(), focus.neighbour_ids.end(), v.id) ==
                           focus.neighbour_ids.end()) {
      continue;
    }
    vehicleCorners(t, v, q);
    const cv::Point* pts = q;
    const int n = 4;
    cv::polylines(img, &pts, &n, 1, true, kNeighbour, 2, cv::LINE_8, kShift);
  }
  const int dot = static_cast<int>(2 * kOne);
  for (const auto& p : focus.observed_history) {
    cv::circle(img, t.fixed(p), dot, kObserved, cv::FILLED, cv::LINE_AA, kShift);
  }
  for (const auto& p : focus.neighbour_observed) {
    cv::circle(img, t.fixed(p), dot, kNeighbour, cv::FILLED, cv::LINE_AA, kShift);
  }
  std::vector<cv::Point> px;
  const auto line = [&](const std::vector<sim::Point2>& pts, const cv::Scalar& colour,
                        int thickness) {
    px.clear();
    for (const auto& p : pts) px.push_back(t.fixed(p));
    if (px.size() >= 2) cv::polylines(img, px, false, colour, thickness, cv::LINE_AA, kShift);
  };
  // Truth as a wide band under the predictions: a good prediction lies on
  // it and both stay visible.
  line(focus.truth_future, kTruth, 5);
  line(focus.planned_path, scalar(Renderer::egoColour()), 3);
  for (std::size_t i = 0; i < focus.predictions.size(); ++i) {
    const RenderPrediction& p = focus.predictions[i];
    const cv::Scalar colour =
        scalar(Renderer::modelColour(modelIndex(f, p.model, static_cast<int>(i))));
    line(p.mean, colour, 2);
    const std::size_t n = std::min(p.mean.size(), p.cov.size());
    for (std::size_t k = 0; k < n; ++k) {
      if ((k + 1) % kEllipseEvery == 0 || k + 1 == n) {
        drawEllipses(img, t, p.mean[k], p.cov[k], colour);
      }
    }
  }
  // The host last, on top of its own predictions: it is what the frame is about.
  if (host != nullptr && visible(*host)) {
    vehicleCorners(t, *host, q);
    cv::fillConvexPoly(img, q, 4,
                       scalar(focus.ego ? Renderer::egoColour() : Renderer::hostColour()),
                       cv::LINE_8, kShift);
  }
}

// Legend icon + label at (x, baseline); returns the x after it.
int legendItem(cv::Mat& img, int x, int baseline, const std::string& label,
               const std::function<void(cv::Mat&, cv::Rect)>& icon) {
  const cv::Rect box(x, baseline - 10, 20, 10);
  icon(img, box);
  cv::putText(img, label, {x + 25, baseline}, kFont, 0.45, kText, 1, cv::LINE_AA);
  int base = 0;
  return x + 25 + cv::getTextSize(label, kFont, 0.45, 1, &base).width + 16;
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace

struct Renderer::Impl {
  Road road;
  std::vector<Tile> tiles;  // fixed view
  double tile_len_m = 0.0;
  cv::Mat fixed_background;  // road, tile labels and static legend, drawn once
  cv::Mat legend_band;       // static legend row (follow view copies it in)
};

namespace {

// Refuses options no frame can be drawn with.
void validate(const RenderOptions& o) {
  if (o.view == RenderView::kMap && !o.road_frame) {
    throw InputError("the map view needs the network's road frame (RenderOptions::road_frame)");
  }
  if (o.width_px < kMinWidthPx || o.height_px < kMinHeightPx || o.width_px > 8192 ||
      o.height_px > 8192) {
    throw InputError("video size " + std::to_string(o.width_px) + "x" +
                     std::to_string(o.height_px) + " is outside " + std::to_string(kMinWidthPx) +
                     "x" + std::to_string(kMinHeightPx) + " .. 8192x8192");
  }
  if (!std::isfinite(o.view_start_m) || !std::isfinite(o.view_end_m) ||
      o.view_end_m <= o.view_start_m) {
    throw InputError("render view x range [" + std::to_string(o.view_start_m) + ", " +
                     std::to_string(o.view_end_m) + "] m is empty");
  }
  if (!(o.follow_span_m > 0) || !std::isfinite(o.follow_span_m)) {
    throw InputError("render follow span " + std::to_string(o.follow_span_m) + " m must be > 0");
  }
  if (!(o.fps > 0) || !std::isfinite(o.fps)) {
    throw InputError("render fps " + std::to_string(o.fps) + " must be > 0");
  }
}

// The static legend row: vehicles, observations, truth, the HOV lane.
cv::Mat legendBand(int W, bool any_hov, bool closed_loop) {
  cv::Mat b(kLegendPx, W, CV_8UC3, kBackground);
  const int y = kLegendPx - 9;
  const auto box = [](const Bgr& c) {
    return [c](cv::Mat& m, cv::Rect r) { cv::rectangle(m, r, scalar(c), cv::FILLED); };
  };
  int x = 8;
  if (closed_loop) {
    x = legendItem(b, x, y, "ego", box(Renderer::egoColour()));
    x = legendItem(b, x, y, "planned path", [](cv::Mat& m, cv::Rect r) {
      cv::line(m, {r.x, r.y + 5}, {r.x + r.width, r.y + 5}, scalar(Renderer::egoColour()), 3,
               cv::LINE_AA);
    });
  } else {
    x = legendItem(b, x, y, "host", box(Renderer::hostColour()));
  }
  x = legendItem(b, x, y, "neighbour", [](cv::Mat& m, cv::Rect r) {
    cv::rectangle(m, r, scalar(Renderer::classColour(VehicleClass::kCar, false)), cv::FILLED);
    cv::rectangle(m, r, kNeighbour, 2);
  });
  x = legendItem(b, x, y, "car", box(Renderer::classColour(VehicleClass::kCar, false)));
  x = legendItem(b, x, y, "HOV car", box(Renderer::classColour(VehicleClass::kCar, true)));
  x = legendItem(b, x, y, "truck", box(Renderer::classColour(VehicleClass::kTruck, false)));
  x = legendItem(b, x, y, "motorcycle",
                 box(Renderer::classColour(VehicleClass::kMotorcycle, false)));
  x = legendItem(b, x, y, "observed", [](cv::Mat& m, cv::Rect r) {
    for (int i = 0; i < 3; ++i)
      cv::circle(m, {r.x + 3 + 7 * i, r.y + 5}, 2, kObserved, cv::FILLED, cv::LINE_AA);
  });
  x = legendItem(b, x, y, "truth", [](cv::Mat& m, cv::Rect r) {
    cv::line(m, {r.x, r.y + 5}, {r.x + r.width, r.y + 5}, kTruth, 2, cv::LINE_AA);
  });
  if (any_hov) {
    legendItem(b, x, y, "HOV lane", [](cv::Mat& m, cv::Rect r) {
      const cv::Point c(r.x + 10, r.y + 5);
      const std::vector<cv::Point> d = {c + cv::Point(-9, 0), c + cv::Point(0, 4),
                                        c + cv::Point(9, 0), c + cv::Point(0, -4)};
      cv::polylines(m, d, true, kHovMarking, 1, cv::LINE_AA);
    });
  }
  return b;
}

}  // namespace

namespace {

// The fixed view. A 640 m x ~25 m road across 1280 px would be a 2 px/m
// sliver, so the x range is cut into n equal strips stacked top to bottom
// (like lines of text), n in 1..4 chosen for the largest scale at 1:1 aspect
// that fits between the HUD and the legend.
std::vector<Tile> stripTiles(const sim::LaneGeometry& lanes, const RenderOptions& o,
                             double* tile_len_m) {
  const int W = o.width_px, H = o.height_px;
  std::vector<Tile> tiles;
  double ymin = 0.0, ymax = 0.0;
  if (!roadYRange(lanes, o.view_start_m, o.view_end_m, &ymin, &ymax)) {
    ymin = -11.1;  // no road in view: a three-lane-high strip of verge
    ymax = 0.0;
  }
  const double band_m = ymax - ymin + 2 * kBandPadM;
  const double range_m = o.view_end_m - o.view_start_m;
  const int avail_px = H - kHudPx - kLegendPx;
  int best_n = 1;
  double best_s = 0.0;
  for (int n = 1; n <= kMaxTiles; ++n) {
    const double s = std::min(W * n / range_m, (avail_px - (n - 1) * kTileGapPx) / (n * band_m));
    if (s > best_s * 1.0001) {
      best_s = s;
      best_n = n;
    }
  }
  *tile_len_m = range_m / best_n;
  const int tile_w = std::min(W, static_cast<int>(std::lround(*tile_len_m * best_s)));
  const int tile_h = std::max(1, std::min(avail_px, static_cast<int>(std::floor(band_m * best_s))));
  const int stack_h = best_n * tile_h + (best_n - 1) * kTileGapPx;
  const int top = kHudPx + std::max(0, (avail_px - stack_h) / 2);
  for (int k = 0; k < best_n; ++k) {
    Tile t;
    t.rect = cv::Rect((W - tile_w) / 2, top + k * (tile_h + kTileGapPx), tile_w, tile_h);
    t.x0_m = o.view_start_m + k * *tile_len_m;
    t.yc_m = (ymin + ymax) / 2;
    t.px_per_m = best_s;
    tiles.push_back(t);
  }

  return tiles;
}

// The map view: one camera over the road of [view_start_m, view_end_m] as it
// lies in SUMO's coordinates, north up, at the largest scale that fits.
Tile mapTile(const sim::LaneGeometry& lanes, const RenderOptions& o) {
  const sim::RoadFrame& frame = *o.road_frame;
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const auto& l : lanes.lanes) {
    for (const auto& p : roadShape(l)) {
      if (p.x_m < o.view_start_m || p.x_m > o.view_end_m) continue;
      const sim::Point2 q = frame.toNetwork(p.x_m, p.y_m);
      const double pad = l.width_m;
      x0 = std::min(x0, q.x_m - pad);
      x1 = std::max(x1, q.x_m + pad);
      y0 = std::min(y0, q.y_m - pad);
      y1 = std::max(y1, q.y_m + pad);
    }
  }
  if (!(x1 > x0) || !(y1 > y0)) {  // no road in view: the reference line's ends
    const sim::Point2 a = frame.toNetwork(o.view_start_m, 0.0),
                      b = frame.toNetwork(o.view_end_m, 0.0);
    x0 = std::min(a.x_m, b.x_m) - 20;
    x1 = std::max(a.x_m, b.x_m) + 20;
    y0 = std::min(a.y_m, b.y_m) - 20;
    y1 = std::max(a.y_m, b.y_m) + 20;
  }
  Tile t;
  const int avail_px = o.height_px - kHudPx - kLegendPx;
  t.rect = cv::Rect(0, kHudPx, o.width_px, avail_px);
  t.map = &frame;
  t.px_per_m = std::min(o.width_px / (x1 - x0), avail_px / (y1 - y0));
  t.mx0 = (x0 + x1) / 2;
  t.my0 = (y0 + y1) / 2;
  t.x0_m = o.view_start_m;
  t.x1_m = o.view_end_m;
  return t;
}

}  // namespace

Renderer::Renderer(const sim::LaneGeometry& lanes, RenderOptions options)
    : impl_(std::make_unique<Impl>()), options_(options) {
  const RenderOptions& o = options_;
  validate(o);
  impl_->road = buildRoad(lanes);
  const int W = o.width_px, H = o.height_px;

  if (o.view == RenderView::kMap) {
    impl_->tiles = {mapTile(lanes, o)};
    impl_->tile_len_m = o.view_end_m - o.view_start_m;
  } else {
    impl_->tiles = stripTiles(lanes, o, &impl_->tile_len_m);
  }

  impl_->legend_band = legendBand(W, impl_->road.any_hov, o.closed_loop);

  impl_->fixed_background = cv::Mat(H, W, CV_8UC3, kBackground);
  for (const Tile& t : impl_->tiles) {
    cv::Mat roi = impl_->fixed_background(t.rect);
    drawRoad(roi, t, impl_->road);
    const std::string label = fmt("x %.0f", t.x0_m) + fmt(" - %.0f m", t.x0_m + impl_->tile_len_m) +
                              (t.map ? " of road, as it lies (north up)" : "");
    cv::putText(roi, label, {4, 12}, kFont, 0.38, kDimText, 1, cv::LINE_AA);
  }
  impl_->legend_band.copyTo(impl_->fixed_background(cv::Rect(0, H - kLegendPx, W, kLegendPx)));
}

Renderer::~Renderer() = default;

namespace {

const RenderVehicle* followedHost(const RenderFrame& f) {
  if (!f.has_focus) return nullptr;
  for (const auto& v : f.vehicles) {
    if (v.id == f.focus.host_id) return &v;
  }
  return nullptr;
}

Tile followTile(const RenderOptions& o, const RenderVehicle& host) {
  Tile t;
  t.rect = cv::Rect(0, 0, o.width_px, o.height_px);
  t.px_per_m = o.width_px / o.follow_span_m;
  t.x0_m = host.cx_m - (o.width_px * 0.5) / t.px_per_m;
  t.yc_m = host.cy_m;
  return t;
}

void drawHud(cv::Mat& img, const RenderFrame& f, const RenderOptions& o) {
  std::string l1 = fmt("t %.1f s", f.time_s);
  if (!f.scenario.empty()) l1 += "   " + f.scenario;
  if (!f.sensor.empty()) l1 += "   sensor " + f.sensor;
  if (f.has_focus) {
    l1 += (f.focus.ego ? "   ego " : "   host ") + std::to_string(f.focus.host_id);
    if (f.focus.predicted_at_s >= 0) l1 += fmt("   predicted at t %.1f s", f.focus.predicted_at_s);
  }
  cv::putText(img, l1, {8, 18}, kFont, 0.5, kText, 1, cv::LINE_AA);
  if (f.rmse.empty()) return;
  int x = 8, base = 0;
  const int y = 39;
  cv::putText(img, "RMSE", {x, y}, kFont, 0.5, kText, 1, cv::LINE_AA);
  x += cv::getTextSize("RMSE", kFont, 0.5, 1, &base).width + 12;
  for (std::size_t i = 0; i < f.rmse.size(); ++i) {
    const ModelRmse& r = f.rmse[i];
    const int idx = modelIndex(f, r.model, -1);
    // Hershey fonts are ASCII only, so "no score yet" is "--" rather than "–".
    const std::string s =
        r.model + (std::isfinite(r.rmse_m) ? fmt(" %.2f m", r.rmse_m) : std::string(" --"));
    cv::putText(img, s, {x, y}, kFont, 0.5, idx >= 0 ? scalar(Renderer::modelColour(idx)) : kText,
                1, cv::LINE_AA);
    x += cv::getTextSize(s, kFont, 0.5, 1, &base).width + 18;
    if (x >= o.width_px) break;
  }
}

void drawModelLegend(cv::Mat& img, const RenderFrame& f, const RenderOptions& o) {
  int x = 8;
  const int y = o.height_px - kLegendPx + 15;
  for (std::size_t i = 0; i < f.models.size() && x < o.width_px; ++i) {
    const cv::Scalar c = scalar(Renderer::modelColour(static_cast<int>(i)));
    x = legendItem(img, x, y, f.models[i], [c](cv::Mat& m, cv::Rect r) {
      cv::line(m, {r.x, r.y + 5}, {r.x + r.width, r.y + 5}, c, 2, cv::LINE_AA);
    });
  }
  if (!f.models.empty() && x < o.width_px) {
    legendItem(img, x, y, "1 / 2 sigma", [](cv::Mat& m, cv::Rect r) {
      cv::ellipse(m, {r.x + 10, r.y + 5}, {5, 3}, 0, 0, 360, kText, 1, cv::LINE_AA);
      cv::ellipse(m, {r.x + 10, r.y + 5}, {10, 6}, 0, 0, 360, kText, 1, cv::LINE_AA);
    });
  }
}

}  // namespace

std::vector<std::uint8_t> Renderer::render(const RenderFrame& frame) {
  const RenderOptions& o = options_;
  std::vector<std::uint8_t> out(static_cast<std::size_t>(o.width_px) * o.height_px * 3);
  cv::Mat img(o.height_px, o.width_px, CV_8UC3, out.data());
  const RenderVehicle* host = o.view == RenderView::kFollow ? followedHost(frame) : nullptr;
  if (host != nullptr) {
    const Tile t = followTile(o, *host);
    // The follow camera moves every frame, so the road is drawn each time,
    // culled to the visible x range (a handful of polygons and dashes).
    img.setTo(kBackground);
    drawRoad(img, t, impl_->road);
    drawDynamic(img, t, frame);
    img(cv::Rect(0, 0, o.width_px, kHudPx)).setTo(kBackground);
    impl_->legend_band.copyTo(img(cv::Rect(0, o.height_px - kLegendPx, o.width_px, kLegendPx)));
  } else {
    impl_->fixed_background.copyTo(img);
    for (const Tile& t : impl_->tiles) {
      cv::Mat roi = img(t.rect);
      drawDynamic(roi, t, frame);
    }
  }
  drawHud(img, frame, o);
  drawModelLegend(img, frame, o);
  return out;
}

std::array<int, 2> Renderer::toPixel(const RenderFrame& frame, double x_m, double y_m) const {
  const RenderVehicle* host = options_.view == RenderView::kFollow ? followedHost(frame) : nullptr;
  Tile t;
  if (host != nullptr) {
    t = followTile(options_, *host);
  } else {
    const int n = static_cast<int>(impl_->tiles.size());
    const int k = std::clamp(
        static_cast<int>(std::floor((x_m - options_.view_start_m) / impl_->tile_len_m)), 0, n - 1);
    t = impl_->tiles[k];
  }
  const cv::Point2d q = t.px(x_m, y_m);
  return {t.rect.x + static_cast<int>(std::lround(q.x)),
          t.rect.y + static_cast<int>(std::lround(q.y))};
}

void Renderer::writePng(const RenderFrame& frame, const std::filesystem::path& path) {
  std::vector<std::uint8_t> px = render(frame);
  const cv::Mat img(options_.height_px, options_.width_px, CV_8UC3, px.data());
  std::vector<std::uint8_t> png;
  if (!cv::imencode(".png", img, png))
    throw RuntimeFailure("PNG encoding failed for '" + path.string() + "'");
  writeFileAtomically(path, std::string(png.begin(), png.end()));  // InputError names the path
}

std::array<std::uint8_t, 3> Renderer::hostColour() { return {0, 255, 255}; }  // saturated yellow
std::array<std::uint8_t, 3> Renderer::egoColour() { return {255, 0, 255}; }   // magenta
std::array<std::uint8_t, 3> Renderer::roadColour() { return {70, 70, 70}; }

std::array<std::uint8_t, 3> Renderer::classColour(VehicleClass c, bool hov) {
  switch (c) {
    case VehicleClass::kTruck:
      return {70, 150, 220};  // tan
    case VehicleClass::kMotorcycle:
      return {210, 120, 210};  // orchid
    case VehicleClass::kCar:
    default:
      return hov ? Bgr{150, 210, 130} : Bgr{200, 170, 140};  // pale green / grey-blue
  }
}

std::array<std::uint8_t, 3> Renderer::modelColour(int index) {
  constexpr int n = sizeof kModelPalette / sizeof kModelPalette[0];
  return kModelPalette[((index % n) + n) % n];
}

// ---------------------------------------------------------------------------

struct VideoWriter::Impl {
  cv::VideoWriter writer;
  std::filesystem::path tmp;
  int width = 0, height = 0;
  bool closed = false;
};

VideoWriter::VideoWriter(const std::filesystem::path& path, double fps, int width_px, int height_px)
    : impl_(std::make_unique<Impl>()), final_path_(path) {
  const std::string what = "cannot write video '" + path.string() + "'";
  if (!(fps > 0) || !std::isfinite(fps) || width_px <= 0 || height_px <= 0) {
    throw InputError(what + ": fps " + std::to_string(fps) + " and size " +
                     std::to_string(width_px) + "x" + std::to_string(height_px) +
                     " must be positive");
  }
  impl_->width = width_px;
  impl_->height = height_px;
  const std::filesystem::path dir =
      path.parent_path().empty() ? std::filesystem::path(".") : path.parent_path();
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    throw InputError(what + ": the directory '" + dir.string() + "' does not exist");
  }
  if (::access(dir.c_str(), W_OK) != 0) {
    throw InputError(what + ": the directory '" + dir.string() + "' is not writable");
  }
  if (!final_path_.has_extension()) final_path_ += ".mp4";
  // The temporary name keeps the extension: FFmpeg picks the container by it.
  static std::atomic<int> counter{0};
  const std::string tag = ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
  const std::string stem = final_path_.stem().string();
  const cv::Size size(width_px, height_px);
  impl_->tmp = dir / (stem + tag + final_path_.extension().string());
  impl_->writer.open(impl_->tmp.string(), cv::CAP_FFMPEG,
                     cv::VideoWriter::fourcc('a', 'v', 'c', '1'), fps, size, true);
  if (!impl_->writer.isOpened()) {
    std::filesystem::remove(impl_->tmp, ec);
    fallback_ = true;
    final_path_.replace_extension(".avi");
    impl_->tmp = dir / (stem + tag + ".avi");
    const int mjpg = cv::VideoWriter::fourcc('M', 'J', 'P', 'G');
    impl_->writer.open(impl_->tmp.string(), cv::CAP_FFMPEG, mjpg, fps, size, true);
    // OpenCV's own MJPEG writer needs no FFmpeg at all.
    if (!impl_->writer.isOpened())
      impl_->writer.open(impl_->tmp.string(), cv::CAP_OPENCV_MJPEG, mjpg, fps, size, true);
    if (!impl_->writer.isOpened()) {
      std::filesystem::remove(impl_->tmp, ec);
      throw InputError(what + ": neither H.264 MP4 (avc1) nor MJPG AVI could be opened in '" +
                       dir.string() + "'");
    }
  }
}

VideoWriter::~VideoWriter() {
  if (!impl_->closed) {
    impl_->writer.release();
    std::error_code ec;
    std::filesystem::remove(impl_->tmp, ec);
  }
}

void VideoWriter::write(const std::vector<std::uint8_t>& bgr) {
  if (impl_->closed)
    throw RuntimeFailure("VideoWriter::write() after close() on '" + final_path_.string() + "'");
  const std::size_t expected = static_cast<std::size_t>(impl_->width) * impl_->height * 3;
  if (bgr.size() != expected) {
    throw InputError("video frame for '" + final_path_.string() + "' has " +
                     std::to_string(bgr.size()) + " bytes, expected " +
                     std::to_string(impl_->width) + "x" + std::to_string(impl_->height) +
                     "x3 = " + std::to_string(expected));
  }
  const cv::Mat img(impl_->height, impl_->width, CV_8UC3, const_cast<std::uint8_t*>(bgr.data()));
  impl_->writer.write(img);
  ++frames_;
}

void VideoWriter::close() {
  if (impl_->closed) return;
  impl_->writer.release();  // flushes the encoder and writes the trailer
  impl_->closed = true;
  std::error_code ec;
  // OpenCV does not report FFmpeg's write errors: a video cut short by a
  // full disk lacks its index, and is caught by reading it back.
  if (frames_ > 0) {
    cv::VideoCapture back(impl_->tmp.string(), cv::CAP_ANY);
    const bool readable = back.isOpened() && back.get(cv::CAP_PROP_FRAME_COUNT) > 0;
    back.release();
    if (!readable) {
      const std::string message = writeFailureMessage(
          final_path_, "video", 0, "the finished file does not read back as a video", impl_->tmp);
      std::filesystem::remove(impl_->tmp, ec);
      throw RuntimeFailure(message);
    }
  }
  std::filesystem::rename(impl_->tmp, final_path_, ec);
  if (ec) {
    std::filesystem::remove(impl_->tmp, ec);
    throw RuntimeFailure("cannot move finished video to '" + final_path_.string() +
                         "': " + ec.message());
  }
}

}  // namespace iaknn::eval
