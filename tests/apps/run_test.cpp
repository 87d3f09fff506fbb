// End-to-end tests of `iaknn run`, `iaknn suite` and `iaknn render`.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <thread>

#include "core/build_config.h"
#include "core/h5_table.h"
#include "tests/common/cli.h"
#include "tests/common/temp_dir.h"

namespace iaknn {
namespace {

using test::iaknn;
using test::quote;
using test::readFile;
using test::TempDir;
using ::testing::HasSubstr;

std::string fixture(const std::string& name) {
  return (std::filesystem::path(kSourceDir) / "tests" / "fixtures" / name).string();
}

nlohmann::json readJson(const std::filesystem::path& p) {
  return nlohmann::json::parse(readFile(p));
}

std::vector<std::filesystem::path> tempFiles(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    if (e.path().filename().string().find(".tmp-") != std::string::npos) out.push_back(e.path());
  }
  return out;
}

TEST(RunCommandTest, WritesMetricsInTheEvaluateSchemaPredictionsAndProvenance) {
  TempDir dir;
  const auto r =
      iaknn(dir,
            "run --scenario us101-moderate --warmup 60 --duration 12 --model cv --model cv-kf "
            "--sensor gps --seed 5 --record full --out out");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("| cv-kf |"));
  EXPECT_THAT(r.out, HasSubstr("real time"));
  for (const char* f :
       {"metrics.json", "metrics.md", "predictions.h5", "trajectories.csv", "rmse.png",
        "calibration.png", "run.json", "run.log", "scenario.resolved.yaml"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "out" / f)) << f;
  }
  const auto m = readJson(dir / "out" / "metrics.json");
  EXPECT_EQ(m["seed"], 5);
  EXPECT_EQ(m["sensor_profile"], "gps");
  for (const char* model : {"cv", "cv-kf"}) {
    const auto& j = m["models"][model];
    EXPECT_GT(j["windows"].get<int>(), 20) << model;
    for (const char* group : {"host", "all"}) {
      for (int t = 1; t <= 5; ++t)
        EXPECT_TRUE(j[group]["rmse_m"][std::to_string(t)].is_number()) << model;
      for (const char* k : {"ade_m", "fde_m", "miss_rate", "predictions", "complete_predictions"}) {
        EXPECT_TRUE(j[group].contains(k)) << model << " " << k;
      }
    }
    EXPECT_TRUE(j.contains("accumulator"));
  }
  EXPECT_TRUE(m["models"]["cv-kf"]["host"].contains("nll"));
  EXPECT_TRUE(m["models"]["cv-kf"]["host"].contains("coverage_2sigma"));
  EXPECT_FALSE(m["models"]["cv"]["host"].contains("nll"));
  EXPECT_GE(m["counts"]["windows"].get<int>(), m["models"]["cv"]["windows"].get<int>());
  const auto run = readJson(dir / "out" / "run.json");
  EXPECT_EQ(run["seed"], 5);
  EXPECT_EQ(run["software_version"], kVersion);
  EXPECT_THAT(run["configuration"].get<std::string>(), HasSubstr("us101-moderate"));
  EXPECT_GT(run["real_time_factor"].get<double>(), 0.0);
  EXPECT_TRUE(tempFiles(dir / "out").empty());
}

