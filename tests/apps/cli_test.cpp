// End-to-end tests of the `iaknn` command line, run as a subprocess.
#include "tests/common/cli.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "core/build_config.h"
#include "core/dataset.h"
#include "core/ngsim.h"
#include "core/units.h"
#include "sim/scenario.h"
#include "tests/common/temp_dir.h"

namespace iaknn {
namespace {

using test::iaknn;
using test::quote;
using test::readFile;
using test::Result;
using test::TempDir;
using ::testing::HasSubstr;

const std::string kScenario =
    "name: cli-small\n"
    "network: us101\n"
    "seed: 21\n"
    "warmup_s: 40\n"
    "duration_s: 15\n"
    "demand: {mainline_vph: 2500, onramp_vph: 400, offramp_share: 0.1}\n";

std::string simulate(const std::filesystem::path& scenario, const std::string& out,
                     const std::string& extra = "") {
  return "simulate --scenario " + quote(scenario.string()) + " --out " + quote(out) + " " + extra;
}

TEST(Cli, SimulateWritesNgsimTrajectoriesAndSummary) {
  TempDir dir;
  const auto scenario = dir.write("s.yaml", kScenario);
  const Result r = iaknn(dir, simulate(scenario, "out"));
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  const auto csv = dir / "out/trajectories.csv";
  ASSERT_TRUE(std::filesystem::exists(csv));

  // Header: the 18 NGSIM columns in the original order.
  const std::string text = readFile(csv);
  const std::string header = text.substr(0, text.find('\n'));
  std::string expected;
  for (const auto& c : ngsim::columnNames()) expected += (expected.empty() ? "" : ",") + c;
  EXPECT_EQ(header, expected);

  const std::vector<ngsim::Row> rows = ngsim::read(csv);
  ASSERT_GT(rows.size(), 500u);
  const double max_local_y_ft = 640.0 / units::kMetresPerFoot;
  std::map<std::int64_t, std::int64_t> frames_of;
  std::map<std::pair<std::int64_t, std::int64_t>, const ngsim::Row*> by_frame_vehicle;
  std::int64_t fmin = INT64_MAX, fmax = INT64_MIN;
  for (const auto& row : rows) {
    EXPECT_GE(row.local_y_ft, 0.0) << row.vehicle_id << "@" << row.frame_id;
    EXPECT_LE(row.local_y_ft, max_local_y_ft) << row.vehicle_id << "@" << row.frame_id;
    EXPECT_GE(row.lane_id, 1);
    EXPECT_LE(row.lane_id, 8);
    EXPECT_GE(row.vclass, 1);
    EXPECT_LE(row.vclass, 3);
    EXPECT_GE(row.vel_ftps, 0.0);
    // Local_X: lateral from the left edge of the road, inside 8 lanes' width.
    EXPECT_GE(row.local_x_ft, 0.0);
    EXPECT_LE(row.local_x_ft, 8 * 3.7 / units::kMetresPerFoot);
    // Frames are 0.1 s steps after the 40 s warm-up, Global_Time in ms on the
    // us101 epoch.
    EXPECT_EQ(row.global_time_ms, 1118847000000 + row.frame_id * 100);
    ++frames_of[row.vehicle_id];
    by_frame_vehicle[{row.frame_id, row.vehicle_id}] = &row;
    fmin = std::min(fmin, row.frame_id);
    fmax = std::max(fmax, row.frame_id);
  }
  EXPECT_EQ(fmin, 401);
  EXPECT_EQ(fmax, 550);
  for (const auto& row : rows) EXPECT_EQ(row.total_frames, frames_of[row.vehicle_id]);
  // Preceding / Following / Space_Headway agree with the rows themselves.
  std::size_t with_leader = 0;
  for (const auto& row : rows) {
    if (row.preceding != 0) {
      const auto it = by_frame_vehicle.find({row.frame_id, row.preceding});
      ASSERT_NE(it, by_frame_vehicle.end()) << "leader of " << row.vehicle_id << " not in frame";
      const ngsim::Row& lead = *it->second;
      EXPECT_EQ(lead.lane_id, row.lane_id);
      EXPECT_GT(lead.local_y_ft, row.local_y_ft);
      EXPECT_NEAR(row.space_headway_ft, lead.local_y_ft - row.local_y_ft, 0.006);
      EXPECT_EQ(lead.following, row.vehicle_id);
      ++with_leader;
    } else {
      EXPECT_EQ(row.time_headway_s, 9999.99);
    }
  }
  EXPECT_GT(with_leader, 100u);

  const auto summary_path = dir / "out/summary.json";
  ASSERT_TRUE(std::filesystem::exists(summary_path));
  const nlohmann::json j = nlohmann::json::parse(readFile(summary_path));
  for (const char* key :
       {"seed", "software_version", "configuration", "mean_speed_mps", "flow_per_lane_vph",
        "density_per_lane_vpkm", "lane_changes_per_vehicle_km", "collisions", "teleports"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j.at("seed").get<std::uint64_t>(), 21u);
  EXPECT_EQ(j.at("software_version").get<std::string>(), kVersion);
  EXPECT_GT(j.at("mean_speed_mps").get<double>(), 5.0);
  EXPECT_LT(j.at("mean_speed_mps").get<double>(), 45.0);
  EXPECT_GT(j.at("flow_per_lane_vph").get<double>(), 0.0);
  EXPECT_GT(j.at("density_per_lane_vpkm").get<double>(), 0.0);
  EXPECT_GE(j.at("lane_changes_per_vehicle_km").get<double>(), 0.0);
  EXPECT_GE(j.at("collisions").get<std::int64_t>(), 0);
  EXPECT_GE(j.at("teleports").get<std::int64_t>(), 0);
  // The recorded configuration is a loadable scenario equal to the input.
  const auto cfg = dir.write("recorded.yaml", j.at("configuration").get<std::string>());
  const sim::Scenario recorded = sim::loadScenario(cfg);
  const sim::Scenario original = sim::loadScenario(scenario);
  EXPECT_EQ(recorded.name, "cli-small");
  EXPECT_EQ(recorded.seed, 21u);
  EXPECT_EQ(recorded.duration_s, original.duration_s);
  EXPECT_EQ(recorded.demand.mainline_vph, original.demand.mainline_vph);
  EXPECT_EQ(recorded.demand.offramp_share, original.demand.offramp_share);
  EXPECT_TRUE(std::filesystem::exists(dir / "out/scenario.resolved.yaml"));
  EXPECT_THAT(r.out, HasSubstr("cli-small:"));
}

TEST(Cli, SameSeedIsByteIdenticalOtherSeedDiffers) {
  TempDir dir;
  const auto scenario = dir.write("s.yaml", kScenario);
  ASSERT_EQ(iaknn(dir, simulate(scenario, "a")).code, 0);
  ASSERT_EQ(iaknn(dir, simulate(scenario, "b")).code, 0);
  const Result c = iaknn(dir, simulate(scenario, "c", "--seed 22"));
  ASSERT_EQ(c.code, 0) << c.err;
  const std::string a = readFile(dir / "a/trajectories.csv");
  ASSERT_GT(a.size(), 1000u);
  EXPECT_TRUE(a == readFile(dir / "b/trajectories.csv")) << "same seed, different trajectories";
  EXPECT_FALSE(a == readFile(dir / "c/trajectories.csv"))
      << "--seed 22 gave seed 21's trajectories";
  const nlohmann::json j = nlohmann::json::parse(readFile(dir / "c/summary.json"));
  EXPECT_EQ(j.at("seed").get<std::uint64_t>(), 22u);
}

TEST(Cli, TraciBackendIsByteIdenticalToLibsumo) {
  TempDir dir;
  const auto scenario = dir.write("s.yaml", kScenario);
  const Result a = iaknn(dir, simulate(scenario, "lib", "--backend libsumo"));
  ASSERT_EQ(a.code, 0) << a.err;
  const Result b = iaknn(dir, simulate(scenario, "traci", "--backend traci"));
  ASSERT_EQ(b.code, 0) << b.err;
  const std::string lib = readFile(dir / "lib/trajectories.csv");
  ASSERT_GT(lib.size(), 1000u);
  EXPECT_TRUE(lib == readFile(dir / "traci/trajectories.csv"));
  const nlohmann::json j = nlohmann::json::parse(readFile(dir / "traci/summary.json"));
  EXPECT_EQ(j.at("backend").get<std::string>(), "traci");
}

TEST(Cli, DurationOverrideShortensTheRecording) {
  TempDir dir;
  const auto scenario = dir.write("s.yaml", kScenario);
  const Result r = iaknn(dir, simulate(scenario, "out", "--duration 3"));
  ASSERT_EQ(r.code, 0) << r.err;
  std::int64_t fmax = 0;
  for (const auto& row : ngsim::read(dir / "out/trajectories.csv"))
    fmax = std::max(fmax, row.frame_id);
  EXPECT_EQ(fmax, 430);  // 40 s warm-up + 3 s at 10 Hz
}

TEST(Cli, BadScenarioExitsTwoNamingFileAndFieldAndWritesNothing) {
  TempDir dir;
  const auto scenario = dir.write("bad.yaml", kScenario + "step_length_s: 5\n");
  const Result r = iaknn(dir, simulate(scenario, "out"));
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr(scenario.string()));
  EXPECT_THAT(r.err, HasSubstr("step_length_s"));
  EXPECT_THAT(r.err, HasSubstr("[0.01, 1]"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out/trajectories.csv"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out/summary.json"));
}

// Resource limits: absurd inputs are refused before SUMO starts, or state
// their cost and need --yes.
TEST(Cli, AbsurdScenariosAreRefusedOrNeedYes) {
  TempDir dir;
  // 10 hours: the cost is stated, and --yes is asked for.
  const auto scenario = dir.write("s.yaml", kScenario);
  for (const std::string& cmd :
       {simulate(scenario, "out", "--duration 36000"),
        "run --scenario " + quote(scenario.string()) + " --model cv --out run --duration 36000"}) {
    SCOPED_TRACE(cmd);
    const Result r = iaknn(dir, cmd);
    EXPECT_EQ(r.code, 2);
    EXPECT_THAT(r.err, HasSubstr("simulates 10.0 h"));
    EXPECT_THAT(r.err, HasSubstr("inserts about 29032 vehicles"));  // 2900 veh/h over 36040 s
    EXPECT_THAT(r.err, HasSubstr("needs --yes"));
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "out/trajectories.csv"));
  // A 10-hour duration in the file is the same.
  const auto ten_h = dir.write(
      "ten-h.yaml",
      std::string(kScenario).replace(kScenario.find("duration_s: 15"), 14, "duration_s: 36000"));
  EXPECT_THAT(iaknn(dir, simulate(ten_h, "out")).err, HasSubstr("needs --yes"));
  // 10^6 vehicles per hour: validated with its reason.
  const auto flood =
      dir.write("flood.yaml", std::string(kScenario).replace(kScenario.find("2500"), 4, "1000000"));
  const Result f = iaknn(dir, simulate(flood, "out"));
  EXPECT_EQ(f.code, 2);
  EXPECT_THAT(f.err, HasSubstr("demand.mainline_vph"));
  EXPECT_THAT(f.err, HasSubstr("allowed: 0 to 18000"));  // 6 lanes x 3000
  // A 10 km study area on a 1 km network.
  const auto wide = dir.write("wide.yaml", kScenario + "study_area: {start_m: 0, end_m: 10000}\n");
  const Result w = iaknn(dir, simulate(wide, "out"));
  EXPECT_EQ(w.code, 2);
  EXPECT_THAT(w.err, HasSubstr("study_area.end_m"));
  // A suite whose cells add up past 48 h.
  dir.write("big-suite.yaml",
            "name: big\nscenarios: [s.yaml]\nseeds: [1, 2, 3]\nduration_s: 86400\n");
  const Result g = iaknn(dir, "generate --suite big-suite.yaml --out gen");
  EXPECT_EQ(g.code, 2);
  EXPECT_THAT(g.err, HasSubstr("suite 'big' simulates 72.0 h"));
  EXPECT_THAT(g.err, HasSubstr("its longest run is 24.0 h"));
  EXPECT_FALSE(std::filesystem::exists(dir / "gen/train.h5"));
}

TEST(Cli, VerifyChecksCheckpointsAndDatasets) {
  TempDir dir;
  const Result ok = iaknn(dir, "verify " + quote(std::string(kSourceDir) + "/models/v-lstm.pt"));
  EXPECT_EQ(ok.code, 0) << ok.err;
  EXPECT_THAT(ok.out, HasSubstr("OK "));
  EXPECT_THAT(ok.out, HasSubstr("sha256:"));
  const auto junk = dir.write("junk.pt", "not a checkpoint");
  const Result bad = iaknn(dir, "verify " + quote(junk.string()));
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.out, HasSubstr("FAILED"));
  EXPECT_THAT(bad.err, HasSubstr(junk.string()));
  // fuzz_checkpoint's finding: this corrupt archive made libtorch segfault
  // (exit 139); the checksum now refuses it before torch reads it.
  const std::string segv =
      std::string(IAKNN_TEST_DATA_DIR) + "/fuzz/checkpoint-torchscript-segv.pt";
  const Result crash = iaknn(dir, "verify " + quote(segv));
  EXPECT_EQ(crash.code, 2) << crash.err;
  EXPECT_THAT(crash.err, HasSubstr("checksum mismatch"));
  const Result ev =
      iaknn(dir, "evaluate --data " +
                     quote(std::string(IAKNN_TEST_DATA_DIR) + "/ngsim/us101-0750am-sample.csv") +
                     " --model " + quote(segv) + " --out ev");
  EXPECT_EQ(ev.code, 2) << ev.err;
  // fuzz_dataset's finding: HDF5 segfaults opening this file; it carries no
  // checksum, so it is refused before HDF5 reads it.
  const std::string h5segv = std::string(IAKNN_TEST_DATA_DIR) + "/fuzz/dataset-hdf5-segv.h5";
  for (const std::string& cmd : {"verify " + quote(h5segv), "inspect " + quote(h5segv),
                                 "evaluate --model cv --out ev2 --data " + quote(h5segv)}) {
    const Result r = iaknn(dir, cmd);
    EXPECT_EQ(r.code, 2) << cmd << "\n" << r.err;
    EXPECT_THAT(r.err, HasSubstr("carries no checksum")) << cmd;
  }
  const Result other = iaknn(dir, "verify " + quote(dir.write("x.csv", "a,b\n").string()));
  EXPECT_EQ(other.code, 2);
  EXPECT_THAT(other.err, HasSubstr("checkpoints (.pt, .json for cv-kf) and datasets (.h5)"));
}

