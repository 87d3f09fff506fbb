// iaknn calibrate: searches a scenario's driver (and demand) parameters so
// that its simulated traffic matches a real NGSIM file's traffic
// statistics. The search is NLopt's (derivative-free); every evaluation is
// one SUMO run per seed, run as child processes in parallel, cached under
// OUT/cache by the hash of what it simulates, so a rerun resumes.
#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <nlopt.hpp>
#include <optional>

#include "apps/commands.h"
#include "apps/common.h"
#include "apps/process_pool.h"
#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/checksum.h"
#include "core/error.h"
#include "core/ngsim.h"
#include "core/progress.h"
#include "core/yaml_reader.h"
#include "eval/calibration.h"
#include "eval/plot.h"
#include "eval/realism.h"
#include "eval/traffic_realism.h"
#include "sim/calibration_params.h"

namespace iaknn::apps {
namespace {

struct CalibrateArgs {
  std::string real, scenario, out, params;
  int jobs = 2;
  int evaluations = 40;  // per car-following model
  std::vector<long long> seeds = {1, 2};
  std::vector<std::string> models;  // empty: the spec's
  double duration_s = -1.0, warmup_s = -1.0;
  std::string algorithm = "sbplx";
  // Vehicles of the real file kept apart for the final figure: the search
  // never sees them.
  double holdout = 0.2;
  long long holdout_seed = 1;
  bool repair = false;
  // like-real: the simulated vehicles cut the way the real file's were
  // (eval::sampleLikeReal); all: every simulated vehicle.
  std::string sample = "like-real";
};

struct Bound {
  std::string name;
  double lo = 0.0, hi = 0.0;
};

// What is searched and how it is scored (--params FILE, or the default).
struct CalibrationSpec {
  std::vector<Bound> parameters;
  std::vector<std::string> models = {"IDM", "EIDM", "Krauss"};
  std::map<std::string, double> weights = eval::defaultCalibrationWeights();
};

const std::vector<std::string> kModels = {"IDM", "EIDM", "Krauss"};

CalibrationSpec defaultSpec() {
  CalibrationSpec s;
  s.parameters = {{"drivers.headway_s", 0.6, 2.2},       {"drivers.min_gap_m", 1.0, 4.0},
                  {"drivers.accel_mps2", 0.5, 2.5},      {"drivers.decel_mps2", 1.0, 4.5},
                  {"drivers.speed_factor.std", 0.02, 0.25}, {"drivers.action_step_s", 0.0, 1.0},
                  {"drivers.krauss_sigma", 0.0, 1.0},    {"drivers.eidm_sigma", 0.0, 0.5},
                  {"drivers.lc_assertive", 0.3, 5.0},    {"drivers.lc_speed_gain", 0.2, 5.0}};
  return s;
}

// where: "FILE: parameter 'NAME'".
void checkBound(const std::string& where, const Bound& b) {
  const sim::CalibrationParameter* p = nullptr;
  try {
    p = &sim::calibrationParameter(b.name);
  } catch (const InputError& e) {
    throw InputError(where + ": " + e.what());
  }
  if (!(b.lo < b.hi)) {
    throw InputError(where + ": bounds [" + YamlReader::fmt(b.lo) + ", " + YamlReader::fmt(b.hi) +
                     "] are empty; allowed: min < max");
  }
  if (b.lo < p->lo || b.hi > p->hi) {
    throw InputError(where + ": bounds [" + YamlReader::fmt(b.lo) + ", " + YamlReader::fmt(b.hi) +
                     "] leave what the scenario allows; allowed: [" + YamlReader::fmt(p->lo) +
                     ", " + YamlReader::fmt(p->hi) + "]");
  }
}

CalibrationSpec loadSpec(const std::string& path) {
  CalibrationSpec spec;
  const YAML::Node root = YamlReader::load(path, "calibration spec");
  const YamlReader r(path);
  r.requireMap(root, "(top level)");
  r.checkKeys(root, "(top level)", {"parameters", "car_follow_models", "weights"});
  if (!root["parameters"].IsDefined())
    r.fail("parameters", "is missing; give NAME: {min: A, max: B} for each searched parameter");
  const YAML::Node ps = root["parameters"];
  r.requireMap(ps, "parameters");
  for (const auto& kv : ps) {
    const std::string name = kv.first.Scalar();
    const std::string f = YamlReader::sub("parameters", name);
    r.requireMap(kv.second, f);
    r.checkKeys(kv.second, f, {"min", "max"});
    Bound b{name, r.number(kv.second["min"], f + ".min", -1e9, 1e9),
            r.number(kv.second["max"], f + ".max", -1e9, 1e9)};
    checkBound(path + ": parameter '" + name + "'", b);
    spec.parameters.push_back(b);
  }
  if (spec.parameters.empty()) r.fail("parameters", "is empty; give at least one parameter");
  if (root["car_follow_models"].IsDefined()) {
    spec.models.clear();
    const YAML::Node ms = root["car_follow_models"];
    if (!ms.IsSequence() || ms.size() == 0)
      r.fail("car_follow_models", "must be a non-empty list of IDM, EIDM, Krauss");
    for (std::size_t i = 0; i < ms.size(); ++i)
      spec.models.push_back(r.choice(ms[i], "car_follow_models", kModels));
  }
  if (root["weights"].IsDefined()) {
    const YAML::Node ws = root["weights"];
    r.requireMap(ws, "weights");
    for (const auto& kv : ws) {
      const std::string g = kv.first.Scalar();
      if (!spec.weights.count(g)) r.fail("weights." + g, "is not a group; allowed: " + [&] {
        std::string a;
        for (const auto& [k, v] : spec.weights) a += (a.empty() ? "" : ", ") + k;
        return a;
      }());
      spec.weights[g] = r.number(kv.second, "weights." + g, 0.0, 1e6);
    }
  }
  return spec;
}

// A parameter that a model does not read is not searched with it.
bool appliesTo(const std::string& name, const std::string& model) {
  if (name == "drivers.krauss_sigma") return model == "Krauss";
  if (name == "drivers.eidm_sigma") return model == "EIDM";
  if (name == "drivers.idm_delta") return model != "Krauss";
  if (name == "drivers.action_step_s") return model != "EIDM";  // SUMO 1.15 aborts on it
  return true;
}

// One evaluation's outcome, as cached.
struct Evaluation {
  std::string model;
  std::map<std::string, double> values;
  double objective = 0.0;
  std::map<std::string, double> by_group;
  bool cached = false;
};

class Evaluator {
 public:
  // real_key: what identifies the real side (its content and held-out draw),
  // part of every cache key.
  // sampling: how the simulated vehicles are cut (null: all of them).
  Evaluator(const sim::Scenario& base, const eval::RealismStats& real, const CalibrationSpec& spec,
            const CalibrateArgs& a, std::filesystem::path out, std::string real_key,
            std::optional<eval::RealSampling> sampling)
      : base_(base),
        real_(real),
        spec_(spec),
        args_(a),
        out_(std::move(out)),
        self_(selfExecutable()),
        real_key_(std::move(real_key)),
        sampling_(std::move(sampling)) {}