// --record: full keeps every agent's predictions and trajectories.csv, host
// (the default) each window's host, metrics neither; the metrics are the
// same in all three, and run.json says which was kept.
TEST(RunCommandTest, EachRecordModeKeepsWhatItSays) {
  TempDir dir;
  const std::string base =
      "run --scenario us101-moderate --warmup 60 --duration 10 --model cv --seed 5 --quiet ";
  std::map<std::string, std::string> metrics;
  for (const std::string mode : {"full", "host", "metrics", "default"}) {
    const auto r =
        iaknn(dir, base + (mode == "default" ? "" : "--record " + mode) + " --out " + mode);
    ASSERT_EQ(r.code, 0) << mode << ": " << r.err;
    const auto out = dir / mode;
    const std::string kept = mode == "default" ? "host" : mode;
    EXPECT_EQ(readJson(out / "run.json")["record"], kept) << mode;
    EXPECT_EQ(std::filesystem::exists(out / "predictions.h5"), kept != "metrics") << mode;
    EXPECT_EQ(std::filesystem::exists(out / "trajectories.csv"), kept == "full") << mode;
    if (kept != "metrics") {
      H5TableReader h5(out / "predictions.h5");
      EXPECT_EQ(h5.stringAttribute("", "record"), kept);
      EXPECT_EQ(h5.dims("models/0/mean")[1], kept == "full" ? 6u : 1u) << mode;
      EXPECT_FALSE(h5.has("windows/truth"));
    }
    auto m = readJson(out / "metrics.json")["models"]["cv"];
    metrics[mode] = m.dump();
  }
  EXPECT_EQ(metrics["full"], metrics["host"]);
  EXPECT_EQ(metrics["full"], metrics["metrics"]);
  EXPECT_LT(std::filesystem::file_size(dir / "host/predictions.h5"),
            std::filesystem::file_size(dir / "full/predictions.h5"));
  const auto bad = iaknn(dir, base + "--record everything --out bad");
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.err, HasSubstr("--record"));
}

TEST(RunCommandTest, BadModelFailsBeforeSimulatingAndNamesIt) {
  TempDir dir;
  const auto r =
      iaknn(dir, "run --scenario us101-moderate --model cv --model no/such/model.pt --out out");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("no/such/model.pt"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "metrics.json"));
  const auto bad = dir.write("bad.pt", "not a checkpoint");
  const auto r2 =
      iaknn(dir, "run --scenario us101-moderate --model " + quote(bad.string()) + " --out out");
  EXPECT_EQ(r2.code, 2) << r2.err;
  EXPECT_THAT(r2.err, HasSubstr("bad.pt"));
}

TEST(RunCommandTest, SumoDyingMidRunIsAClearErrorAndLeavesNoOutputThatLooksComplete) {
  TempDir dir;
  // The TraCI backend runs SUMO as a child process; kill it mid-run.
  // The TraCI backend runs a SUMO server (found by this run's own input
  // files); kill it mid-run (SIGKILL: a crash, not a polite stop).
  const std::string script =
      "cd " + quote(dir.path().string()) + "; env SUMO_HOME=/usr/share/sumo " +
      quote(IAKNN_BINARY) +
      " run --scenario us101-moderate --duration 300 --model cv --backend traci --out out "
      ">run.stdout 2>run.stderr & pid=$!; "
      "for i in $(seq 1 200); do s=$(pgrep -f -- \"sumo --net-file .*$(pwd)/out/sumo/\"); [ -n "
      "\"$s\" ] && break; "
      "sleep 0.05; done; "
      "sleep 2; kill -KILL $s; wait $pid; echo $? >rc";
  ASSERT_EQ(std::system(("bash -c " + quote(script)).c_str()), 0);
  EXPECT_EQ(readFile(dir / "rc"), "3\n") << readFile(dir / "run.stderr");
  EXPECT_THAT(readFile(dir / "run.stderr"), HasSubstr("error: SUMO failed at t = "));
  EXPECT_THAT(readFile(dir / "run.stderr"), HasSubstr("lost the connection"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "metrics.json"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "predictions.h5"));
  EXPECT_TRUE(tempFiles(dir / "out").empty());
}