TEST(Cli, TorchScriptModelsThatBreakTheContractExitTwoBeforeAnyRun) {
  TempDir dir;
  const std::string fixtures = std::string(IAKNN_TEST_DATA_DIR);
  const std::string ngsim = quote(fixtures + "/ngsim/us101-0750am-sample.csv");
  const auto text = dir.write("notes.ts", "not TorchScript\n");
  const std::string wrong = quote(fixtures + "/torchscript/wrong-shape.ts");
  // The checkpoint that made libtorch segfault, renamed: a .ts carries no
  // checksum of ours, so the child-process check is what keeps it out.
  std::filesystem::copy_file(fixtures + "/fuzz/checkpoint-torchscript-segv.pt", dir / "crash.ts");
  struct Case {
    std::string cmd, expect;
  };
  const std::vector<Case> cases = {
      {"run --scenario us101-moderate --model cv --model " + quote(text.string()) + " --out r1",
       "is not a TorchScript module"},
      {"evaluate --data " + ngsim + " --model " + wrong + " --out e1",
       "'mean' has shape [2,50,6,3], the contract wants [2,50,6,2]"},
      {"suite --suite " + quote(std::string(kSourceDir) + "/scenarios/suites/smoke.yaml") +
           " --model " + wrong + " --out s1",
       "the contract wants"},
      {"run --scenario us101-moderate --model crash.ts --out r2", "crashed libtorch"},
      {"check-model crash.ts", "crashed libtorch"},
  };
  for (const Case& c : cases) {
    const Result r = iaknn(dir, c.cmd);
    EXPECT_EQ(r.code, 2) << c.cmd << "\n" << r.err;
    EXPECT_THAT(r.err, HasSubstr(c.expect)) << c.cmd;
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "r1" / "run.json"));
  EXPECT_FALSE(std::filesystem::exists(dir / "s1" / "cells"));
}