  // The cache folder of a point: the hash of everything that decides its result.
  std::filesystem::path dirOf(const std::string& model,
                              const std::map<std::string, double>& values) const {
    std::string key_text = std::string(kVersion) + "\n" + real_key_ + "\n";
    for (long long seed : args_.seeds) key_text += sim::toYaml(scenarioAt(model, values, seed));
    for (const auto& [g, w] : spec_.weights) key_text += g + "=" + std::to_string(w) + "\n";
    return out_ / "cache" / Sha256().update(key_text).hex().substr(0, 20);
  }

  // The scenario a point describes (model and values set, one seed).
  sim::Scenario scenarioAt(const std::string& model, const std::map<std::string, double>& values,
                           long long seed) const {
    sim::Scenario s = base_;
    s.drivers.car_follow_model = model;
    if (model == "EIDM") s.drivers.action_step_s = {};  // SUMO 1.15 aborts on EIDM with one
    for (const auto& [name, v] : values) sim::setParameter(s, name, v);
    s.seed = static_cast<std::uint64_t>(seed);
    if (args_.duration_s > 0) s.duration_s = args_.duration_s;
    if (args_.warmup_s >= 0) s.warmup_s = args_.warmup_s;
    return s;
  }

  // Simulates every seed into DIR/seed-S (skipping finished ones) and
  // returns the pooled ground truth.
  std::vector<ngsim::Row> simulate(const std::string& model,
                                   const std::map<std::string, double>& values,
                                   const std::filesystem::path& dir) const {
    std::vector<Job> jobs;
    std::vector<std::filesystem::path> runs;
    for (long long seed : args_.seeds) {
      const auto run = dir / ("seed-" + std::to_string(seed));
      runs.push_back(run);
      if (std::filesystem::exists(run / "trajectories.csv")) continue;
      std::filesystem::create_directories(run);
      const auto file = run / "scenario.yaml";
      writeFileAtomically(file, sim::toYaml(scenarioAt(model, values, seed)));
      sim::loadScenario(file);  // a value out of range fails here, naming the field
      jobs.push_back({{self_, "simulate", "--scenario", file.string(), "--out", run.string(), "--yes"},
                      run / "simulate.log",
                      "seed " + std::to_string(seed)});
    }
    const auto failures = runJobs(jobs, args_.jobs);
    if (!failures.empty()) {
      throw RuntimeFailure("calibrate: SUMO run '" + failures[0].label + "' in '" + dir.string() +
                           "' failed (exit " + std::to_string(failures[0].exit_code) +
                           "); its log: " + failures[0].log.string());
    }
    std::vector<std::vector<ngsim::Row>> files;
    for (const auto& run : runs) files.push_back(ngsim::read(run / "trajectories.csv"));
    return eval::poolFiles(files);
  }

