// Google Benchmark for the predictor: structured vs dense Kalman step at
// N = 6, L = 50, IaKNN inference at batch 1 and 256, training throughput.
// Peak memory (max RSS) is printed at exit.
//   build/bench/model_bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>
#include <malloc.h>
#include <sys/resource.h>
#include <torch/torch.h>

#include <cstdio>

#include "predictor/layers.h"
#include "predictor/models.h"

using namespace iaknn;
using namespace iaknn::predictor;

namespace {

constexpr int64_t kN = 6, kL = 50;

FilterState randomState(int64_t B, torch::Dtype dt) {
  const auto o = torch::TensorOptions().dtype(dt);
  return {torch::randn({B, kN, kL, 2}, o), torch::randn({B, kN, kL, 2}, o), torch::ones({B, kN, kL, 2}, o),
          torch::zeros({B, kN, kL, 2}, o), torch::ones({B, kN, kL, 2}, o)};
}

void BM_StructuredKalmanStep(benchmark::State& st) {
  torch::set_num_threads(1);
  const int64_t B = st.range(0);
  const auto o = torch::TensorOptions().dtype(torch::kDouble);
  FilterState s = randomState(B, torch::kDouble);
  const torch::Tensor q = torch::full({B, kN, kL, 2}, 0.1, o), r = torch::full({B, kN, kL, 2}, 0.5, o);
  const torch::Tensor z = torch::zeros({B, kN, kL, 2}, o), u = torch::zeros({B, kN, 1, 2}, o);
  const torch::Tensor tp = torch::randn({B, kN, kL, 2}, o), tv = torch::randn({B, kN, kL, 2}, o);
  for (auto _ : st) {
    FilterState n = kalmanUpdate(kalmanPredict(s, u, q, z, q, 0.1), tp, tv, r, z, r);
    benchmark::DoNotOptimize(n.p.data_ptr());
  }
  st.counters["scenes/s"] = benchmark::Counter(static_cast<double>(B) * st.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_StructuredKalmanStep)->Arg(1)->Arg(256)->Unit(benchmark::kMicrosecond);

void BM_DenseKalmanStep(benchmark::State& st) {
  torch::set_num_threads(1);
  const int64_t n = 4 * kN * kL;
  const auto o = torch::TensorOptions().dtype(torch::kDouble);
  const torch::Tensor s = torch::randn({n}, o), P = torch::eye(n, o), Q = 0.1 * torch::eye(n, o),
                      R = 0.5 * torch::eye(n, o), t = torch::randn({n}, o), u = torch::zeros({kN, kL, 2}, o);
  for (auto _ : st) {
    auto [s2, P2] = denseKalmanStep(s, P, u, Q, R, t, 0.1);
    benchmark::DoNotOptimize(P2.data_ptr());
  }
  st.counters["scenes/s"] = benchmark::Counter(static_cast<double>(st.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_DenseKalmanStep)->Unit(benchmark::kMillisecond)->Iterations(3);

// "iaknn-trajectory": IaKNN with the paper's LSTM_R input (T only), to
// price the shipped innovation input.
ModelConfig benchConfig(const std::string& name) {
  const bool paper_r = name == "iaknn-trajectory";
  const std::string model = paper_r ? "iaknn" : name;
  ModelConfig c;
  c.model = model;
  c.features = featureCount(6);
  c.feature_mean.assign(c.features, 0.0f);
  c.feature_std.assign(c.features, 1.0f);
  if (model.rfind("iaknn", 0) == 0) {  // as shipped (scripts/train-models.sh)
    c.state_correction = "learned";
    c.dropout = 0.2;
    c.last_step_weight = 1.0;
    if (model == "iaknn") {
      c.nll_weight = 1.0;
      c.noise_input = paper_r ? "trajectory" : "innovation";
    }
  }
  return c;
}

BatchTensors randomBatch(const ModelConfig& c, int64_t B) {
  BatchTensors b;
  b.x_raw = torch::randn({B, c.history, c.agents, c.features});
  b.x_norm = b.x_raw.clone();
  b.in_mask = torch::ones({B, c.history, c.agents});
  b.hist_truth = torch::randn({B, c.history, c.agents, 2});
  b.targets = torch::randn({B, c.horizon, c.agents, 2});
  b.t_mask = torch::ones({B, c.horizon, c.agents});
  return b;
}

void BM_Inference(benchmark::State& st, const std::string& model) {
  torch::set_num_threads(static_cast<int>(st.range(1)));
  const ModelConfig c = benchConfig(model);
  auto m = makeLearnedModel(c);
  m->eval();
  const BatchTensors b = randomBatch(c, st.range(0));
  torch::NoGradGuard g;
  for (auto _ : st) benchmark::DoNotOptimize(m->predict(b).mean.data_ptr());
  st.counters["scenes/s"] =
      benchmark::Counter(static_cast<double>(st.range(0)) * st.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK_CAPTURE(BM_Inference, iaknn, std::string("iaknn"))
    ->Args({1, 1})->Args({64, 1})->Args({128, 1})->Args({256, 1})->Args({256, 2})->Args({512, 1})->Args({1024, 1})->Args({2400, 1})
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Inference, iaknn_trajectory, std::string("iaknn-trajectory"))
    ->Args({256, 1})->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Inference, cs_lstm, std::string("cs-lstm"))->Args({256, 2})->Unit(benchmark::kMillisecond);

// "iaknn-reference": IaKNN's filter step through autograd's tensor algebra
// (iaknn train --filter-backward reference), to price the fused backward.
void BM_TrainStep(benchmark::State& st, const std::string& model) {
  torch::set_num_threads(static_cast<int>(st.range(1)));
  const bool reference = model == "iaknn-reference";
  const ModelConfig c = benchConfig(reference ? "iaknn" : model);
  auto m = makeLearnedModel(c);
  for (const auto& mod : m->modules()) {
    if (auto* f = mod->as<FilterLayerImpl>()) f->options.fused_training(!reference);
  }
  m->train();
  torch::optim::Adam opt(m->parameters(), torch::optim::AdamOptions(1e-3).betas({0.9, 0.99}));
  const BatchTensors b = randomBatch(c, st.range(0));
  for (auto _ : st) {
    opt.zero_grad();
    torch::Tensor loss = m->loss(b, 5);
    loss.backward();
    torch::nn::utils::clip_grad_norm_(m->parameters(), 5.0);
    opt.step();
  }
  st.counters["windows/s"] =
      benchmark::Counter(static_cast<double>(st.range(0)) * st.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK_CAPTURE(BM_TrainStep, iaknn, std::string("iaknn"))
    ->Args({128, 1})
    ->Args({128, 2})
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TrainStep, iaknn_reference, std::string("iaknn-reference"))
    ->Args({128, 1})
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TrainStep, iaknn_nofl, std::string("iaknn-nofl"))->Args({128, 2})->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TrainStep, cs_lstm, std::string("cs-lstm"))
    ->Args({128, 1})
    ->Args({128, 2})
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TrainStep, v_lstm, std::string("v-lstm"))->Args({128, 2})->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TrainStep, s_lstm, std::string("s-lstm"))->Args({128, 2})->Unit(benchmark::kMillisecond);

// The constant-input LSTM decoder every model uses, forward and backward,
// at IaKNN's training shape (batch 128 x 20 filter steps, hidden 32, 50 steps).
void BM_DecoderTrain(benchmark::State& st) {
  torch::set_num_threads(1);
  const int64_t rows = st.range(0), hid = 32, L = 50;
  torch::nn::LSTM lstm(torch::nn::LSTMOptions(hid, hid).batch_first(true));
  const torch::Tensor x = torch::randn({rows, hid}, torch::requires_grad());
  for (auto _ : st) {
    lstm->zero_grad();
    x.mutable_grad().reset();
    torch::Tensor y = decodeRepeated(lstm, x, x, x, L);
    y.square().sum().backward();
    benchmark::DoNotOptimize(x.grad().data_ptr());
  }
}
BENCHMARK(BM_DecoderTrain)->Arg(2560)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);  // as the iaknn binary does
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  std::printf("peak memory (max RSS): %.1f MiB\n", ru.ru_maxrss / 1024.0);
  return 0;
}
