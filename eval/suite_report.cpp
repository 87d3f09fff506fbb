#include "eval/suite_report.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <tuple>

#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/error.h"
#include "eval/plot.h"
#include "eval/run_report.h"

namespace iaknn::eval {
namespace {

std::string num(double v, int precision = 3) {
  if (!std::isfinite(v)) return "";
  std::ostringstream o;
  o << std::fixed << std::setprecision(precision) << v;
  return o.str();
}

std::string scale(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

nlohmann::ordered_json hostSummary(const MetricsAccumulator& m) {
  const nlohmann::json j = m.toJson();
  nlohmann::ordered_json s;
  s["windows"] = j["windows"];
  s["rmse_m"] = j["host"]["rmse_m"];
  s["ade_m"] = j["host"]["ade_m"];
  s["fde_m"] = j["host"]["fde_m"];
  s["miss_rate"] = j["host"]["miss_rate"];
  if (j["host"].contains("nll")) {
    s["nll"] = j["host"]["nll"];
    s["coverage_1sigma"] = j["host"]["coverage_1sigma"];
    s["coverage_2sigma"] = j["host"]["coverage_2sigma"];
  }
  s["predictions"] = j["host"]["predictions"];
  s["complete_predictions"] = j["host"]["complete_predictions"];
  return s;
}

double at5(const nlohmann::json& j, const char* key) {
  if (!j["host"].contains(key)) return NAN;
  const auto& v = j["host"][key].value("5", nlohmann::json(nullptr));
  return v.is_number() ? v.get<double>() : NAN;
}

}  // namespace

std::string conditionOf(const std::string& scenario) {
  const auto pos = scenario.rfind('-');
  const std::string tail = pos == std::string::npos ? scenario : scenario.substr(pos + 1);
  return tail == "mild" || tail == "moderate" || tail == "congested" ? tail : scenario;
}

CellResult readCellResult(const std::filesystem::path& dir) {
  const auto path = dir / "metrics.json";
  std::ifstream in(path);
  if (!in)
    throw InputError("suite cell '" + dir.string() + "': no metrics.json (unfinished cell?)");
  try {
    const nlohmann::ordered_json j = nlohmann::ordered_json::parse(in);
    CellResult c;
    c.key = dir.filename().string();
    c.scenario = j.at("scenario").get<std::string>();
    c.condition = conditionOf(c.scenario);
    c.sensor_profile = j.at("sensor_profile").get<std::string>();
    c.seed = j.at("seed").get<std::uint64_t>();
    c.noise_scale = j.at("noise_scale").get<double>();
    if (std::filesystem::exists(dir / "cell.json")) {
      std::ifstream cf(dir / "cell.json");
      const nlohmann::json cj = nlohmann::json::parse(cf);
      c.sweep_axis = cj.at("sweep_axis").get<std::string>();
      c.sweep_level = cj.at("sweep_level").get<double>();
    }
    for (const auto& [name, m] : j.at("models").items()) {
      c.models.push_back(name);
      c.metrics.push_back(MetricsAccumulator::fromRaw(m.at("accumulator")));
    }
    return c;
  } catch (const nlohmann::json::exception& e) {
    throw InputError("'" + path.string() + "': malformed (" + std::string(e.what()) + ")");
  } catch (const InputError& e) {
    throw InputError("'" + path.string() + "': " + e.what());
  }
}

namespace {

// condition ("" = all), model, sensor, noise, sweep axis ("" = none), level
using Key = std::tuple<std::string, std::string, std::string, double, std::string, double>;

// The cells merged: per (model, sensor, noise[, sweep level]) over all
// conditions and per condition.
struct Aggregates {
  std::map<Key, MetricsAccumulator> agg;
  std::vector<std::string> model_order;  // as the cells first name them
  std::set<std::string> conditions;
  bool sweeps = false;
  // Outside any sweep.
  const MetricsAccumulator* merged(const std::string& cond, const std::string& model,
                                   const std::string& sensor, double noise) const {
    const auto it = agg.find(Key{cond, model, sensor, noise, "", 0.0});
    return it == agg.end() ? nullptr : &it->second;
  }
};

// results.csv's rows and results.json's cells; fills the aggregates.
std::string cellRows(const std::vector<CellResult>& cells, Aggregates& t,
                     nlohmann::ordered_json& jcells) {
  std::ostringstream csv;
  csv << "cell,scenario,condition,seed,sensor_profile,noise_scale,"
      << (t.sweeps ? "sweep_axis,sweep_level," : "")
      << "model,windows,rmse_1s_m,rmse_2s_m,rmse_3s_m,"
         "rmse_4s_m,rmse_5s_m,ade_m,fde_m,miss_rate,nll_5s,coverage_1sigma_5s,coverage_2sigma_5s\n";
  for (const CellResult& c : cells) {
    nlohmann::ordered_json jc = {{"cell", c.key},
                                 {"scenario", c.scenario},
                                 {"condition", c.condition},
                                 {"seed", c.seed},
                                 {"sensor_profile", c.sensor_profile},
                                 {"noise_scale", c.noise_scale}};
    if (!c.sweep_axis.empty()) {
      jc["sweep_axis"] = c.sweep_axis;
      jc["sweep_level"] = c.sweep_level;
    }
    t.conditions.insert(c.condition);
    for (std::size_t m = 0; m < c.models.size(); ++m) {
      const std::string& name = c.models[m];
      if (std::find(t.model_order.begin(), t.model_order.end(), name) == t.model_order.end())
        t.model_order.push_back(name);
      const nlohmann::json j = c.metrics[m].toJson();
      csv << c.key << "," << c.scenario << "," << c.condition << "," << c.seed << ","
          << c.sensor_profile << "," << scale(c.noise_scale) << ",";
      if (t.sweeps)
        csv << c.sweep_axis << "," << (c.sweep_axis.empty() ? "" : scale(c.sweep_level)) << ",";
      csv << name << "," << j["windows"].get<std::int64_t>();
      for (int s = 1; s <= 5; ++s) csv << "," << num(c.metrics[m].rmse(true, s));
      auto val = [&](const char* k) {
        const auto& v = j["host"][k];
        return v.is_number() ? v.get<double>() : NAN;
      };
      csv << "," << num(val("ade_m")) << "," << num(val("fde_m")) << "," << num(val("miss_rate"))
          << "," << num(at5(j, "nll")) << "," << num(at5(j, "coverage_1sigma")) << ","
          << num(at5(j, "coverage_2sigma")) << "\n";
      jc["models"][name] = hostSummary(c.metrics[m]);
      for (const std::string& cond : {std::string(), c.condition}) {
        const Key k{cond, name, c.sensor_profile, c.noise_scale, c.sweep_axis, c.sweep_level};
        auto it = t.agg.find(k);
        if (it == t.agg.end()) {
          t.agg.emplace(k, c.metrics[m]);
        } else {
          it->second.merge(c.metrics[m]);
        }
      }
    }
    jcells.push_back(jc);
  }

  return csv.str();
}

// One Markdown table of the aggregates of a condition ("" = all), and its
// rows in results.json.
void appendTable(const Aggregates& t, const std::string& cond, std::ostringstream& md,
                 nlohmann::ordered_json& jagg) {
  md << "| model | sensor | noise |" << (t.sweeps ? " sweep |" : "")
     << " windows | 1 s | 2 s | 3 s | 4 s | 5 s | ADE | FDE | NLL 5 s | 1σ / 2σ 5 s |\n"
     << "|---|---|---|" << (t.sweeps ? "---|" : "") << "---|---|---|---|---|---|---|---|---|---|\n";
  for (const std::string& model : t.model_order) {
    for (const auto& [k, m] : t.agg) {
      if (std::get<0>(k) != cond || std::get<1>(k) != model) continue;
      const nlohmann::json j = m.toJson();
      md << "| " << model << " | " << std::get<2>(k) << " | " << scale(std::get<3>(k)) << " | ";
      if (t.sweeps)
        md << (std::get<4>(k).empty() ? "–" : std::get<4>(k) + " = " + scale(std::get<5>(k)))
           << " | ";
      md << j["windows"].get<std::int64_t>() << " |";
      auto cell = [](double x) { return std::isfinite(x) ? num(x, 2) : std::string("–"); };
      for (int s = 1; s <= 5; ++s) md << " " << cell(m.rmse(true, s)) << " |";
      auto v = [&](const char* key) {
        return j["host"][key].is_number() ? j["host"][key].get<double>() : NAN;
      };
      md << " " << cell(v("ade_m")) << " | " << cell(v("fde_m")) << " | " << cell(at5(j, "nll"))
         << " | ";
      const double c1 = at5(j, "coverage_1sigma"), c2 = at5(j, "coverage_2sigma");
      md << (std::isfinite(c1) ? num(100 * c1, 0) + " % / " + num(100 * c2, 0) + " %" : "–")
         << " |\n";
      nlohmann::ordered_json e = {{"condition", cond.empty() ? "all" : cond},
                                  {"model", model},
                                  {"sensor_profile", std::get<2>(k)},
                                  {"noise_scale", std::get<3>(k)}};
      if (!std::get<4>(k).empty()) {
        e["sweep_axis"] = std::get<4>(k);
        e["sweep_level"] = std::get<5>(k);
      }
      e["host"] = hostSummary(m);
      jagg.push_back(e);
    }
  }
  md << "\n";
}

// The sensor profiles and noise scales outside any sweep, and each sweep
// axis's levels.
struct PlotAxes {
  std::set<std::string> sensors;
  std::set<double> noises;
  std::map<std::string, std::set<double>> axes;
};

// rmse_horizon.png and calibration.png at the noise scale closest to 1 of
// the first sensor (cells outside any sweep; a suite of sweeps alone has none).
void horizonPlots(const std::filesystem::path& dir, const std::string& suite_name,
                  const Aggregates& t, const PlotAxes& p) {
  const auto& sensors = p.sensors;
  const auto& noises = p.noises;
  std::vector<Series> horizon, calib;
  const std::string sensor0 = sensors.empty() ? std::string() : *sensors.begin();
  double noise_ref = noises.empty() ? 1.0 : *noises.begin();
  for (double n : noises) noise_ref = std::abs(n - 1.0) < std::abs(noise_ref - 1.0) ? n : noise_ref;
  for (std::size_t mi = 0; mi < t.model_order.size(); ++mi) {
    const MetricsAccumulator* m = t.merged("", t.model_order[mi], sensor0, noise_ref);
    if (!m) continue;
    Series s{t.model_order[mi], {}, {}, false, static_cast<int>(mi)};
    for (int h = 1; h <= 5; ++h) {
      s.x.push_back(h);
      s.y.push_back(m->rmse(true, h));
    }
    horizon.push_back(s);
    appendCalibrationSeries(t.model_order[mi], m->raw(), static_cast<int>(mi), &calib);
  }
  if (!horizon.empty())
    writeLinePlot(dir / "rmse_horizon.png",
                  "Host RMSE vs horizon (" + sensor0 + " x" + scale(noise_ref) + ", suite " +
                      suite_name + ")",
                  "horizon [s]", "RMSE [m]", horizon);
  if (!calib.empty()) {
    appendCalibratedReference(&calib);
    writeLinePlot(dir / "calibration.png",
                  "Host truth inside the 1s / 2s ellipse (" + sensor0 + " x" + scale(noise_ref) +
                      "); grey = calibrated",
                  "horizon [s]", "coverage", calib);
  }
}

// rmse5_noise.png (and one per condition): host RMSE at 5 s against the
// noise scale.
void noisePlots(const std::filesystem::path& dir, const Aggregates& t, const PlotAxes& p) {
  const auto& sensors = p.sensors;
  const auto& noises = p.noises;
  auto noisePlot = [&](const std::string& cond, const std::filesystem::path& file) {
    std::vector<Series> out;
    for (std::size_t mi = 0; mi < t.model_order.size(); ++mi) {
      for (const std::string& sensor : sensors) {
        Series s{t.model_order[mi] + (sensors.size() > 1 ? " " + sensor : ""),
                 {},
                 {},
                 false,
                 static_cast<int>(mi)};
        for (double n : noises) {
          const MetricsAccumulator* m = t.merged(cond, t.model_order[mi], sensor, n);
          if (!m) continue;
          s.x.push_back(n);
          s.y.push_back(m->rmse(true, 5));
        }
        if (!s.x.empty()) out.push_back(s);
      }
    }
    writeLinePlot(file,
                  "Host RMSE at 5 s vs noise scale (" +
                      (cond.empty() ? std::string("all conditions") : cond) + ")",
                  "noise scale", "RMSE at 5 s [m]", out);
  };
  if (noises.size() > 1) {
    noisePlot("", dir / "rmse5_noise.png");
    for (const std::string& cond : t.conditions)
      noisePlot(cond, dir / ("rmse5_noise_" + cond + ".png"));
  }
}

// One plot per sweep axis: host RMSE at 5 s against the axis's level, over
// all conditions, one line per model (and sensor × noise scale when the
// suite has several).
void sweepPlots(const std::filesystem::path& dir, const std::string& suite_name,
                const Aggregates& t, const PlotAxes& p) {
  std::set<std::pair<std::string, double>> bases;
  for (const auto& [k, m] : t.agg) {
    if (!std::get<4>(k).empty()) bases.insert({std::get<2>(k), std::get<3>(k)});
  }
  for (const auto& [axis, levels] : p.axes) {
    std::vector<Series> out;
    for (std::size_t mi = 0; mi < t.model_order.size(); ++mi) {
      for (const auto& [sensor, noise] : bases) {
        Series s{t.model_order[mi] + (bases.size() > 1 ? " " + sensor + " x" + scale(noise) : ""),
                 {},
                 {},
                 false,
                 static_cast<int>(mi)};
        for (double level : levels) {
          const auto it = t.agg.find(Key{"", t.model_order[mi], sensor, noise, axis, level});
          if (it == t.agg.end()) continue;
          s.x.push_back(level);
          s.y.push_back(it->second.rmse(true, 5));
        }
        if (!s.x.empty()) out.push_back(s);
      }
    }
    writeLinePlot(dir / ("rmse5_sweep_" + axis + ".png"),
                  "Host RMSE at 5 s vs " + axis + " (suite " + suite_name + ")", axis + " level",
                  "RMSE at 5 s [m]", out);
  }
}

}  // namespace

std::string writeSuiteReport(const std::filesystem::path& dir, const std::string& suite_name,
                             std::vector<CellResult> cells) {
  std::sort(cells.begin(), cells.end(),
            [](const CellResult& a, const CellResult& b) { return a.key < b.key; });
  if (cells.empty()) throw InputError("suite '" + suite_name + "': no finished cells to report");
  Aggregates t;
  for (const CellResult& c : cells) t.sweeps |= !c.sweep_axis.empty();
  nlohmann::ordered_json jcells = nlohmann::ordered_json::array();
  const std::string csv = cellRows(cells, t, jcells);

  nlohmann::ordered_json jagg = nlohmann::ordered_json::array();
  std::ostringstream md;
  md << "# Suite " << suite_name << "\n\n"
     << cells.size()
     << " cells. Host RMSE in metres at each horizon, merged over scenarios and seeds; NLL in "
        "nats; coverage "
        "= share of ground truth inside the 1σ / 2σ ellipse at 5 s (calibrated: 39 % / 86 %).\n\n";
  md << "## All conditions\n\n";
  appendTable(t, "", md, jagg);
  for (const std::string& cond : t.conditions) {
    md << "## " << cond << "\n\n";
    appendTable(t, cond, md, jagg);
  }
  md << "software " << kVersion << "\n";

  PlotAxes axes;
  for (const auto& [k, m] : t.agg) {
    if (!std::get<4>(k).empty()) {
      axes.axes[std::get<4>(k)].insert(std::get<5>(k));
      continue;
    }
    axes.sensors.insert(std::get<2>(k));
    axes.noises.insert(std::get<3>(k));
  }
  horizonPlots(dir, suite_name, t, axes);
  noisePlots(dir, t, axes);
  sweepPlots(dir, suite_name, t, axes);

  nlohmann::ordered_json results = {{"suite", suite_name},
                                    {"software_version", kVersion},
                                    {"cells", jcells},
                                    {"aggregates", jagg}};
  writeFileAtomically(dir / "results.csv", csv);
  writeFileAtomically(dir / "results.json", results.dump(2) + "\n");
  writeFileAtomically(dir / "results.md", md.str());
  return md.str();
}

}  // namespace iaknn::eval
