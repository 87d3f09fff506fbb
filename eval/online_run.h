#pragma once
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/vehicle_state.h"
#include "eval/metrics.h"
#include "eval/online_scorer.h"
#include "eval/renderer.h"
#include "predictor/predictor.h"
#include "sim/scenario.h"
#include "sim/simulation.h"

namespace iaknn::eval {

struct VideoOptions {
  std::filesystem::path path;  // empty = no video
  RenderOptions render;        // its view_start_m / view_end_m are set from fixed_view_m
  // The fixed view's x range along the road; unset: the study area.
  std::optional<std::pair<double, double>> fixed_view_m;
  std::int64_t follow_id = -1;  // stable vehicle id; -1 = automatic focus
  double from_s = -1.0;         // < 0: end of warm-up
  double to_s = -1.0;           // < 0: end of run
  double snapshot_s = -1.0;     // >= 0: also write one PNG at this time
  std::filesystem::path snapshot_path;
};

struct OnlineRunOptions {
  std::string sensor_profile = "ngsim-like";
  double noise_scale = 1.0;
  std::vector<std::pair<std::string, double>> sensor_overrides;  // sim::SensorSpec::overrides
  double cadence_s = 1.0;                                        // prediction cadence
  sim::SimulationOptions sim;
  std::filesystem::path predictions_path;   // predictions.h5; empty = not written
  bool record_host_only = false;            // predictions.h5 keeps each window's host only
  std::filesystem::path trajectories_path;  // NGSIM-format truth CSV; empty = not written
  VideoOptions video;
  bool progress = true;
  // Models predict on both threads of the loop: each model that can be
  // copied (Predictor::clone) predicts every batch in parts (two halves,
  // or parts of at most 256 windows for a batch over 512), the others
  // whole. The model thread runs these tasks, and the SUMO thread
  // takes some whenever it would otherwise wait (a full queue, or its
  // simulation over): the models get the second core only while SUMO does
  // not need it. A part gives the same bits on either thread, so the
  // outputs do not depend on who ran what. false: every model, whole, on
  // the model thread; outputs equal the split ones to ~1e-7 relative (a
  // window's prediction moves at that level with the size of its batch).
  bool parallel_models = true;
  // Called with every step's ground truth before it is scored (tests).
  std::function<void(const WorldSnapshot&)> on_truth;
};

// Busy time per stage, seconds. The loop runs as two threads: SUMO and the
// NGSIM trajectory file on one; sensor, windows, scoring, models, the
// predictions file and video on the other. The first also predicts while it
// would wait (sumo_thread_models_s; model_s sums both threads, so it can add
// up to more than the wall time). producer_wait_s is the first thread's
// time blocked on a full queue with nothing to help with.
struct StageTimes {
  double sumo_s = 0, sensor_windows_s = 0, trajectories_s = 0, producer_wait_s = 0;
  double sumo_thread_models_s = 0;
  double scoring_s = 0, recording_s = 0, video_s = 0, total_s = 0;
  double warmup_done_s = 0;  // wall time at which the last warm-up step was consumed
  std::vector<double> model_s;
};

struct OnlineRunResult {
  std::vector<std::string> models;
  // Per model: where it predicted (see OnlineRunOptions::parallel_models).
  enum class Lane { kModelThread, kEitherThread, kSplit };
  std::vector<Lane> lanes;
  // How run summaries name a lane ("" for the model thread).
  static const char* laneLabel(Lane l) {
    return l == Lane::kSplit          ? " (in parts, on both threads)"
           : l == Lane::kEitherThread ? " (whole, on either thread)"
                                      : "";
  }
  std::vector<MetricsAccumulator> metrics;
  OnlineScorer::Counts counts;
  StageTimes times;
  std::int64_t steps = 0;
  double simulated_s = 0.0;
  std::int64_t prediction_times = 0;
  std::size_t max_batch = 0;
  // Video: where it went and whether the MJPG fallback was used; a video
  // that could not be written leaves video_error set and the rest intact.
  std::string video_path, snapshot_path, video_error;
  std::pair<double, double> video_view_m{0.0, 0.0};  // the fixed view's x range drawn
  bool video_fallback = false;
  std::int64_t video_frames = 0;
};

// The online co-simulation loop (HARNESS.md "Online loop and scoring"):
// every step SUMO's truth goes through the sensor into the window builder;
// at the cadence every eligible host is predicted by each model in one
// batch; predictions wait in the scorer for their future frames. Prediction
// times are those after the warm-up whose whole horizon fits in the run, so
// only vehicles leaving cut a prediction short. No models: the harness alone
// (benchmarks).
OnlineRunResult runOnline(const sim::Scenario& scenario,
                          const std::vector<predictor::Predictor*>& models,
                          const std::vector<std::string>& model_specs,
                          const OnlineRunOptions& options);

}  // namespace iaknn::eval
