// iaknn noise-response: does IaKNN's filter adapt to the noise it sees? One
// simulation run observed through the sensor at several noise scales (the
// same traffic, the same seed), and for every window the measurement noise R
// that LSTM_R expects at the last filter step. A filter that adapts expects
// more noise from noisier input (the paper's case for learning Q and R).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/error.h"
#include "core/progress.h"
#include "core/yaml_reader.h"
#include "eval/plot.h"
#include "predictor/predictor.h"
#include "predictor/runtime.h"
#include "sim/scenario.h"
#include "sim/window_export.h"

namespace iaknn::apps {
namespace {

struct NoiseResponseArgs {
  std::string model = "iaknn";
  std::string scenario = "us101-moderate";
  std::string sensor = "ngsim-like";
  std::vector<double> scales = {0, 0.5, 1, 2, 4};
  long long seed = -1;
  double duration_s = 60.0, warmup_s = -1.0, cadence_s = 1.0;
  std::string out;
  int threads = 0;
};

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const auto i = static_cast<std::size_t>(pos);
  return i + 1 < v.size() ? v[i] + (pos - i) * (v[i + 1] - v[i]) : v[i];
}

// LSTM_R's position variance at one noise scale (m²).
struct Row {
  double scale;
  std::size_t windows;
  double host_median, host_p25, host_p75, host_mean, all_median;
  double host_next_median, host_next_p25, host_next_p75;  // R of the first future index
};

// Simulates the scenario at one noise scale and reads the model's R on
// every window.
Row measureScale(const NoiseResponseArgs& a, const sim::Scenario& s,
                 predictor::MeasurementNoiseProbe& probe, const std::filesystem::path& out,
                 double scale) {
  sim::ExportOptions o;
  o.sensor_profile = a.sensor;
  o.noise_scale = scale;
  o.cadence_s = a.cadence_s;
  o.spec = sim::windowSpecOf(s);
  sim::SimulationOptions so;
  so.work_dir = out / ("sumo-x" + YamlReader::fmt(scale));
  const auto windows = sim::collectWindows(s, so, o);
  std::filesystem::remove_all(so.work_dir);
  std::vector<double> host, all, host_next;
  const int N = probe.agents(), L = probe.horizon();
  for (std::size_t b = 0; b < windows.size(); b += 256) {
    std::vector<const SceneWindow*> batch;
    for (std::size_t j = b; j < std::min(windows.size(), b + 256); ++j)
      batch.push_back(&windows[j]);
    const std::vector<float> r = probe.positionR(batch);
    for (std::size_t j = 0; j < batch.size(); ++j) {
      for (int n = 0; n < N; ++n) {
        if (!batch[j]->agent_mask[n]) continue;
        const float* rk = &r[(j * N + n) * L];
        double horizon_mean = 0;
        for (int k = 0; k < L; ++k) horizon_mean += rk[k] / L;
        all.push_back(horizon_mean);
        if (n == 0) {
          host.push_back(horizon_mean);
          host_next.push_back(rk[0]);
        }
      }
    }
  }
  double mean = 0;
  for (double v : host) mean += v / std::max<std::size_t>(1, host.size());
  return {scale,
          windows.size(),
          quantile(host, 0.5),
          quantile(host, 0.25),
          quantile(host, 0.75),
          mean,
          quantile(all, 0.5),
          quantile(host_next, 0.5),
          quantile(host_next, 0.25),
          quantile(host_next, 0.75)};
}

// noise_response.md / .json, r_vs_noise.csv and the two plots; returns the
// Markdown.
std::string writeReport(const NoiseResponseArgs& a, const sim::Scenario& s,
                        const std::vector<Row>& rows, const std::filesystem::path& out) {
  std::ostringstream csv, md;
  csv << "noise_scale,windows,host_r_median_m2,host_r_p25_m2,host_r_p75_m2,host_r_mean_m2,all_r_"
         "median_m2,host_r_next_median_m2,host_r_next_p25_m2,host_r_next_p75_m2\n";
  md << "# Learned measurement noise against input noise\n\n"
     << "Model `" << a.model << "`, scenario `" << s.name << "` (seed " << s.seed << ", "
     << s.duration_s << " s after the warm-up), sensor " << a.sensor
     << " at each noise scale. R: LSTM_R's position variance at the last filter step, summed over "
        "the two axes "
        "and averaged over the horizon (m²), per window; \"next\": the same at the first future "
        "index (0.1 s ahead), where T is closest to a measurement.\n\n"
     << "| noise scale | windows | host R median | 25–75 % | host R mean | all agents R median | "
        "host R next, median | 25–75 % |\n"
     << "|---|---|---|---|---|---|---|---|\n";
  nlohmann::ordered_json j = {{"model", a.model},
                              {"scenario", s.name},
                              {"seed", s.seed},
                              {"sensor_profile", a.sensor},
                              {"software_version", kVersion},
                              {"scales", nlohmann::json::array()}};
  // The 25 % and 75 % lines bound one band, so one legend row names both.
  eval::Series med{"host median", {}, {}, false, 0}, lo{"host 25-75 %", {}, {}, true, 0},
      hi{"", {}, {}, true, 0}, allm{"all median", {}, {}, false, 1},
      next_med{"host median", {}, {}, false, 0}, next_lo{"host 25-75 %", {}, {}, true, 0},
      next_hi{"", {}, {}, true, 0};
  char b[256];
  for (const Row& r : rows) {
    std::snprintf(b, sizeof b, "%g,%zu,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g\n", r.scale,
                  r.windows, r.host_median, r.host_p25, r.host_p75, r.host_mean, r.all_median,
                  r.host_next_median, r.host_next_p25, r.host_next_p75);
    csv << b;
    std::snprintf(b, sizeof b,
                  "| %g | %zu | %.4f | %.4f – %.4f | %.4f | %.4f | %.4f | %.4f – %.4f |\n", r.scale,
                  r.windows, r.host_median, r.host_p25, r.host_p75, r.host_mean, r.all_median,
                  r.host_next_median, r.host_next_p25, r.host_next_p75);
    md << b;
    j["scales"].push_back({{"noise_scale", r.scale},
                           {"windows", r.windows},
                           {"host_r_median_m2", r.host_median},
                           {"host_r_p25_m2", r.host_p25},
                           {"host_r_p75_m2", r.host_p75},
                           {"host_r_mean_m2", r.host_mean},
                           {"all_r_median_m2", r.all_median},
                           {"host_r_next_median_m2", r.host_next_median},
                           {"host_r_next_p25_m2", r.host_next_p25},
                           {"host_r_next_p75_m2", r.host_next_p75}});
    for (auto [series, v] : {std::pair{&med, r.host_median},
                             {&lo, r.host_p25},
                             {&hi, r.host_p75},
                             {&allm, r.all_median},
                             {&next_med, r.host_next_median},
                             {&next_lo, r.host_next_p25},
                             {&next_hi, r.host_next_p75}}) {
      series->x.push_back(r.scale);
      series->y.push_back(v);
    }
  }
  md << "\nsoftware " << kVersion << "\n";
  eval::writeLinePlot(out / "r_vs_noise.png",
                      "Learned R (LSTM_R, last filter step) vs input noise: " + a.model,
                      "noise scale of the observations", "position R [m^2]", {med, lo, hi, allm});
  eval::writeLinePlot(out / "r_next_vs_noise.png",
                      "Learned R at the first future index (0.1 s) vs input noise: " + a.model,
                      "noise scale of the observations", "position R [m^2]",
                      {next_med, next_lo, next_hi});
  writeFileAtomically(out / "r_vs_noise.csv", csv.str());
  writeFileAtomically(out / "noise_response.json", j.dump(2) + "\n");
  writeFileAtomically(out / "noise_response.md", md.str());
  return md.str();
}

int runNoiseResponse(const NoiseResponseArgs& a) {
  predictor::setThreads(a.threads);
  predictor::MeasurementNoiseProbe probe(a.model);  // fails before any simulation
  sim::Scenario s = sim::loadScenario(sim::resolveScenarioPath(a.scenario));
  if (a.seed >= 0) s.seed = static_cast<std::uint64_t>(a.seed);
  s.duration_s = a.duration_s;
  if (a.warmup_s >= 0) s.warmup_s = a.warmup_s;
  const std::filesystem::path out = makeOutputDir(a.out);

  std::vector<Row> rows;
  Progress progress("noise-response " + s.name, static_cast<double>(a.scales.size()), "scales");
  for (std::size_t i = 0; i < a.scales.size(); ++i) {
    rows.push_back(measureScale(a, s, probe, out, a.scales[i]));
    progress.update(static_cast<double>(i + 1));
  }
  progress.finish();

  const std::string md = writeReport(a, s, rows, out);
  std::fputs(md.c_str(), stdout);
  std::printf(
      "\nwrote %s/r_vs_noise.png, r_next_vs_noise.png (and r_vs_noise.csv, "
      "noise_response.json, noise_response.md)\n",
      out.c_str());
  return kExitOk;
}

}  // namespace

