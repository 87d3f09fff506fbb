#include "eval/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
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
      if (prev.x >= 0) strokeLine(img, prev, p, col, s.dashed, dash_phase_px);
      if (markers) cv::circle(img, p, 3, col, cv::FILLED, cv::LINE_AA);
      prev = p;
    }
    if (s.name.empty()) continue;
    const int ly = top + 20 + legend_rows++ * 24;
    double legend_phase_px = 0;
    strokeLine(img, {W - right + 15, ly - 5}, {W - right + 45, ly - 5}, col, s.dashed,
               legend_phase_px);
    cv::putText(img, s.name, {W - right + 52, ly}, font, 0.5, {20, 20, 20}, 1, cv::LINE_AA);
  }
  // Encoded in memory and written through AtomicFile, which names a full
  // disk and leaves no partial file.
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", img, png))
    throw RuntimeFailure("cannot encode plot '" + path.string() + "'");
  writeFileAtomically(path, std::string(png.begin(), png.end()));
}

}  // namespace iaknn::eval
