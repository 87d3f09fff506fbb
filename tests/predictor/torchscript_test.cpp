// TorchScript predictors: the contract is enforced on load and per batch,
// and a module that honours it runs behind the Predictor interface.
#include <gtest/gtest.h>
#include <torch/script.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "predictor/baselines.h"
#include "predictor/predictor.h"
#include "tests/common/windows.h"

namespace iaknn::predictor {
namespace {

class TorchScriptTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("iaknn-ts-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Saves a module whose forward is the given TorchScript source.
  std::string save(const std::string& name, const std::string& forward_src,
                   const std::function<void(torch::jit::Module&)>& attrs = {}) {
    torch::jit::Module m("M");
    if (attrs) attrs(m);
    m.define(forward_src);
    const auto path = (dir_ / (name + ".ts")).string();
    m.save(path);
    return path;
  }

  // The InputError message of loading `path` (empty if it loaded).
  static std::string loadError(const std::string& path) {
    try {
      loadTorchScriptPredictor(path);
    } catch (const InputError& e) {
      return e.what();
    }
    return {};
  }

  std::filesystem::path dir_;
};

// Constant velocity from the last history frame, in TorchScript.
const char* kCvForward = R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> Dict[str, Tensor]:
    H = inputs.size(1)
    pos = inputs[:, H - 1, :, 0:2].unsqueeze(1)
    vel = inputs[:, H - 1, :, 2:4].unsqueeze(1)
    t = torch.arange(1.0, 51.0).view(1, 50, 1, 1) * 0.1
    return {"mean": pos + vel * t}
)";

SceneWindow movingWindow() {
  SceneWindow w = test::blankWindow(20, 50, 6);
  for (int n = 0; n < 6; ++n) {
    for (int h = 0; h < 20; ++h) {
      const double t = (h - 19) * 0.1;
      w.input(h, n, kPx) = static_cast<float>(3.7 * n + 0.1 * n * t);
      w.input(h, n, kPy) = static_cast<float>(10.0 * n + (20.0 + n) * t);
      w.input(h, n, kVx) = static_cast<float>(0.1 * n);
      w.input(h, n, kVy) = static_cast<float>(20.0 + n);
    }
  }
  return w;
}

TEST_F(TorchScriptTest, ConformingModuleRunsBehindThePredictorInterface) {
  const auto path = save("cv", kCvForward);
  auto p = makePredictor(path);  // the factory routes .ts here
  EXPECT_EQ(p->name(), "cv");    // no model_name attribute: the file stem
  const SceneWindow w = movingWindow();
  const Predictions got = p->predict({&w, &w, &w});
  const Predictions want = ConstantVelocity().predict({&w, &w, &w});
  ASSERT_EQ(got.batch, 3);
  ASSERT_EQ(got.mean.size(), want.mean.size());
  EXPECT_FALSE(got.has_cov());
  for (std::size_t i = 0; i < got.mean.size(); ++i)
    ASSERT_NEAR(got.mean[i], want.mean[i], 1e-4) << i;
}

TEST_F(TorchScriptTest, TupleOutputWithCovarianceAndDeclaredMetadata) {
  const auto path =
      save("tuple",
           R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> Tuple[Tensor, Tensor]:
    B = inputs.size(0)
    N = inputs.size(2)
    mean = torch.zeros([B, 50, N, 2])
    cov = torch.zeros([B, 50, N, 3])
    cov[:, :, :, 0] = 2.0
    cov[:, :, :, 1] = 0.5
    cov[:, :, :, 2] = 3.0
    return mean, cov
)",
           [](torch::jit::Module& m) {
             m.register_attribute("model_name", c10::StringType::get(), std::string("mine"));
             m.register_attribute("horizon_frames", c10::IntType::get(), int64_t{50});
             c10::List<std::string> names;
             for (const auto& f : featureNames(6)) names.push_back(f);
             m.register_attribute("feature_names", c10::ListType::ofStrings(), names);
           });
  auto p = loadTorchScriptPredictor(path);
  EXPECT_EQ(p->name(), "mine");
  const SceneWindow w = movingWindow();
  const Predictions got = p->predict({&w});
  ASSERT_TRUE(got.has_cov());
  EXPECT_FLOAT_EQ(got.covAt(0, 49, 5, 0), 2.0f);
  EXPECT_FLOAT_EQ(got.covAt(0, 0, 0, 1), 0.5f);
  EXPECT_FLOAT_EQ(got.covAt(0, 7, 3, 2), 3.0f);
}

