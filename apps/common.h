#pragma once
#include <CLI/CLI.hpp>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/ngsim.h"
#include "predictor/predictor.h"
#include "sim/scenario.h"
#include "sim/simulation.h"
#include "sim/suite.h"

namespace iaknn::apps {

// Options of `iaknn run` (also what `iaknn suite` passes to each cell).
struct RunArgs {
  std::string scenario;
  std::vector<std::string> models;
  std::string out;
  double duration_s = -1.0;
  double warmup_s = -1.0;
  long long seed = -1;
  std::string sensor;                   // empty: the scenario's
  double noise_scale = -1.0;            // < 0: the scenario's
  std::vector<std::string> sensor_set;  // FIELD=VALUE overrides of single sensor parameters
  double cadence_s = -1.0;              // <= 0: the scenario's
  std::string backend = "libsumo";
  std::string traci;
  int threads = 1;
  bool quiet = false;
  // What the run records beside its metrics: full (predictions.h5 of every
  // agent, trajectories.csv), host (predictions.h5 of each window's host)
  // or metrics (nothing more; --metrics-only is its old name).
  std::string record = "host";
  bool metrics_only = false;
  bool yes = false;  // run even above the cost that needs consent
  // Video.
  bool video = false;
  std::string video_out;  // default DIR/video.mp4
  std::string view = "fixed";
  long long follow_id = -1;
  double from_s = -1.0, to_s = -1.0, snapshot_s = -1.0;
  int width_px = 1280, height_px = 720;
  double fps = 10.0;
};
void addRunOptions(CLI::App* cmd, RunArgs& a);

// --backend / --traci-connect HOST:PORT -> options; InputError on a bad value.
sim::SimulationOptions simulationOptions(const std::string& backend,
                                         const std::string& traci_connect);

// Throws InputError stating the cost when a run is longer than
// kConsentRunSimulatedS, or all runs together than kConsentSuiteSimulatedS,
// and --yes was not given; with --yes, logs it and goes on.
void confirmCost(const std::string& what, const sim::RunCost& cost, bool yes);
// Every cell of a suite, with the suite's duration and warm-up overrides.
sim::RunCost suiteCost(const sim::Suite& suite);

// Every --model, loaded before any simulation so a bad one fails in a
// second. A TorchScript file is first loaded and checked in a child process
// (`iaknn check-model`): a file that crashes libtorch ends in a message, not
// a dead run. Model names must be distinct (they key the results).
std::vector<std::unique_ptr<predictor::Predictor>> loadModels(
    const std::vector<std::string>& specs);
// The child-process half of that for one spec (a no-op unless it is a .ts
// file): InputError with the child's message, or saying that it crashed.
void checkTorchScriptInChild(const std::string& spec);

// The command line of one suite cell's child process: SELF COMMAND with the
// cell's scenario, seed, sensor, noise scale and sensor overrides, the
// suite's cadence, duration and warm-up, and --out OUT; callers add the rest.
std::vector<std::string> cellArgs(const std::string& self, const std::string& command,
                                  const sim::Suite& suite, const sim::SuiteCell& c,
                                  const std::filesystem::path& out);

// --shard K/N -> (K, N); InputError unless 1 <= K <= N.
std::pair<int, int> parseShard(const std::string& s);
// Records the shard count of a --slurm output directory (DIR/shards) on the
// first submission; InputError when a later one asks for another count
// (the cells of a shard would change under its finished ones).
void checkShardCount(const std::filesystem::path& dir, int shards, bool dry_run);

// A real NGSIM file (ngsim::read), refused when its structure is broken; with
// repair (--repair), rows that repeat another exactly are dropped and the
// count logged (unless !log: the caller reports ReadInfo::repaired itself).
std::vector<ngsim::Row> readNgsimFile(const std::string& path, bool repair,
                                      ngsim::ReadInfo* info = nullptr, bool log = true);
// Adds --repair (for commands that read real NGSIM files).
void addRepairOption(CLI::App* cmd, bool& repair);

// Creates the directory (and parents); InputError naming it when it cannot.
std::filesystem::path makeOutputDir(const std::string& dir);

}  // namespace iaknn::apps
