// `iaknn calibrate` end to end: it recovers a driver parameter that a
// synthetic "real" file was made with, resumes from its cache, and refuses
// bad input with exit 2 and a message naming the problem.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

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

std::string fixture(const std::string& name) { return std::string(IAKNN_TEST_DATA_DIR) + "/" + name; }

void write(const std::filesystem::path& p, const std::string& text) { std::ofstream(p) << text; }

// The fixture scenario with its desired headway (1.8 s) replaced, and
// another seed: the "real" traffic the calibration is not told about.
void writeHidden(const TempDir& dir, const std::string& headway) {
  std::string s = readFile(fixture("calibrate-lane1.yaml"));
  const std::string from = "headway_s: {mean: 1.8, std: 0, min: 1.8, max: 1.8}";
  s.replace(s.find(from), from.size(),
            "headway_s: {mean: " + headway + ", std: 0, min: " + headway + ", max: " + headway + "}");
  s.replace(s.find("seed: 11"), 8, "seed: 5");
  write(dir / "hidden.yaml", s);
}

const char* const kSpec =
    "parameters:\n"
    "  drivers.headway_s: {min: 0.6, max: 2.4}\n"
    "car_follow_models: [Krauss]\n"
    "weights: {stop_and_go: 0, lane_changes: 0, kinematics: 0}\n";

TEST(Calibrate, RecoversAHiddenHeadwayAndResumesFromItsCache) {
  TempDir dir;
  writeHidden(dir, "1.1");
  ASSERT_EQ(iaknn(dir, "simulate --scenario hidden.yaml --out real").code, 0);
  write(dir / "spec.yaml", kSpec);
  const std::string cmd = "calibrate --real real/trajectories.csv --scenario " +
                          quote(fixture("calibrate-lane1.yaml")) +
                          " --params spec.yaml --out cal --evaluations 12 --seeds 1,2 --jobs 2"
                          " --holdout 0";  // every real vehicle: the distances are sampling noise
  const auto r = iaknn(dir, cmd);
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  const auto j = nlohmann::json::parse(readFile(dir / "cal/calibration.json"));
  EXPECT_EQ(j.at("software_version").get<std::string>(), kVersion);
  const double before = j.at("before").at("objective").get<double>();
  const double after = j.at("after").at("objective").get<double>();
  const double headway = j.at("after").at("values").at("drivers.headway_s").get<double>();
  // Started at 1.8 s; the real traffic was made with 1.1 s. The distance
  // that is left is seed-to-seed noise (other seeds than the real file's).
  EXPECT_NEAR(headway, 1.1, 0.15);
  EXPECT_LT(after, 0.6 * before);
  EXPECT_LT(after, 0.5);
  for (const char* f : {"calibration.md", "search.csv", "search.png", "drivers.yaml",
                        "scenario.yaml", "realism/realism.md", "realism/space_time_speed.png"})
    EXPECT_TRUE(std::filesystem::exists(dir / "cal" / f)) << f;
  EXPECT_THAT(readFile(dir / "cal/drivers.yaml"), HasSubstr("drivers:"));
  // The simulated vehicles are cut the way the "real" file's were (here:
  // the same simulation's, so its lane and every stretch).
  EXPECT_THAT(readFile(dir / "cal/calibration.md"), HasSubstr("cut like the real file's (lanes "));
  EXPECT_EQ(j.at("inputs").at("sample").get<std::string>(), "like-real");
  // The calibrated scenario runs as it is.
  EXPECT_EQ(iaknn(dir, "simulate --scenario cal/scenario.yaml --out again --duration 5").code, 0);

  // A second run finds every evaluation in the cache and ends where the
  // first did.
  const auto again = iaknn(dir, cmd);
  ASSERT_EQ(again.code, 0) << again.err;
  const auto k = nlohmann::json::parse(readFile(dir / "cal/calibration.json"));
  EXPECT_EQ(k.at("after"), j.at("after"));
  const std::string csv = readFile(dir / "cal/search.csv");
  EXPECT_EQ(csv.find(",0,"), std::string::npos) << "an evaluation ran again:\n" << csv;
}

TEST(Calibrate, BadInputExitsTwoNamingTheProblem) {
  TempDir dir;
  writeHidden(dir, "1.1");
  ASSERT_EQ(iaknn(dir, "simulate --scenario hidden.yaml --out real --duration 30").code, 0);
  const std::string base = "calibrate --real real/trajectories.csv --scenario " +
                           quote(fixture("calibrate-lane1.yaml")) + " --out cal";
  // Free-flowing traffic, but the default weights score stop-and-go.
  auto r = iaknn(dir, base);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("real/trajectories.csv"));
  EXPECT_THAT(r.err, HasSubstr("congestion"));
  EXPECT_THAT(r.err, HasSubstr("stop_and_go: 0"));

  write(dir / "empty.yaml", "parameters:\n  drivers.headway_s: {min: 1.5, max: 1.5}\n");
  r = iaknn(dir, base + " --params empty.yaml");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("empty.yaml"));
  EXPECT_THAT(r.err, HasSubstr("drivers.headway_s"));
  EXPECT_THAT(r.err, HasSubstr("are empty"));

  write(dir / "unknown.yaml", "parameters:\n  drivers.patience: {min: 0, max: 1}\n");
  r = iaknn(dir, base + " --params unknown.yaml");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("unknown.yaml: parameter 'drivers.patience'"));
  EXPECT_THAT(r.err, HasSubstr("allowed: drivers.speed_factor"));

  write(dir / "wide.yaml", "parameters:\n  drivers.headway_s: {min: 0.1, max: 2}\n");
  r = iaknn(dir, base + " --params wide.yaml");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("allowed: [0.3, 4]"));

  r = iaknn(dir, "calibrate --real missing.csv --scenario " + quote(fixture("calibrate-lane1.yaml")) +
                     " --out cal");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("missing.csv"));
  EXPECT_EQ(iaknn(dir, base + " --algorithm annealing").code, 2);
  r = iaknn(dir, base + " --sample some");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("like-real"));
}

}  // namespace
}  // namespace iaknn
