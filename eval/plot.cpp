#include "eval/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/atomic_file.h"
#include "core/error.h"

namespace iaknn::eval {
namespace {

const cv::Scalar kPalette[] = {{180, 119, 31}, {14, 127, 255}, {44, 160, 44},  {40, 39, 214},
                               {189, 103, 148}, {75, 86, 140}, {194, 119, 227}, {127, 127, 127}};

std::string tick(double v) {
  char b[32];
  std::snprintf(b, sizeof b, std::abs(v) >= 10 || v == std::floor(v) ? "%.0f" : "%.1f", v);
  return b;
}

double niceStep(double range) {
  const double raw = range / 6.0;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    if (raw <= m * mag) return m * mag;
  }
  return 10 * mag;
}

// A 2 px line from a to b, solid or dashed (8 px on, 6 px off). The dash
// pattern carries over from segment to segment through phase_px, so a
// series of many short segments still reads as dashed.
void strokeLine(cv::Mat& img, cv::Point a, cv::Point b, const cv::Scalar& col, bool dashed,
                double& phase_px) {
  if (!dashed) {
    cv::line(img, a, b, col, 2, cv::LINE_AA);
    return;
  }
  constexpr double kOn = 8, kPeriod = 14;
  const double dx = b.x - a.x, dy = b.y - a.y, len = std::hypot(dx, dy);
  double t = 0;
  while (t < len) {
    const double in_period = std::fmod(phase_px + t, kPeriod);
    const double run = in_period < kOn ? kOn - in_period : kPeriod - in_period;
    const double t1 = std::min(len, t + run);
    if (in_period < kOn) {
      const auto at = [&](double u) {
        return cv::Point(static_cast<int>(std::lround(a.x + dx * u / len)),
                         static_cast<int>(std::lround(a.y + dy * u / len)));
      };
      cv::line(img, at(t), at(t1), col, 2, cv::LINE_AA);
    }
    t = t1;
  }
  phase_px = std::fmod(phase_px + len, kPeriod);
}

void writePng(const std::filesystem::path& path, const cv::Mat& img) {
  // Encoded in memory and written through AtomicFile, which names a full
  // disk and leaves no partial file.
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", img, png))
    throw RuntimeFailure("cannot encode plot '" + path.string() + "'");
  writeFileAtomically(path, std::string(png.begin(), png.end()));
}

}  // namespace

