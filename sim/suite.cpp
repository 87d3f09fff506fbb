#include "sim/suite.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <map>
#include <sstream>

#include "core/names.h"
#include "core/yaml_reader.h"
#include "sim/scenario.h"
#include "sim/sensor.h"

namespace iaknn::sim {

std::string SuiteCell::key() const {
  std::ostringstream o;
  o << scenario << "-s" << seed << "-" << sensor_profile << "-x" << std::fixed
    << std::setprecision(2) << noise_scale;
  if (!sweep_axis.empty()) o << "-" << sweep_axis << "=" << YamlReader::fmt(sweep_level);
  return o.str();
}

std::vector<SuiteCell> Suite::cells() const {
  std::vector<SuiteCell> out;
  for (const auto& sc : scenarios) {
    const std::string name = loadScenario(sc).name;
    // Split this scenario's seeds: first train, then val, then test.
    const int n = static_cast<int>(seeds.size());
    int n_test = test_share > 0 ? std::max(1, static_cast<int>(std::lround(n * test_share))) : 0;
    int n_val = val_share > 0 ? std::max(1, static_cast<int>(std::lround(n * val_share))) : 0;
    if (train_share > 0 && n_test + n_val >= n) {  // too few seeds for three splits: all train
      n_test = n_val = 0;
    }
    n_test = std::min(n_test, n);
    n_val = std::min(n_val, n - n_test);
    for (int i = 0; i < n; ++i) {
      const std::string split = i < n - n_val - n_test ? "train" : i < n - n_test ? "val" : "test";
      for (const auto& profile : sensor_profiles) {
        for (double scale : noise_scales) {
          SuiteCell c{sc, name, seeds[i], profile, scale, split, sensor_overrides, "", 0.0};
          if (sweep.empty()) out.push_back(c);
          for (const SweepAxis& axis : sweep) {
            for (std::size_t l = 0; l < axis.levels(); ++l) {
              SuiteCell p = c;
              p.sweep_axis = axis.name;
              p.sweep_level = axis.level[l];
              for (std::size_t f = 0; f < axis.fields.size(); ++f) {
                p.sensor_overrides.emplace_back(axis.fields[f], axis.values[f][l]);
              }
              out.push_back(std::move(p));
            }
          }
        }
      }
    }
  }
  return out;
}

namespace {

// The sections of a suite file that take more than a line, each read by one
// function of loadSuite.

void readScenarios(const YamlReader& r, const YAML::Node& n, const std::filesystem::path& path,
                   Suite& s) {
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string field = "scenarios[" + std::to_string(i) + "]";
    const std::string v = r.string(n[i], field);
    std::filesystem::path rel = path.parent_path() / v;
    try {
      s.scenarios.push_back(std::filesystem::exists(rel) && !std::filesystem::is_directory(rel)
                                ? rel
                                : resolveScenarioPath(v));
    } catch (const InputError& e) {
      r.fail(field, e.what());
    }
    loadScenario(s.scenarios.back());  // validate now, not in a worker
  }
}

void readSeeds(const YamlReader& r, const YAML::Node& n, Suite& s) {
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string field = "seeds[" + std::to_string(i) + "]";
    const double v = r.number(n[i], field, 0, 4294967295.0);
    if (std::floor(v) != v) r.fail(field, "must be a whole number in [0, 4294967295]");
    for (auto prev : s.seeds) {
      if (prev == static_cast<std::uint64_t>(v))
        r.fail(field, "seed " + YamlReader::fmt(v) + " is listed twice");
    }
    s.seeds.push_back(static_cast<std::uint64_t>(v));
  }
}

