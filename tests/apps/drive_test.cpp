// End-to-end tests of `iaknn drive` and of a suite's drive: cells.
#include <gtest/gtest.h>

#include <cstdlib>
#include <map>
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
  const auto bad =
      dir.write("bad.yaml", readFile(fixture("lane1-ego.yaml")) + "  route: express\n");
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

// The closed-loop table of a drive suite's output, by condition, axis,
// level and model (a merge may list the models in another order).
std::map<std::string, nlohmann::json> driveGroups(const std::filesystem::path& out) {
  std::map<std::string, nlohmann::json> g;
  for (const auto& row : nlohmann::json::parse(readFile(out / "drive_results.json"))["groups"]) {
    g[row["condition"].get<std::string>() + "/" + row["axis"].get<std::string>() + "/" +
      row["level"].dump() + "/" + row["model"].get<std::string>()] = row;
  }
  return g;
}

const char* kDriveSuite =
    "name: ds\nscenarios: [{F}]\nseeds: [1, 2]\nnoise_scales: [0, 1]\nmodels: [cv, sumo]\n"
    "drive: {egos: 2}\n";

std::string driveSuite() {
  std::string s = kDriveSuite;
  s.replace(s.find("{F}"), 3, fixture("lane1-ego.yaml"));
  return s;
}

// Shards and single models run apart merge into the tables of one run:
// every cell gets both models' episodes, its report is redrawn.
TEST(DriveCommandTest, MergedShardsAndModelsEqualOneRun) {
  TempDir dir;
  dir.write("s.yaml", driveSuite());
  for (const char* args : {"--out one", "--out a --shard 1/2 --model cv",
                           "--out b --shard 2/2 --model cv", "--out c --model sumo"}) {
    const auto r = iaknn(dir, std::string("suite --suite s.yaml --jobs 2 ") + args);
    ASSERT_EQ(r.code, 0) << args << "\n" << r.err;
  }
  const auto m = iaknn(dir, "suite --merge a b c --out m");
  ASSERT_EQ(m.code, 0) << m.err;
  EXPECT_THAT(m.out, HasSubstr("merged 4 closed-loop cells"));
  EXPECT_EQ(driveGroups(dir / "m"), driveGroups(dir / "one"));
  EXPECT_EQ(nlohmann::json::parse(readFile(dir / "m" / "drive_results.json"))["cells"], 4);
  const auto cell = dir / "m" / "cells" / "lane1-ego-s2-ngsim-like-x0.00";
  const auto j = nlohmann::json::parse(readFile(cell / "drive.json"));
  ASSERT_EQ(j["episodes"].size(), 2u);
  EXPECT_EQ(j["episodes"][0]["model"], "cv");
  EXPECT_EQ(j["episodes"][1]["model"], "sumo");
  const std::string md = readFile(cell / "drive.md");
  EXPECT_THAT(md, HasSubstr("| cv | predictive-acc |"));
  EXPECT_THAT(md, HasSubstr("| sumo | sumo |"));
  EXPECT_THAT(md, HasSubstr("2 egos from"));
  EXPECT_TRUE(std::filesystem::exists(cell / "drive.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "m" / "drive_collisions_noise.png"));

  // A scenario recorded by a version that did not write a setting left at
  // its default (lc_strategic: 1) is the same traffic; another demand is not.
  const auto other = dir / "c" / "cells" / "lane1-ego-s2-ngsim-like-x0.00" / "drive.json";
  const auto original = readFile(other);
  auto o = nlohmann::json::parse(original);
  const std::string text = o["scenario"];
  const auto at = text.find("lc_strategic: 1\n");
  ASSERT_NE(at, std::string::npos) << text;
  const auto line_start = text.rfind('\n', at) + 1;
  o["scenario"] = text.substr(0, line_start) + text.substr(at + 16);
  dir.write("c/cells/lane1-ego-s2-ngsim-like-x0.00/drive.json", o.dump());
  const auto same = iaknn(dir, "suite --merge a b c --out m1");
  ASSERT_EQ(same.code, 0) << same.err;
  EXPECT_EQ(driveGroups(dir / "m1"), driveGroups(dir / "one"));
  auto vph = nlohmann::json::parse(original);
  std::string t2 = vph["scenario"];
  t2.replace(t2.find("mainline_vph: 900"), 17, "mainline_vph: 950");
  vph["scenario"] = t2;
  dir.write("c/cells/lane1-ego-s2-ngsim-like-x0.00/drive.json", vph.dump());
  const auto demand = iaknn(dir, "suite --merge a b c --out m3");
  EXPECT_EQ(demand.code, 2);
  EXPECT_THAT(demand.err, HasSubstr("its scenario differs"));
  EXPECT_THAT(demand.err, HasSubstr("'  mainline_vph: 950' against '  mainline_vph: 900'"));

  // A cell that met other traffic (here another seed) is not the same run.
  o = nlohmann::json::parse(original);
  o["seed"] = 99;
  dir.write("c/cells/lane1-ego-s2-ngsim-like-x0.00/drive.json", o.dump());
  const auto bad = iaknn(dir, "suite --merge a b c --out m2");
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.err, HasSubstr("field 'seed' differs"));
  EXPECT_THAT(bad.err, HasSubstr("c/cells/lane1-ego-s2-ngsim-like-x0.00/drive.json"));
  EXPECT_FALSE(std::filesystem::exists(dir / "m2" / "drive_results.json"));
}

// --slurm for a drive suite: the array's tasks run the cells as drive
// episodes, the merge job writes the closed-loop tables of one run.
TEST(DriveCommandTest, ADriveSuiteRunsUnderSlurmAsOneRunDoes) {
  TempDir dir;
  dir.write("s.yaml", driveSuite());
  std::filesystem::create_directories(dir / "bin");
  const auto sbatch = dir.write("bin/sbatch", "#!/bin/bash\necho 4242\n");
  std::filesystem::permissions(sbatch, std::filesystem::perms::owner_all);
  const std::string env = "PATH=" + (dir / "bin").string() + ":/usr/bin:/bin";
  auto r = iaknn(dir, "suite --suite s.yaml --out one --jobs 2");
  ASSERT_EQ(r.code, 0) << r.err;
  r = iaknn(dir, "suite --suite s.yaml --out sl --slurm --shards 2 --yes", env);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto slurm = dir / "sl" / "slurm";
  for (const auto& [script, id] :
       {std::pair<std::string, std::string>{"task.sh", "1"}, {"task.sh", "2"}, {"merge.sh", ""}}) {
    const auto log = dir / (script + id + ".log");
    const std::string cmd = "cd / && env SUMO_HOME=/usr/share/sumo SLURM_ARRAY_TASK_ID=" + id +
                            " bash " + quote((slurm / script).string()) + " > " +
                            quote(log.string()) + " 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << script << id << ":\n" << readFile(log);
  }
  EXPECT_TRUE(std::filesystem::exists(dir / "sl" / "shards" / "2" / "drive_results.json"));
  EXPECT_EQ(driveGroups(dir / "sl"), driveGroups(dir / "one"));
}

}  // namespace
}  // namespace iaknn
