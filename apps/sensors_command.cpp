// iaknn sensors [PROFILE]: every sensor parameter, its range and meaning,
// and its value in each profile (or in one profile at a scale with
// overrides, as a scenario or suite would give it).
#include <cstdio>
#include <nlohmann/json.hpp>

#include "apps/commands.h"
#include "sim/scenario.h"
#include "sim/sensor.h"

namespace iaknn::apps {
namespace {

std::string value(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

std::string range(const sim::SensorField& f) {
  if (f.kind == "flag") return "0 | 1";
  return (f.kind == "integer" ? "int " : "") + value(f.min) + " .. " + value(f.max);
}

}  // namespace

Command addSensorsCommand(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand(
      "sensors",
      "List the sensor parameters (what overrides and sweeps may set) and the profiles' values");
  auto profile = std::make_shared<std::string>();
  auto scale = std::make_shared<double>(1.0);
  auto sets = std::make_shared<std::vector<std::string>>();
  auto json = std::make_shared<bool>(false);
  cmd->add_option("profile", *profile, "One profile to show (with --noise-scale and --set)")
      ->check(CLI::IsMember(sim::sensorProfiles()));
  cmd->add_option("--noise-scale", *scale, "Noise scale of that profile")
      ->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--set", *sets, "FIELD=VALUE override (repeatable)");
  cmd->add_flag("--json", *json, "Machine-readable output");
  return {
      cmd, [=] {
        std::vector<sim::SensorSpec> specs;
        if (profile->empty()) {
          for (const auto& p : sim::sensorProfiles()) specs.push_back({p, *scale, {}});
        } else {
          sim::SensorSpec s{*profile, *scale, {}};
          for (const auto& t : *sets) s.overrides.push_back(sim::parseSensorSetting(t, "--set"));
          specs.push_back(s);
        }
        std::vector<sim::SensorParams> params;
        for (const auto& s : specs) params.push_back(s.params());
        if (*json) {
          nlohmann::ordered_json j = nlohmann::ordered_json::array();
          for (const auto& f : sim::sensorFields()) {
            nlohmann::ordered_json e = {
                {"name", f.name}, {"kind", f.kind}, {"min", f.min}, {"max", f.max}, {"doc", f.doc}};
            for (std::size_t i = 0; i < specs.size(); ++i)
              e["values"][specs[i].label()] = sim::sensorField(params[i], f.name);
            j.push_back(e);
          }
          std::printf("%s\n", j.dump(2).c_str());
          return 0;
        }
        if (!profile->empty()) std::printf("values of %s\n\n", specs[0].label().c_str());
        std::printf("%-24s %-16s", "parameter", "range");
        for (const auto& s : specs) std::printf(" %12s", s.profile.c_str());
        std::printf("  meaning\n");
        for (const auto& f : sim::sensorFields()) {
          std::printf("%-24s %-16s", f.name.c_str(), range(f).c_str());
          for (const auto& p : params)
            std::printf(" %12s", value(sim::sensorField(p, f.name)).c_str());
          std::printf("  %s\n", f.doc.c_str());
        }
        std::printf(
            "\nA scenario sets single parameters with sensor: {profile: ngsim-like, overrides: "
            "{dropout_prob: "
            "0.05}}, or gives a full set with sensor: {params: {...}}; a run takes --sensor-set "
            "FIELD=VALUE; a "
            "suite takes sensor_overrides: {...} and sweep: {FIELD: [levels]}.\n");
        return 0;
      }};
}

}  // namespace iaknn::apps
