#pragma once
#include <filesystem>
#include <string>
#include <vector>

namespace iaknn::eval {

struct Series {
  std::string name;          // empty: drawn, but without a legend row
  std::vector<double> x, y;  // NaN y values are skipped
  bool dashed = false;
  int colour = -1;  // palette index; -1 = the series' position
  bool points = false;  // a scatter: dots, no line
};

// A line plot as PNG (OpenCV drawing, no display). Written atomically.
void writeLinePlot(const std::filesystem::path& path, const std::string& title, const std::string& x_label,
                   const std::string& y_label, const std::vector<Series>& series, int width = 900,
                   int height = 560);

// One panel of a heat map: cols × rows cells over [x0, x1] × [y0, y1],
// values[row · cols + col] with row 0 at y0 (the bottom); NaN is drawn grey.
struct HeatmapPanel {
  std::string name;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  int cols = 0, rows = 0;
  std::vector<double> values;
};

// Panels side by side on one colour scale [lo, hi] (red low, blue high, as
// traffic speed maps are drawn), with a colour bar. Written atomically.
void writeHeatmaps(const std::filesystem::path& path, const std::string& title,
                   const std::string& x_label, const std::string& y_label,
                   const std::string& value_label, const std::vector<HeatmapPanel>& panels,
                   double lo, double hi, int panel_width = 520, int height = 560);

}  // namespace iaknn::eval