// A parameter's values at the levels (name empty: the level list itself,
// whose numbers must differ, as they name the cells).
std::vector<double> levels(const YamlReader& r, const YAML::Node& list, const std::string& field,
                           const std::string& name, bool distinct) {
  if (!list.IsSequence() || list.size() == 0) r.fail(field, "must be a non-empty list of levels");
  std::vector<double> v;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string f = field + "[" + std::to_string(i) + "]";
    v.push_back(r.number(list[i], f, -1e300, 1e300));
    const std::string error = name.empty() ? std::string() : sensorFieldError(name, v.back());
    if (!error.empty()) r.fail(f, error);
    for (std::size_t j = 0; distinct && j + 1 < v.size(); ++j) {
      if (v[j] == v.back()) r.fail(f, "level " + YamlReader::fmt(v.back()) + " is listed twice");
    }
  }
  return v;
}

// One axis of the sweep: a parameter's list of levels, or a stage (a mapping
// of parameters to parallel lists, with an optional 'level' list).
SweepAxis readSweepAxis(const YamlReader& r, const std::string& key, const YAML::Node& value) {
  SweepAxis axis;
  axis.name = key;
  const std::string field = YamlReader::sub("sweep", axis.name);
  if (axis.name.empty() ||
      axis.name.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789_") != std::string::npos) {
    r.fail(field, "an axis name is lower-case letters, digits and '_' (it names cells and plots)");
  }
  if (value.IsSequence()) {  // gm_long_sigma_m: [0, 0.5, 1]
    if (!isSensorField(axis.name))
      r.fail(field,
             sensorFieldError(axis.name, 0.0) + " (or give a stage: {FIELD: [levels], ...})");
    axis.fields = {axis.name};
    axis.values = {levels(r, value, field, axis.name, true)};
    axis.level = axis.values.front();
  } else if (value.IsMap()) {
    // white: {level: [0, 1, 10], white_long_sigma_m: [...], white_lat_sigma_m: [...]}
    for (const auto& f : value) {
      const std::string name = f.first.Scalar(), sub = YamlReader::sub(field, name);
      if (name == "level") {
        axis.level = levels(r, f.second, sub, "", true);
        continue;
      }
      if (!isSensorField(name))
        r.fail(sub, sensorFieldError(name, 0.0) + "; or 'level' (the axis's own numbers)");
      axis.fields.push_back(name);
      axis.values.push_back(levels(r, f.second, sub, name, false));
    }
    if (axis.fields.empty()) r.fail(field, "must name at least one sensor parameter");
    if (axis.level.empty()) {  // the first parameter's values name the levels
      axis.level = levels(r, value[axis.fields.front()],
                          YamlReader::sub(field, axis.fields.front()), "", true);
    }
    for (std::size_t f = 0; f < axis.fields.size(); ++f) {
      if (axis.values[f].size() != axis.level.size()) {
        r.fail(YamlReader::sub(field, axis.fields[f]),
               "has " + std::to_string(axis.values[f].size()) + " values for " +
                   std::to_string(axis.level.size()) +
                   " levels (the parameters of one axis step together)");
      }
    }
  } else {
    r.fail(field,
           "must be a list of levels of that parameter, or a mapping of parameters to parallel "
           "lists");
  }
  return axis;
}

void readModels(const YamlReader& r, const YAML::Node& n, const std::filesystem::path& path,
                Suite& s) {
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string v = r.string(n[i], "models[" + std::to_string(i) + "]");
    // A model file (checkpoint, cv-kf .json, TorchScript .ts) is relative
    // to the suite file; a model name is kept.
    const std::filesystem::path rel = path.parent_path() / v;
    const std::string ext = std::filesystem::path(v).extension().string();
    const bool file_like = v.find('/') != std::string::npos || ext == ".pt" || ext == ".json" ||
                           ext == ".ts" || ext == ".torchscript";
    s.models.push_back(file_like && std::filesystem::exists(rel) ? rel.string() : v);
  }
}

}  // namespace

