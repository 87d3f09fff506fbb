#pragma once
// The stages of the online loop, in the order of the data flow (README's
// architecture diagram): simulation, observation and windows, prediction,
// scoring, recording, video. eval/online_run.cpp wires them together on two
// threads with the queues of eval/online_queues.h between them. Internal to
// eval: include only from online_run.cpp and its tests.
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/scene_window.h"
#include "core/vehicle_state.h"
#include "eval/online_queues.h"
#include "eval/online_run.h"
#include "eval/online_scorer.h"
#include "predictor/predictor.h"
#include "sim/scenario.h"
#include "sim/sensor.h"
#include "sim/simulation.h"
#include "sim/trajectory_recorder.h"
#include "sim/window_builder.h"

namespace iaknn::eval {
class FrameBuilder;
class PredictionLogWriter;
class Renderer;
class VideoWriter;
}  // namespace iaknn::eval

namespace iaknn::eval::online {

using Clock = std::chrono::steady_clock;
inline double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// The run's clock in steps: when the warm-up ends, when hosts are predicted
// (after the warm-up, at the cadence, whole horizon inside the run), and the
// x range of what is recorded and drawn (the study area and the sensor's
// reach around it).
struct StepPlan {
  double dt = 0.1;
  int history = 20, horizon = 50;
  std::int64_t cadence_steps = 10, warmup_steps = 0, last_step = 0;
  double view_start_m = 0.0, view_end_m = 0.0;

  StepPlan(const sim::Scenario& scenario, double cadence_s);
  bool predicts(std::int64_t step) const {
    return step > warmup_steps && step % cadence_steps == 0 && step + horizon <= last_step;
  }
  // First step that predictions.h5 and the video's frame builder see: the
  // first prediction's history.
  bool logged(std::int64_t step) const { return step > warmup_steps - history; }
};

// One step on its way from the simulation thread to the model thread.
struct StepItem {
  WorldSnapshot truth, observed;
  std::vector<SceneWindow> windows;
  bool stop = false;
};

// Observation and windows (model thread): the scenario's sensor over the
// truth, and at prediction steps a window per eligible host.
class ObservationStage {
 public:
  ObservationStage(const sim::Scenario& scenario, const sim::SensorSpec& sensor,
                   const OnlineRunOptions& o, const StepPlan& plan);
  void run(StepItem& it);

 private:
  const sim::Scenario& scenario_;
  const OnlineRunOptions& o_;
  const StepPlan& plan_;
  sim::Sensor sensor_;
  sim::WindowBuilder builder_;
};

// Prediction: every model on a step's batch. Each model that can be copied
// predicts in parts (two halves, or parts of at most kPartWindows for a
// larger batch), on the model itself on the model thread and on its copy on
// the simulation thread, which takes parts while it would wait
// (OnlineRunOptions::parallel_models). A part gives the same bits on either
// thread.
class PredictionStage {
 public:
  PredictionStage(const std::vector<predictor::Predictor*>& models,
                  const std::vector<std::string>& names, bool parallel);
  const std::vector<OnlineRunResult::Lane>& lanes() const { return lanes_; }
  // Model thread: every model's predictions of `batch`, checked finite;
  // busy time added to model_s. `announce` wakes the simulation thread.
  std::vector<predictor::Predictions> predict(const std::vector<const SceneWindow*>& batch,
                                              double time_s, std::vector<double>& model_s,
                                              const std::function<void()>& announce);
  // Simulation thread: runs one shared task; false when there is none.
  bool help() { return parallel_ && shared_.help(); }
  template <class HelpOne>
  void helpUntilClosed(HelpOne&& help_one) {
    if (parallel_) shared_.helpUntilClosed(help_one);
  }
  void close() { shared_.close(); }

  // A corridor's batch of thousands of windows goes in parts of at most this
  // size: both threads stay busy to the end of the batch (with two halves,
  // one thread sat idle while the other finished), and a part's working
  // memory is that of a small batch. Up to twice the size, two halves.
  static constexpr std::size_t kPartWindows = 256;
  static std::vector<std::vector<const SceneWindow*>> parts(
      const std::vector<const SceneWindow*>& batch);

 private:
  void merge(std::size_t m, std::vector<std::vector<predictor::Predictions>>& part,
             predictor::Predictions& out) const;
  std::vector<predictor::Predictor*> models_;
  std::vector<std::string> names_;
  bool parallel_;
  std::vector<std::unique_ptr<predictor::Predictor>> copies_;
  std::vector<OnlineRunResult::Lane> lanes_;
  SharedTasks shared_;
};

// Recording: predictions.h5 (every frame from the first history on, every
// scored window) on the model thread, and the NGSIM trajectory file of the
// truth on the simulation thread. Either may be off (empty path).
class RecordingStage {
 public:
  RecordingStage(const sim::Scenario& scenario, const std::vector<std::string>& models,
                 const std::vector<std::string>& specs, const OnlineRunOptions& o,
                 const StepPlan& plan, const sim::Simulation& simulation);
  ~RecordingStage();
  void addWindow(const ScoredWindow& w);  // the scorer's on_complete
  void addFrame(const WorldSnapshot& truth, const WorldSnapshot& observed);
  void recordTruth(const WorldSnapshot& truth);  // simulation thread
  void close();                                  // writes both files
  double windows_s = 0.0;                        // busy time in addWindow

 private:
  const OnlineRunOptions& o_;
  const StepPlan& plan_;
  std::unique_ptr<PredictionLogWriter> log_;
  std::unique_ptr<sim::TrajectoryRecorder> recorder_;
};

// Video: the frame builder fed from the first logged step on (so that
// `iaknn render`, which starts there, picks the same focus and draws the
// same frames), the video file and the snapshot. A video that cannot be
// written is reported in the result; the run goes on.
class VideoStage {
 public:
  VideoStage(const sim::Scenario& scenario, const sim::SensorSpec& sensor,
             const std::vector<std::string>& models, const OnlineRunOptions& o,
             const StepPlan& plan, const sim::Simulation& simulation, OnlineRunResult& res);
  ~VideoStage();
  bool on() const { return frames_ != nullptr; }
  // The step's vehicles and observed points; true when this step feeds the
  // frame builder (then predictions of the step go to addPredictions).
  bool begin(const WorldSnapshot& truth, const WorldSnapshot& observed);
  void addPredictions(const std::vector<const ScoredWindow*>& windows);
  // Draws the step's frame into the video and the snapshot, if due.
  void draw(std::int64_t step, const OnlineScorer& scorer);
  void close();

 private:
  const OnlineRunOptions& o_;
  const StepPlan& plan_;
  OnlineRunResult& res_;
  std::unique_ptr<Renderer> renderer_;
  std::unique_ptr<VideoWriter> writer_;
  std::unique_ptr<FrameBuilder> frames_;
  std::int64_t from_ = 0, to_ = 0, stride_ = 1, snapshot_step_ = -1;
};

}  // namespace iaknn::eval::online
