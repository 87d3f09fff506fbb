#include "apps/common.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <set>

#include "apps/process_pool.h"
#include "core/atomic_file.h"
#include "core/error.h"
#include "core/yaml_reader.h"
#include "sim/scenario.h"

namespace iaknn::apps {

void addRunOptions(CLI::App* cmd, RunArgs& a) {
  cmd->add_option("--scenario", a.scenario, "Scenario YAML file or preset name (us101-moderate)")
      ->required();
  cmd->add_option("--model", a.models,
                  "cv, cv-ls, cv-kf, a shipped model (iaknn, iaknn-nofl, cs-lstm, s-lstm, v-lstm), "
                  "a checkpoint "
                  "path or a TorchScript module (.ts, docs/torchscript.md); NAME=MODEL names it in "
                  "the tables; repeatable")
      ->required();
  cmd->add_option("--out", a.out, "Output directory")->required();
  cmd->add_option("--duration", a.duration_s, "Seconds after warm-up (overrides the file)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--warmup", a.warmup_s, "Warm-up seconds (overrides the file)")
      ->check(CLI::Range(0.0, 3600.0));
  cmd->add_option("--seed", a.seed, "Seed (overrides the file)")
      ->check(CLI::Range(0LL, 4294967295LL));
  cmd->add_option("--sensor", a.sensor, "Sensor profile (overrides the file)")
      ->check(CLI::IsMember(sim::sensorProfiles()));
  cmd->add_option("--noise-scale", a.noise_scale,
                  "Multiplies every sensor sigma (overrides the file)")
      ->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--sensor-set", a.sensor_set,
                  "FIELD=VALUE: set one sensor parameter after the profile's scaling (repeatable; "
                  "`iaknn sensors` lists them)");
  cmd->add_option("--cadence", a.cadence_s, "Seconds between prediction times (overrides the file)")
      ->check(CLI::Range(0.1, 60.0));
  cmd->add_option("--backend", a.backend, "libsumo (in-process) or traci")
      ->check(CLI::IsMember({"libsumo", "traci"}));
  cmd->add_option("--traci-connect", a.traci,
                  "HOST:PORT of a SUMO server already running this scenario");
  cmd->add_option("--threads", a.threads, "Torch threads (0 = all cores)")
      ->check(CLI::Range(0, 256));
  cmd->add_flag("--quiet", a.quiet, "Print only the summary lines");
  cmd->add_flag("--yes", a.yes,
                "Run even when the scenario simulates more than 3 h (its cost is stated first)");
  cmd->add_option("--record", a.record,
                  "What to keep beside metrics and plots: full (predictions.h5 of every agent, "
                  "trajectories.csv), host (predictions.h5 of each window's host) or metrics")
      ->check(CLI::IsMember({"full", "host", "metrics"}));
  cmd->add_flag("--metrics-only", a.metrics_only, "The same as --record metrics");
  cmd->add_flag("--video", a.video, "Record a top-down video (DIR/video.mp4) while running");
  cmd->add_option("--video-out", a.video_out,
                  "Video file (implies --video; default DIR/video.mp4)");
  cmd->add_option("--view", a.view,
                  "Video camera: fixed (study area, straightened), follow (a host) or map (the "
                  "road as it lies in SUMO's coordinates)")
      ->check(CLI::IsMember({"fixed", "follow", "map"}));
  cmd->add_option("--follow", a.follow_id,
                  "Vehicle id the video focuses on (default: chosen automatically)")
      ->check(CLI::Range(0LL, 1LL << 40));
  cmd->add_option("--video-from", a.from_s,
                  "Video start, simulated seconds (default: end of warm-up)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--video-to", a.to_s, "Video end, simulated seconds (default: end of run)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--snapshot", a.snapshot_s, "Also write DIR/snapshot.png at this simulated time")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--width", a.width_px, "Video width in pixels")->check(CLI::Range(320, 7680));
  cmd->add_option("--height", a.height_px, "Video height in pixels")->check(CLI::Range(240, 4320));
  cmd->add_option("--fps", a.fps, "Video frames per simulated second")
      ->check(CLI::Range(1.0, 10.0));
}

