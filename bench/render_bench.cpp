// Google Benchmark for the off-screen renderer: frames/s at 1280x720 on one
// thread (cv::setNumThreads(1)) in the fixed and follow views, and the cost
// of VideoWriter::write (H.264 encode) per frame. The scene is the real
// US-101 geometry (one short libsumo start) with ~150 vehicles on the study
// area and a focus with 3 models x 50-point predictions with covariances.
//   build/bench/render_bench [--benchmark_filter=...]
// IAKNN_RENDER_BENCH_PNG=<dir> also writes fixed.png and follow.png there.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/core.hpp>
#include <random>

#include "eval/renderer.h"
#include "sim/scenario.h"
#include "sim/simulation.h"

using namespace iaknn;
using namespace iaknn::eval;

namespace {

sim::LaneGeometry geometryOf(const std::string& scenario) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("iaknn-render-bench-" + std::to_string(::getpid()));
  sim::Scenario s = sim::loadScenario(sim::resolveScenarioPath(scenario));
  s.warmup_s = 0;
  s.duration_s = 1;
  sim::SimulationOptions o;
  o.work_dir = dir;
  auto sim = sim::makeSimulation(o);
  sim->start(s);
  sim::LaneGeometry g = sim->laneGeometry();
  sim->close();
  std::filesystem::remove_all(dir);
  return g;
}

const sim::LaneGeometry& us101() {
  static const sim::LaneGeometry geo = geometryOf("us101-moderate");
  return geo;
}

double laneY(int ngsim_lane) { return -(ngsim_lane - 0.5) * 3.7; }

// Moderate traffic on the six study-area lanes: ~25 m spacing, NGSIM-like
// class mix; vehicle 0 (lane 3, x ~ 320 m) is the host.
RenderFrame scene(double t_s) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-4.0, 4.0), u(0.0, 1.0);
  RenderFrame f;
  f.time_s = t_s;
  f.scenario = "us101-moderate";
  f.sensor = "ngsim-like x1";
  f.models = {"iaknn", "kf-cv", "lstm"};
  f.rmse = {{"iaknn", 1.12}, {"kf-cv", 2.31}, {"lstm", std::nan("")}};
  const double speed = 19.4;
  std::int64_t id = 0;
  for (int lane = 1; lane <= 6; ++lane) {
    for (int k = 0; k < 25; ++k) {
      RenderVehicle v;
      v.id = id++;
      v.cx_m = std::fmod(k * 25.6 + lane * 7.0 + jitter(rng) + speed * t_s, 640.0);
      v.cy_m = laneY(lane) + 0.3 * jitter(rng) / 4;
      v.heading_rad = 0.01 * jitter(rng) / 4;
      const double r = u(rng);
      v.vclass = r < 0.04   ? VehicleClass::kTruck
                 : r < 0.05 ? VehicleClass::kMotorcycle
                            : VehicleClass::kCar;
      v.length_m = v.vclass == VehicleClass::kTruck        ? 13.5
                   : v.vclass == VehicleClass::kMotorcycle ? 2.2
                                                           : 4.7;
      v.width_m = v.vclass == VehicleClass::kTruck        ? 2.5
                  : v.vclass == VehicleClass::kMotorcycle ? 0.8
                                                          : 1.85;
      f.vehicles.push_back(v);
    }
  }
  RenderVehicle& host = f.vehicles[2 * 25 + 12];  // lane 3
  f.has_focus = true;
  RenderFocus& focus = f.focus;
  focus.host_id = host.id;
  for (const auto& v : f.vehicles) {
    if (v.id != host.id && std::abs(v.cx_m - host.cx_m) < 30 && std::abs(v.cy_m - host.cy_m) < 5) {
      focus.neighbour_ids.push_back(v.id);
      focus.neighbour_observed.push_back({v.cx_m + jitter(rng) / 8, v.cy_m + jitter(rng) / 16});
    }
  }
  for (int k = 20; k >= 1; --k) {
    focus.observed_history.push_back(
        {host.cx_m - speed * 0.1 * k + jitter(rng) / 8, host.cy_m + jitter(rng) / 16});
  }
  focus.predicted_at_s = t_s;
  for (int m = 0; m < 3; ++m) {
    RenderPrediction p;
    p.model = f.models[m];
    for (int k = 1; k <= 50; ++k) {
      const double dt = 0.1 * k;
      p.mean.push_back({host.cx_m + speed * dt * (1 + 0.02 * m), host.cy_m + 0.05 * m * dt * dt});
      const double var = 0.05 + 0.3 * dt * dt * (1 + m);
      p.cov.push_back({var, 0.1 * var, 0.2 * var});
    }
    focus.predictions.push_back(p);
  }
  for (int k = 1; k <= 30; ++k)
    focus.truth_future.push_back({host.cx_m + speed * 0.1 * k, host.cy_m});
  return f;
}