  eval::RealismStats measure(const std::vector<ngsim::Row>& rows) const {
    if (!sampling_) return eval::measureRealism(rows, options_.sim_lane_width_ft, options_);
    const std::vector<ngsim::Row> cut =
        eval::sampleLikeReal(rows, *sampling_, options_.sim_lane_width_ft);
    if (cut.empty()) {
      throw RuntimeFailure("calibrate: no simulated vehicle is cut like the real file's (" +
                           eval::describe(*sampling_) +
                           "); pass --sample all to measure every one");
    }
    return eval::measureRealism(cut, options_.sim_lane_width_ft, options_);
  }

  eval::RealismReport compare(const eval::RealismStats& sim) const {
    return eval::compareRealism(real_, sim, nullptr, options_);
  }

  Evaluation evaluate(const std::string& model, const std::map<std::string, double>& values) {
    Evaluation e;
    e.model = model;
    e.values = values;
    const auto dir = dirOf(model, values);
    const auto result = dir / "result.json";
    if (std::filesystem::exists(result)) {
      const auto j = nlohmann::json::parse(readFile(result));
      e.objective = j.at("objective").get<double>();
      e.by_group = j.at("by_group").get<std::map<std::string, double>>();
      e.cached = true;
      return e;
    }
    const eval::CalibrationScore score =
        eval::scoreCalibration(compare(measure(simulate(model, values, dir))), spec_.weights);
    e.objective = score.total;
    e.by_group = score.by_group;
    writeFileAtomically(result, nlohmann::json{{"model", model},
                                               {"values", values},
                                               {"objective", score.total},
                                               {"by_group", score.by_group}}
                                        .dump(2) + "\n");
    // The trajectories were measured: only the result is kept (tens of MB a run).
    for (long long seed : args_.seeds)
      std::filesystem::remove(dir / ("seed-" + std::to_string(seed)) / "trajectories.csv");
    return e;
  }