void writeLinePlot(const std::filesystem::path& path, const std::string& title, const std::string& x_label,
                   const std::string& y_label, const std::vector<Series>& series, int W, int H) {
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 80, right = 190, top = 50, bottom = 60;
  double x0 = 1e300, x1 = -1e300, y1 = 0;
  for (const auto& s : series) {
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y1 = std::max(y1, s.y[i]);
    }
  }
  if (x0 >= x1) {
    x0 = 0;
    x1 = 1;
  }
  if (y1 <= 0) y1 = 1;
  const double ystep = niceStep(y1);
  y1 = std::ceil(y1 * 1.05 / ystep) * ystep;
  const double y0 = 0;
  auto px = [&](double x) { return left + (x - x0) / (x1 - x0) * (W - left - right); };
  auto py = [&](double y) { return H - bottom - (y - y0) / (y1 - y0) * (H - top - bottom); };
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  // Grid and ticks.
  for (double y = y0; y <= y1 + 1e-9; y += ystep) {
    cv::line(img, {left, static_cast<int>(py(y))}, {W - right, static_cast<int>(py(y))}, {230, 230, 230}, 1);
    cv::putText(img, tick(y), {left - 45, static_cast<int>(py(y)) + 5}, font, 0.45, {60, 60, 60}, 1, cv::LINE_AA);
  }
  const double xstep = niceStep(x1 - x0);
  for (double x = std::ceil(x0 / xstep) * xstep; x <= x1 + 1e-9; x += xstep) {
    cv::line(img, {static_cast<int>(px(x)), top}, {static_cast<int>(px(x)), H - bottom}, {235, 235, 235}, 1);
    cv::putText(img, tick(x), {static_cast<int>(px(x)) - 8, H - bottom + 20}, font, 0.45, {60, 60, 60}, 1, cv::LINE_AA);
  }
  cv::rectangle(img, {left, top}, {W - right, H - bottom}, {80, 80, 80}, 1);
  cv::putText(img, title, {left, 24}, font, 0.6, {20, 20, 20}, 1, cv::LINE_AA);
  cv::putText(img, x_label, {(left + W - right) / 2 - 40, H - 15}, font, 0.5, {20, 20, 20}, 1, cv::LINE_AA);
  cv::putText(img, y_label, {8, top - 8}, font, 0.45, {20, 20, 20}, 1, cv::LINE_AA);
  // Series and legend (a series without a name has no legend row: the
  // second line of a band drawn like the first).
  int legend_rows = 0;
  for (std::size_t si = 0; si < series.size(); ++si) {
    const auto& s = series[si];
    const cv::Scalar col = kPalette[(s.colour >= 0 ? s.colour : static_cast<int>(si)) % 8];
    cv::Point prev(-1, -1);
    double dash_phase_px = 0;
    // Point markers only where points are far apart: dense ones would
    // cover the line (and a dashed line's gaps).
    const bool markers =
        s.x.size() < 2 || (W - left - right) / static_cast<double>(s.x.size() - 1) >= 20;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i])) {
        prev = {-1, -1};
        continue;
      }
      const cv::Point p(static_cast<int>(px(s.x[i])), static_cast<int>(py(s.y[i])));
      if (s.points) {
        cv::circle(img, p, 1, col, cv::FILLED);
        continue;
      }
      if (prev.x >= 0) strokeLine(img, prev, p, col, s.dashed, dash_phase_px);
      if (markers) cv::circle(img, p, 3, col, cv::FILLED, cv::LINE_AA);
      prev = p;
    }
    if (s.name.empty()) continue;
    const int ly = top + 20 + legend_rows++ * 24;
    double legend_phase_px = 0;
    if (s.points) {
      cv::circle(img, {W - right + 30, ly - 5}, 4, col, cv::FILLED, cv::LINE_AA);
    } else {
      strokeLine(img, {W - right + 15, ly - 5}, {W - right + 45, ly - 5}, col, s.dashed,
                 legend_phase_px);
    }
    cv::putText(img, s.name, {W - right + 52, ly}, font, 0.5, {20, 20, 20}, 1, cv::LINE_AA);
  }
  writePng(path, img);
}

namespace {

// JET reversed: lo red, hi blue.
cv::Vec3b heatColour(double v, double lo, double hi) {
  static const cv::Mat lut = [] {
    cv::Mat ramp(1, 256, CV_8UC1), out;
    for (int i = 0; i < 256; ++i) ramp.at<unsigned char>(0, i) = static_cast<unsigned char>(255 - i);
    cv::applyColorMap(ramp, out, cv::COLORMAP_JET);
    return out;
  }();
  const double f = hi > lo ? std::clamp((v - lo) / (hi - lo), 0.0, 1.0) : 0.0;
  return lut.at<cv::Vec3b>(0, static_cast<int>(std::lround(f * 255)));
}

void drawPanel(cv::Mat& img, const HeatmapPanel& p, int left, int top, int w, int h, double lo,
               double hi) {
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  for (int y = 0; y < h; ++y) {
    const int row = std::min(p.rows - 1, (h - 1 - y) * p.rows / h);
    for (int x = 0; x < w; ++x) {
      const int col = std::min(p.cols - 1, x * p.cols / w);
      const double v = p.rows > 0 && p.cols > 0
                           ? p.values[static_cast<std::size_t>(row) * p.cols + col]
                           : std::numeric_limits<double>::quiet_NaN();
      img.at<cv::Vec3b>(top + y, left + x) =
          std::isfinite(v) ? heatColour(v, lo, hi) : cv::Vec3b(215, 215, 215);
    }
  }
  cv::rectangle(img, {left, top}, {left + w, top + h}, {80, 80, 80}, 1);
  cv::putText(img, p.name, {left, top - 8}, font, 0.55, {20, 20, 20}, 1, cv::LINE_AA);
  const double xstep = niceStep(p.x1 - p.x0), ystep = niceStep(p.y1 - p.y0);
  for (double x = std::ceil(p.x0 / xstep) * xstep; x <= p.x1 + 1e-9; x += xstep) {
    const int px = left + static_cast<int>((x - p.x0) / (p.x1 - p.x0) * w);
    cv::line(img, {px, top + h}, {px, top + h + 4}, {60, 60, 60}, 1);
    cv::putText(img, tick(x), {px - 10, top + h + 18}, font, 0.4, {60, 60, 60}, 1, cv::LINE_AA);
  }
  for (double y = std::ceil(p.y0 / ystep) * ystep; y <= p.y1 + 1e-9; y += ystep) {
    const int py = top + h - static_cast<int>((y - p.y0) / (p.y1 - p.y0) * h);
    cv::line(img, {left - 4, py}, {left, py}, {60, 60, 60}, 1);
    cv::putText(img, tick(y), {left - 40, py + 4}, font, 0.4, {60, 60, 60}, 1, cv::LINE_AA);
  }
}

}  // namespace