TEST(Cli, SlurmWithoutSbatchExitsTwoAndDryRunPrintsTheScripts) {
  TempDir dir;
  const std::string suite = quote(std::string(kSourceDir) + "/scenarios/suites/smoke.yaml");
  for (const std::string& cmd : {"suite --suite " + suite + " --model cv --out s --slurm",
                                 "generate --suite " + suite + " --out g --slurm"}) {
    const Result r = iaknn(dir, cmd, "PATH=/nonexistent");
    EXPECT_EQ(r.code, 2) << cmd << "\n" << r.err;
    EXPECT_THAT(r.err, HasSubstr("sbatch is not on the PATH")) << cmd;
  }
  const Result d =
      iaknn(dir, "suite --suite " + suite + " --model cv --out s --slurm --shards 2 --dry-run",
            "PATH=/nonexistent");
  ASSERT_EQ(d.code, 0) << d.err;
  EXPECT_THAT(d.out, HasSubstr("#SBATCH --array=1-2"));
  EXPECT_THAT(d.out, HasSubstr("--shard \"$SLURM_ARRAY_TASK_ID\"/2"));
  EXPECT_THAT(d.out, HasSubstr("--dependency=afterok:"));
  EXPECT_THAT(d.out, HasSubstr("--merge " + (dir / "s" / "shards" / "1").string() + " " +
                               (dir / "s" / "shards" / "2").string()));
  EXPECT_FALSE(std::filesystem::exists(dir / "s")) << "a dry run writes nothing";
  const Result many =
      iaknn(dir, "suite --suite " + suite + " --model cv --out s --slurm --shards 4 --dry-run");
  EXPECT_EQ(many.code, 2);
  EXPECT_THAT(many.err, HasSubstr("more than the suite's 3 cells"));
}