Suite loadSuite(const std::filesystem::path& path) {
  const YAML::Node root = YamlReader::load(path, "suite");
  const YamlReader r(path);
  if (!root.IsMap()) r.fail("(top level)", "a suite file must be a YAML mapping");
  r.checkKeys(
      root, "",
      {"name", "description", "scenarios", "seeds", "sensor_profiles", "noise_scales",
       "sensor_overrides", "sweep", "duration_s", "warmup_s", "cadence_s", "splits", "models",
       "drive"});
  Suite s;
  s.source = path;
  for (const char* key : {"name", "scenarios", "seeds"}) {
    if (!root[key].IsDefined()) r.fail(key, "is required");
  }
  s.name = r.string(root["name"], "name");
  if (!isPlainName(s.name)) {
    r.fail("name", "value '" + s.name + "' must be 1 to 64 " + kPlainNameRule +
                       " (it names Slurm jobs and shard folders)");
  }
  if (root["description"].IsDefined()) s.description = r.string(root["description"], "description");
  auto list = [&](const char* key) {
    const YAML::Node n = root[key];
    if (!n.IsSequence() || n.size() == 0) r.fail(key, "must be a non-empty list");
    return n;
  };
  readScenarios(r, list("scenarios"), path, s);
  readSeeds(r, list("seeds"), s);
  if (root["sensor_profiles"].IsDefined()) {
    const YAML::Node n = list("sensor_profiles");
    s.sensor_profiles.clear();
    for (std::size_t i = 0; i < n.size(); ++i) {
      s.sensor_profiles.push_back(
          r.choice(n[i], "sensor_profiles[" + std::to_string(i) + "]", sensorProfiles()));
    }
  }
  if (root["noise_scales"].IsDefined()) {
    const YAML::Node n = list("noise_scales");
    s.noise_scales.clear();
    for (std::size_t i = 0; i < n.size(); ++i) {
      s.noise_scales.push_back(
          r.number(n[i], "noise_scales[" + std::to_string(i) + "]", 0.0, 100.0));
    }
  }
  if (root["sensor_overrides"].IsDefined()) {
    s.sensor_overrides = readSensorOverrides(r, root["sensor_overrides"], "sensor_overrides");
  }
  if (root["sweep"].IsDefined()) {
    const YAML::Node n = root["sweep"];
    r.requireMap(n, "sweep");
    if (n.size() == 0) r.fail("sweep", "must name at least one axis");
    for (const auto& kv : n) s.sweep.push_back(readSweepAxis(r, kv.first.Scalar(), kv.second));
  }
  if (root["models"].IsDefined()) readModels(r, list("models"), path, s);
  s.duration_s = r.optNumber(root, "", "duration_s", 0.0, 0.0, 86400.0);
  s.warmup_s = r.optNumber(root, "", "warmup_s", -1.0, -1.0, 3600.0);
  s.cadence_s = r.optNumber(root, "", "cadence_s", 1.0, 0.1, 60.0);
  if (root["drive"].IsDefined()) {
    const YAML::Node n = root["drive"];
    r.checkKeys(n, "drive", {"egos", "planner", "interval_s", "first_depart_s"});
    s.drive.interval_s = r.optNumber(n, "drive", "interval_s", -1.0, 0.01, 3600.0);
    s.drive.first_depart_s = r.optNumber(n, "drive", "first_depart_s", -1.0, 0.0, 86400.0);
    s.drive.enabled = true;
    const double egos = r.optNumber(n, "drive", "egos", 0.0, 0.0, 1000.0);
    if (std::floor(egos) != egos) r.fail("drive.egos", "value must be a whole number in [0, 1000]");
    s.drive.egos = static_cast<int>(egos);
    if (n["planner"].IsDefined()) s.drive.planner = r.choice(n["planner"], "drive.planner", plannerNames());
  }
  if (root["splits"].IsDefined()) {
    const YAML::Node n = root["splits"];
    r.checkKeys(n, "splits", {"train", "val", "test"});
    s.train_share = r.optNumber(n, "splits", "train", 0.7, 0.0, 1.0);
    s.val_share = r.optNumber(n, "splits", "val", 0.15, 0.0, 1.0);
    s.test_share = r.optNumber(n, "splits", "test", 0.15, 0.0, 1.0);
    if (std::abs(s.train_share + s.val_share + s.test_share - 1.0) > 1e-6) {
      r.fail("splits", "train + val + test must add up to 1");
    }
  }
  return s;
}

}  // namespace iaknn::sim
