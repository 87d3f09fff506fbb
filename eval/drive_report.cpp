#include "eval/drive_report.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <tuple>

#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/error.h"
#include "eval/plot.h"
#include "eval/suite_report.h"

namespace iaknn::eval {
namespace {

using nlohmann::json;

constexpr double kDtS = 0.1;  // TTC samples are one per driven step
constexpr int kTtcCurvePoints = 40;
constexpr double kTtcCurveStepS = 0.25;

json number(double v) { return std::isfinite(v) && std::abs(v) < 1e8 ? json(v) : json(); }

std::string fmt(const json& v, const char* f, double scale = 1.0) {
  if (v.is_null()) return "–";
  char b[32];
  std::snprintf(b, sizeof b, f, v.get<double>() * scale);
  return b;
}

// The exact sums of one episode (or of several, added).
struct Sums {
  double egos = 0, driven = 0, colliding = 0, collisions = 0, hard_brakes = 0;
  double lane_changes = 0, aborted = 0;
  double driven_s = 0, distance_m = 0, ttc_low_s = 0, hard_brake_s = 0, follower_brake_s = 0;
  double jerk_sq = 0, jerk_n = 0;
  double min_ttc_s = 1e9, min_gap_m = 1e9, follower_min_accel = 0;
  std::vector<double> nb_sq = {0, 0, 0}, nb_n = {0, 0, 0};