// ngsim-windows --split: a dataset directory split by vehicle that train
// reads. No vehicle is in two splits (not as host, not as neighbour); the
// first split is calibrate's held-out share for the seed; --neighbours all
// lets the held-out hosts see every vehicle but masks the others' futures.
// train --init fine-tunes a shipped model on it, and evaluate's NAME=MODEL
// scores the two side by side.
TEST(Cli, NgsimWindowsSplitsByVehicleAndTrainFineTunesOnIt) {
  TempDir dir;
  const std::string file = std::string(IAKNN_TEST_DATA_DIR) + "/ngsim/us101-0750am-frames1200-1799.csv";
  const Result w = iaknn(dir, "ngsim-windows --input " + quote(file) +
                                  " --out real --split val=0.2,train=0.8 --seed 3 --cadence-frames 4");
  ASSERT_EQ(w.code, 0) << w.err;
  const auto card = nlohmann::json::parse(readFile(dir / "real" / "dataset.json"));
  const auto val_ids = card["vehicles"]["val"].get<std::vector<std::int64_t>>();
  const auto train_ids = card["vehicles"]["train"].get<std::vector<std::int64_t>>();
  const auto rows = ngsim::read(file);
  EXPECT_EQ(val_ids, ngsim::splitVehicles(rows, 0.2, 3).held_ids);
  std::set<std::int64_t> all;
  for (const auto& r : rows) all.insert(r.vehicle_id);
  std::set<std::int64_t> both(val_ids.begin(), val_ids.end());
  both.insert(train_ids.begin(), train_ids.end());
  EXPECT_EQ(both, all);
  EXPECT_EQ(val_ids.size() + train_ids.size(), all.size());
  for (const char* split : {"train", "val"}) {
    const auto& ids = split == std::string("train") ? train_ids : val_ids;
    const auto windows = readDataset(dir / "real" / (std::string(split) + ".h5"));
    ASSERT_EQ(windows.size(), card["windows"][split].get<std::size_t>());
    for (const SceneWindow& win : windows) {
      for (std::int64_t id : win.agent_ids) {
        if (id >= 0) {
          ASSERT_TRUE(std::binary_search(ids.begin(), ids.end(), id)) << split << " " << id;
        }
      }
    }
  }
  const Result all_n = iaknn(dir, "ngsim-windows --input " + quote(file) +
                                      " --out held --split val=0.2,rest=0.8 --neighbours all "
                                      "--seed 3 --cadence-frames 4");
  ASSERT_EQ(all_n.code, 0) << all_n.err;
  const auto held = readDataset(dir / "held" / "val.h5");
  ASSERT_EQ(held.size(), card["windows"]["val"].get<std::size_t>());  // the same hosts
  int outsiders = 0;
  for (const SceneWindow& win : held) {
    ASSERT_TRUE(std::binary_search(val_ids.begin(), val_ids.end(), win.host_id));
    for (int n = 1; n < win.agents; ++n) {
      if (win.agent_ids[n] < 0 || std::binary_search(val_ids.begin(), val_ids.end(), win.agent_ids[n]))
        continue;
      ++outsiders;
      for (int k = 0; k < win.horizon; ++k) ASSERT_EQ(win.target_mask[k * win.agents + n], 0);
    }
  }
  EXPECT_GT(outsiders, 0);
  // --hide val: the training hosts see every vehicle but the held-out ones
  // (here also the third part's); the held-out hosts see all.
  const Result hid = iaknn(dir, "ngsim-windows --input " + quote(file) +
                                    " --out hid --split val=0.2,train=0.5,other=0.3 "
                                    "--neighbours all --hide val --seed 3 --cadence-frames 4");
  ASSERT_EQ(hid.code, 0) << hid.err;
  const auto hid_card = nlohmann::json::parse(readFile(dir / "hid" / "dataset.json"));
  EXPECT_EQ(hid_card["hidden"], nlohmann::json::array({"val"}));
  EXPECT_EQ(hid_card["vehicles"]["val"].get<std::vector<std::int64_t>>(), val_ids);
  const auto hid_train = hid_card["vehicles"]["train"].get<std::vector<std::int64_t>>();
  const auto other_ids = hid_card["vehicles"]["other"].get<std::vector<std::int64_t>>();
  int others_seen = 0;
  for (const SceneWindow& win : readDataset(dir / "hid" / "train.h5")) {
    ASSERT_TRUE(std::binary_search(hid_train.begin(), hid_train.end(), win.host_id));
    for (std::int64_t id : win.agent_ids) {
      ASSERT_FALSE(std::binary_search(val_ids.begin(), val_ids.end(), id)) << id;
      others_seen += std::binary_search(other_ids.begin(), other_ids.end(), id);
    }
  }
  EXPECT_GT(others_seen, 0);
  EXPECT_EQ(readFile(dir / "hid" / "val.h5").size(), readFile(dir / "held" / "val.h5").size());
  const Result tune = iaknn(dir, "train --model iaknn-nofl --data real --init iaknn-nofl --epochs 1 "
                                 "--lr 3e-4 --threads 1 --out ft.pt");
  ASSERT_EQ(tune.code, 0) << tune.err;
  EXPECT_THAT(tune.out, HasSubstr("wrote ft.pt"));
  const Result e = iaknn(dir, "evaluate --data held/val.h5 --model cv --model iaknn-nofl "
                              "--model nofl-ft=ft.pt --out e");
  ASSERT_EQ(e.code, 0) << e.err;
  const auto m = nlohmann::json::parse(readFile(dir / "e" / "metrics.json"));
  ASSERT_TRUE(m["models"].contains("nofl-ft")) << m["models"].dump();
  ASSERT_TRUE(m["models"].contains("iaknn-nofl-k5"));
  EXPECT_NE(m["models"]["nofl-ft"]["host"].dump(), m["models"]["iaknn-nofl-k5"]["host"].dump());
  ASSERT_EQ(iaknn(dir, "ngsim-windows --input " + quote(file) +
                           " --out short --split train=0.8,val=0.2 --history-frames 10")
                .code,
            0);
  // Bad input: shares over or under 1, a share that is not NAME=SHARE, a
  // split left empty, --init with a checkpoint of another window shape,
  // --seed alone, --hide without --neighbours all or of no part, --resume with a finished
  // checkpoint, two models under one name.
  for (const std::string& bad :
       {"ngsim-windows --input " + quote(file) + " --out x --split train=0.9,val=0.2",
        "ngsim-windows --input " + quote(file) + " --out x --split train",
        "ngsim-windows --input " + quote(file) + " --out x --split train=0.5,val=0.3",
        "ngsim-windows --input " + quote(file) + " --out x --split train=0.999,val=0.001",
        std::string("train --model iaknn-nofl --data short --init iaknn-nofl --out z.pt"),
        "ngsim-windows --input " + quote(file) + " --out x.h5 --seed 2",
        "ngsim-windows --input " + quote(file) + " --out x --split val=0.2,train=0.8 --hide val",
        "ngsim-windows --input " + quote(file) +
            " --out x --split val=0.2,train=0.8 --neighbours all --hide test",
        std::string("train --model iaknn-nofl --data real --resume ft.pt --out y.pt"),
        std::string("evaluate --data held/val.h5 --model a=cv --model a=cv-ls --out e2")}) {
    const Result r = iaknn(dir, bad);
    EXPECT_EQ(r.code, 2) << bad << "\n" << r.err;
    EXPECT_FALSE(r.err.empty()) << bad;
  }
}

