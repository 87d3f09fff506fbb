// End-to-end tests of `iaknn drive` and of a suite's drive: cells.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "core/build_config.h"
#include "tests/common/cli.h"
#include "tests/common/temp_dir.h"

namespace iaknn {
namespace {

using test::iaknn;
using test::quote;
using test::readFile;
using test::TempDir;
using ::testing::HasSubstr;

std::string fixture(const std::string& name) {
  return (std::filesystem::path(kSourceDir) / "tests" / "fixtures" / name).string();
}

TEST(DriveCommandTest, WritesTheReportWithSeedConfigAndAVideoOfTheEgo) {
  TempDir dir;
  const auto r = iaknn(dir,
                       "drive --scenario " + quote(fixture("lane1-ego.yaml")) +
                           " --egos 2 --model cv --model sumo --sensor gps --video --width 640 "
                           "--height 360 --out out --quiet",
                       "-u DISPLAY");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(readFile(dir / "out" / "drive.json"));
  EXPECT_EQ(j["seed"], 7);
  EXPECT_THAT(j["scenario"].get<std::string>(), HasSubstr("ego:"));
  EXPECT_THAT(j["software"].get<std::string>(), HasSubstr(kVersion));
  ASSERT_EQ(j["episodes"].size(), 2u);
  EXPECT_EQ(j["episodes"][0]["model"], "sumo");
  EXPECT_EQ(j["episodes"][1]["model"], "cv");
  EXPECT_EQ(j["episodes"][1]["planner"], "predictive-acc");
  EXPECT_EQ(j["episodes"][1]["egos_driven"], 2);
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "drive.md"));
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "drive.png"));
  // The video follows ego 0 over its driven span, one frame per step; the
  // ego is drawn in magenta.
  const double driven_s = j["episodes"][1]["per_ego"][0]["driven_s"];
  cv::VideoCapture cap((dir / "out" / "video-cv.mp4").string());
  ASSERT_TRUE(cap.isOpened());
  int frames = 0, magenta_frames = 0;
  for (cv::Mat f; cap.read(f);) {
    ++frames;
    cv::Mat mask;
    cv::inRange(f, cv::Scalar(200, 0, 200), cv::Scalar(255, 70, 255), mask);
    magenta_frames += cv::countNonZero(mask) > 50 ? 1 : 0;
  }
  EXPECT_NEAR(frames, driven_s * 10.0, 1.5);
  EXPECT_EQ(magenta_frames, frames);
}

TEST(DriveCommandTest, BadPlannerRouteAndEgoCountsExitTwoWithAMessage) {
  TempDir dir;
  const std::string s = quote(fixture("lane1-ego.yaml"));
  auto r = iaknn(dir, "drive --scenario " + s + " --model cv --planner autopilot --out o");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("predictive-acc"));
  const auto bad = dir.write("bad.yaml", readFile(fixture("lane1-ego.yaml")) + "  route: express\n");
  r = iaknn(dir, "drive --scenario bad.yaml --model cv --out o");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("'ego.route'"));
  EXPECT_THAT(r.err, HasSubstr("allowed values: main"));
  r = iaknn(dir, "drive --scenario " + s + " --model cv --egos 20 --out o");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("the last of 20 egos would depart"));
  r = iaknn(dir, "drive --scenario " + s + " --out o");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("needs a predictor"));
  EXPECT_FALSE(std::filesystem::exists(dir / "o" / "drive.json"));
}

TEST(DriveCommandTest, ADriveSuiteRunsOneEpisodePerModelPerCellAndSumsThem) {
  TempDir dir;
  dir.write("s.yaml", "name: ds\nscenarios: [" + fixture("lane1-ego.yaml") +
                          "]\nseeds: [1, 2]\nnoise_scales: [0, 1]\nmodels: [cv, sumo]\n"
                          "drive: {egos: 2}\n");
  const auto r = iaknn(dir, "suite --suite s.yaml --out out --jobs 2");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(readFile(dir / "out" / "drive_results.json"));
  EXPECT_EQ(j["cells"], 4);
  // Per model and level, the sums of the two seeds' cells.
  int rows = 0;
  for (const auto& g : j["groups"]) {
    if (g["condition"] != "all") continue;
    ++rows;
    EXPECT_EQ(g["egos"], 4) << g.dump();
  }
  EXPECT_EQ(rows, 4);  // 2 models x 2 noise scales
  double driven = 0.0;
  for (const char* cell : {"lane1-ego-s1-ngsim-like-x1.00", "lane1-ego-s2-ngsim-like-x1.00"}) {
    const auto c = nlohmann::json::parse(readFile(dir / "out" / "cells" / cell / "drive.json"));
    driven += c["episodes"][1]["sums"]["driven_s"].get<double>();
  }
  for (const auto& g : j["groups"]) {
    if (g["condition"] == "all" && g["model"] == "cv" && g["level"] == 1.0) {
      EXPECT_NEAR(g["driven_s"].get<double>(), driven, 1e-9);
    }
  }
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "drive_collisions_noise.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "drive_ttc_noise.png"));
  // Resumed: nothing to run again.
  const auto again = iaknn(dir, "suite --suite s.yaml --out out --jobs 2");
  ASSERT_EQ(again.code, 0) << again.err;
  EXPECT_THAT(again.err + again.out, HasSubstr("4 already done"));
}

}  // namespace
}  // namespace iaknn
