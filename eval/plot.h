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
};

// A line plot as PNG (OpenCV drawing, no display). Written atomically.
void writeLinePlot(const std::filesystem::path& path, const std::string& title, const std::string& x_label,
                   const std::string& y_label, const std::vector<Series>& series, int width = 900,
                   int height = 560);

}  // namespace iaknn::eval