void writeHeatmaps(const std::filesystem::path& path, const std::string& title,
                   const std::string& x_label, const std::string& y_label,
                   const std::string& value_label, const std::vector<HeatmapPanel>& panels,
                   double lo, double hi, int panel_width, int height) {
  const int left = 60, gap = 70, top = 60, bottom = 50, bar = 90;
  const int n = static_cast<int>(panels.size());
  const int W = left + n * panel_width + (n - 1) * gap + bar;
  cv::Mat img(height, W, CV_8UC3, cv::Scalar(255, 255, 255));
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  const int h = height - top - bottom;
  for (int i = 0; i < n; ++i) {
    const HeatmapPanel& p = panels[static_cast<std::size_t>(i)];
    if (p.values.size() != static_cast<std::size_t>(p.rows) * static_cast<std::size_t>(p.cols) ||
        !(p.x1 > p.x0) || !(p.y1 > p.y0)) {
      throw std::invalid_argument("writeHeatmaps: panel '" + p.name +
                                  "' has values != rows x cols or an empty extent");
    }
    drawPanel(img, p, left + i * (panel_width + gap), top, panel_width, h, lo, hi);
  }
  cv::putText(img, title, {left, 24}, font, 0.6, {20, 20, 20}, 1, cv::LINE_AA);
  cv::putText(img, x_label, {left + panel_width / 2 - 30, height - 12}, font, 0.5, {20, 20, 20}, 1,
              cv::LINE_AA);
  cv::putText(img, y_label, {6, top - 26}, font, 0.45, {20, 20, 20}, 1, cv::LINE_AA);
  // Colour bar.
  const int bx = W - bar + 20, bw = 18;
  for (int y = 0; y < h; ++y) {
    const double v = lo + (hi - lo) * (h - 1 - y) / std::max(1, h - 1);
    cv::line(img, {bx, top + y}, {bx + bw, top + y}, cv::Scalar(heatColour(v, lo, hi)), 1);
  }
  cv::rectangle(img, {bx, top}, {bx + bw, top + h}, {80, 80, 80}, 1);
  const double step = niceStep(hi - lo);
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9; v += step) {
    const int y = top + h - static_cast<int>((v - lo) / (hi - lo) * h);
    cv::putText(img, tick(v), {bx + bw + 4, y + 4}, font, 0.4, {60, 60, 60}, 1, cv::LINE_AA);
  }
  cv::putText(img, value_label, {bx - 10, top - 10}, font, 0.45, {20, 20, 20}, 1, cv::LINE_AA);
  writePng(path, img);
}

}  // namespace iaknn::eval