sim::SimulationOptions simulationOptions(const std::string& backend, const std::string& traci) {
  sim::SimulationOptions opts;
  opts.backend = sim::parseBackend(backend);
  if (!traci.empty()) {
    if (opts.backend != sim::Backend::kTraci)
      throw InputError("--traci-connect needs --backend traci");
    const auto colon = traci.rfind(':');
    if (colon == std::string::npos)
      throw InputError("--traci-connect: value '" + traci + "' must be HOST:PORT");
    opts.traci_host = traci.substr(0, colon);
    try {
      opts.traci_port = std::stoi(traci.substr(colon + 1));
    } catch (const std::exception&) {
      throw InputError("--traci-connect: port in '" + traci + "' is not a number");
    }
  }
  return opts;
}

std::vector<ngsim::Row> readNgsimFile(const std::string& path, bool repair, ngsim::ReadInfo* info,
                                      bool log) {
  ngsim::ReadOptions o;
  o.repair = repair;
  ngsim::ReadInfo local;
  ngsim::ReadInfo& i = info ? *info : local;
  std::vector<ngsim::Row> rows = ngsim::read(path, &i, o);
  if (log) {
    for (const auto& r : i.repaired) spdlog::warn("--repair: {}: {}", path, r);
  }
  return rows;
}

void addRepairOption(CLI::App* cmd, bool& repair) {
  cmd->add_flag("--repair", repair,
                "Real NGSIM input: drop rows that repeat another row exactly (same vehicle, "
                "frame and values) instead of refusing the file, and report how many; "
                "conflicting repeats are refused either way");
}

std::filesystem::path makeOutputDir(const std::string& dir) {
  const std::filesystem::path out(dir);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec || !std::filesystem::is_directory(out)) {
    throw InputError("--out: cannot create directory '" + out.string() + "'" +
                     (ec ? ": " + ec.message() : ""));
  }
  return out;
}

void confirmCost(const std::string& what, const sim::RunCost& cost, bool yes) {
  const bool long_run = cost.longest_run_s > sim::kConsentRunSimulatedS;
  if (!long_run && cost.simulated_s <= sim::kConsentSuiteSimulatedS) return;
  const double limit_s = long_run ? sim::kConsentRunSimulatedS : sim::kConsentSuiteSimulatedS;
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "%s simulates %.1f h (warm-up included) and inserts about %.0f vehicles",
                what.c_str(), cost.simulated_s / 3600.0, cost.vehicles);
  std::string msg = buf;
  if (cost.simulated_s > cost.longest_run_s + 1e-9) {
    std::snprintf(buf, sizeof buf, "; its longest run is %.1f h", cost.longest_run_s / 3600.0);
    msg += buf;
  }
  if (yes) {
    spdlog::warn("{} (--yes given)", msg);
    return;
  }
  throw InputError(msg + "; more than " + std::to_string(static_cast<int>(limit_s / 3600.0)) +
                   " h" + (long_run ? " in one run" : " in all") +
                   " needs --yes (check duration_s / warmup_s: 36000 is 10 h)");
}

sim::RunCost suiteCost(const sim::Suite& suite) {
  std::map<std::string, sim::Scenario> loaded;
  sim::RunCost total;
  for (const sim::SuiteCell& c : suite.cells()) {
    auto it = loaded.find(c.scenario_path.string());
    if (it == loaded.end())
      it = loaded.emplace(c.scenario_path.string(), sim::loadScenario(c.scenario_path)).first;
    sim::Scenario s = it->second;
    if (suite.duration_s > 0) s.duration_s = suite.duration_s;
    if (suite.warmup_s >= 0) s.warmup_s = suite.warmup_s;
    total += sim::runCost(s);
  }
  return total;
}