TEST(RunCommandTest, VideoWithoutDisplayHasOneFramePerStepAndRenderReproducesTheLiveFrame) {
  TempDir dir;
  // lane1: 45 s warm-up + 30 s, so the video (after the warm-up) is 30 s.
  const auto r = iaknn(
      dir,
      "run --scenario " + quote(fixture("lane1-constant.yaml")) +
          " --warmup 45 --duration 30 --model cv --model cv-kf --sensor gps --video --snapshot 62 "
          "--width 640 --height 360 --out out",
      "-u DISPLAY");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto run = readJson(dir / "out" / "run.json");
  const std::string video = (dir / run["video"]["path"].get<std::string>()).string();
  cv::VideoCapture cap(video);
  ASSERT_TRUE(cap.isOpened()) << video;
  int frames = 0;
  for (cv::Mat f; cap.read(f);) ++frames;
  EXPECT_EQ(frames, 300);  // 30 s × 10 fps
  EXPECT_EQ(run["video"]["frames"], 300);
  EXPECT_EQ(static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT)), 300);

  // Re-rendered from predictions.h5 alone, the frame at 62 s is the same image.
  const auto rr = iaknn(
      dir, "render --run out --snapshot 62 --width 640 --height 360 --out again.png", "-u DISPLAY");
  ASSERT_EQ(rr.code, 0) << rr.err;
  const cv::Mat live = cv::imread((dir / "out" / "snapshot.png").string());
  const cv::Mat replay = cv::imread((dir / "again.png").string());
  ASSERT_FALSE(live.empty());
  ASSERT_EQ(live.size(), replay.size());
  EXPECT_EQ(cv::norm(live, replay, cv::NORM_INF), 0.0);

  const auto rv = iaknn(dir, "render --run out --from 50 --to 55 --out clip.mp4", "-u DISPLAY");
  ASSERT_EQ(rv.code, 0) << rv.err;
  cv::VideoCapture clip((dir / "clip.mp4").string());
  int clip_frames = 0;
  for (cv::Mat f; clip.read(f);) ++clip_frames;
  EXPECT_EQ(clip_frames, 51);  // 50.0 .. 55.0 s inclusive
}

TEST(RunCommandTest, UnwritableVideoPathIsAClearErrorAndTheMetricsAreStillWritten) {
  TempDir dir;
  const auto r = iaknn(
      dir,
      "run --scenario " + quote(fixture("lane1-constant.yaml")) +
          " --warmup 45 --duration 10 --model cv --video-out /nonexistent-dir/v.mp4 --out out");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("/nonexistent-dir/v.mp4"));
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "metrics.json"));
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "predictions.h5"));
}

std::string suiteArgs(const std::string& out, const std::string& extra = "") {
  return "suite --suite " + quote(fixture("suite-lane1.yaml")) + " --out " + out + " " + extra;
}

void expectSameResults(const std::filesystem::path& a, const std::filesystem::path& b) {
  for (const char* f : {"results.csv", "results.json", "results.md"}) {
    EXPECT_EQ(readFile(a / f), readFile(b / f)) << f;
    EXPECT_FALSE(readFile(a / f).empty()) << f;
  }
}

TEST(SuiteCommandTest, JobsShardsAndMergeGiveTheSameTable) {
  TempDir dir;
  ASSERT_EQ(iaknn(dir, suiteArgs("one", "--jobs 1")).code, 0);
  ASSERT_EQ(iaknn(dir, suiteArgs("two", "--jobs 2")).code, 0);
  expectSameResults(dir / "one", dir / "two");
  const auto csv = readFile(dir / "one" / "results.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 4 * 2);  // header + 4 cells × 2 models
  for (const char* f : {"rmse_horizon.png", "rmse5_noise.png", "rmse5_noise_lane1-constant.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "one" / f)) << f;
  }
  const auto a = iaknn(dir, suiteArgs("shard1", "--shard 1/2"));
  const auto b = iaknn(dir, suiteArgs("shard2", "--shard 2/2"));
  ASSERT_EQ(a.code, 0) << a.err;
  ASSERT_EQ(b.code, 0) << b.err;
  int n1 = 0, n2 = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir / "shard1" / "cells"))
    n1 += e.is_directory();
  for (const auto& e : std::filesystem::directory_iterator(dir / "shard2" / "cells"))
    n2 += e.is_directory();
  EXPECT_EQ(n1, 2);
  EXPECT_EQ(n2, 2);
  const auto m = iaknn(dir, "suite --merge shard1 shard2 --out merged");
  ASSERT_EQ(m.code, 0) << m.err;
  expectSameResults(dir / "one", dir / "merged");
  // The noise sweep shows in the table: CV exact at noise 0, not at 2.
  EXPECT_THAT(csv, HasSubstr(",gps,0,cv,"));
  const auto j = readJson(dir / "one" / "results.json");
  bool seen0 = false, seen2 = false;
  for (const auto& e : j["aggregates"]) {
    if (e["condition"] != "all" || e["model"] != "cv") continue;
    const double r5 = e["host"]["rmse_m"]["5"].get<double>();
    if (e["noise_scale"] == 0.0) seen0 = r5 < 1e-3;
    if (e["noise_scale"] == 2.0) seen2 = r5 > 0.5;
  }
  EXPECT_TRUE(seen0);
  EXPECT_TRUE(seen2);
}