// Issue inputs: a real NGSIM file with (Vehicle_ID, Frame_ID) rows repeated,
// and one with a decimal comma in Local_Y, must not be scored.
// evaluate streams an .h5 split: read 300 windows at a time (slices that
// cut the file's 256-window chunks and the 128-window batches), it scores
// exactly what it scores reading the file whole, every figure to the bit.
TEST(Cli, StreamingEvaluateEqualsTheWholeFileToTheBit) {
  TempDir dir;
  const std::string ngsim =
      quote(std::string(IAKNN_TEST_DATA_DIR) + "/ngsim/us101-0750am-frames1200-1799.csv");
  const Result w = iaknn(dir, "ngsim-windows --input " + ngsim + " --out w.h5 --cadence-frames 4");
  ASSERT_EQ(w.code, 0) << w.err;
  std::map<std::string, nlohmann::json> models;
  for (const std::string read : {"1000000", "300"}) {
    const Result e =
        iaknn(dir,
              "evaluate --data w.h5 --model cv --model cv-kf --model iaknn --batch-size 128 "
              "--read-windows " +
                  read + " --out e" + read);
    ASSERT_EQ(e.code, 0) << e.err;
    auto m = nlohmann::json::parse(readFile(dir / ("e" + read) / "metrics.json"));
    ASSERT_GT(m["windows"].get<int>(), 2 * 300);
    for (auto& [name, j] : m["models"].items()) j.erase("timing");
    models[read] = m["models"];
  }
  EXPECT_EQ(models["300"].dump(), models["1000000"].dump());
  EXPECT_TRUE(models["300"]["cv-kf"]["host"].contains("nll"));
  const Result bad = iaknn(dir, "evaluate --data w.h5 --model cv --read-windows 0 --out e0");
  EXPECT_EQ(bad.code, 2);
}

