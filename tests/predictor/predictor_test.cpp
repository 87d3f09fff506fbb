// Baselines against closed-form motion, the factory, and checkpoints.
#include "predictor/predictor.h"

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <unistd.h>

#include <cctype>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <nlohmann/json.hpp>
#include <random>

#include "core/build_config.h"
#include "core/error.h"
#include "predictor/baselines.h"
#include "predictor/checkpoint.h"
#include "predictor/runtime.h"
#include "tests/common/windows.h"

namespace iaknn::predictor {
namespace {

// A noise-free window: every agent moves at constant velocity (vx, vy)
// (agent n: vx = 0.1 n, vy = 20 + n) from (3.7 n, 10 n) at the last frame.
SceneWindow constantVelocityWindow(int H = 20, int L = 50, int N = 6) {
  SceneWindow w = test::blankWindow(H, L, N);
  for (int n = 0; n < N; ++n) {
    w.agent_ids[n] = n + 1;
    const double vx = 0.1 * n, vy = 20.0 + n, x0 = 3.7 * n, y0 = 10.0 * n;
    for (int h = 0; h < H; ++h) {
      const double t = (h - (H - 1)) * 0.1;
      w.input(h, n, kPx) = static_cast<float>(x0 + vx * t);
      w.input(h, n, kPy) = static_cast<float>(y0 + vy * t);
      w.input(h, n, kVx) = static_cast<float>(vx);
      w.input(h, n, kVy) = static_cast<float>(vy);
    }
    for (int k = 0; k < L; ++k) {
      const double t = (k + 1) * 0.1;
      w.target(k, n, 0) = static_cast<float>(x0 + vx * t);
      w.target(k, n, 1) = static_cast<float>(y0 + vy * t);
    }
  }
  return w;
}

double maxError(const Predictions& p, const SceneWindow& w) {
  double e = 0;
  for (int k = 0; k < w.horizon; ++k)
    for (int n = 0; n < w.agents; ++n)
      for (int a = 0; a < 2; ++a)
        e = std::max(e, static_cast<double>(std::abs(p.meanAt(0, k, n, a) - w.target(k, n, a))));
  return e;
}

TEST(Baselines, ConstantVelocityIsExactOnConstantVelocityMotion) {
  const SceneWindow w = constantVelocityWindow();
  EXPECT_LT(maxError(ConstantVelocity().predict({&w}), w), 1e-4);
  EXPECT_LT(maxError(LeastSquaresCv().predict({&w}), w), 1e-3);
}

TEST(Baselines, ConstantVelocityExtrapolatesFromTheLastObservedFrame) {
  SceneWindow w = constantVelocityWindow();
  // Agent 2 missed in the last three frames: CV must extrapolate over the gap.
  for (int h = 17; h < 20; ++h) w.input_mask[h * w.agents + 2] = 0;
  EXPECT_LT(maxError(ConstantVelocity().predict({&w}), w), 1e-4);
}

TEST(Baselines, LeastSquaresUsesPositionsNotVelocityReadings) {
  SceneWindow w = constantVelocityWindow();
  // Velocity readings biased by +2 m/s along the road (positions exact): CV
  // from the last state is off by 2 m/s x t, the line through the positions
  // is exact.
  for (int h = 0; h < w.history; ++h)
    for (int n = 0; n < w.agents; ++n) w.input(h, n, kVy) += 2.0f;
  EXPECT_NEAR(maxError(ConstantVelocity().predict({&w}), w), 2.0 * 5.0, 1e-3);
  EXPECT_LT(maxError(LeastSquaresCv().predict({&w}), w), 1e-3);
}

TEST(Baselines, CvKalmanTracksConstantVelocityAndGrowsItsCovariance) {
  const SceneWindow w = constantVelocityWindow();
  const Predictions p = CvKalman({0.01, 0.01}).predict({&w});
  ASSERT_TRUE(p.has_cov());
  EXPECT_LT(maxError(p, w), 0.05);
  double prev = 0;
  for (int k = 0; k < w.horizon; ++k) {
    const double var = p.covAt(0, k, 0, 0);
    EXPECT_GT(var, prev);
    prev = var;
  }
}

TEST(Baselines, CvKalmanFitPrefersSmallNoiseOnCleanData) {
  const SceneWindow w = constantVelocityWindow();
  const CvKfParams fitted = CvKalman::fit({&w, &w});
  EXPECT_LE(fitted.q_m2ps3, 0.03);
}

TEST(Factory, NamesAndErrors) {
  EXPECT_EQ(makePredictor("cv")->name(), "cv");
  EXPECT_EQ(makePredictor("cv-ls")->name(), "cv-ls");
  EXPECT_EQ(makePredictor("cv-kf")->name(), "cv-kf");
  try {
    makePredictor("no-such-model.pt");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cv, cv-ls, cv-kf"), std::string::npos);
  }
}

ModelConfig smallConfig(const std::string& model) {
  ModelConfig c;
  c.model = model;
  c.history = 20;
  c.horizon = 50;
  c.agents = 6;
  c.features = featureCount(6);
  c.feature_mean.assign(c.features, 0.0f);
  c.feature_std.assign(c.features, 10.0f);
  return c;
}

class CheckpointTest : public ::testing::TestWithParam<std::string> {};

TEST_P(CheckpointTest, RoundTripGivesIdenticalPredictions) {
  torch::manual_seed(5);
  const auto dir = std::filesystem::temp_directory_path() / ("iaknn-ckpt-" + GetParam());
  std::filesystem::create_directories(dir);
  // "iaknn+innovation": IaKNN whose LSTM_R also reads the innovations.
  const std::string model = GetParam() == "iaknn+innovation" ? "iaknn" : GetParam();
  Checkpoint c;
  c.config = smallConfig(model);
  if (model != GetParam()) c.config.noise_input = "innovation";
  c.model = makeLearnedModel(c.config);
  c.data_card = "{\"suite\": \"test\"}";
  const std::string path = (dir / "m.pt").string();
  saveCheckpoint(path, c);
  const SceneWindow w = constantVelocityWindow();
  auto loaded = makePredictor(path);
  EXPECT_EQ(loaded->name(), model);
  EXPECT_EQ(loadCheckpoint(path).config.noise_input, c.config.noise_input);
  if (model == "iaknn") {
    // Fewer filter steps name the model apart; all of them is the model itself.
    Checkpoint k = c;
    k.config.filter_steps = 5;
    saveCheckpoint((dir / "k5.pt").string(), k);
    EXPECT_EQ(makePredictor((dir / "k5.pt").string())->name(), "iaknn-k5");
    k.config.filter_steps = k.config.history;
    saveCheckpoint((dir / "k20.pt").string(), k);
    EXPECT_EQ(makePredictor((dir / "k20.pt").string())->name(), "iaknn");
  }
  if (model == "cs-lstm") {  // K means nothing to the other models
    Checkpoint k = c;
    k.config.filter_steps = 5;
    saveCheckpoint((dir / "k5.pt").string(), k);
    EXPECT_EQ(makePredictor((dir / "k5.pt").string())->name(), "cs-lstm");
  }
  c.model->eval();
  torch::NoGradGuard g;
  const ModelOutput direct = c.model->predict(toTensors({&w}, c.config));
  const Predictions p = loaded->predict({&w});
  ASSERT_EQ(p.mean.size(), static_cast<std::size_t>(direct.mean.numel()));
  const torch::Tensor m = direct.mean.contiguous();
  // Same weights; the loaded LSTM may pack its weights differently, so allow
  // float rounding.
  for (std::size_t i = 0; i < p.mean.size(); ++i)
    ASSERT_NEAR(p.mean[i], m.data_ptr<float>()[i], 1e-4);
  EXPECT_EQ(loadCheckpoint(path).data_card, c.data_card);
  std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(AllLearnedModels, CheckpointTest,
                         ::testing::Values("iaknn", "iaknn-nofl", "v-lstm", "s-lstm", "cs-lstm",
                                           "iaknn+innovation"),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& ch : n)
                             ch = std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
                           return n;
                         });

TEST(Checkpoint, CorruptOrForeignFilesGiveClearErrors) {
  const auto dir = std::filesystem::temp_directory_path() / "iaknn-ckpt-bad";
  std::filesystem::create_directories(dir);
  const std::string junk = (dir / "junk.pt").string();
  std::ofstream(junk) << "this is not a checkpoint";
  for (const std::string& path : {junk, (dir / "missing.pt").string()}) {
    try {
      loadCheckpoint(path);
      FAIL() << "expected InputError for " << path;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  // Truncated real checkpoint.
  Checkpoint c;
  c.config = smallConfig("v-lstm");
  c.model = makeLearnedModel(c.config);
  const std::string good = (dir / "good.pt").string();
  saveCheckpoint(good, c);
  const auto size = std::filesystem::file_size(good);
  std::filesystem::resize_file(good, size / 2);
  EXPECT_THROW(loadCheckpoint(good), InputError);
  std::filesystem::remove_all(dir);
}

TEST(Checkpoint, MismatchedCheckpointsGiveClearErrors) {
  const auto dir = std::filesystem::temp_directory_path() / "iaknn-ckpt-mismatch";
  std::filesystem::create_directories(dir);
  auto expectError = [](const std::function<void()>& f, const std::string& needle) {
    try {
      f();
      FAIL() << "expected InputError containing '" << needle << "'";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  // Another feature layout.
  Checkpoint c;
  c.config = smallConfig("iaknn");
  c.config.feature_layout_version = kFeatureLayoutVersion + 1;
  c.model = makeLearnedModel(c.config);
  const std::string layout = (dir / "layout.pt").string();
  saveCheckpoint(layout, c);
  expectError([&] { loadCheckpoint(layout); }, "feature layout");
  // Weights that do not fit the configuration stored beside them.
  ModelConfig small = smallConfig("iaknn");
  small.encoder_hidden = small.decoder_hidden = 16;
  c.config = smallConfig("iaknn");
  c.model = makeLearnedModel(small);
  const std::string weights = (dir / "weights.pt").string();
  saveCheckpoint(weights, c);
  expectError([&] { loadCheckpoint(weights); }, weights);
  // Windows of another shape than the model's.
  c.model = makeLearnedModel(c.config);
  const std::string good = (dir / "good.pt").string();
  saveCheckpoint(good, c);
  const SceneWindow w = constantVelocityWindow(20, 30, 6);
  auto p = makePredictor(good);
  expectError([&] { p->predict({&w}); }, "does not match");
  std::filesystem::remove_all(dir);
}

// Integrity: torch archives do not check their CRCs, so without the
// checksum a flipped byte in a weight loads silently (and some corrupt
// archives crash libtorch's reader: the checksum is checked before it runs).
class CheckpointIntegrity : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("iaknn-ckpt-integrity-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    torch::manual_seed(3);
    c_.config = smallConfig("v-lstm");
    c_.model = makeLearnedModel(c_.config);
    c_.data_card = "{\"suite\": \"integrity\"}";
    path_ = (dir_ / "m.pt").string();
    saveCheckpoint(path_, c_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string bytes() const {
    std::ifstream in(path_, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  void writeBytes(const std::string& b) const { std::ofstream(path_, std::ios::binary) << b; }
  std::string errorOf(const std::function<void()>& f) const {
    try {
      f();
    } catch (const InputError& e) {
      return e.what();
    }
    return "(no error)";
  }
  std::filesystem::path dir_;
  Checkpoint c_;
  std::string path_;
};

TEST_F(CheckpointIntegrity, SavedCheckpointVerifies) {
  const Checkpoint back = loadCheckpoint(path_);
  EXPECT_EQ(back.checksum.rfind("sha256:", 0), 0u);
  EXPECT_EQ(back.checksum.size(), 7u + 64u);
  EXPECT_EQ(verifyCheckpoint(path_, false), back.checksum);
}

TEST_F(CheckpointIntegrity, OneFlippedByteInAWeightIsRefused) {
  // Locate a parameter's raw bytes in the archive (stored uncompressed) and
  // flip one byte in the middle of them.
  const torch::Tensor w = c_.model->named_parameters().begin()->value().detach().contiguous();
  const std::string raw(static_cast<const char*>(w.data_ptr()), w.numel() * w.element_size());
  std::string b = bytes();
  const auto at = b.find(raw);
  ASSERT_NE(at, std::string::npos) << "parameter bytes not found in the archive";
  b[at + raw.size() / 2] ^= 0x01;
  writeBytes(b);
  const std::string msg = errorOf([&] { loadCheckpoint(path_); });
  EXPECT_NE(msg.find(path_), std::string::npos) << msg;
  EXPECT_NE(msg.find("checksum mismatch"), std::string::npos) << msg;
  EXPECT_THROW(makePredictor(path_), InputError);
}

TEST_F(CheckpointIntegrity, EditedMetadataIsRefused) {
  // Same length, so the archive stays a valid zip: only the checksum can tell.
  std::string b = bytes();
  const auto at = b.find("integrity");
  ASSERT_NE(at, std::string::npos);
  b.replace(at, 9, "INTEGRITY");
  writeBytes(b);
  EXPECT_NE(errorOf([&] { loadCheckpoint(path_); }).find("checksum mismatch"), std::string::npos);
}

TEST_F(CheckpointIntegrity, FuzzFindingCorruptTorchScriptNeverReachesTorch) {
  // fuzz_checkpoint found archives whose mangled TorchScript source makes
  // libtorch 1.13 segfault in ScriptTypeParser. Any change to the code
  // record is now refused by the checksum first.
  std::string b = bytes();
  const auto at = b.find("def ");
  const auto code = at == std::string::npos ? b.find("__torch__") : at;
  ASSERT_NE(code, std::string::npos);
  b[code] = '\x01';
  writeBytes(b);
  EXPECT_NE(errorOf([&] { loadCheckpoint(path_); }).find("checksum mismatch"), std::string::npos);
}

TEST_F(CheckpointIntegrity, TruncatedIsRefusedNamingTheFile) {
  const std::string b = bytes();
  for (double keep : {0.99, 0.5, 0.05}) {
    writeBytes(b.substr(0, static_cast<std::size_t>(b.size() * keep)));
    EXPECT_NE(errorOf([&] { loadCheckpoint(path_); }).find(path_), std::string::npos) << keep;
  }
}

TEST_F(CheckpointIntegrity, CheckpointWithoutChecksumIsRefusedUntilUpgraded) {
  // A checkpoint as builds before checksums wrote it.
  torch::serialize::OutputArchive archive;
  c_.model->save(archive);
  archive.write("iaknn.config", c10::IValue(toJson(c_.config)));
  archive.write("iaknn.data_card", c10::IValue(c_.data_card));
  archive.write("iaknn.train_info", c10::IValue(std::string()));
  archive.save_to(path_);
  const std::string msg = errorOf([&] { loadCheckpoint(path_); });
  EXPECT_NE(msg.find("carries no checksum"), std::string::npos) << msg;
  EXPECT_NE(msg.find("iaknn verify --upgrade " + path_), std::string::npos) << msg;
  bool upgraded = false;
  const std::string sum = verifyCheckpoint(path_, true, &upgraded);
  EXPECT_TRUE(upgraded);
  const Checkpoint back = loadCheckpoint(path_);
  EXPECT_EQ(back.checksum, sum);
  EXPECT_EQ(back.checksum, loadCheckpoint(path_).checksum);
  // The upgraded file holds the same weights.
  const auto a = c_.model->named_parameters(), z = back.model->named_parameters();
  ASSERT_EQ(a.size(), z.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    EXPECT_TRUE(torch::equal(a[i].value(), z[i].value())) << a[i].key();
  upgraded = true;
  verifyCheckpoint(path_, true, &upgraded);  // already has one: left alone
  EXPECT_FALSE(upgraded);
}

TEST(CvKfFile, ChecksumIsWrittenVerifiedAndSurvivesReindenting) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("iaknn-cvkf-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "kf.json").string();
  saveCvKf(path, {0.7, 0.01, 0.02}, "{}");
  EXPECT_EQ(loadCvKf(path).q_m2ps3, 0.7);
  std::ifstream in(path);
  nlohmann::json j;
  in >> j;
  in.close();
  std::ofstream(path) << j.dump(8);  // another indent: same fields, still verifies
  EXPECT_EQ(loadCvKf(path).r_m2, 0.01);
  j["q_m2ps3"] = 0.8;  // an edit
  std::ofstream(path) << j.dump(2);
  try {
    loadCvKf(path);
    ADD_FAILURE() << "an edited CV-KF file loaded";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("checksum mismatch"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  j.erase("sha256");  // as written before checksums: refused until upgraded
  std::ofstream(path) << j.dump(2);
  EXPECT_THROW(loadCvKf(path), InputError);
  bool upgraded = false;
  verifyCheckpoint(path, true, &upgraded);
  EXPECT_TRUE(upgraded);
  EXPECT_EQ(loadCvKf(path).q_m2ps3, 0.8);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace iaknn::predictor

namespace iaknn::predictor {
namespace {

// Seeded traffic-like windows: six vehicles in three lanes with their own
// speeds, accelerations and sensor-like jitter; the last agent of every
// fourth window is padding and two frames of agent 2 are dropped.
std::vector<SceneWindow> jitteredWindows(int count) {
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.3);
  std::uniform_real_distribution<double> speed(8.0, 30.0), accel(-1.5, 1.5);
  std::vector<SceneWindow> out;
  for (int b = 0; b < count; ++b) {
    SceneWindow w = test::blankWindow(20, 50, 6);
    for (int n = 0; n < 6; ++n) {
      w.agent_ids[n] = n + 1;
      const bool padding = n == 5 && b % 4 == 0;
      const double v = speed(rng), a = accel(rng), x0 = 3.7 * ((n % 3) - 1),
                   y0 = 12.0 * (n / 3) * (n % 2 ? 1 : -1);
      for (int h = 0; h < 20; ++h) {
        if (padding || (n == 2 && (h == 7 || h == 8))) {
          w.input_mask[h * 6 + n] = 0;
          continue;
        }
        const double t = (h - 19) * 0.1;
        w.input(h, n, kPx) = static_cast<float>(x0 + noise(rng) * 0.3);
        w.input(h, n, kPy) = static_cast<float>(y0 + v * t + 0.5 * a * t * t + noise(rng));
        w.input(h, n, kVx) = static_cast<float>(noise(rng) * 0.2);
        w.input(h, n, kVy) = static_cast<float>(v + a * t + noise(rng));
        w.input(h, n, kAx) = static_cast<float>(noise(rng) * 0.1);
        w.input(h, n, kAy) = static_cast<float>(a + noise(rng));
        w.input(h, n, kWidth) = 1.8f;
        w.input(h, n, kLength) = 4.6f;
        for (int j = 0; j < 5; ++j)
          w.input(h, n, kFirstDistance + j) = static_cast<float>(10.0 + 5 * j + noise(rng));
      }
      if (padding) w.agent_mask[n] = 0;
    }
    out.push_back(std::move(w));
  }
  return out;
}

// The inference path (constant-input decoder, and for IaKNN the fused
// filter step) against the training path (nn::LSTM over L copies of the
// input, the filter's tensor algebra) on every shipped model: the same
// means to 1e-5 (relative), covariances to 1e-4. The covariance comes out of
// LSTM_Q and LSTM_R, fed with the innovation squashed at a 2 cm scale; for
// IaKNN trained against observed targets the paths differ there by 3.5e-5
// (the means by 2.6e-6).
constexpr double kCovRelTol = 1e-4;
class ShippedInference : public ::testing::TestWithParam<std::string> {};

TEST_P(ShippedInference, FastPathEqualsTheReferencePath) {
  const std::string path = std::string(kSourceDir) + "/models/" + GetParam() + ".pt";
  Checkpoint c = loadCheckpoint(path);
  c.model->eval();
  const auto windows = jitteredWindows(48);
  std::vector<const SceneWindow*> batch;
  for (const auto& w : windows) batch.push_back(&w);
  const BatchTensors t = toTensors(batch, c.config);
  ModelOutput fast, ref;
  {
    torch::NoGradGuard no_grad;
    fast = c.model->predict(t);
  }
  ASSERT_TRUE(torch::GradMode::is_enabled());
  ref = c.model->predict(t);
  // 1e-5 relative to the value (and absolute below 1): positions reach
  // 150 m, where one float32 step is already 1.5e-5 m.
  auto worst = [](const torch::Tensor& a, const torch::Tensor& b) {
    return ((a.detach() - b.detach()).abs() / b.detach().abs().clamp_min(1.0)).max().item<double>();
  };
  const double dmean = worst(fast.mean, ref.mean);
  EXPECT_LT(dmean, 1e-5) << "max relative |Δmean| " << dmean;
  std::printf("%s fast vs reference: max |Δmean| %.3g m (relative %.3g)", GetParam().c_str(),
              (fast.mean - ref.mean.detach()).abs().max().item<double>(), dmean);
  ASSERT_EQ(fast.cov.defined(), ref.cov.defined());
  if (fast.cov.defined()) {
    const double dcov = worst(fast.cov, ref.cov);
    EXPECT_LT(dcov, kCovRelTol) << "max relative |Δcov| " << dcov;
    std::printf(", max |Δcov| %.3g m² (relative %.3g)",
                (fast.cov - ref.cov.detach()).abs().max().item<double>(), dcov);
  }
  std::printf("\n");
  // Not trivially equal: the two paths do run different code.
  EXPECT_GT(ref.mean.abs().max().item<double>(), 1.0);
}

// A fixed thread count repeats its bits, and one and two threads agree to
// 1e-5 (covariances 1e-4) but not bit for bit (OpenBLAS blocks the
// products differently): why the online loop keeps one thread count for a whole run instead of
// switching to two whenever the SUMO thread waits, which would make a run's
// bits depend on timing.
// predict runs the filter for its last step alone (FilterLayer's
// last_only): the same bits as the last step of the full run.
TEST(IaknnPredict, LastStepOnlyEqualsTheFullRunsLastStep) {
  Checkpoint c = loadCheckpoint(std::string(kSourceDir) + "/models/iaknn.pt");
  c.model->eval();
  auto* m = dynamic_cast<IaknnModel*>(c.model.get());
  ASSERT_NE(m, nullptr);
  const auto windows = jitteredWindows(16);
  std::vector<const SceneWindow*> batch;
  for (const auto& w : windows) batch.push_back(&w);
  const BatchTensors t = toTensors(batch, c.config);
  torch::NoGradGuard no_grad;
  const IaknnModel::Run full = m->run(t);
  const ModelOutput o = m->predict(t);
  const int64_t H = full.filt_p.size(1);
  ASSERT_GT(H, 1);
  EXPECT_TRUE(torch::equal(o.mean, full.filt_p.select(1, H - 1)));
  EXPECT_TRUE(torch::equal(o.cov.select(-1, 0), full.filt_var.select(1, H - 1).select(-1, 0)));
  EXPECT_TRUE(torch::equal(o.cov.select(-1, 2), full.filt_var.select(1, H - 1).select(-1, 1)));
  EXPECT_EQ(m->run(t, /*last_only=*/true).filt_p.size(1), 1);
}

TEST_P(ShippedInference, TwoThreadsRepeatTheirBitsAndEqualOneThreadTo1e5) {
  const std::string path = std::string(kSourceDir) + "/models/" + GetParam() + ".pt";
  Checkpoint c = loadCheckpoint(path);
  c.model->eval();
  const auto windows = jitteredWindows(96);
  std::vector<const SceneWindow*> batch;
  for (const auto& w : windows) batch.push_back(&w);
  const BatchTensors t = toTensors(batch, c.config);
  torch::NoGradGuard no_grad;
  const int before = threads();
  setThreads(1);
  const ModelOutput one = c.model->predict(t);
  setThreads(2);
  ASSERT_EQ(threads(), 2);
  const ModelOutput two = c.model->predict(t);
  const ModelOutput two_again = c.model->predict(t);
  setThreads(before);
  EXPECT_TRUE(torch::equal(two.mean, two_again.mean));
  auto worst = [](const torch::Tensor& a, const torch::Tensor& b) {
    return ((a - b).abs() / b.abs().clamp_min(1.0)).max().item<double>();
  };
  std::printf("%s 1 vs 2 threads: max relative |Δmean| %.3g", GetParam().c_str(),
              worst(one.mean, two.mean));
  if (one.cov.defined()) std::printf(", |Δcov| %.3g", worst(one.cov, two.cov));
  std::printf("\n");
  EXPECT_LT(worst(one.mean, two.mean), 1e-5);
  if (one.cov.defined()) {
    EXPECT_LT(worst(one.cov, two.cov), kCovRelTol);  // measured 4.5e-5: see above
  }
}

// A batch larger than a slice (256 windows) predicts as its slices would on
// their own, to the bit: the working memory and the speed per window are
// those of a 256-window batch, and evaluate's --batch beyond 256 changes
// nothing. A whole-batch pass of 600 windows differs in the last bits (the
// BLAS blocks by shape), so this fails without the slicing.
TEST_P(ShippedInference, LargeBatchesPredictAsTheirSlices) {
  auto model = makePredictor(std::string(kSourceDir) + "/models/" + GetParam() + ".pt");
  const auto windows = jitteredWindows(600);
  std::vector<const SceneWindow*> all;
  for (const auto& w : windows) all.push_back(&w);
  const Predictions whole = model->predict(all);
  ASSERT_EQ(whole.batch, 600);
  std::vector<float> mean, cov;
  for (std::size_t i = 0; i < all.size(); i += 256) {
    const std::vector<const SceneWindow*> slice(all.begin() + i,
                                                all.begin() + std::min(all.size(), i + 256));
    const Predictions p = model->predict(slice);
    mean.insert(mean.end(), p.mean.begin(), p.mean.end());
    cov.insert(cov.end(), p.cov.begin(), p.cov.end());
  }
  EXPECT_EQ(whole.mean, mean);
  EXPECT_EQ(whole.cov, cov);
}

INSTANTIATE_TEST_SUITE_P(AllShippedModels, ShippedInference,
                         ::testing::Values("iaknn", "iaknn-nofl", "cs-lstm", "s-lstm", "v-lstm"),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (auto& ch : n) ch = ch == '-' ? '_' : ch;
                           return n;
                         });

}  // namespace
}  // namespace iaknn::predictor