// One model rerun alone (say, retrained) merges into the full run: the
// cells' models combine, the first directory's copy of a model wins, and
// runs of a cell that scored different windows refuse to combine.
TEST(SuiteCommandTest, MergeJoinsTheModelsOfOneCellRunSeparately) {
  TempDir dir;
  ASSERT_EQ(iaknn(dir, suiteArgs("both")).code, 0);
  ASSERT_EQ(iaknn(dir, suiteArgs("cv", "--model cv")).code, 0);
  ASSERT_EQ(iaknn(dir, suiteArgs("ls", "--model cv-ls")).code, 0);
  auto m = iaknn(dir, "suite --merge cv ls --out joined");
  ASSERT_EQ(m.code, 0) << m.err;
  expectSameResults(dir / "both", dir / "joined");
  // cv from "cv" and cv-ls from "both" (its cv is skipped, with a warning).
  m = iaknn(dir, "suite --merge cv both --out kept");
  ASSERT_EQ(m.code, 0) << m.err;
  EXPECT_THAT(m.out, HasSubstr("model cv is in more than one directory"));  // spdlog: stdout
  expectSameResults(dir / "both", dir / "kept");
  // The same suite run shorter scores fewer windows per cell: not the same
  // cells, so they do not combine.
  std::string shorter = readFile(fixture("suite-lane1.yaml"));
  shorter.replace(shorter.find("duration_s: 30"), 14, "duration_s: 20");
  shorter.replace(shorter.find("[lane1-constant.yaml]"), 21,
                  "[" + fixture("lane1-constant.yaml") + "]");
  dir.write("short.yaml", shorter);
  ASSERT_EQ(iaknn(dir, "suite --suite short.yaml --model cv-ls --out short").code, 0);
  m = iaknn(dir, "suite --merge cv short --out mixed");
  EXPECT_EQ(m.code, 2);
  EXPECT_THAT(m.err, HasSubstr("not the same run of the cell"));
  EXPECT_THAT(m.err, HasSubstr("short"));
}

// A sweep over one sensor parameter: its cells are keyed by the level, the
// table groups by it, and a cell equals `iaknn run` with the same
// --sensor-set by hand, to the last digit.
TEST(SuiteCommandTest, ASweepsMergedTableEqualsAHandRunOfItsCells) {
  TempDir dir;
  const std::string suite =
      "name: sweep-lane1\n"
      "scenarios: [" +
      fixture("lane1-constant.yaml") +
      "]\n"
      "seeds: [1]\n"
      "sensor_profiles: [gps]\n"
      "sensor_overrides: {outlier_prob: 0}\n"
      "sweep:\n"
      "  gm_long_sigma_m: [0, 3]\n"
      "  white: {level: [0, 10], white_long_sigma_m: [0, 1], white_lat_sigma_m: [0, 0.5]}\n"
      "models: [cv]\n"
      "duration_s: 30\n"
      "warmup_s: 45\n";
  dir.write("sweep.yaml", suite);
  const auto r = iaknn(dir, "suite --suite sweep.yaml --out out --jobs 2");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* cell :
       {"lane1-constant-s1-gps-x1.00-gm_long_sigma_m=0",
        "lane1-constant-s1-gps-x1.00-gm_long_sigma_m=3", "lane1-constant-s1-gps-x1.00-white=0",
        "lane1-constant-s1-gps-x1.00-white=10"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "out" / "cells" / cell / "run.json")) << cell;
  }
  for (const char* f : {"rmse5_sweep_gm_long_sigma_m.png", "rmse5_sweep_white.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "out" / f)) << f;
  }
  EXPECT_THAT(readFile(dir / "out" / "results.md"), HasSubstr("gm_long_sigma_m = 3"));
  const auto j = readJson(dir / "out" / "results.json");
  auto aggregate = [&](const std::string& axis, double level) {
    for (const auto& e : j["aggregates"]) {
      if (e["condition"] == "all" && e["model"] == "cv" && e.value("sweep_axis", "") == axis &&
          e["sweep_level"] == level) {
        return e["host"]["rmse_m"]["5"].get<double>();
      }
    }
    ADD_FAILURE() << "no aggregate for " << axis << " = " << level;
    return 0.0;
  };
  auto byHand = [&](const std::string& out, const std::string& sets) {
    const auto h = iaknn(
        dir, "run --scenario " + quote(fixture("lane1-constant.yaml")) +
                 " --seed 1 --sensor gps --noise-scale 1 --sensor-set outlier_prob=0 " + sets +
                 " --model cv --duration 30 --warmup 45 --cadence 1 --metrics-only --quiet --out " +
                 out);
    EXPECT_EQ(h.code, 0) << h.err;
    const auto m = readJson(dir / out / "metrics.json");
    EXPECT_EQ(m["sensor_overrides"].size(),
              1u + (sets.find("white") != std::string::npos ? 2u : 1u));
    return m["models"]["cv"]["host"]["rmse_m"]["5"].get<double>();
  };
  const double gm3 = byHand("gm3", "--sensor-set gm_long_sigma_m=3");
  const double white10 =
      byHand("white10", "--sensor-set white_long_sigma_m=1 --sensor-set white_lat_sigma_m=0.5");
  EXPECT_EQ(aggregate("gm_long_sigma_m", 3.0), gm3);
  EXPECT_EQ(aggregate("white", 10.0), white10);
  // And the levels do what they say: a 3 m bias hurts CV far more than none.
  EXPECT_GT(gm3, aggregate("gm_long_sigma_m", 0.0) + 0.5);
}