void checkTorchScriptInChild(const std::string& spec) {
  const std::string m = predictor::splitModelName(spec).second;
  if (!predictor::isTorchScriptPath(m) || !std::filesystem::is_regular_file(m)) return;
  const auto log = std::filesystem::temp_directory_path() /
                   ("iaknn-check-model-" + std::to_string(::getpid()) + "-" +
                    std::to_string(std::hash<std::string>{}(m)) + ".log");
  const auto failures =
      runJobs({{{selfExecutable(), "check-model", "--in-process", m}, log, m}}, 1);
  std::string why;
  std::ifstream in(log);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("error: ", 0) == 0) why = line.substr(7);
  }
  in.close();
  std::error_code ec;
  std::filesystem::remove(log, ec);
  if (failures.empty()) return;
  if (!why.empty()) throw InputError(why);
  throw InputError("--model: loading '" + m + "' " +
                   (failures[0].exit_code < 0
                        ? std::string("crashed libtorch (killed by a signal)")
                        : "failed (exit " + std::to_string(failures[0].exit_code) + ")") +
                   ": it is not a usable TorchScript module");
}

std::vector<std::unique_ptr<predictor::Predictor>> loadModels(
    const std::vector<std::string>& specs) {
  std::vector<std::unique_ptr<predictor::Predictor>> out;
  std::set<std::string> names;
  for (const auto& m : specs) {
    checkTorchScriptInChild(m);
    out.push_back(predictor::makePredictor(m));
    if (!names.insert(out.back()->name()).second) {
      throw InputError(
          "--model: two models are named '" + out.back()->name() + "' (" + m +
          " is the second); give each a distinct name (a TorchScript module's 'model_name' "
          "attribute or file name, or NAME=MODEL)");
    }
  }
  return out;
}

std::vector<std::string> cellArgs(const std::string& self, const std::string& command,
                                  const sim::Suite& suite, const sim::SuiteCell& c,
                                  const std::filesystem::path& out) {
  std::vector<std::string> args = {self,
                                   command,
                                   "--scenario",
                                   c.scenario_path.string(),
                                   "--seed",
                                   std::to_string(c.seed),
                                   "--sensor",
                                   c.sensor_profile,
                                   "--noise-scale",
                                   YamlReader::fmt(c.noise_scale),
                                   "--cadence",
                                   YamlReader::fmt(suite.cadence_s),
                                   "--out",
                                   out.string()};
  if (suite.duration_s > 0)
    args.insert(args.end(), {"--duration", YamlReader::fmt(suite.duration_s)});
  if (suite.warmup_s >= 0) args.insert(args.end(), {"--warmup", YamlReader::fmt(suite.warmup_s)});
  for (const auto& [field, value] : c.sensor_overrides) {
    args.insert(args.end(), {"--sensor-set", field + "=" + YamlReader::fmt(value)});
  }
  return args;
}

std::pair<int, int> parseShard(const std::string& s) {
  const auto slash = s.find('/');
  int k = 0, n = 0;
  try {
    if (slash == std::string::npos) throw std::invalid_argument("no slash");
    std::size_t used = 0;
    k = std::stoi(s.substr(0, slash), &used);
    if (used != slash) throw std::invalid_argument("junk");
    n = std::stoi(s.substr(slash + 1), &used);
    if (used != s.size() - slash - 1) throw std::invalid_argument("junk");
  } catch (const std::exception&) {
    throw InputError("--shard: '" + s + "' must be K/N with whole numbers, e.g. 1/4");
  }
  if (n < 1 || k < 1 || k > n) throw InputError("--shard: '" + s + "' needs 1 <= K <= N");
  return {k, n};
}

void checkShardCount(const std::filesystem::path& dir, int shards, bool dry_run) {
  const auto f = dir / "shards";
  if (std::filesystem::exists(f)) {
    std::ifstream in(f);
    int before = 0;
    in >> before;
    if (before != shards) {
      throw InputError("--shards: " + dir.parent_path().string() + " was submitted with " +
                       std::to_string(before) + " shards, not " + std::to_string(shards) + " (" +
                       f.string() + "); give --shards " + std::to_string(before) +
                       " to resume it, or a new --out");
    }
  } else if (!dry_run) {
    std::filesystem::create_directories(dir);
    writeFileAtomically(f, std::to_string(shards) + "\n");
  }
}

}  // namespace iaknn::apps