  void add(const Sums& o) {
    for (auto [a, b] : {std::pair{&egos, o.egos},
                        {&driven, o.driven},
                        {&colliding, o.colliding},
                        {&collisions, o.collisions},
                        {&hard_brakes, o.hard_brakes},
                        {&lane_changes, o.lane_changes},
                        {&aborted, o.aborted},
                        {&driven_s, o.driven_s},
                        {&distance_m, o.distance_m},
                        {&ttc_low_s, o.ttc_low_s},
                        {&hard_brake_s, o.hard_brake_s},
                        {&follower_brake_s, o.follower_brake_s},
                        {&jerk_sq, o.jerk_sq},
                        {&jerk_n, o.jerk_n}}) {
      *a += b;
    }
    min_ttc_s = std::min(min_ttc_s, o.min_ttc_s);
    min_gap_m = std::min(min_gap_m, o.min_gap_m);
    follower_min_accel = std::min(follower_min_accel, o.follower_min_accel);
    for (std::size_t h = 0; h < nb_sq.size(); ++h) {
      nb_sq[h] += o.nb_sq[h];
      nb_n[h] += o.nb_n[h];
    }
  }
  json sumsJson() const {
    return {{"egos", egos},
            {"egos_driven", driven},
            {"colliding_egos", colliding},
            {"collisions", collisions},
            {"hard_brakes", hard_brakes},
            {"lane_changes", lane_changes},
            {"lane_changes_aborted", aborted},
            {"driven_s", driven_s},
            {"distance_m", distance_m},
            {"ttc_below_1_5_s", ttc_low_s},
            {"hard_brake_s", hard_brake_s},
            {"follower_hard_brake_s", follower_brake_s},
            {"jerk_sq_sum", jerk_sq},
            {"jerk_n", jerk_n},
            {"min_ttc_s", number(min_ttc_s)},
            {"min_gap_m", number(min_gap_m)},
            {"follower_min_accel_mps2", follower_min_accel},
            {"neighbour_sq_sum", nb_sq},
            {"neighbour_n", nb_n}};
  }
  static Sums fromJson(const json& j) {
    Sums s;
    s.egos = j.at("egos");
    s.driven = j.at("egos_driven");
    s.colliding = j.at("colliding_egos");
    s.collisions = j.at("collisions");
    s.hard_brakes = j.at("hard_brakes");
    s.lane_changes = j.at("lane_changes");
    s.aborted = j.at("lane_changes_aborted");
    s.driven_s = j.at("driven_s");
    s.distance_m = j.at("distance_m");
    s.ttc_low_s = j.at("ttc_below_1_5_s");
    s.hard_brake_s = j.at("hard_brake_s");
    s.follower_brake_s = j.at("follower_hard_brake_s");
    s.jerk_sq = j.at("jerk_sq_sum");
    s.jerk_n = j.at("jerk_n");
    s.min_ttc_s = j.at("min_ttc_s").is_null() ? 1e9 : j.at("min_ttc_s").get<double>();
    s.min_gap_m = j.at("min_gap_m").is_null() ? 1e9 : j.at("min_gap_m").get<double>();
    s.follower_min_accel = j.at("follower_min_accel_mps2");
    s.nb_sq = j.at("neighbour_sq_sum").get<std::vector<double>>();
    s.nb_n = j.at("neighbour_n").get<std::vector<double>>();
    return s;
  }
  // The figures a table shows.
  json figures() const {
    json r = json::object();
    const char* keys[] = {"1s", "3s", "5s"};
    for (std::size_t h = 0; h < nb_sq.size(); ++h)
      r[keys[h]] = nb_n[h] > 0 ? json(std::sqrt(nb_sq[h] / nb_n[h])) : json();
    return {{"egos", egos},
            {"egos_driven", driven},
            {"driven_s", driven_s},
            {"collisions", collisions},
            {"collision_rate", driven > 0 ? colliding / driven : 0.0},
            {"min_ttc_s", number(min_ttc_s)},
            {"ttc_below_1_5_share", driven_s > 0 ? ttc_low_s / driven_s : 0.0},
            {"min_gap_m", number(min_gap_m)},
            {"hard_brakes", hard_brakes},
            {"hard_brakes_per_ego_min", driven_s > 0 ? hard_brakes / (driven_s / 60.0) : 0.0},
            {"progress_mps", driven_s > 0 ? distance_m / driven_s : 0.0},
            {"rms_jerk_mps3", jerk_n > 0 ? std::sqrt(jerk_sq / jerk_n) : 0.0},
            {"lane_changes", lane_changes},
            {"lane_changes_aborted", aborted},
            {"follower_min_accel_mps2", follower_min_accel},
            {"follower_hard_brake_s", follower_brake_s},
            {"neighbour_rmse_m", r}};
  }
};

Sums sumsOf(const DriveEpisode& ep) {
  Sums s;
  for (const EgoMetrics& e : ep.egos) {
    ++s.egos;
    if (!e.driven) continue;
    ++s.driven;
    s.colliding += e.collisions > 0 ? 1 : 0;
    s.collisions += e.collisions;
    s.hard_brakes += e.hard_brakes;
    s.lane_changes += e.lane_changes;
    s.aborted += e.lane_changes_aborted;
    s.driven_s += e.driven_s;
    s.distance_m += e.distance_m;
    s.ttc_low_s += e.ttc_below_1_5_s;
    s.hard_brake_s += e.hard_brake_s;
    s.follower_brake_s += e.follower_hard_brake_s;
    s.jerk_sq += e.sum_jerk2;
    s.jerk_n += e.jerk_n;
    s.min_ttc_s = std::min(s.min_ttc_s, e.min_ttc_s);
    s.min_gap_m = std::min(s.min_gap_m, e.min_gap_m);
    s.follower_min_accel = std::min(s.follower_min_accel, e.follower_min_accel_mps2);
  }
  s.nb_sq = ep.neighbours.sum_sq;
  s.nb_n = ep.neighbours.n;
  return s;
}

const char* kTableHead =
    "| model | planner | egos driven | collisions | egos that collided | min TTC (s) | time TTC < "
    "1.5 s | hard brakes per ego-minute | progress (m/s) | RMS jerk (m/s³) | lane changes "
    "(aborted) | follower min accel (m/s²) | neighbour RMSE 1 / 3 / 5 s (m) |";
const char* kTableRule = "|---|---|---|---|---|---|---|---|---|---|---|---|---|";

std::string row(const std::string& model, const std::string& planner, const json& f) {
  const auto& r = f["neighbour_rmse_m"];
  std::ostringstream m;
  m << "| " << model << " | " << planner << " | " << fmt(f["egos_driven"], "%.0f") << "/"
    << fmt(f["egos"], "%.0f") << " | " << fmt(f["collisions"], "%.0f") << " | "
    << fmt(f["collision_rate"], "%.0f %%", 100.0) << " | " << fmt(f["min_ttc_s"], "%.2f") << " | "
    << fmt(f["ttc_below_1_5_share"], "%.2f %%", 100.0) << " | "
    << fmt(f["hard_brakes_per_ego_min"], "%.2f") << " | " << fmt(f["progress_mps"], "%.2f") << " | "
    << fmt(f["rms_jerk_mps3"], "%.2f") << " | " << fmt(f["lane_changes"], "%.0f") << " ("
    << fmt(f["lane_changes_aborted"], "%.0f") << ") | " << fmt(f["follower_min_accel_mps2"], "%.2f")
    << " | " << fmt(r["1s"], "%.2f") << " / " << fmt(r["3s"], "%.2f") << " / "
    << fmt(r["5s"], "%.2f") << " |\n";
  return m.str();
}

// The share of driven time (%) below TTC x = 0, 0.25, ... 10 s: kept in
// drive.json, so that a merged cell redraws its plot.
json ttcShareCurve(const DriveEpisode& ep) {
  std::vector<double> t = ep.ttc_samples_s;
  std::sort(t.begin(), t.end());
  const double steps = ep.drivenS() / kDtS;
  json y = json::array();
  for (int i = 0; i <= kTtcCurvePoints; ++i) {
    const auto n = std::upper_bound(t.begin(), t.end(), i * kTtcCurveStepS) - t.begin();
    y.push_back(steps > 0 ? json(100.0 * static_cast<double>(n) / steps) : json());
  }
  return y;
}

// drive.png: the share of driven time below each TTC, one line per episode
// (an episode from a drive.json without the curve is left out).
void ttcPlot(const std::filesystem::path& path, const json& episodes) {
  std::vector<Series> series;
  for (const auto& ep : episodes) {
    if (!ep.contains("ttc_share_pct")) continue;
    Series s;
    s.name = ep.at("model").get<std::string>();
    const json& y = ep.at("ttc_share_pct");
    for (std::size_t i = 0; i < y.size(); ++i) {
      s.x.push_back(static_cast<double>(i) * kTtcCurveStepS);
      s.y.push_back(y[i].is_null() ? NAN : y[i].get<double>());
    }
    series.push_back(std::move(s));
  }
  writeLinePlot(path, "Closed loop: driven time closing on the leader below a TTC",
                "time to collision (s)", "share of driven time (%)", series);
}

// Writes DIR/drive.png, drive.md, then drive.json from drive.json's content.
std::string renderDriveReport(const std::filesystem::path& dir, const json& j) {
  std::ostringstream m;
  m << "# Closed loop: " << j.at("scenario_name").get<std::string>() << ", seed "
    << j.at("seed").dump() << "\n\nSensor " << j.at("sensor").get<std::string>();
  if (j.contains("ego")) {
    const json& e = j["ego"];
    m << "; " << e.at("count").dump() << " egos from " << e.at("first_depart_s").dump()
      << " s after the warm-up, every " << e.at("interval_s").dump() << " s, on route `"
      << e.at("route").get<std::string>() << "`; replanning every " << e.at("replan_s").dump()
      << " s";
  }
  m << ". Software " << j.at("software").get<std::string>() << ".\n\n"
    << kTableHead << " real time |\n"
    << kTableRule << "---|\n";
  for (const auto& e : j.at("episodes")) {
    std::string r = row(e.at("model"), e.at("planner"), e);
    r.pop_back();
    m << r << " " << fmt(e["real_time_factor"], "%.1f×") << " |\n";
  }
  m << "\nTTC is to the true leader in the ego's lane, while closing; a collision is SUMO's "
       "(bodies touching; nobody teleports). `drive.png`: the share of driven time below each "
       "TTC. Definitions: docs/closed-loop.md.\n";
  ttcPlot(dir / "drive.png", j.at("episodes"));
  writeFileAtomically(dir / "drive.md", m.str());
  writeFileAtomically(dir / "drive.json", j.dump(2) + "\n");
  return m.str();
}

}  // namespace

json episodeJson(const DriveEpisode& ep) {
  const Sums s = sumsOf(ep);
  json j = s.figures();
  j["model"] = ep.model;
  j["planner"] = ep.planner;
  j["sums"] = s.sumsJson();
  j["predictions"] = ep.predictions;
  j["wall_s"] = ep.wall_s;
  j["model_s"] = ep.model_s;
  j["real_time_factor"] = ep.wall_s > 0 ? ep.simulated_s / ep.wall_s : 0.0;
  j["ttc_share_pct"] = ttcShareCurve(ep);
  json egos = json::array();
  for (const EgoMetrics& e : ep.egos) {
    egos.push_back({{"id", e.sumo_id},
                    {"driven", e.driven},
                    {"depart_s", number(e.depart_s)},
                    {"start_s", number(e.start_s)},
                    {"end_s", number(e.end_s)},
                    {"driven_s", e.driven_s},
                    {"collisions", e.collisions},
                    {"min_ttc_s", number(e.min_ttc_s)},
                    {"ttc_below_1_5_s", e.ttc_below_1_5_s},
                    {"min_gap_m", number(e.min_gap_m)},
                    {"hard_brakes", e.hard_brakes},
                    {"progress_mps", e.progressMps()},
                    {"rms_jerk_mps3", e.rmsJerk()},
                    {"lane_changes", e.lane_changes},
                    {"lane_changes_aborted", e.lane_changes_aborted},
                    {"follower_min_accel_mps2", e.follower_min_accel_mps2},
                    {"follower_hard_brake_s", e.follower_hard_brake_s}});
    json events = json::array();
    for (const CollisionEvent& c : e.collision_events) {
      events.push_back({{"time_s", c.time_s},
                        {"other", c.other},
                        {"dx_m", c.dx_m},
                        {"dy_m", c.dy_m},
                        {"ego_speed_mps", c.ego_speed_mps},
                        {"other_speed_mps", c.other_speed_mps}});
    }
    egos.back()["collision_events"] = events;
  }
  j["per_ego"] = egos;
  return j;
}

std::string writeDriveReport(const std::filesystem::path& dir, const sim::Scenario& sc,
                             const std::string& sensor_profile, double noise_scale,
                             const std::string& sensor_label,
                             const std::vector<std::string>& model_specs,
                             const std::vector<DriveEpisode>& eps) {
  json j;
  j["software"] = kVersion;
  j["scenario_name"] = sc.name;
  j["scenario"] = sim::toYaml(sc);
  j["seed"] = sc.seed;
  j["sensor_profile"] = sensor_profile;
  j["noise_scale"] = noise_scale;
  j["sensor"] = sensor_label;
  j["models"] = model_specs;
  j["ego"] = {{"count", sc.ego.count},
              {"first_depart_s", sc.ego.first_depart_s},
              {"interval_s", sc.ego.interval_s},
              {"route", sc.ego.route},
              {"replan_s", sc.ego.replan_s}};
  j["episodes"] = json::array();
  for (const auto& ep : eps) j["episodes"].push_back(episodeJson(ep));
  return renderDriveReport(dir, j);
}

namespace {

// "" when two recorded scenarios simulate the same, else the first line that
// differs. Both are read back and written again, so a setting that a later
// version writes out and an earlier one left at the same default (e.g.
// drivers' lc_strategic) does not count.
std::string scenarioDifference(const json& a, const std::filesystem::path& a_file, const json& b) {
  if (!a.is_string() || !b.is_string()) return a == b ? "" : "not both YAML text";
  std::string ta = a.get<std::string>(), tb = b.get<std::string>();
  if (ta == tb) return "";
  try {
    std::string ca = sim::toYaml(sim::scenarioFromYaml(ta, a_file));
    std::string cb = sim::toYaml(sim::scenarioFromYaml(tb, a_file));
    ta = std::move(ca);
    tb = std::move(cb);
  } catch (const InputError&) {
    // A scenario this version cannot read: both are compared as text.
  }
  std::istringstream la(ta), lb(tb);
  std::string x, y;
  while (true) {
    const bool more_a = static_cast<bool>(std::getline(la, x));
    const bool more_b = static_cast<bool>(std::getline(lb, y));
    if (!more_a && !more_b) return "";
    if (!more_a || !more_b || x != y) {
      return "'" + (more_a ? x : std::string("(end)")) + "' against '" +
             (more_b ? y : std::string("(end)")) + "'";
    }
  }
}

}  // namespace

void mergeDriveCell(const std::vector<std::filesystem::path>& cells,
                    const std::filesystem::path& dest) {
  json merged;
  std::filesystem::path first;
  for (const auto& cell : cells) {
    const auto file = cell / "drive.json";
    json j;
    try {
      std::ifstream f(file);
      j = json::parse(f);
      if (merged.is_null()) {
        merged = std::move(j);
        first = file;
        continue;
      }
      // The same run of the cell meets the same traffic: one scenario (with
      // its seed), one sensor, one noise scale.
      const std::string diff = scenarioDifference(j.at("scenario"), file, merged.at("scenario"));
      if (!diff.empty()) {
        throw InputError("--merge: " + file.string() + ": its scenario differs from " +
                         first.string() + "'s (" + diff +
                         "); not the same run of the cell, cannot merge");
      }
      for (const char* k : {"seed", "sensor", "sensor_profile", "noise_scale"}) {
        if (j.at(k) != merged.at(k)) {
          throw InputError("--merge: " + file.string() + ": field '" + k + "' differs from " +
                           first.string() + "; not the same run of the cell, cannot merge");
        }
      }
      for (auto& ep : j.at("episodes")) {
        const std::string model = ep.at("model");
        bool have = false;
        for (const auto& e : merged["episodes"]) have = have || e.at("model") == model;
        if (have) {
          spdlog::warn("cell {}: model {} is in more than one directory; keeping the first",
                       cell.filename().string(), model);
          continue;
        }
        merged["episodes"].push_back(std::move(ep));
      }
      for (const auto& m : j.value("models", json::array())) {
        auto& have = merged["models"];
        if (std::find(have.begin(), have.end(), m) == have.end()) have.push_back(m);
      }
    } catch (const json::exception& e) {
      throw InputError(file.string() + ": not a drive report (" + e.what() + ")");
    }
  }
  if (merged.is_null()) return;
  std::filesystem::create_directories(dest);
  const auto cell_json = cells.front() / "cell.json";
  if (std::filesystem::exists(cell_json)) {
    std::ifstream f(cell_json);
    std::ostringstream text;
    text << f.rdbuf();
    writeFileAtomically(dest / "cell.json", text.str());
  }
  try {
    renderDriveReport(dest, merged);
  } catch (const json::exception& e) {
    throw InputError(first.string() + ": not a drive report (" + e.what() + ")");
  }
}

namespace {

// A drive suite's cells summed per (condition, axis, level or noise scale,
// model's first appearance, model, planner): tables by condition and axis,
// rows by level and model.
struct DriveGroups {
  using Key = std::tuple<std::string, std::string, double, int, std::string, std::string>;
  std::map<Key, Sums> groups;
  std::map<std::string, int> model_order;
  std::set<std::string> conditions;
  int cells = 0;

