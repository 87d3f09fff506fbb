// The shipped weights in models/ load and beat the constant-velocity
// baseline on fresh data (a run with a seed no training split used).
#include <gtest/gtest.h>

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

}  // namespace
