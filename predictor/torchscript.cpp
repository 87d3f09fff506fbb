// A user's TorchScript module behind the Predictor interface. The contract
// (docs/torchscript.md) is checked on a dummy batch when the module loads,
// and every batch's outputs are checked again at run time.
#include <torch/script.h>

#include <cmath>
#include <filesystem>
#include <sstream>

#include "core/error.h"
#include "predictor/predictor.h"

namespace iaknn::predictor {
namespace {

std::string firstLine(const std::string& s) {
  const auto nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

std::string shapeString(const torch::Tensor& t) {
  std::ostringstream o;
  o << "[";
  for (int64_t i = 0; i < t.dim(); ++i) o << (i ? "," : "") << t.size(i);
  o << "]";
  return o.str();
}

// An optional int attribute of the module, or -1.
int intAttr(const torch::jit::Module& m, const std::string& name, const std::string& path) {
  if (!m.hasattr(name)) return -1;
  const c10::IValue v = m.attr(name);
  if (!v.isInt() || v.toInt() < 1 || v.toInt() > 100000) {
    throw InputError("TorchScript model '" + path + "': attribute '" + name +
                     "' must be a positive int");
  }
  return static_cast<int>(v.toInt());
}

class TorchScriptPredictor : public Predictor {
 public:
  TorchScriptPredictor(const std::string& path, const WindowSpec& spec) : path_(path) {
    if (!std::filesystem::is_regular_file(path)) {
      throw InputError("--model: TorchScript file '" + path + "' does not exist");
    }
    try {
      module_ = torch::jit::load(path, torch::kCPU);
    } catch (const c10::Error& e) {
      throw InputError("--model: '" + path +
                       "' is not a TorchScript module (torch.jit.save output): " +
                       firstLine(e.what_without_backtrace()));
    } catch (const std::exception& e) {
      throw InputError(
          "--model: '" + path +
          "' is not a TorchScript module (torch.jit.save output): " + firstLine(e.what()));
    }
    module_.eval();
    if (!module_.find_method("forward")) {
      throw InputError("TorchScript model '" + path + "' has no forward method");
    }
    name_ = std::filesystem::path(path).stem().string();
    if (module_.hasattr("model_name")) {
      const c10::IValue v = module_.attr("model_name");
      if (!v.isString() || v.toStringRef().empty()) {
        throw InputError("TorchScript model '" + path +
                         "': attribute 'model_name' must be a non-empty str");
      }
      name_ = v.toStringRef();
    }
    history_ = intAttr(module_, "history_frames", path);
    horizon_ = intAttr(module_, "horizon_frames", path);
    agents_ = intAttr(module_, "agents", path);
    const int N = agents_ > 0 ? agents_ : spec.agents;
    if (module_.hasattr("feature_names")) {
      const c10::IValue v = module_.attr("feature_names");
      std::vector<std::string> got;
      if (v.isList()) {
        for (const auto& e : v.toListRef()) got.push_back(e.isString() ? e.toStringRef() : "?");
      }
      if (got != featureNames(N)) {
        std::string want;
        for (const auto& f : featureNames(N)) want += (want.empty() ? "" : ",") + f;
        throw InputError("TorchScript model '" + path +
                         "': attribute 'feature_names' must be the harness's " + std::to_string(N) +
                         "-agent layout [" + want + "] (List[str], in that order)");
      }
    }
    checkContract(spec);
  }

  std::string name() const override { return name_; }

  Predictions predict(const std::vector<const SceneWindow*>& batch) override {
    Predictions p;
    p.batch = static_cast<int>(batch.size());
    if (batch.empty()) return p;
    const SceneWindow& w0 = *batch[0];
    p.horizon = w0.horizon;
    p.agents = w0.agents;
    const int64_t B = p.batch, H = w0.history, N = w0.agents, F = w0.features;
    checkShape(H, w0.horizon, N);
    torch::Tensor x = torch::empty({B, H, N, F}, torch::kFloat32);
    torch::Tensor m = torch::empty({B, H, N}, torch::kUInt8);
    float* xp = x.data_ptr<float>();
    std::uint8_t* mp = m.data_ptr<std::uint8_t>();
    for (int64_t b = 0; b < B; ++b) {
      const SceneWindow& w = *batch[b];
      if (w.history != H || w.horizon != w0.horizon || w.agents != N || w.features != F) {
        throw InputError("TorchScript model '" + name_ +
                         "': the windows of one batch must share a shape");
      }
      std::copy(w.inputs.begin(), w.inputs.end(), xp + b * H * N * F);
      std::copy(w.input_mask.begin(), w.input_mask.end(), mp + b * H * N);
    }
    const auto [mean, cov] = run(x, m, w0.horizon);
    p.mean.assign(mean.data_ptr<float>(), mean.data_ptr<float>() + mean.numel());
    if (cov.defined()) p.cov.assign(cov.data_ptr<float>(), cov.data_ptr<float>() + cov.numel());
    return p;
  }

 private:
  void checkShape(int64_t H, int64_t L, int64_t N) const {
    auto check = [&](int declared, int64_t got, const char* what) {
      if (declared > 0 && declared != got) {
        throw InputError("TorchScript model '" + path_ + "' declares " + what + " = " +
                         std::to_string(declared) + ", but the run's windows have " +
                         std::to_string(got));
      }
    };
    check(history_, H, "history_frames");
    check(horizon_, L, "horizon_frames");
    check(agents_, N, "agents");
  }

  // Forward, then the output half of the contract. Returns contiguous
  // float32 mean [B,L,N,2] and cov [B,L,N,3] (undefined when absent).
  std::pair<torch::Tensor, torch::Tensor> run(const torch::Tensor& x, const torch::Tensor& m,
                                              int64_t L) {
    const std::string who = "TorchScript model '" + path_ + "'";
    c10::IValue out;
    try {
      torch::NoGradGuard no_grad;
      out = module_.forward({x, m});
    } catch (const c10::Error& e) {
      throw InputError(who +
                       ": forward(inputs [B,H,N,F] float32, input_mask [B,H,N] uint8) failed: " +
                       firstLine(e.what_without_backtrace()));
    }
    torch::Tensor mean, cov;
    auto tensorOf = [&](const c10::IValue& v, const char* what) {
      if (!v.isTensor()) throw InputError(who + ": output '" + what + "' is not a tensor");
      return v.toTensor();
    };
    if (out.isTensor()) {
      mean = out.toTensor();
    } else if (out.isTuple()) {
      const auto& e = out.toTupleRef().elements();
      if (e.empty() || e.size() > 2)
        throw InputError(who + ": forward must return (mean) or (mean, cov)");
      mean = tensorOf(e[0], "mean");
      if (e.size() == 2 && !e[1].isNone()) cov = tensorOf(e[1], "cov");
    } else if (out.isGenericDict()) {
      const auto d = out.toGenericDict();
      for (const auto& kv : d) {
        const std::string k = kv.key().isString() ? kv.key().toStringRef() : "?";
        if (k == "mean") {
          mean = tensorOf(kv.value(), "mean");
        } else if (k == "cov") {
          if (!kv.value().isNone()) cov = tensorOf(kv.value(), "cov");
        } else {
          throw InputError(who + ": output key '" + k + "' is unknown (allowed: mean, cov)");
        }
      }
      if (!mean.defined()) throw InputError(who + ": output dict has no 'mean'");
    } else {
      throw InputError(who +
                       ": forward must return a dict {'mean', 'cov'?}, a tuple or a tensor, not " +
                       out.tagKind());
    }
    const int64_t B = x.size(0), N = x.size(2);
    auto check = [&](torch::Tensor& t, int64_t last, const char* what) {
      if (!t.is_floating_point())
        throw InputError(who + ": '" + what + "' must be a floating-point tensor");
      if (t.dim() != 4 || t.size(0) != B || t.size(1) != L || t.size(2) != N || t.size(3) != last) {
        throw InputError(who + ": '" + what + "' has shape " + shapeString(t) +
                         ", the contract wants [" + std::to_string(B) + "," + std::to_string(L) +
                         "," + std::to_string(N) + "," + std::to_string(last) +
                         "] (B, horizon L, agents N, " + (last == 2 ? "x y" : "σxx σxy σyy") + ")");
      }
      t = t.to(torch::kFloat32).contiguous();
      if (!torch::isfinite(t).all().item<bool>()) {
        throw InputError(who + ": '" + what + "' holds NaN or infinite values");
      }
    };
    check(mean, 2, "mean");
    if (cov.defined()) {
      check(cov, 3, "cov");
      const torch::Tensor sxx = cov.select(-1, 0), sxy = cov.select(-1, 1), syy = cov.select(-1, 2);
      if (!((sxx >= 0) & (syy >= 0) & (sxy * sxy <= sxx * syy * 1.0001 + 1e-9))
               .all()
               .item<bool>()) {
        throw InputError(
            who +
            ": 'cov' is not a covariance everywhere (needs σxx ≥ 0, σyy ≥ 0, σxy² ≤ σxx σyy)");
      }
    }
    return {mean, cov};
  }

  // One dummy batch of two windows: six vehicles in three lanes at
  // highway speed, the last agent of the second window padding.
  void checkContract(const WindowSpec& spec) {
    const int64_t H = history_ > 0 ? history_ : spec.history_frames;
    const int64_t L = horizon_ > 0 ? horizon_ : spec.horizon_frames;
    const int64_t N = agents_ > 0 ? agents_ : spec.agents;
    const int64_t F = featureCount(static_cast<int>(N));
    torch::Tensor x = torch::zeros({2, H, N, F}, torch::kFloat32);
    torch::Tensor m = torch::ones({2, H, N}, torch::kUInt8);
    auto xa = x.accessor<float, 4>();
    for (int64_t b = 0; b < 2; ++b) {
      for (int64_t n = 0; n < N; ++n) {
        if (b == 1 && n == N - 1) {
          m[b].select(1, n).fill_(0);
          continue;
        }
        const double vy = 20.0 + n, x0 = 3.7 * ((n % 3) - 1), y0 = 15.0 * (n / 3) - 7.5 * (n % 2);
        for (int64_t h = 0; h < H; ++h) {
          const double t = (h - (H - 1)) * spec.dt_s;
          xa[b][h][n][kPx] = static_cast<float>(x0);
          xa[b][h][n][kPy] = static_cast<float>(y0 + vy * t);
          xa[b][h][n][kVy] = static_cast<float>(vy);
          xa[b][h][n][kWidth] = 1.8f;
          xa[b][h][n][kLength] = 4.6f;
        }
      }
    }
    run(x, m, L);
  }

  std::string path_, name_;
  torch::jit::Module module_;
  int history_ = -1, horizon_ = -1, agents_ = -1;
};

}  // namespace

bool isTorchScriptPath(const std::string& spec) {
  const std::string ext = std::filesystem::path(spec).extension().string();
  return ext == ".ts" || ext == ".torchscript";
}

std::unique_ptr<Predictor> loadTorchScriptPredictor(const std::string& path,
                                                    const WindowSpec& spec) {
  return std::make_unique<TorchScriptPredictor>(path, spec);
}

}  // namespace iaknn::predictor