TEST_F(TorchScriptTest, NotTorchScriptIsRefusedNamingTheFile) {
  const auto path = (dir_ / "notes.ts").string();
  std::ofstream(path) << "this is not a zip archive\n";
  const std::string e = loadError(path);
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("is not a TorchScript module"), std::string::npos) << e;
  EXPECT_NE(loadError((dir_ / "absent.ts").string()).find("does not exist"), std::string::npos);
}

TEST_F(TorchScriptTest, ContractBreachesAreCaughtOnTheDummyBatch) {
  struct Case {
    const char* name;
    const char* src;
    const char* expect;
  };
  const Case cases[] = {
      {"wrong-shape", R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> Dict[str, Tensor]:
    return {"mean": torch.zeros([inputs.size(0), 50, inputs.size(2), 3])}
)",
       "has shape [2,50,6,3], the contract wants [2,50,6,2]"},
      {"short-horizon", R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> Tensor:
    return torch.zeros([inputs.size(0), 30, inputs.size(2), 2])
)",
       "has shape [2,30,6,2]"},
      {"nan", R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> Dict[str, Tensor]:
    return {"mean": torch.zeros([inputs.size(0), 50, inputs.size(2), 2]) / 0.0}
)",
       "NaN or infinite"},
      {"no-mean", R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> Dict[str, Tensor]:
    d: Dict[str, Tensor] = {}
    return d
)",
       "no 'mean'"},
      {"unknown-key", R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> Dict[str, Tensor]:
    return {"mean": torch.zeros([inputs.size(0), 50, inputs.size(2), 2]), "var": inputs}
)",
       "output key 'var' is unknown (allowed: mean, cov)"},
      {"one-argument", R"(
def forward(self, inputs: Tensor) -> Tensor:
    return inputs
)",
       "forward(inputs [B,H,N,F] float32, input_mask [B,H,N] uint8) failed"},
      {"not-a-tensor", R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> int:
    return 3
)",
       "must return a dict"},
      {"bad-cov", R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> Dict[str, Tensor]:
    z = torch.zeros([inputs.size(0), 50, inputs.size(2), 2])
    return {"mean": z, "cov": -torch.ones([inputs.size(0), 50, inputs.size(2), 3])}
)",
       "'cov' is not a covariance"},
      {"integer-mean", R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> Tensor:
    return torch.zeros([inputs.size(0), 50, inputs.size(2), 2]).long()
)",
       "must be a floating-point tensor"},
  };
  for (const Case& c : cases) {
    const std::string e = loadError(save(c.name, c.src));
    EXPECT_NE(e.find(c.expect), std::string::npos) << c.name << ": " << e;
    EXPECT_NE(e.find(c.name), std::string::npos)
        << c.name << " (the message names the file): " << e;
  }
}

TEST_F(TorchScriptTest, DeclaredMetadataMustMatchTheHarness) {
  const std::string bad_names = loadError(save("names", kCvForward, [](torch::jit::Module& m) {
    c10::List<std::string> names({"x", "y"});
    m.register_attribute("feature_names", c10::ListType::ofStrings(), names);
  }));
  EXPECT_NE(bad_names.find("feature_names"), std::string::npos) << bad_names;
  EXPECT_NE(bad_names.find("px,py,vx,vy,ax,ay,w,l,d1"), std::string::npos) << bad_names;

  // A module built for a 3 s horizon passes its own dummy batch, then
  // refuses the run's 5 s windows with a message rather than a shape error.
  const auto path = save("three-seconds", R"(
def forward(self, inputs: Tensor, input_mask: Tensor) -> Tensor:
    return torch.zeros([inputs.size(0), 30, inputs.size(2), 2])
)",
                         [](torch::jit::Module& m) {
                           m.register_attribute("horizon_frames", c10::IntType::get(), int64_t{30});
                         });
  auto p = loadTorchScriptPredictor(path);
  const SceneWindow w = movingWindow();
  try {
    p->predict({&w});
    ADD_FAILURE() << "a 30-frame model ran on 50-frame windows";
  } catch (const InputError& e) {
    EXPECT_NE(
        std::string(e.what()).find("declares horizon_frames = 30, but the run's windows have 50"),
        std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace iaknn::predictor