TEST(Cli, RealNgsimFileWithRepeatedRowsOrAnExtraFieldIsNotScored) {
  TempDir dir;
  const std::string slice =
      readFile(std::string(IAKNN_TEST_DATA_DIR) + "/ngsim/us101-0750am-frames1200-1799.csv");
  std::vector<std::string> lines;
  for (std::size_t at = 0; at < slice.size();) {
    const std::size_t nl = slice.find('\n', at);
    lines.push_back(slice.substr(at, nl - at + 1));
    at = nl + 1;
  }
  // Lines 101..110 (1-based, after the header) again at the end: 10 exact repeats.
  std::string repeated = slice;
  for (int i = 100; i < 110; ++i) repeated += lines[static_cast<std::size_t>(i)];
  const auto dup = dir.write("repeated.csv", repeated);
  const Result e = iaknn(dir, "evaluate --data " + quote(dup.string()) + " --model cv --out e1");
  EXPECT_EQ(e.code, 2) << e.err;
  EXPECT_THAT(e.err, HasSubstr(dup.string() + ": 10 row(s) repeat an earlier row exactly"));
  EXPECT_THAT(e.err, HasSubstr("lines 101 and " + std::to_string(lines.size() + 1)));
  EXPECT_THAT(e.err, HasSubstr("--repair"));
  EXPECT_FALSE(std::filesystem::exists(dir / "e1" / "metrics.json"));

  // --repair drops them, says so, and scores what a clean copy scores.
  const auto clean = dir.write("clean.csv", slice);
  const Result r =
      iaknn(dir, "evaluate --data " + quote(dup.string()) + " --model cv --out e2 --repair");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err + r.out, HasSubstr("dropped 10 row(s) that repeat an earlier row exactly"));
  const Result c = iaknn(dir, "evaluate --data " + quote(clean.string()) + " --model cv --out e3");
  ASSERT_EQ(c.code, 0) << c.err;
  const auto m2 = nlohmann::json::parse(readFile(dir / "e2" / "metrics.json"));
  const auto m3 = nlohmann::json::parse(readFile(dir / "e3" / "metrics.json"));
  EXPECT_EQ(m2["models"]["cv"]["host"]["rmse_m"], m3["models"]["cv"]["host"]["rmse_m"]);
  EXPECT_EQ(m2["models"]["cv"]["windows"], m3["models"]["cv"]["windows"]);
  const Result in = iaknn(dir, "inspect --repair " + quote(dup.string()));
  ASSERT_EQ(in.code, 0) << in.err;
  EXPECT_THAT(in.out, HasSubstr("repaired: dropped 10 row(s)"));
  EXPECT_THAT(in.out, HasSubstr("rows 11146,"));
  const Result ij = iaknn(dir, "inspect --json --repair " + quote(dup.string()));
  ASSERT_EQ(ij.code, 0) << ij.err;
  EXPECT_EQ(nlohmann::json::parse(ij.out)["dropped_duplicate_rows"], 10);
  EXPECT_EQ(iaknn(dir, "inspect " + quote(dup.string())).code, 2);

  // A decimal comma in Local_Y of line 51: refused with or without --repair.
  std::string comma;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    std::string l = lines[i];
    if (i == 50) {
      // Local_Y is field 6: its '.' becomes ','.
      std::size_t at = 0;
      for (int k = 0; k < 5; ++k) at = l.find(',', at) + 1;
      l[l.find('.', at)] = ',';
    }
    comma += l;
  }
  const auto bad = dir.write("decimal-comma.csv", comma);
  for (const std::string flag : {"", " --repair"}) {
    const Result b =
        iaknn(dir, "evaluate --data " + quote(bad.string()) + " --model cv --out e4" + flag);
    EXPECT_EQ(b.code, 2) << flag << b.err;
    EXPECT_THAT(b.err, HasSubstr(bad.string() + ":51: row has 11 fields, the header has 10"));
    EXPECT_THAT(b.err, HasSubstr("decimal comma"));
    EXPECT_FALSE(std::filesystem::exists(dir / "e4" / "metrics.json"));
  }
}

// Issue input: an --out path with a space, both quotes, $(...), a backtick and
// '%'. The scripts --slurm writes, run by bash as Slurm would run them (a
// stand-in sbatch records the submissions), execute nothing the path says and
// write where the path says.
TEST(Cli, SlurmScriptsQuoteEveryPathAndRunNothingItNames) {
  TempDir dir;
  const std::string suite = std::string(IAKNN_TEST_DATA_DIR) + "/suite-lane1.yaml";
  std::filesystem::create_directories(dir / "bin");
  // Stand-in sbatch: records its arguments, answers a job id.
  const auto sbatch =
      dir.write("bin/sbatch",
                "#!/bin/bash\nprintf '%s\\n' \"$@\" >> \"$(dirname \"$0\")/calls\"\n"
                "echo 4242\n");
  std::filesystem::permissions(sbatch, std::filesystem::perms::owner_all);
  const std::string out = "runs/a b$(touch pwned1)\"y'`touch pwned2`%j";
  const std::string env = "PATH=" + (dir / "bin").string() + ":/usr/bin:/bin";
  const Result r = iaknn(dir,
                         "suite --suite " + quote(suite) + " --model cv --out " + quote(out) +
                             " --slurm --shards 1 --yes",
                         env);
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  const std::filesystem::path abs_out = dir / out;
  const std::string task = readFile(abs_out / "slurm" / "task.sh");
  const std::string merge = readFile(abs_out / "slurm" / "merge.sh");
  // #SBATCH values in double quotes, Slurm's '%' doubled, the quote escaped.
  const std::string log_dir = (abs_out / "slurm").string();
  std::string pattern;
  for (char ch : log_dir)
    pattern += ch == '%' ? std::string("%%") : ch == '"' ? std::string("\\\"") : std::string(1, ch);
  EXPECT_THAT(task, HasSubstr("#SBATCH --output=\"" + pattern + "/task-%a.log\"\n")) << task;
  EXPECT_THAT(merge, HasSubstr("#SBATCH --output=\"" + pattern + "/merge.log\"\n")) << merge;
  // Run both scripts as Slurm would: the task, then the merge.
  for (const auto& [script, id] :
       {std::pair<std::string, std::string>{"task.sh", "1"}, {"merge.sh", ""}}) {
    const std::string cmd = "cd / && env SUMO_HOME=/usr/share/sumo SLURM_ARRAY_TASK_ID=" + id +
                            " bash " + quote((abs_out / "slurm" / script).string()) + " > " +
                            quote((dir / (script + ".log")).string()) + " 2>&1";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << script << ":\n" << readFile(dir / (script + ".log"));
  }
  for (const char* marker : {"pwned1", "pwned2"}) {
    EXPECT_FALSE(std::filesystem::exists(dir / marker)) << marker;
    EXPECT_FALSE(std::filesystem::exists(std::filesystem::path("/") / marker)) << marker;
  }
  EXPECT_TRUE(std::filesystem::exists(abs_out / "shards" / "1" / "results.json"));
  EXPECT_TRUE(std::filesystem::exists(abs_out / "results.json"));
  EXPECT_TRUE(std::filesystem::exists(abs_out / "results.md"));
  // The stand-in saw the task script's path as one argument.
  EXPECT_THAT(readFile(dir / "bin" / "calls"),
              HasSubstr((abs_out / "slurm" / "task.sh").string() + "\n"));

  // A newline cannot be held by a script: refused, nothing written.
  const Result nl = iaknn(dir, "suite --suite " + quote(suite) + " --model cv --out " +
                                   quote("runs/new\nline") + " --slurm --dry-run");
  EXPECT_EQ(nl.code, 2);
  EXPECT_THAT(nl.err, HasSubstr("control character"));
  const Result bs = iaknn(dir, "suite --suite " + quote(suite) + " --model cv --out " +
                                   quote("runs/back\\slash") + " --slurm --dry-run");
  EXPECT_EQ(bs.code, 2);
  EXPECT_THAT(bs.err, HasSubstr("backslash"));
}