  const eval::RealismOptions& options() const { return options_; }
  // What the measured simulated vehicles are, in words.
  std::string sampled() const {
    return sampling_ ? "those cut like the real file's (" + eval::describe(*sampling_) + ")"
                     : "all of them";
  }

 private:
  static std::string readFile(const std::filesystem::path& p) {
    std::ifstream in(p);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

  const sim::Scenario& base_;
  const eval::RealismStats& real_;
  const CalibrationSpec& spec_;
  const CalibrateArgs& args_;
  std::filesystem::path out_;
  std::string self_;
  std::string real_key_;
  eval::RealismOptions options_;
  std::optional<eval::RealSampling> sampling_;
};

nlopt::algorithm algorithmOf(const std::string& name) {
  if (name == "sbplx") return nlopt::LN_SBPLX;
  if (name == "neldermead") return nlopt::LN_NELDERMEAD;
  if (name == "bobyqa") return nlopt::LN_BOBYQA;
  if (name == "cobyla") return nlopt::LN_COBYLA;
  throw InputError("--algorithm: value '" + name +
                   "' is not allowed; allowed: sbplx, neldermead, bobyqa, cobyla");
}

struct Search {
  Evaluator* evaluator;
  std::string model;
  std::vector<Bound> bounds;
  std::vector<Evaluation>* trajectory;
  Progress* progress;
  int done = 0;
};

// NLopt's objective: x in [0, 1]^n, mapped onto the bounds.
double searchObjective(const std::vector<double>& x, std::vector<double>&, void* data) {
  auto* s = static_cast<Search*>(data);
  std::map<std::string, double> values;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const Bound& b = s->bounds[i];
    values[b.name] = b.lo + std::clamp(x[i], 0.0, 1.0) * (b.hi - b.lo);
  }
  Evaluation e = s->evaluator->evaluate(s->model, values);
  s->trajectory->push_back(e);
  s->progress->update(++s->done);
  return e.objective;
}

// Searches one car-following model from the base scenario's values.
void searchModel(Evaluator& ev, const sim::Scenario& base, const CalibrationSpec& spec,
                 const CalibrateArgs& a, const std::string& model,
                 std::vector<Evaluation>* trajectory, Progress* progress, int* done) {
  Search s{&ev, model, {}, trajectory, progress, *done};
  std::vector<double> x0;
  for (const Bound& b : spec.parameters) {
    if (!appliesTo(b.name, model)) continue;
    s.bounds.push_back(b);
    const double v = sim::getParameter(base, b.name);
    x0.push_back(std::clamp((v - b.lo) / (b.hi - b.lo), 0.0, 1.0));
  }
  nlopt::opt opt(algorithmOf(a.algorithm), static_cast<unsigned>(x0.size()));
  opt.set_lower_bounds(std::vector<double>(x0.size(), 0.0));
  opt.set_upper_bounds(std::vector<double>(x0.size(), 1.0));
  opt.set_min_objective(searchObjective, &s);
  opt.set_maxeval(a.evaluations);
  opt.set_xtol_rel(1e-3);
  opt.set_initial_step(std::vector<double>(x0.size(), 0.2));
  double best = 0.0;
  try {
    opt.optimize(x0, best);
  } catch (const nlopt::roundoff_limited&) {
    // The objective is piecewise constant at fine scales (counts of vehicles): stop there.
  } catch (const nlopt::forced_stop&) {
  }
  *done = s.done;
}

// The real file must show what the spec scores: stop-and-go needs vehicles
// in congestion.
void checkReal(const std::string& path, const eval::RealismStats& real,
               const CalibrationSpec& spec, const eval::RealismOptions& o) {
  constexpr std::int64_t kMinCongested = 3;
  if (spec.weights.at("stop_and_go") > 0.0 && real.stop_and_go.congested_runs < kMinCongested) {
    throw InputError(
        "--real: '" + path + "' has " + std::to_string(real.stop_and_go.congested_runs) +
        " vehicle(s) in congestion (a run's mean smoothed speed below " +
        YamlReader::fmt(o.traffic.congestion_speed_mps) + " m/s; at least " +
        std::to_string(kMinCongested) +
        " needed), but the calibration scores stop-and-go (period, amplitude, wave speed); give a "
        "real file of congested traffic, or set weights: {stop_and_go: 0} in --params");
  }
}

std::map<std::string, double> valuesAt(const sim::Scenario& s, const CalibrationSpec& spec,
                                       const std::string& model) {
  std::map<std::string, double> v;
  for (const Bound& b : spec.parameters) {
    if (appliesTo(b.name, model)) v[b.name] = sim::getParameter(s, b.name);
  }
  return v;
}

std::string cell(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return std::isfinite(v) ? b : "n/a";
}

struct Outcome {
  Evaluation evaluation;
  eval::RealismStats stats;
  eval::RealismReport report;
  eval::CalibrationScore score;
  eval::CalibrationScore held_score;  // against the held-out vehicles (total NaN: none)
};

// Simulates a point again (its cached result kept only the distances), in
// its cache folder, and keeps the trajectories this time.
Outcome finalRun(Evaluator& ev, const Evaluation& e, const CalibrationSpec& spec,
                 const eval::RealismStats* held) {
  Outcome o;
  o.evaluation = e;
  o.stats = ev.measure(ev.simulate(e.model, e.values, ev.dirOf(e.model, e.values)));
  o.report = ev.compare(o.stats);
  o.score = eval::scoreCalibration(o.report, spec.weights);
  o.held_score.total = NAN;
  if (held) {
    o.held_score = eval::scoreCalibration(
        eval::compareRealism(*held, o.stats, nullptr, ev.options()), spec.weights);
  }
  return o;
}

void writeSearch(const std::filesystem::path& out, const std::vector<Evaluation>& trajectory) {
  std::string csv = "evaluation,model,objective,cached,values\n";
  std::map<std::string, eval::Series> by_model;
  eval::Series best{"best so far", {}, {}, true, 7};
  double best_v = 1e300;
  for (std::size_t i = 0; i < trajectory.size(); ++i) {
    const Evaluation& e = trajectory[i];
    std::string values;
    for (const auto& [k, v] : e.values) values += (values.empty() ? "" : ";") + k + "=" + cell(v);
    csv += std::to_string(i + 1) + "," + e.model + "," + cell(e.objective) + "," +
           (e.cached ? "1" : "0") + "," + values + "\n";
    auto& s = by_model[e.model];
    s.name = e.model;
    s.points = true;
    s.x.push_back(static_cast<double>(i + 1));
    s.y.push_back(e.objective);
    best_v = std::min(best_v, e.objective);
    best.x.push_back(static_cast<double>(i + 1));
    best.y.push_back(best_v);
  }
  writeFileAtomically(out / "search.csv", csv);
  std::vector<eval::Series> series;
  for (auto& [m, s] : by_model) series.push_back(s);
  series.push_back(best);
  eval::writeLinePlot(out / "search.png", "calibration search: objective per evaluation",
                      "evaluation", "objective (weighted mean distance)", series);
}

nlohmann::ordered_json outcomeJson(const Outcome& o) {
  nlohmann::ordered_json j = {{"car_follow_model", o.evaluation.model},
                              {"values", o.evaluation.values},
                              {"objective", o.score.total},
                              {"by_group", o.score.by_group}};
  if (std::isfinite(o.held_score.total)) {
    j["held_out"] = {{"objective", o.held_score.total}, {"by_group", o.held_score.by_group}};
  }
  return j;
}

std::string calibrationMarkdown(const CalibrateArgs& a, const Outcome& before, const Outcome& after,
                                const std::vector<Evaluation>& trajectory,
                                const std::string& sampled) {
  std::string md = "# Calibration of " + a.scenario + " against " + a.real + "\n\n";
  md += std::to_string(trajectory.size()) + " evaluations (" + a.algorithm + ", seeds";
  for (long long s : a.seeds) md += " " + std::to_string(s);
  md +=
      "). Objective: the weighted mean over groups of each group's mean distance (KS for "
      "distributions, |relative difference| for scalars, capped at 2). Simulated vehicles "
      "measured: " +
      sampled + ".\n\n";
  md += "| | before | after |\n|---|---|---|\n";
  md += "| car-following model | " + before.evaluation.model + " | " + after.evaluation.model +
        " |\n";
  md += "| objective | " + cell(before.score.total) + " | " + cell(after.score.total) + " |\n";
  if (std::isfinite(after.held_score.total)) {
    md += "| objective on the held-out vehicles | " + cell(before.held_score.total) + " | " +
          cell(after.held_score.total) + " |\n";
  }
  for (const auto& [g, v] : after.score.by_group) {
    const auto b = before.score.by_group.find(g);
    md += "| " + g + " | " + cell(b == before.score.by_group.end() ? NAN : b->second) + " | " +
          cell(v) + " |\n";
  }
  // Parameters of either model (a model-specific one is n/a for the other).
  std::map<std::string, std::pair<double, double>> params;
  for (const auto& [k, v] : before.evaluation.values) params[k] = {v, NAN};
  for (const auto& [k, v] : after.evaluation.values) {
    params.try_emplace(k, NAN, NAN);
    params[k].second = v;
  }
  for (const auto& [k, p] : params)
    md += "| " + k + " | " + cell(p.first) + " | " + cell(p.second) + " |\n";
  md += "\n| statistic | group | real | before | after | distance before | distance after |\n"
        "|---|---|---|---|---|---|---|\n";
  std::map<std::string, double> before_d;
  for (const auto& s : before.score.statistics) before_d[s.name] = s.distance;
  for (const auto& s : after.score.statistics) {
    const auto& st = after.report.at(s.name);
    double b = NAN;
    for (const auto& x : before.report.statistics) {
      if (x.name == s.name) b = x.observed;
    }
    md += "| " + s.name + " | " + s.group + " | " + cell(st.real) + " | " + cell(b) + " | " +
          cell(st.observed) + " | " +
          cell(before_d.count(s.name) ? before_d[s.name] : NAN) + " | " + cell(s.distance) +
          " |\n";
  }
  md += "\nsoftware " + std::string(kVersion) + "\n";
  return md;
}

// The calibrated scenario, and its drivers: block on its own.
void writeScenarios(const std::filesystem::path& out, const sim::Scenario& calibrated,
                    const CalibrateArgs& a) {
  const std::string header = "# Calibrated by iaknn " + std::string(kVersion) + " against " +
                             a.real + " from " + a.scenario + "\n";
  writeFileAtomically(out / "scenario.yaml", header + sim::toYaml(calibrated));
  const YAML::Node n = YAML::Load(sim::toYaml(calibrated));
  YAML::Emitter e;
  e << YAML::BeginMap << YAML::Key << "drivers" << YAML::Value << n["drivers"] << YAML::EndMap;
  writeFileAtomically(out / "drivers.yaml", header + e.c_str() + "\n");
}

void writeOutputs(const std::filesystem::path& out, const CalibrateArgs& a,
                  const CalibrationSpec& spec, const Evaluator& ev, const Outcome& before,
                  const Outcome& after, const eval::RealismStats& real,
                  const std::vector<Evaluation>& trajectory, const sim::Scenario& calibrated) {
  writeSearch(out, trajectory);
  writeScenarios(out, calibrated, a);
  std::filesystem::create_directories(out / "realism");
  eval::RealismInputs inputs{a.real, {"after"}, {"before"}, "calibrated", "before"};
  eval::RealismReport three = eval::compareRealism(real, after.stats, &before.stats, ev.options());
  eval::writeRealismReport(out / "realism", three, real, after.stats, &before.stats, inputs,
                           ev.options());
  nlohmann::ordered_json bounds = nlohmann::ordered_json::array();
  for (const Bound& b : spec.parameters) bounds.push_back({{"name", b.name}, {"min", b.lo}, {"max", b.hi}});
  nlohmann::ordered_json stats = nlohmann::ordered_json::array();
  for (const auto& s : after.score.statistics) {
    nlohmann::ordered_json j = {{"name", s.name}, {"group", s.group}, {"after", s.distance}};
    for (const auto& b : before.score.statistics) {
      if (b.name == s.name) j["before"] = b.distance;
    }
    stats.push_back(j);
  }
  nlohmann::ordered_json search = nlohmann::ordered_json::array();
  for (const auto& e : trajectory)
    search.push_back({{"model", e.model}, {"values", e.values}, {"objective", e.objective}});
  const nlohmann::ordered_json j = {{"software_version", kVersion},
                                    {"inputs",
                                     {{"real", a.real},
                                      {"scenario", a.scenario},
                                      {"params", a.params},
                                      {"seeds", a.seeds},
                                      {"evaluations_per_model", a.evaluations},
                                      {"algorithm", a.algorithm},
                                      {"holdout", a.holdout},
                                      {"holdout_seed", a.holdout_seed},
                                      {"sample", a.sample},
                                      {"duration_s", calibrated.duration_s},
                                      {"warmup_s", calibrated.warmup_s}}},
                                    {"bounds", bounds},
                                    {"weights", spec.weights},
                                    {"before", outcomeJson(before)},
                                    {"after", outcomeJson(after)},
                                    {"distances", stats},
                                    {"search", search}};
  writeFileAtomically(out / "calibration.json", j.dump(2) + "\n");
  const std::string md = calibrationMarkdown(a, before, after, trajectory, ev.sampled());
  writeFileAtomically(out / "calibration.md", md);
  std::fputs(md.c_str(), stdout);
}

}  // namespace

int runCalibrate(const CalibrateArgs& a) {
  if (a.seeds.empty()) throw InputError("--seeds: give at least one seed");
  for (long long s : a.seeds) {
    if (s < 0) throw InputError("--seeds: value " + std::to_string(s) + " is not allowed; allowed: >= 0");
  }
  algorithmOf(a.algorithm);
  CalibrationSpec spec = a.params.empty() ? defaultSpec() : loadSpec(a.params);
  if (!a.models.empty()) spec.models = a.models;
  const sim::Scenario base = sim::loadScenario(sim::resolveScenarioPath(a.scenario));
  if (!std::filesystem::is_regular_file(a.real))
    throw InputError("--real: NGSIM file '" + a.real + "' does not exist (or is not a file)");
  const std::filesystem::path out = makeOutputDir(a.out);
  const std::vector<ngsim::Row> real_rows = readNgsimFile(a.real, a.repair);
  if (real_rows.empty()) throw InputError("--real: NGSIM file '" + a.real + "' holds no rows");
  const ngsim::VehicleSplit split =
      ngsim::splitVehicles(real_rows, a.holdout, static_cast<std::uint64_t>(a.holdout_seed));
  if (split.kept.empty())
    throw InputError("--holdout " + YamlReader::fmt(a.holdout) + " leaves no vehicle to calibrate on");
  const eval::RealismOptions options;
  const eval::RealismStats real =
      eval::measureRealism(split.kept, options.real_lane_width_ft, options);
  eval::RealismStats held;
  if (!split.held.empty())
    held = eval::measureRealism(split.held, options.real_lane_width_ft, options);
  const eval::RealismStats* held_ptr = split.held.empty() ? nullptr : &held;
  spdlog::info("calibrate: {} real vehicles, {} of them held out (seed {})",
               split.held_ids.size() + (real.vehicles), split.held_ids.size(), a.holdout_seed);
  checkReal(a.real, real, spec, options);

  std::ifstream real_file(a.real, std::ios::binary);
  const std::string real_bytes((std::istreambuf_iterator<char>(real_file)), {});
  std::optional<eval::RealSampling> sampling;
  if (a.sample == "like-real") {
    sampling = eval::realSampling(real_rows, options.real_lane_width_ft);
    spdlog::info("calibrate: simulated vehicles cut like the real ones: {} (--sample like-real)",
                 eval::describe(*sampling));
  }
  Evaluator ev(base, real, spec, a, out,
               Sha256().update(real_bytes).hex() + " holdout " + YamlReader::fmt(a.holdout) +
                   " seed " + std::to_string(a.holdout_seed) + (a.repair ? " repair" : "") +
                   " sample " + a.sample,
               sampling);
  std::vector<Evaluation> trajectory;
  Progress progress("calibrate " + base.name,
                    static_cast<double>(a.evaluations * static_cast<int>(spec.models.size())),
                    "evaluations");
  const Evaluation start = ev.evaluate(base.drivers.car_follow_model,
                                       valuesAt(base, spec, base.drivers.car_follow_model));
  int done = 0;
  for (const std::string& model : spec.models) {
    searchModel(ev, base, spec, a, model, &trajectory, &progress, &done);
    spdlog::info("calibrate: {} searched, {} evaluations so far", model, done);
  }
  progress.finish();
  const Evaluation* best = &start;
  for (const auto& e : trajectory) {
    if (e.objective < best->objective) best = &e;
  }
  const Outcome before = finalRun(ev, start, spec, held_ptr);
  const Outcome after = finalRun(ev, *best, spec, held_ptr);
  sim::Scenario calibrated = ev.scenarioAt(best->model, best->values, static_cast<long long>(base.seed));
  writeOutputs(out, a, spec, ev, before, after, real, trajectory, calibrated);
  std::printf("\nwrote %s/calibration.md, calibration.json, scenario.yaml, drivers.yaml, "
              "search.csv, search.png and realism/\n",
              out.c_str());
  return kExitOk;
}

Command addCalibrateCommand(CLI::App& app) {
  auto a = std::make_shared<CalibrateArgs>();
  CLI::App* cmd = app.add_subcommand(
      "calibrate",
      "Search a scenario's driver parameters so that its traffic matches a real NGSIM file");
  cmd->add_option("--real", a->real, "Real NGSIM trajectories (.csv/.txt)")->required();
  cmd->add_option("--scenario", a->scenario, "Scenario YAML file or preset name (us101-0750)")
      ->required();
  cmd->add_option("--out", a->out, "Output directory (calibration.md/.json, plots, cache/)")
      ->required();
  cmd->add_option("--params", a->params,
                  "Calibration spec YAML: parameters {NAME: {min, max}}, car_follow_models, "
                  "weights (default: the drivers' parameters of README, Calibration)");
  cmd->add_option("--jobs", a->jobs, "SUMO runs at a time")->check(CLI::Range(1, 256));
  cmd->add_option("--evaluations", a->evaluations, "Evaluations per car-following model")
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--seeds", a->seeds, "Seeds of each evaluation (pooled)")->delimiter(',');
  cmd->add_option("--models", a->models, "Car-following models to search (IDM, EIDM, Krauss)")
      ->delimiter(',')
      ->check(CLI::IsMember(kModels));
  cmd->add_option("--duration", a->duration_s, "Recorded seconds per run (overrides the scenario)");
  cmd->add_option("--warmup", a->warmup_s, "Warm-up seconds per run (overrides the scenario)");
  cmd->add_option("--algorithm", a->algorithm, "NLopt algorithm: sbplx, neldermead, bobyqa, cobyla");
  cmd->add_option("--holdout", a->holdout,
                  "Share of the real vehicles kept apart (never searched on) for the final figure")
      ->check(CLI::Range(0.0, 0.9));
  cmd->add_option("--holdout-seed", a->holdout_seed, "Seed of the held-out vehicles' draw");
  addRepairOption(cmd, a->repair);
  cmd->add_option("--sample", a->sample,
                  "Simulated vehicles to measure: like-real (those cut the way the real file's "
                  "were: its lanes, the stretch each of its vehicles covers) or all")
      ->check(CLI::IsMember({"like-real", "all"}));
  return {cmd, [a] { return runCalibrate(*a); }};
}

}  // namespace iaknn::apps
