// The parameters `iaknn calibrate` searches: set and read back by name on a
// scenario, the reaction time and EIDM as SUMO receives them.
#include "sim/calibration_params.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/yaml_reader.h"
#include "sim/sumo_inputs.h"
#include "tests/common/temp_dir.h"

namespace iaknn::sim {
namespace {

using test::TempDir;
using ::testing::HasSubstr;

const std::string kBase =
    "name: t\n"
    "network: us101\n"
    "seed: 1\n"
    "demand: {mainline_vph: 1000}\n";

std::string readAll(const std::filesystem::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(CalibrationParams, DistributionMeansMoveTheirBoundsAndSpreadsAreTheirOwn) {
  TempDir dir;
  Scenario s = loadScenario(dir.write(
      "a.yaml", kBase + "drivers: {headway_s: {mean: 1.3, std: 0.25, min: 0.8, max: 2.2}}\n"));
  setParameter(s, "drivers.headway_s", 1.0);
  EXPECT_DOUBLE_EQ(s.drivers.headway_s.mean, 1.0);
  EXPECT_NEAR(s.drivers.headway_s.min, 0.5, 1e-12);  // 0.5 below, as before
  EXPECT_NEAR(s.drivers.headway_s.max, 1.9, 1e-12);
  EXPECT_DOUBLE_EQ(s.drivers.headway_s.std, 0.25);
  setParameter(s, "drivers.headway_s", 0.4);  // min clipped to the field's 0.3
  EXPECT_DOUBLE_EQ(s.drivers.headway_s.min, 0.3);
  setParameter(s, "drivers.headway_s.std", 0.1);
  EXPECT_DOUBLE_EQ(s.drivers.headway_s.std, 0.1);
  EXPECT_DOUBLE_EQ(getParameter(s, "drivers.headway_s"), 0.4);
  setParameter(s, "bottleneck_speed_mps", 9.0);
  EXPECT_DOUBLE_EQ(s.bottleneck_speed_mps, 9.0);
  setParameter(s, "demand.mainline_vph", 8000);
  EXPECT_DOUBLE_EQ(s.demand.mainline_vph, 8000);
  // The changed scenario is still a valid file.
  const Scenario back = loadScenario(dir.write("b.yaml", toYaml(s)));
  EXPECT_DOUBLE_EQ(back.drivers.headway_s.mean, 0.4);
  try {
    setParameter(s, "drivers.patience", 1.0);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("'drivers.patience' is unknown"));
    EXPECT_THAT(e.what(), HasSubstr("drivers.lc_assertive"));
  }
  for (const auto& p : calibrationParameters()) {
    EXPECT_LT(p.lo, p.hi) << p.name;
    EXPECT_NO_THROW(getParameter(s, p.name)) << p.name;
  }
}

// calibrate may set a driver field to any value its parameter's range holds,
// and to no other, exactly as a scenario file may: one table for both.
TEST(CalibrationParams, DriverRangesAreTheScenarioFilesOwn) {
  TempDir dir;
  int checked = 0;
  for (const auto& p : calibrationParameters()) {
    const std::string prefix = "drivers.";
    if (p.name.rfind(prefix, 0) != 0 || p.name.find(".std") != std::string::npos) continue;
    const std::string key = p.name.substr(prefix.size());
    const bool dist = p.description.find("(mean;") != std::string::npos;
    const auto file = [&](double v) {
      const std::string x = YamlReader::fmt(v);
      return dir.write(
          key + ".yaml",
          kBase + "drivers: {" + key + ": " +
              (dist ? "{mean: " + x + ", std: 0, min: " + x + ", max: " + x + "}" : x) + "}\n");
    };
    EXPECT_NO_THROW(loadScenario(file(p.lo))) << p.name;
    EXPECT_NO_THROW(loadScenario(file(p.hi))) << p.name;
    for (const double outside : {p.lo - 1.0, p.hi + 1.0}) {
      try {
        loadScenario(file(outside));
        ADD_FAILURE() << p.name << " = " << outside << " was accepted";
      } catch (const InputError& e) {
        EXPECT_THAT(e.what(), HasSubstr(key)) << p.name;
        EXPECT_THAT(e.what(),
                    HasSubstr("[" + YamlReader::fmt(p.lo) + ", " + YamlReader::fmt(p.hi) + "]"))
            << p.name << " = " << outside;
      }
    }
    ++checked;
  }
  EXPECT_EQ(checked, 16);  // every numeric field of DriverParams
}

TEST(CalibrationParams, ReactionTimeAndEidmReachSumo) {
  TempDir dir;
  Scenario s = loadScenario(dir.write(
      "a.yaml", kBase + "drivers: {types_per_class: 1, action_step_s: {mean: 0.34, std: 0, min: "
                        "0.34, max: 0.34}}\n"));
  std::string routes = readAll(writeSumoInputs(s, dir / "idm").routes_file);
  EXPECT_THAT(routes, HasSubstr("actionStepLength=\"0.300\""));  // whole steps of 0.1 s
  EXPECT_THAT(routes, HasSubstr("carFollowModel=\"IDM\" delta=\"4.00\" actionStepLength"));

  Scenario e = loadScenario(dir.write(
      "e.yaml", kBase + "drivers: {types_per_class: 1, car_follow_model: EIDM, eidm_sigma: 0.2}\n"));
  routes = readAll(writeSumoInputs(e, dir / "eidm").routes_file);
  EXPECT_THAT(routes, HasSubstr("carFollowModel=\"EIDM\""));
  EXPECT_THAT(routes, HasSubstr("sigmaerror=\"0.200\" sigmagap=\"0.200\" sigmaleader=\"0.200\""));
  EXPECT_THAT(routes, ::testing::Not(HasSubstr("actionStepLength")));

  // The sublane model replaces LC2013's continuous changes.
  const auto option = [](const SumoInputs& in, const std::string& key) {
    for (const auto& [k, v] : in.options) {
      if (k == key) return v;
    }
    return std::string("(absent)");
  };
  const SumoInputs lc = writeSumoInputs(e, dir / "lc2013");
  EXPECT_EQ(option(lc, "--lanechange.duration"), "3.00");
  EXPECT_EQ(option(lc, "--lateral-resolution"), "(absent)");
  Scenario sub = loadScenario(dir.write(
      "s.yaml", kBase + "drivers: {types_per_class: 1, lane_change_model: SL2015, "
                        "lateral_resolution_m: 0.5}\n"));
  const SumoInputs sl = writeSumoInputs(sub, dir / "sl2015");
  EXPECT_EQ(option(sl, "--lateral-resolution"), "0.50");
  EXPECT_EQ(option(sl, "--lanechange.duration"), "(absent)");
  EXPECT_THAT(readAll(sl.routes_file), HasSubstr("laneChangeModel=\"SL2015\""));

  // SUMO 1.15 aborts on EIDM with an action step: refused, saying so.
  try {
    loadScenario(dir.write("bad.yaml", kBase + "drivers: {car_follow_model: EIDM, action_step_s: "
                                               "{mean: 0.5, std: 0, min: 0.5, max: 0.5}}\n"));
    FAIL();
  } catch (const InputError& err) {
    EXPECT_THAT(err.what(), HasSubstr("drivers.action_step_s"));
    EXPECT_THAT(err.what(), HasSubstr("EIDM"));
  }
}

// Every maxSpeedLat="V" of a routes file, in order.
std::vector<double> lateralSpeeds(const std::string& routes) {
  std::vector<double> v;
  const std::string key = "maxSpeedLat=\"";
  for (auto p = routes.find(key); p != std::string::npos; p = routes.find(key, p + 1))
    v.push_back(std::stod(routes.substr(p + key.size())));
  return v;
}

// The vType lines with their maxSpeedLat taken out.
std::string withoutLateralSpeeds(std::string routes) {
  const std::string key = " maxSpeedLat=\"";
  for (auto p = routes.find(key); p != std::string::npos; p = routes.find(key)) {
    routes.erase(p, routes.find('"', p + key.size()) + 1 - p);
  }
  return routes;
}

TEST(CalibrationParams, LaneChangeDurationSpreadReachesSumoAsEachTypesLateralSpeed) {
  TempDir dir;
  const std::string types = "drivers: {types_per_class: 6, lane_change_duration_s: ";
  const Scenario one = loadScenario(dir.write("one.yaml", kBase + types + "2.2}\n"));
  const Scenario spread = loadScenario(
      dir.write("spread.yaml", kBase + types + "{mean: 2.2, std: 1.2, min: 0.8, max: 6.0}}\n"));
  const SumoInputs a = writeSumoInputs(one, dir / "one");
  const SumoInputs b = writeSumoInputs(spread, dir / "spread");
  const std::string ra = readAll(a.routes_file), rb = readAll(b.routes_file);
  EXPECT_TRUE(lateralSpeeds(ra).empty());  // one duration: SUMO's global option only
  const std::vector<double> v = lateralSpeeds(rb);
  ASSERT_EQ(v.size(), 18u);  // 6 types for each of the 3 classes
  // us101's 3.70 m lanes crossed in 0.8 .. 6 s.
  double lo = 1e9, hi = 0.0;
  for (double x : v) {
    EXPECT_GE(x, 3.70 / 6.0 - 1e-3);
    EXPECT_LE(x, 3.70 / 0.8 + 1e-3);
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  EXPECT_GT(hi / lo, 1.3);  // the types differ
  // Its own random stream: every other draw of the types is unchanged (the
  // header comment names the scenario file, so it is left out).
  const auto body = [](const std::string& r) { return r.substr(r.find("<routes>")); };
  EXPECT_EQ(body(withoutLateralSpeeds(rb)), body(ra));
  for (const SumoInputs* in : {&a, &b}) {
    for (const auto& [k, val] : in->options) {
      if (k == "--lanechange.duration") {
        EXPECT_EQ(val, "2.20");
      }
    }
  }
}

}  // namespace
}  // namespace iaknn::sim
