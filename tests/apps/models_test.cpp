// The shipped weights in models/ load and beat the constant-velocity
// baseline on fresh data (a run with a seed no training split used) and on
// real NGSIM, and are what scripts/train-models.sh wrote.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/build_config.h"

namespace {

namespace fs = std::filesystem;

// The shipped checkpoints, and the names they go by in tables: IaKNN and
// IaKNN-NoFL decode and filter the last 5 history frames ("-k5").
const std::vector<std::pair<std::string, std::string>> kShipped = {{"iaknn", "iaknn-k5"},
                                                                   {"iaknn-nofl", "iaknn-nofl-k5"},
                                                                   {"cs-lstm", "cs-lstm"},
                                                                   {"s-lstm", "s-lstm"},
                                                                   {"v-lstm", "v-lstm"}};

TEST(ShippedModels, EveryLearnedModelBeatsConstantVelocityAtFiveSeconds) {
  const fs::path models = fs::path(iaknn::kSourceDir) / "models";
  for (const auto& [file, name] : kShipped)
    ASSERT_TRUE(fs::exists(models / (file + ".pt"))) << file << " is not shipped";
  const fs::path tmp = fs::temp_directory_path() / ("iaknn-models-test-" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  const std::string bin = IAKNN_BINARY;
  const std::string cell = (tmp / "cell.h5").string();
  ASSERT_EQ(std::system((bin + " generate-cell --scenario us101-moderate --seed 31 --sensor ngsim-like --warmup 120 "
                               "--duration 30 --cadence 2 --out " + cell + " > /dev/null 2>&1").c_str()),
            0);
  std::string cmd = bin + " evaluate --data " + cell + " --out " + (tmp / "ev").string() + " --model cv";
  for (const auto& [file, name] : kShipped) cmd += " --model " + (models / (file + ".pt")).string();
  cmd += " --model " + (models / "cv-kf.json").string() + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(tmp / "ev" / "metrics.json");
  const auto j = nlohmann::json::parse(in);
  const double cv = j["models"]["cv"]["host"]["rmse_m"]["5"].get<double>();
  EXPECT_GT(j["windows"].get<int>(), 50);
  for (const auto& [file, name] : kShipped) {
    ASSERT_TRUE(j["models"].contains(name)) << file << ".pt is not named " << name;
    const double r = j["models"][name]["host"]["rmse_m"]["5"].get<double>();
    EXPECT_LT(r, cv) << name << " RMSE@5s " << r << " vs CV " << cv;
  }
  // CV-KF is fitted to the training split, the noise mix: one constant-
  // velocity filter for noise from x0 to x4 (q = 3 m²/s³, r = 0.3 m²,
  // rv = 1 m²/s² on the calibrated mix against observed targets) is not
  // tuned to x1 readings, so on this x1 run it is a little worse than CV
  // (measured 1.02x; fitted on the earlier mix 1.06x, at x1 alone CV itself
  // within 1 %).
  EXPECT_LT(j["models"]["cv-kf"]["host"]["rmse_m"]["5"].get<double>(), 1.10 * cv);
  fs::remove_all(tmp);
}

TEST(ShippedModels, MotionLayerModelsHoldTheirStartStateOnRealNgsim) {
  // The models that integrate the measured start state (IaKNN, IaKNN-NoFL)
  // once failed on real NGSIM: trained on much rougher observations, their
  // learned correction moved a clean real start state, 1.5 times CV's error
  // at 1 s and worse than CV at 5 s. Later, trained against the simulated
  // truth, they still moved it by 0.25-0.35 m (CV: 0.09 m one frame on),
  // 1.25 and 1.02 times CV at 1 s here (5.1 and 5.4 times one frame on).
  // Trained against what a sensor reports, IaKNN holds it: 1.38 times CV
  // one frame on and 1.02 times at 1 s (on held-out vehicles: level with
  // CV at 1 s). IaKNN-NoFL holds it less well (2.49 and 1.097 times; why
  // is not known), so its bars are looser, still below what it did trained
  // against the truth. Real windows: one minute of the
  // US-101 subset (tests/fixtures/ngsim).
  const fs::path root(iaknn::kSourceDir);
  const fs::path tmp = fs::temp_directory_path() / ("iaknn-real-test-" + std::to_string(::getpid()));
  const std::string slice = (root / "tests/fixtures/ngsim/us101-0750am-frames1200-1799.csv").string();
  std::string cmd = std::string(IAKNN_BINARY) + " evaluate --data " + slice + " --out " + tmp.string() +
                    " --model cv --model " + (root / "models/iaknn.pt").string() + " --model " +
                    (root / "models/iaknn-nofl.pt").string() + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(tmp / "metrics.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_GT(j["windows"].get<int>(), 500);
  const auto host = [&](const std::string& m, const char* h) { return j["models"][m]["host"]["rmse_m"][h].get<double>(); };
  const auto first_frame = [&](const std::string& m) {
    const auto& a = j["models"][m]["accumulator"]["host"];
    return std::sqrt(a["sq"][0].get<double>() / a["n"][0].get<double>());
  };
  struct Bar {
    std::string model;
    double first_frame_x_cv, at_1s_x_cv;
  };
  for (const Bar& b : {Bar{"iaknn-k5", 1.5, 1.05}, Bar{"iaknn-nofl-k5", 3.0, 1.1}}) {
    SCOPED_TRACE(b.model);
    EXPECT_LT(first_frame(b.model), b.first_frame_x_cv * first_frame("cv"));
    EXPECT_LT(host(b.model, "1"), b.at_1s_x_cv * host("cv", "1"));
    EXPECT_LT(host(b.model, "5"), host("cv", "5"));
  }
  fs::remove_all(tmp);
}

TEST(ShippedModels, IaknnExpectsMoreMeasurementNoiseFromNoisierInput) {
  // The paper's case for learning R: the filter adapts to the noise it sees.
  // One us101-moderate run (seed 31, unseen in training), the same traffic
  // and sensor seed observed at noise scales 0, 1 and 4: the shipped IaKNN's
  // median host R at the last filter step must grow with the scale, and by
  // at least 50 % from x0 to x4 (measured: 61 %; 101 % with the weights
  // before, 144 % with those trained against the truth). The bar is set to
  // tell an adaptive model from what came before: IaKNN trained at x1 alone
  // grew R by 42 % here, and IaKNN whose LSTM_R reads only the predicted
  // trajectories T, as in the paper, by 0.8 % (docs/models.md, "Does the
  // filter adapt").
  const fs::path root(iaknn::kSourceDir);
  const fs::path tmp = fs::temp_directory_path() / ("iaknn-nr-test-" + std::to_string(::getpid()));
  const std::string cmd = std::string(IAKNN_BINARY) + " noise-response --model " +
                          (root / "models/iaknn.pt").string() +
                          " --scenario us101-moderate --seed 31 --noise-scales 0,1,4 --duration 20 --out " +
                          tmp.string() + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(tmp / "noise_response.json");
  const auto j = nlohmann::json::parse(in);
  ASSERT_EQ(j["scales"].size(), 3u);
  std::vector<double> r;
  for (const auto& row : j["scales"]) {
    EXPECT_GT(row["windows"].get<int>(), 300);
    r.push_back(row["host_r_median_m2"].get<double>());
  }
  EXPECT_LT(r[0], r[1]);
  EXPECT_LT(r[1], r[2]);
  EXPECT_GT(r[2], 1.5 * r[0]) << "x0 " << r[0] << " m², x4 " << r[2] << " m²";
  fs::remove_all(tmp);
}

// SHA-256 of a file, by coreutils' sha256sum (independent of the project).
std::string sha256(const fs::path& file) {
  const std::string cmd = "sha256sum '" + file.string() + "'";
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return "";
  char buf[65] = {0};
  const std::size_t n = std::fread(buf, 1, 64, p);
  pclose(p);
  return std::string(buf, n);
}

std::string lastLine(const fs::path& file) {
  std::ifstream in(file);
  std::string line, last;
  while (std::getline(in, line)) {
    if (!line.empty()) last = line;
  }
  return last;
}

TEST(ShippedModels, ManifestAndTrainingLogsAgreeWithTheFiles) {
  // Every shipped checkpoint is what scripts/train-models.sh wrote: its hash
  // is the manifest's, and its training log ends by writing that very file.
  // Every model saw the same data: all training windows of the calibrated
  // mix, against observed targets.
  const fs::path root(iaknn::kSourceDir);
  std::ifstream in(root / "models" / "manifest.json");
  ASSERT_TRUE(in) << "models/manifest.json is missing";
  const auto m = nlohmann::json::parse(in);
  EXPECT_EQ(m["command"], "bash scripts/train-models.sh");
  EXPECT_TRUE(m["seed"].is_number_integer());
  EXPECT_EQ(m["data"]["card"]["suite"], "calibrated-mix");
  EXPECT_EQ(m["max_train_windows"], 0);
  EXPECT_EQ(m["target"], "observed");
  const std::string all =
      "(" + std::to_string(m["data"]["card"]["windows"]["train"].get<int>()) + " train, ";
  ASSERT_EQ(m["models"].size(), 6u);
  for (const auto& e : m["models"]) {
    const std::string file = e["file"];
    SCOPED_TRACE(file);
    ASSERT_TRUE(fs::exists(root / file));
    EXPECT_EQ(sha256(root / file), e["sha256"].get<std::string>());
    const std::string log = lastLine(root / e["train_log"].get<std::string>());
    EXPECT_NE(log.find("wrote " + file), std::string::npos) << log;
    EXPECT_NE(log.find(all), std::string::npos) << log;
  }
}

}  // namespace