// A few seconds of frames, so that the follow camera moves and the encoder
// sees motion.
const std::vector<RenderFrame>& frames() {
  static const std::vector<RenderFrame> fs = [] {
    std::vector<RenderFrame> v;
    for (int i = 0; i < 30; ++i) v.push_back(scene(0.1 * i));
    return v;
  }();
  return fs;
}

void renderView(benchmark::State& st, RenderView view) {
  RenderOptions o;  // 1280x720
  o.view = view;
  Renderer r(us101(), o);
  std::size_t i = 0;
  for (auto _ : st) {
    auto px = r.render(frames()[i++ % frames().size()]);
    benchmark::DoNotOptimize(px.data());
  }
  st.counters["frames/s"] =
      benchmark::Counter(static_cast<double>(st.iterations()), benchmark::Counter::kIsRate);
}

void BM_RenderFixed(benchmark::State& st) { renderView(st, RenderView::kFixed); }
void BM_RenderFollow(benchmark::State& st) { renderView(st, RenderView::kFollow); }

void BM_VideoWrite(benchmark::State& st) {
  RenderOptions o;
  Renderer r(us101(), o);
  std::vector<std::vector<std::uint8_t>> px;
  for (const auto& f : frames()) px.push_back(r.render(f));
  const auto path = std::filesystem::temp_directory_path() /
                    ("iaknn-render-bench-" + std::to_string(::getpid()) + ".mp4");
  VideoWriter w(path, o.fps, o.width_px, o.height_px);
  st.SetLabel(w.fallbackUsed() ? "MJPG AVI (fallback)" : "H.264 avc1 MP4");
  std::size_t i = 0;
  for (auto _ : st) w.write(px[i++ % px.size()]);
  w.close();
  st.counters["frames/s"] =
      benchmark::Counter(static_cast<double>(st.iterations()), benchmark::Counter::kIsRate);
  st.counters["MB"] = static_cast<double>(std::filesystem::file_size(w.path())) / 1e6;
  std::filesystem::remove(w.path());
}

BENCHMARK(BM_RenderFixed)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderFollow)->Unit(benchmark::kMillisecond);
// The encoder may run its own threads: real time is the number that matters.
BENCHMARK(BM_VideoWrite)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);
  if (const char* dir = std::getenv("IAKNN_RENDER_BENCH_PNG")) {
    RenderOptions o;
    Renderer fixed(us101(), o);
    fixed.writePng(frames()[5], std::filesystem::path(dir) / "fixed.png");
    o.view = RenderView::kFollow;
    Renderer follow(us101(), o);
    follow.writePng(frames()[5], std::filesystem::path(dir) / "follow.png");
    RenderOptions i80;  // the I-80 study area, with its HOV lane
    i80.view_end_m = 500;
    Renderer hov(geometryOf("i80-moderate"), i80);
    hov.writePng(RenderFrame{}, std::filesystem::path(dir) / "fixed-i80.png");
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