TEST(SuiteCommandTest, AnInterruptedSuiteResumesAndKeepsFinishedCells) {
  TempDir dir;
  ASSERT_EQ(iaknn(dir, suiteArgs("full", "--jobs 1")).code, 0);
  // Start a suite in its own process group, stop it as soon as one cell is done.
  const std::string cmd = "cd " + quote(dir.path().string()) +
                          " && exec setsid env SUMO_HOME=/usr/share/sumo " + quote(IAKNN_BINARY) +
                          " " + suiteArgs("part", "--jobs 1") + " >/dev/null 2>&1";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  std::filesystem::path first;
  for (int i = 0; i < 2000 && first.empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (!std::filesystem::is_directory(dir / "part" / "cells")) continue;
    for (const auto& e : std::filesystem::directory_iterator(dir / "part" / "cells")) {
      if (std::filesystem::exists(e.path() / "run.json")) first = e.path();
    }
  }
  ::kill(-pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_FALSE(first.empty()) << "no cell finished";
  int finished = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir / "part" / "cells")) {
    finished += std::filesystem::exists(e.path() / "run.json");
  }
  ASSERT_LT(finished, 4) << "the suite finished before it could be interrupted";
  const auto stamp = std::filesystem::last_write_time(first / "run.json");
  const auto r = iaknn(dir, suiteArgs("part", "--jobs 1"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err + r.out, HasSubstr(std::to_string(finished) + " already done"));
  EXPECT_EQ(std::filesystem::last_write_time(first / "run.json"), stamp);  // not run again
  expectSameResults(dir / "full", dir / "part");
}

TEST(SuiteCommandTest, BadSuiteFilesAndShardsAreClearErrors) {
  TempDir dir;
  const auto unknown = dir.write(
      "a.yaml", "name: a\nscenarios: [us101-mild]\nseeds: [1]\nmodels: [cv]\nmodles: [cv]\n");
  auto r = iaknn(dir, "suite --suite " + quote(unknown.string()) + " --out o");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("modles"));
  const auto nomodels = dir.write("b.yaml", "name: b\nscenarios: [us101-mild]\nseeds: [1]\n");
  r = iaknn(dir, "suite --suite " + quote(nomodels.string()) + " --out o");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("models"));
  const auto badmodel =
      dir.write("c.yaml", "name: c\nscenarios: [us101-mild]\nseeds: [1]\nmodels: [cv, nope.pt]\n");
  r = iaknn(dir, "suite --suite " + quote(badmodel.string()) + " --out o");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("nope.pt"));
  r = iaknn(dir, suiteArgs("o", "--shard 3/2"));
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("--shard"));
  r = iaknn(dir, "suite --merge . --out m");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("suite.name"));
}

}  // namespace
}  // namespace iaknn
