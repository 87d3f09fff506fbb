// The shipped weights in models/ load and beat the constant-velocity
// baseline on fresh data (a run with a seed no training split used).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/build_config.h"

namespace {

namespace fs = std::filesystem;

TEST(ShippedModels, EveryLearnedModelBeatsConstantVelocityAtFiveSeconds) {
  const fs::path models = fs::path(iaknn::kSourceDir) / "models";
  const std::vector<std::string> names = {"iaknn", "iaknn-nofl", "cs-lstm", "s-lstm", "v-lstm"};
  for (const auto& n : names) ASSERT_TRUE(fs::exists(models / (n + ".pt"))) << n << " is not shipped";
  const fs::path tmp = fs::temp_directory_path() / ("iaknn-models-test-" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  const std::string bin = IAKNN_BINARY;
  const std::string cell = (tmp / "cell.h5").string();
  ASSERT_EQ(std::system((bin + " generate-cell --scenario us101-moderate --seed 31 --sensor ngsim-like --warmup 120 "
                               "--duration 30 --cadence 2 --out " + cell + " > /dev/null 2>&1").c_str()),
            0);
  std::string cmd = bin + " evaluate --data " + cell + " --out " + (tmp / "ev").string() + " --model cv";
  for (const auto& n : names) cmd += " --model " + (models / (n + ".pt")).string();
  cmd += " --model " + (models / "cv-kf.json").string() + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(tmp / "ev" / "metrics.json");
  const auto j = nlohmann::json::parse(in);
  const double cv = j["models"]["cv"]["host"]["rmse_m"]["5"].get<double>();
  EXPECT_GT(j["windows"].get<int>(), 50);
  for (const auto& n : names) {
    const double r = j["models"][n]["host"]["rmse_m"]["5"].get<double>();
    EXPECT_LT(r, cv) << n << " RMSE@5s " << r << " vs CV " << cv;
  }
  EXPECT_LT(j["models"]["cv-kf"]["host"]["rmse_m"]["5"].get<double>(), cv);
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
  const fs::path root(iaknn::kSourceDir);
  std::ifstream in(root / "models" / "manifest.json");
  ASSERT_TRUE(in) << "models/manifest.json is missing";
  const auto m = nlohmann::json::parse(in);
  EXPECT_EQ(m["command"], "bash scripts/train-models.sh");
  EXPECT_TRUE(m["seed"].is_number_integer());
  EXPECT_EQ(m["data"]["card"]["suite"], "default");
  ASSERT_EQ(m["models"].size(), 6u);
  for (const auto& e : m["models"]) {
    const std::string file = e["file"];
    SCOPED_TRACE(file);
    ASSERT_TRUE(fs::exists(root / file));
    EXPECT_EQ(sha256(root / file), e["sha256"].get<std::string>());
    const std::string log = lastLine(root / e["train_log"].get<std::string>());
    EXPECT_NE(log.find("wrote " + file), std::string::npos) << log;
  }
}

}  // namespace