Command addNoiseResponseCommand(CLI::App& app) {
  auto a = std::make_shared<NoiseResponseArgs>();
  CLI::App* cmd = app.add_subcommand("noise-response",
                                     "IaKNN's learned measurement noise R against the noise of its "
                                     "input (does the filter adapt?)");
  cmd->add_option("--model", a->model, "IaKNN checkpoint or shipped name (default iaknn)");
  cmd->add_option("--scenario", a->scenario, "Scenario preset or file (default us101-moderate)");
  cmd->add_option("--sensor", a->sensor, "Sensor profile (default ngsim-like)")
      ->check(CLI::IsMember(sim::sensorProfiles()));
  cmd->add_option("--noise-scales", a->scales, "Noise scales (default 0 0.5 1 2 4)")
      ->delimiter(',')
      ->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--seed", a->seed, "Seed (overrides the scenario's)")
      ->check(CLI::Range(0LL, 4294967295LL));
  cmd->add_option("--duration", a->duration_s, "Seconds recorded after the warm-up (default 60)")
      ->check(CLI::Range(1.0, 3600.0));
  cmd->add_option("--warmup", a->warmup_s, "Warm-up seconds (default: the scenario's)")
      ->check(CLI::Range(0.0, 3600.0));
  cmd->add_option("--cadence", a->cadence_s, "Seconds between windows of one host (default 1)")
      ->check(CLI::Range(0.1, 60.0));
  cmd->add_option("--threads", a->threads, "Torch threads (0 = all cores)")
      ->check(CLI::Range(0, 256));
  cmd->add_option("--out", a->out, "Output directory")->required();
  return {cmd, [a] { return runNoiseResponse(*a); }};
}

}  // namespace iaknn::apps
