// Suite files: loading, splitting by simulation run, and validation errors.
#include "sim/suite.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "core/build_config.h"
#include "core/error.h"
#include "sim/sensor.h"
#include "tests/common/temp_dir.h"

namespace iaknn::sim {
namespace {

using test::inputErrorOf;
using test::TempDir;
using ::testing::HasSubstr;

std::filesystem::path smokeSuite() {
  return std::filesystem::path(kSourceDir) / "scenarios" / "suites" / "smoke.yaml";
}

TEST(Suite, SmokeSuiteLoads) {
  const Suite s = loadSuite(smokeSuite());
  EXPECT_EQ(s.name, "smoke");
  ASSERT_EQ(s.scenarios.size(), 1u);
  EXPECT_EQ(s.scenarios[0].filename(), "us101-moderate.yaml");
  EXPECT_EQ(s.seeds, (std::vector<std::uint64_t>{1, 2, 3}));
  EXPECT_EQ(s.sensor_profiles, (std::vector<std::string>{"ngsim-like"}));
  EXPECT_EQ(s.noise_scales, (std::vector<double>{1.0}));
  EXPECT_DOUBLE_EQ(s.warmup_s, 120.0);
  EXPECT_DOUBLE_EQ(s.duration_s, 30.0);
  EXPECT_DOUBLE_EQ(s.cadence_s, 1.0);
  EXPECT_DOUBLE_EQ(s.train_share, 0.34);
  EXPECT_DOUBLE_EQ(s.val_share, 0.33);
  EXPECT_DOUBLE_EQ(s.test_share, 0.33);

  // Three seeds at 0.34/0.33/0.33: one run per split.
  const auto cells = s.cells();
  ASSERT_EQ(cells.size(), 3u);
  std::map<std::string, std::uint64_t> by_split;
  std::set<std::string> keys;
  for (const auto& c : cells) {
    EXPECT_EQ(c.scenario, "us101-moderate");
    EXPECT_EQ(c.sensor_profile, "ngsim-like");
    EXPECT_EQ(c.noise_scale, 1.0);
    EXPECT_TRUE(by_split.emplace(c.split, c.seed).second) << "two runs in split " << c.split;
    keys.insert(c.key());
  }
  EXPECT_EQ(by_split.size(), 3u);
  EXPECT_TRUE(by_split.count("train") && by_split.count("val") && by_split.count("test"));
  EXPECT_EQ(keys.size(), 3u);
}

TEST(Suite, SweepAxesGiveOneCellPerLevelWithTheirOverrides) {
  TempDir dir;
  const auto path = dir.write(
      "sweep.yaml",
      "name: stages\n"
      "scenarios: [us101-moderate]\n"
      "seeds: [7]\n"
      "noise_scales: [1, 2]\n"
      "sensor_overrides: {outlier_prob: 0}\n"
      "sweep:\n"
      "  gm_long_sigma_m: [0, 0.5, 2]\n"
      "  white: {level: [0, 1], white_long_sigma_m: [0, 0.002], white_lat_sigma_m: [0, 0.0015]}\n");
  const Suite s = loadSuite(path);
  ASSERT_EQ(s.sweep.size(), 2u);
  EXPECT_EQ(s.sweep[0].name, "gm_long_sigma_m");
  EXPECT_EQ(s.sweep[0].level, (std::vector<double>{0, 0.5, 2}));
  EXPECT_EQ(s.sweep[1].fields,
            (std::vector<std::string>{"white_long_sigma_m", "white_lat_sigma_m"}));
  EXPECT_EQ(s.sweep[1].level, (std::vector<double>{0, 1}));
  const auto cells = s.cells();
  ASSERT_EQ(cells.size(), 2u * (3 + 2));  // noise scales × levels of both axes
  std::set<std::string> keys;
  for (const auto& c : cells) keys.insert(c.key());
  EXPECT_EQ(keys.size(), cells.size());
  const SuiteCell& gm = cells[2];  // scale 1, gm_long_sigma_m = 2
  EXPECT_EQ(gm.key(), "us101-moderate-s7-ngsim-like-x1.00-gm_long_sigma_m=2");
  EXPECT_EQ(gm.sweep_axis, "gm_long_sigma_m");
  EXPECT_EQ(gm.sweep_level, 2.0);
  EXPECT_EQ(gm.sensor_overrides, (std::vector<std::pair<std::string, double>>{
                                     {"outlier_prob", 0.0}, {"gm_long_sigma_m", 2.0}}));
  const SuiteCell& white = cells[4];  // scale 1, white level 1
  EXPECT_EQ(white.key(), "us101-moderate-s7-ngsim-like-x1.00-white=1");
  EXPECT_EQ(
      white.sensor_overrides,
      (std::vector<std::pair<std::string, double>>{
          {"outlier_prob", 0.0}, {"white_long_sigma_m", 0.002}, {"white_lat_sigma_m", 0.0015}}));
  // Those overrides give the parameters of the level, at the cell's scale.
  const SensorParams p =
      SensorSpec{white.sensor_profile, cells[9].noise_scale, white.sensor_overrides}.params();
  EXPECT_EQ(p.white_long_sigma_m, 0.002);
  EXPECT_EQ(p.gm_long_sigma_m, sensorPreset("ngsim-like", 2.0).gm_long_sigma_m);
  // A suite without a sweep keeps its keys.
  EXPECT_EQ(loadSuite(smokeSuite()).cells()[0].key().find('='), std::string::npos);
}

// Every shipped suite loads and resolves its cells' sensors; the
// calibrated training mix draws coverage per host in [0.1, 1].
TEST(Suite, EveryShippedSuiteLoads) {
  int suites = 0;
  for (const auto& e :
       std::filesystem::directory_iterator(std::filesystem::path(kSourceDir) / "scenarios" / "suites")) {
    if (e.path().extension() != ".yaml") continue;
    SCOPED_TRACE(e.path().string());
    const Suite s = loadSuite(e.path());
    ++suites;
    for (const SuiteCell& c : s.cells()) {
      EXPECT_NO_THROW((SensorSpec{c.sensor_profile, c.noise_scale, c.sensor_overrides}.params()));
    }
  }
  EXPECT_GE(suites, 8);
  const Suite mix =
      loadSuite(std::filesystem::path(kSourceDir) / "scenarios" / "suites" / "calibrated-mix.yaml");
  const auto cells = mix.cells();
  const SuiteCell& c = cells.front();
  const SensorParams p = SensorSpec{c.sensor_profile, c.noise_scale, c.sensor_overrides}.params();
  EXPECT_EQ(p.coverage, 1.0);
  EXPECT_EQ(p.coverage_min, 0.1);
  EXPECT_EQ(p.vehicle_scale_max, 4.0);
}

TEST(Suite, ShippedStressStagesSuiteSweepsEveryNoiseStagePastNgsimsLevel) {
  const Suite s =
      loadSuite(std::filesystem::path(kSourceDir) / "scenarios" / "suites" / "stress-stages.yaml");
  std::set<std::string> axes;
  const SensorParams ngsim = sensorPreset("ngsim-like", 1.0);
  for (const SweepAxis& a : s.sweep) {
    axes.insert(a.name);
    SCOPED_TRACE(a.name);
    // Coverage steps down from every vehicle (ngsim-like's value) to one in ten.
    if (a.name == "coverage") {
      EXPECT_EQ(a.values[0].front(), ngsim.coverage);
      EXPECT_LE(a.values[0].back(), 0.1);
      continue;
    }
    EXPECT_EQ(a.level.front(), 0.0);  // from nothing ...
    bool has_ngsim = false;
    for (std::size_t l = 0; l < a.levels(); ++l) {
      bool all = true;
      for (std::size_t f = 0; f < a.fields.size(); ++f)
        all &= a.values[f][l] == sensorField(ngsim, a.fields[f]);
      has_ngsim |= all;
    }
    EXPECT_TRUE(has_ngsim) << "no level at ngsim-like's own values";
    // ... to well past NGSIM's level (levels are multiples of it).
    EXPECT_GE(a.level.back(), 3.0);
  }
  for (const char* stage :
       {"white", "gauss_markov", "jitter", "time_varying", "kinematics", "dropouts", "outliers",
        "coverage"}) {
    EXPECT_TRUE(axes.count(stage)) << stage;
  }
}

void splitByRun() {
  TempDir dir;
  std::string seeds;
  for (int i = 0; i < 20; ++i) seeds += (i ? ", " : "") + std::to_string(100 + i);
  const auto path = dir.write("suite.yaml",
                              "name: by-run\n"
                              "scenarios: [us101-moderate]\n"
                              "seeds: [" +
                                  seeds +
                                  "]\n"
                                  "sensor_profiles: [none, ngsim-like]\n"
                                  "noise_scales: [0.5, 1.0, 2.0]\n");
  const Suite s = loadSuite(path);
  const auto cells = s.cells();
  ASSERT_EQ(cells.size(), 20u * 2 * 3);
  std::map<std::uint64_t, std::set<std::string>> splits_of_seed;
  std::map<std::uint64_t, int> cells_of_seed;
  std::set<std::string> keys;
  for (const auto& c : cells) {
    splits_of_seed[c.seed].insert(c.split);
    ++cells_of_seed[c.seed];
    EXPECT_TRUE(keys.insert(c.key()).second) << "duplicate key " << c.key();
  }
  std::map<std::string, int> seeds_per_split;
  for (const auto& [seed, splits] : splits_of_seed) {
    ASSERT_EQ(splits.size(), 1u) << "seed " << seed << " is in several splits";
    EXPECT_EQ(cells_of_seed[seed], 6) << "seed " << seed;
    ++seeds_per_split[*splits.begin()];
  }
  // Default shares 0.7 / 0.15 / 0.15 of 20 runs: 14 / 3 / 3.
  EXPECT_EQ(seeds_per_split["train"], 14);
  EXPECT_EQ(seeds_per_split["val"], 3);
  EXPECT_EQ(seeds_per_split["test"], 3);
}

void relativeScenarioPath() {
  TempDir dir;
  dir.write("sc/mine.yaml", "name: mine\nnetwork: us101\nseed: 1\ndemand: {mainline_vph: 1000}\n");
  const auto path = dir.write("suite.yaml", "name: rel\nscenarios: [sc/mine.yaml]\nseeds: [1]\n");
  const Suite s = loadSuite(path);
  ASSERT_EQ(s.scenarios.size(), 1u);
  EXPECT_EQ(s.scenarios[0], dir / "sc/mine.yaml");
  ASSERT_EQ(s.cells().size(), 1u);
  EXPECT_EQ(s.cells()[0].scenario, "mine");
  EXPECT_EQ(s.cells()[0].split, "train");  // one run: everything trains
}

TEST(Suite, CellsAreSplitByRunAndScenariosResolveRelativeToTheSuite) {
  {
    SCOPED_TRACE("split by run");
    splitByRun();
  }
  {
    SCOPED_TRACE("relative scenario path");
    relativeScenarioPath();
  }
}

struct BadSuite {
  const char* what;
  std::string body;
  std::string field;
  std::string says;
};

TEST(Suite, BadFilesAreInputErrorsNamingFileAndField) {
  const std::string head = "name: bad\nscenarios: [us101-moderate]\n";
  const std::vector<BadSuite> cases = {
      {"unknown key", head + "seeds: [1]\nsedes: [2]\n", "sedes", "unknown key"},
      {"unknown split key", head + "seeds: [1]\nsplits: {train: 1.0, dev: 0}\n", "splits.dev",
       "unknown key"},
      {"duplicate seed", head + "seeds: [1, 2, 1]\n", "seeds[2]", "listed twice"},
      {"bad profile", head + "seeds: [1]\nsensor_profiles: [ngsim-like, lidar]\n",
       "sensor_profiles[1]", "lidar"},
      {"empty seeds", head + "seeds: []\n", "seeds", "non-empty list"},
      {"empty profiles", head + "seeds: [1]\nsensor_profiles: []\n", "sensor_profiles",
       "non-empty list"},
      {"missing seeds", head, "seeds", "required"},
      {"shares not 1", head + "seeds: [1, 2, 3]\nsplits: {train: 0.5, val: 0.2, test: 0.2}\n",
       "splits", "add up to 1"},
      {"unknown scenario", "name: bad\nscenarios: [no-such-scenario]\nseeds: [1]\n", "scenarios[0]",
       "no-such-scenario"},
      {"fractional seed", head + "seeds: [1.5]\n", "seeds[0]", "whole number"},
      {"unknown sweep field", head + "seeds: [1]\nsweep: {drop: [0, 1]}\n", "sweep.drop",
       "not a sensor parameter"},
      {"sweep level out of range", head + "seeds: [1]\nsweep: {dropout_prob: [0, 2]}\n",
       "sweep.dropout_prob[1]", "[0, 1]"},
      {"sweep level twice", head + "seeds: [1]\nsweep: {dropout_prob: [0.1, 0.1]}\n",
       "sweep.dropout_prob[1]", "listed twice"},
      {"sweep lists of unequal length",
       head + "seeds: [1]\nsweep: {white: {white_long_sigma_m: [0, 1], white_lat_sigma_m: [0]}}\n",
       "sweep.white.white_lat_sigma_m", "step together"},
      {"sweep axis name", head + "seeds: [1]\nsweep: {White-Noise: {white_long_sigma_m: [0, 1]}}\n",
       "sweep.White-Noise", "lower-case"},
      {"unknown suite override", head + "seeds: [1]\nsensor_overrides: {lidar: 1}\n",
       "sensor_overrides.lidar", "not a sensor parameter"},
      {"negative noise scale", head + "seeds: [1]\nnoise_scales: [-1]\n", "noise_scales[0]", "-1"},
      {"key given twice", head + "seeds: [1]\nseeds: [2]\n", "seeds", "lines 3 and 4"},
      {"nested key given twice", head + "seeds: [1]\nsplits: {train: 1.0, train: 0}\n",
       "splits.train", "key given twice"},
      // The name becomes Slurm job names and shard folders.
      {"name with a newline", "name: \"a\\nb\"\nscenarios: [us101-moderate]\nseeds: [1]\n", "name",
       "letters, digits"},
      {"name with a shell expansion", "name: \"x$(touch y)\"\nscenarios: [us101-moderate]\nseeds: [1]\n",
       "name", "Slurm jobs"},
  };
  TempDir dir;
  int i = 0;
  for (const BadSuite& c : cases) {
    SCOPED_TRACE(c.what);
    const auto path = dir.write("bad" + std::to_string(i++) + ".yaml", c.body);
    const std::string msg = inputErrorOf([&] { loadSuite(path); });
    EXPECT_THAT(msg, HasSubstr(path.string()));
    EXPECT_THAT(msg, HasSubstr("'" + c.field + "'"));
    EXPECT_THAT(msg, HasSubstr(c.says));
  }
  // A missing file.
  const std::string msg = inputErrorOf([&] { loadSuite(dir / "nope.yaml"); });
  EXPECT_THAT(msg, HasSubstr("nope.yaml"));
  EXPECT_THAT(msg, HasSubstr("does not exist"));
}

}  // namespace
}  // namespace iaknn::sim