  void read(const std::filesystem::path& cell) {
    try {
      std::ifstream f(cell / "drive.json");
      const json j = json::parse(f);
      std::string axis;
      double level = j.at("noise_scale");
      if (std::filesystem::exists(cell / "cell.json")) {
        std::ifstream c(cell / "cell.json");
        const json cj = json::parse(c);
        axis = cj.at("sweep_axis");
        level = cj.at("sweep_level");
      }
      const std::string condition = conditionOf(j.at("scenario_name"));
      conditions.insert(condition);
      for (const auto& ep : j.at("episodes")) {
        const std::string model = ep.at("model");
        model_order.emplace(model, static_cast<int>(model_order.size()));
        const int order = model_order.at(model);
        const Sums sums = Sums::fromJson(ep.at("sums"));
        groups[{condition, axis, level, order, model, ep.at("planner")}].add(sums);
        groups[{"all", axis, level, order, model, ep.at("planner")}].add(sums);
      }
    } catch (const json::exception& e) {
      throw InputError((cell / "drive.json").string() + ": not a drive report (" + e.what() + ")");
    }
    ++cells;
  }

  // Per axis: collision and TTC plots, one line per model and condition.
  void plots(const std::filesystem::path& dir) const {
    std::set<std::string> axes;
    for (const auto& [key, s] : groups) axes.insert(std::get<1>(key));
    for (const std::string& axis : axes) {
      std::vector<Series> coll, ttc;
      int ci = 0;
      for (const std::string& condition : conditions) {
        for (const auto& [model, order] : model_order) {
          Series a, b;
          a.name = b.name = conditions.size() > 1 ? model + " (" + condition + ")" : model;
          a.colour = b.colour = order;
          a.dashed = b.dashed = ci > 0;
          for (const auto& [key, s] : groups) {
            if (std::get<4>(key) != model || std::get<0>(key) != condition ||
                std::get<1>(key) != axis)
              continue;
            const json f = s.figures();
            a.x.push_back(std::get<2>(key));
            a.y.push_back(100.0 * f["collision_rate"].get<double>());
            b.x.push_back(std::get<2>(key));
            b.y.push_back(100.0 * f["ttc_below_1_5_share"].get<double>());
          }
          if (a.x.empty()) continue;
          coll.push_back(std::move(a));
          ttc.push_back(std::move(b));
        }
        ++ci;
      }
      const std::string suffix = axis.empty() ? "noise" : "sweep_" + axis;
      const std::string x_label = axis.empty() ? "sensor noise scale" : axis;
      writeLinePlot(dir / ("drive_collisions_" + suffix + ".png"),
                    "Closed loop: egos that collided", x_label, "egos with a collision (%)", coll);
      writeLinePlot(dir / ("drive_ttc_" + suffix + ".png"),
                    "Closed loop: driven time with TTC below 1.5 s", x_label,
                    "share of driven time (%)", ttc);
    }
  }
};

}  // namespace

std::string writeDriveSuiteReport(const std::filesystem::path& dir, const std::string& suite_name) {
  DriveGroups d;
  const auto cells_dir = dir / "cells";
  std::vector<std::filesystem::path> found;
  if (std::filesystem::is_directory(cells_dir)) {
    for (const auto& e : std::filesystem::directory_iterator(cells_dir)) {
      if (e.is_directory() && std::filesystem::exists(e.path() / "drive.json"))
        found.push_back(e.path());
    }
  }
  std::sort(found.begin(), found.end());
  for (const auto& cell : found) d.read(cell);
  json out;
  out["suite"] = suite_name;
  out["software"] = kVersion;
  out["cells"] = d.cells;
  out["groups"] = json::array();
  std::ostringstream md, csv;
  md << "# Closed-loop suite " << suite_name << "\n\n"
     << d.cells << " cells; each row sums every seed of its condition and level. Software "
     << kVersion << ".\n";
  csv << "model,planner,condition,axis,level,egos_driven,collisions,collision_rate,ttc_below_1_5_"
         "share,hard_brakes_per_ego_min,progress_mps,rms_jerk_mps3,min_ttc_s,neighbour_rmse_5s_m\n";
  std::string last_table;
  for (const auto& [key, sums] : d.groups) {
    const auto& [condition, axis, level, order, model, planner] = key;
    const json f = sums.figures();
    json g = f;
    g["model"] = model;
    g["planner"] = planner;
    g["condition"] = condition;
    g["axis"] = axis.empty() ? "noise_scale" : axis;
    g["level"] = level;
    out["groups"].push_back(g);
    const std::string table = condition + " / " + (axis.empty() ? "noise scale" : axis);
    char lv[32];
    std::snprintf(lv, sizeof lv, "%g", level);
    if (table != last_table) {
      md << "\n## " << table << "\n\n| level " << kTableHead << "\n|---" << kTableRule << "\n";
      last_table = table;
    }
    md << "| " << lv << " " << row(model, planner, f);
    csv << model << "," << planner << "," << condition << "," << g["axis"].get<std::string>() << ","
        << lv << "," << f["egos_driven"] << "," << f["collisions"] << "," << f["collision_rate"]
        << "," << f["ttc_below_1_5_share"] << "," << f["hard_brakes_per_ego_min"] << ","
        << f["progress_mps"] << "," << f["rms_jerk_mps3"] << ","
        << (f["min_ttc_s"].is_null() ? "" : f["min_ttc_s"].dump()) << ","
        << (f["neighbour_rmse_m"]["5s"].is_null() ? "" : f["neighbour_rmse_m"]["5s"].dump())
        << "\n";
  }
  d.plots(dir);
  writeFileAtomically(dir / "drive_results.csv", csv.str());
  writeFileAtomically(dir / "drive_results.json", out.dump(2) + "\n");
  writeFileAtomically(dir / "drive_results.md", md.str());
  return md.str();
}

}  // namespace iaknn::eval