// SUMO's inputs in a folder whose name holds XML's special characters and
// "--" (which an XML comment may not hold): SUMO reads them, as the run does;
// a ',' (SUMO's list separator) is refused before SUMO starts.
TEST(Cli, SumoInputsInAFolderWithXmlSpecialCharactersReadInSumo) {
  TempDir dir;
  const std::string scenario = std::string(IAKNN_TEST_DATA_DIR) + "/lane1-constant.yaml";
  const std::string out = "runs/a&b \"c\" <d> --e' &amp;";
  const Result r = iaknn(
      dir, "simulate --scenario " + quote(scenario) + " --out " + quote(out) + " --duration 5");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir / out / "trajectories.csv"));
  // SUMO itself loads the written configuration, whose comment and values
  // hold the folder's name.
  const auto cfg = dir / out / "sumo" / "scenario.sumocfg";
  ASSERT_TRUE(std::filesystem::exists(cfg)) << cfg;
  const std::string cmd = "sumo -c " + quote(cfg.string()) + " --end 2 --no-step-log > " +
                          quote((dir / "sumo.out").string()) + " 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << readFile(dir / "sumo.out");
  const Result comma = iaknn(dir, "simulate --scenario " + quote(scenario) + " --out " +
                                      quote("runs/a,b") + " --duration 5");
  EXPECT_EQ(comma.code, 2) << comma.err;
  EXPECT_THAT(comma.err, HasSubstr("SUMO splits file lists at ','"));
  EXPECT_FALSE(std::filesystem::exists(dir / "runs/a,b/trajectories.csv"));
}

TEST(Cli, UnknownPresetExitsTwoListingPresets) {
  TempDir dir;
  const Result r = iaknn(dir, "simulate --scenario no-such-preset --out out");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("no-such-preset"));
  EXPECT_THAT(r.err, HasSubstr("presets:"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out/trajectories.csv"));
}

TEST(Cli, MissingNetworkFileExitsTwoAndWritesNoTrajectories) {
  TempDir dir;
  const auto scenario = dir.write("s.yaml", kScenario);
  std::filesystem::create_directories(dir / "no-nets");
  const Result r = iaknn(dir, simulate(scenario, "out"),
                         "IAKNN_NETWORK_DIR=" + quote((dir / "no-nets").string()));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_THAT(r.err, HasSubstr((dir / "no-nets" / "us101.net.xml").string()));
  EXPECT_FALSE(std::filesystem::exists(dir / "out/trajectories.csv"));
}

TEST(Cli, UnknownSubcommandOrFlagExitsNonZero) {
  TempDir dir;
  const auto scenario = dir.write("s.yaml", kScenario);
  const Result a = iaknn(dir, "frobnicate");
  EXPECT_NE(a.code, 0);
  EXPECT_EQ(a.code, 2);
  const Result b = iaknn(dir, simulate(scenario, "out", "--no-such-flag"));
  EXPECT_EQ(b.code, 2);
  EXPECT_FALSE(std::filesystem::exists(dir / "out/trajectories.csv"));
  const Result c = iaknn(dir, "simulate --out out");  // --scenario is required
  EXPECT_EQ(c.code, 2);
  EXPECT_THAT(c.err + c.out, HasSubstr("--scenario"));
  const Result d = iaknn(dir, simulate(scenario, "out", "--backend sumo-gui"));
  EXPECT_EQ(d.code, 2);
  const Result e = iaknn(dir, "");  // a subcommand is required
  EXPECT_EQ(e.code, 2);
}

TEST(Cli, InspectRealNgsimSample) {
  TempDir dir;
  const std::string sample = std::string(IAKNN_TEST_DATA_DIR) + "/ngsim/us101-0750am-sample.csv";
  const Result r = iaknn(dir, "inspect " + quote(sample));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("rows 150"));
  EXPECT_THAT(r.out, HasSubstr("vehicles 6"));
  EXPECT_THAT(r.out, HasSubstr("frames 30 (129..158"));
  EXPECT_THAT(r.out, HasSubstr("3:30 4:90 5:30"));  // rows per Lane_ID
}

