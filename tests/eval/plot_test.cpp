#include "eval/plot.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <opencv2/imgcodecs.hpp>

#include "tests/common/temp_dir.h"

namespace iaknn::eval {
namespace {

// A pixel of colour bgr: the anti-aliased stroke's core is the exact
// colour; 30 per channel of slack.
bool matches(const cv::Vec3b& p, const cv::Vec3b& bgr) {
  return std::abs(p[0] - bgr[0]) < 30 && std::abs(p[1] - bgr[1]) < 30 &&
         std::abs(p[2] - bgr[2]) < 30;
}

// Runs of image columns in [c0, c1) holding a pixel of colour bgr.
struct Runs {
  int count = 0, on = 0, first = -1, last = -1;
};
Runs columnRuns(const cv::Mat& img, cv::Vec3b bgr, int c0, int c1) {
  Runs r;
  bool was_on = false;
  for (int c = c0; c < c1; ++c) {
    bool on = false;
    for (int row = 0; row < img.rows && !on; ++row) on = matches(img.at<cv::Vec3b>(row, c), bgr);
    if (on) {
      r.on++;
      if (r.first < 0) r.first = c;
      r.last = c;
    }
    if (on && !was_on) r.count++;
    was_on = on;
  }
  return r;
}

TEST(LinePlot, DashedSeriesAreDashedAlongEverySegmentAndInTheLegend) {
  // Two flat series of six points (five long segments): the dashed one used
  // to draw every other segment whole, with a solid legend sample.
  test::TempDir dir;
  Series solid{"solid", {0, 2, 4, 6, 8, 10}, {1, 1, 1, 1, 1, 1}, false, 0};
  Series dashed{"dashed", {0, 2, 4, 6, 8, 10}, {2, 2, 2, 2, 2, 2}, true, 1};
  const auto png = dir / "p.png";
  writeLinePlot(png, "t", "x", "y", {solid, dashed});
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  const cv::Vec3b blue(180, 119, 31), orange(14, 127, 255);  // palette 0 and 1 (BGR)
  // The plot area ends 190 px from the right edge; the legend is beyond it.
  const int legend_x = img.cols - 190;
  const Runs s = columnRuns(img, blue, 0, legend_x);
  const Runs d = columnRuns(img, orange, 0, legend_x);
  ASSERT_GT(s.last - s.first, 400);  // both span the plot
  ASSERT_GT(d.last - d.first, 400);
  EXPECT_EQ(s.count, 1);
  // 8 px on, 6 px off: about span / 14 dashes, on for 8 / 14 of the span
  // plus the anti-aliased caps (~1 px each end) and the point markers.
  const double span = d.last - d.first + 1;
  EXPECT_GT(d.count, span / 14 * 0.7) << d.count << " runs over " << span << " px";
  EXPECT_GT(d.on / span, 0.45);
  EXPECT_LT(d.on / span, 0.85);
  // The legend samples (past the last point's marker, which overhangs).
  EXPECT_EQ(columnRuns(img, blue, legend_x + 8, img.cols).count, 1);
  EXPECT_GE(columnRuns(img, orange, legend_x + 8, img.cols).count, 2);
}

// Groups of consecutive image rows in columns [c0, c1) holding colour bgr.
int rowGroups(const cv::Mat& img, cv::Vec3b bgr, int c0, int c1) {
  int groups = 0;
  bool was_on = false;
  for (int row = 0; row < img.rows; ++row) {
    bool on = false;
    for (int c = c0; c < c1 && !on; ++c) on = matches(img.at<cv::Vec3b>(row, c), bgr);
    if (on && !was_on) groups++;
    was_on = on;
  }
  return groups;
}

TEST(LinePlot, AnUnnamedSeriesIsDrawnButHasNoLegendRow) {
  // A band's two bounds in one style: the second is unnamed, so the legend
  // names the band once (noise-response's 25-75 % lines). Both lines are drawn.
  test::TempDir dir;
  Series lo{"band", {0, 10}, {1, 1}, true, 0};
  Series hi{"", {0, 10}, {3, 3}, true, 0};
  Series other{"other", {0, 10}, {2, 2}, false, 1};
  const auto png = dir / "p.png";
  writeLinePlot(png, "t", "x", "y", {lo, hi, other});
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  const cv::Vec3b blue(180, 119, 31), orange(14, 127, 255);
  const int legend_x = img.cols - 190;
  EXPECT_EQ(rowGroups(img, blue, 60, legend_x), 2);  // both lines, inside the plot
  EXPECT_EQ(rowGroups(img, blue, legend_x + 8, img.cols), 1);
  // The next named series has a legend row of its own.
  EXPECT_EQ(rowGroups(img, orange, legend_x + 8, img.cols), 1);
}

}  // namespace
}  // namespace iaknn::eval