TEST(Cli, InspectJsonGivesTheSameFactsAndSaysWhatWasDerived) {
  TempDir dir;
  const std::string sample = std::string(IAKNN_TEST_DATA_DIR) + "/ngsim/us101-0750am-sample.csv";
  const Result r = iaknn(dir, "inspect --json " + quote(sample));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["vehicles"], 6);
  EXPECT_EQ(j["frames"], 30);
  EXPECT_EQ(j["rows"], 150);
  EXPECT_NEAR(j["mean_speed_mps"].get<double>(), 12.49, 0.005);
  EXPECT_TRUE(j["derived"].empty());
  EXPECT_EQ(j["rows_per_lane_id"]["4"], 90);
  // The 10-column subset: Lane_ID derived, sizes and class defaulted.
  const std::string slice =
      std::string(IAKNN_TEST_DATA_DIR) + "/ngsim/us101-0750am-frames1200-1799.csv";
  const Result s = iaknn(dir, "inspect --json " + quote(slice));
  ASSERT_EQ(s.code, 0) << s.err;
  const auto k = nlohmann::json::parse(s.out);
  EXPECT_EQ(k["rows"], 11146);
  EXPECT_EQ(k["columns"].size(), 10u);
  ASSERT_EQ(k["derived"].size(), 1u);
  EXPECT_THAT(k["derived"][0].get<std::string>(), HasSubstr("Lane_ID"));
  EXPECT_EQ(k["defaulted"].size(), 4u);
  const Result t = iaknn(dir, "inspect " + quote(slice));
  EXPECT_THAT(t.out, HasSubstr("derived: Lane_ID"));
  EXPECT_THAT(t.out, HasSubstr("defaulted: v_length = 15.0 ft"));
}

TEST(Cli, InspectMissingOrMalformedFileExitsTwo) {
  TempDir dir;
  const Result a = iaknn(dir, "inspect " + quote((dir / "missing.csv").string()));
  EXPECT_EQ(a.code, 2);
  EXPECT_THAT(a.err, HasSubstr("missing.csv"));
  const auto bad = dir.write("bad.csv", "Vehicle_ID,Frame_ID\n1,2\n");
  const Result b = iaknn(dir, "inspect " + quote(bad.string()));
  EXPECT_EQ(b.code, 2);
  EXPECT_THAT(b.err, HasSubstr(bad.string() + ":1:"));
}

// `iaknn sensors`: every parameter with its range, each profile's value,
// one profile as a scenario would resolve it, and bad overrides refused.
TEST(Cli, SensorsListsEveryParameterAndResolvesOverrides) {
  TempDir dir;
  const Result all = iaknn(dir, "sensors");
  ASSERT_EQ(all.code, 0) << all.err;
  for (const char* name : {"white_long_sigma_m", "gm_order", "derive_kinematics", "dropout_prob",
                           "outlier_sigma_m", "vehicle_scale_max"}) {
    EXPECT_THAT(all.out, HasSubstr(name));
  }
  const Result one =
      iaknn(dir, "sensors ngsim-like --noise-scale 2 --set dropout_prob=0.05 --json");
  ASSERT_EQ(one.code, 0) << one.err;
  const auto j = nlohmann::json::parse(one.out);
  ASSERT_EQ(j.size(), 29u);
  const std::string label = "ngsim-like x2 {dropout_prob=0.05}";
  for (const auto& f : j) {
    if (f["name"] == "dropout_prob") {
      EXPECT_EQ(f["values"][label].get<double>(), 0.05);
    }
    if (f["name"] == "gm_long_sigma_m") {
      EXPECT_EQ(f["values"][label].get<double>(), 0.8);  // 0.4 at x2
    }
  }
  const Result bad = iaknn(dir, "sensors ngsim-like --set dropout_prob=2");
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.err, HasSubstr("out of range; allowed: [0, 1]"));
}

// `iaknn noise-response`: refuses a model without a filter layer before
// simulating, and on a short run writes its table, JSON and plot with one
// row per noise scale.
TEST(Cli, NoiseResponseRefusesModelsWithoutAFilterAndWritesOneRowPerScale) {
  TempDir dir;
  const Result bad = iaknn(dir, "noise-response --model cs-lstm --out nr-bad");
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.err, HasSubstr("cs-lstm checkpoint"));
  EXPECT_FALSE(std::filesystem::exists(dir / "nr-bad" / "noise_response.json"));
  const auto scenario = dir.write("small.yaml", kScenario);
  const Result r =
      iaknn(dir, "noise-response --model iaknn --scenario " + quote(scenario.string()) +
                     " --noise-scales 0,2 --duration 10 --out nr");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(readFile(dir / "nr" / "noise_response.json"));
  ASSERT_EQ(j["scales"].size(), 2u);
  EXPECT_EQ(j["scales"][0]["noise_scale"].get<double>(), 0.0);
  EXPECT_EQ(j["scales"][1]["noise_scale"].get<double>(), 2.0);
  for (const auto& row : j["scales"]) {
    EXPECT_GT(row["windows"].get<int>(), 0);
    EXPECT_GT(row["host_r_median_m2"].get<double>(), 0.0);  // a variance
    EXPECT_GT(row["host_r_next_median_m2"].get<double>(), 0.0);
  }
  EXPECT_TRUE(std::filesystem::exists(dir / "nr" / "r_vs_noise.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "nr" / "r_next_vs_noise.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "nr" / "r_vs_noise.csv"));
}

}  // namespace
}  // namespace iaknn
