// The online loop: the stages of eval/online_stages.h on two threads, with
// the queues of eval/online_queues.h between them.
//
//   simulation thread        step queue         model thread
//   SUMO step ─► trajectories ──────────► observation + windows ─► scoring (truth)
//        ▲                                        │
//        └── helps with the prediction tasks ◄── prediction ─► scoring (predictions)
//            while it would wait                  │
//                                          recording (predictions.h5) ─► video
#include "eval/online_run.h"

#include <atomic>
#include <exception>
#include <stdexcept>
#include <thread>

#include "core/heap_trim.h"
#include "core/progress.h"
#include "eval/online_stages.h"
#include "predictor/runtime.h"
#include "sim/window_export.h"

namespace iaknn::eval {
namespace {

using online::Clock;
using online::since;
using online::StepItem;

// The model thread's stages, run for every step in step order.
struct ModelThread {
  const online::StepPlan& plan;
  online::ObservationStage& observation;
  online::PredictionStage& prediction;
  OnlineScorer& scorer;
  online::RecordingStage& recording;
  online::VideoStage& video;
  online::BoundedQueue<StepItem>& queue;
  bool parallel;
  Clock::time_point t_start;
  OnlineRunResult& res;
  HeapTrimmer heap;  // keeps the RSS flat over hours (core/heap_trim.h)

  void step(StepItem& it) {
    StageTimes& times = res.times;
    const WorldSnapshot& truth = it.truth;
    if (truth.step == plan.warmup_steps) times.warmup_done_s = since(t_start);
    // The sensor and the windows here rather than on the simulation thread:
    // SUMO's stepping is the one part that cannot be shared, and when it
    // sets the pace this thread has time to spare (when it does not, the
    // simulation thread helps with the models).
    auto t0 = Clock::now();
    observation.run(it);
    times.sensor_windows_s += since(t0);

    // Scoring the truth completes windows, which go to predictions.h5
    // (recording time, not scoring).
    t0 = Clock::now();
    const double logged_before = recording.windows_s;
    scorer.observe(truth);
    times.scoring_s += since(t0) - (recording.windows_s - logged_before);
    times.recording_s += recording.windows_s - logged_before;

    t0 = Clock::now();
    const bool feed = video.begin(truth, it.observed);
    if (feed) times.video_s += since(t0);

    if (!it.windows.empty()) predict(it, feed);

    t0 = Clock::now();
    recording.addFrame(truth, it.observed);
    times.recording_s += since(t0);

    t0 = Clock::now();
    video.draw(truth.step, scorer);
    if (video.on()) times.video_s += since(t0);
  }

  void predict(const StepItem& it, bool feed) {
    std::vector<const SceneWindow*> batch;
    for (const auto& w : it.windows) batch.push_back(&w);
    ++res.prediction_times;
    res.max_batch = std::max(res.max_batch, batch.size());
    const auto preds = prediction.predict(batch, it.truth.time_s, res.times.model_s, [&] {
      if (parallel) queue.poke();
    });
    for (std::size_t m = 0; m < preds.size(); ++m) {
      const auto t0 = Clock::now();
      scorer.submit(static_cast<int>(m), batch, preds[m]);
      res.times.scoring_s += since(t0);
    }
    if (feed) video.addPredictions(scorer.lastBatch());
    heap.maybeTrim();
  }
};

// The simulation thread: steps SUMO, records the NGSIM trajectories and
// queues each step for the model thread; while the queue is full, and once
// the simulation is over, it helps with the prediction tasks. It runs on a
// worker thread and the models on the calling thread: glibc gives other
// threads their own malloc arenas, which hand torch's large buffers back to
// the kernel after every forward pass (measured: inference 2x slower
// there), and OpenMP thread counts set by the caller apply to the caller
// only.
struct SimulationThread {
  const sim::Scenario& scenario;
  const OnlineRunOptions& o;
  const online::StepPlan& plan;
  sim::Simulation& simulation;
  online::RecordingStage& recording;
  online::PredictionStage& prediction;
  online::BoundedQueue<StepItem>& queue;
  OnlineRunResult& res;
  // OpenMP's intra-op thread count is per thread, and a model's output
  // depends on it in the last bits: this thread takes the caller's.
  int torch_threads;
  std::atomic<bool> failed{false};
  double helping_s = 0.0;  // time spent predicting (it is not waiting then)
  std::exception_ptr error;

  bool help() {
    const auto t = Clock::now();
    const bool ran = prediction.help();
    if (ran) helping_s += since(t);
    return ran;
  }

  void run() {
    const auto help_one = [this] { return help(); };
    try {
      predictor::setThreads(torch_threads);
      Progress progress("run " + scenario.name, static_cast<double>(plan.last_step), "steps");
      while (!failed) {
        auto t0 = Clock::now();
        if (!simulation.step()) break;
        StepItem it;
        it.truth = simulation.snapshot();
        res.times.sumo_s += since(t0);
        ++res.steps;
        const WorldSnapshot& truth = it.truth;
        if (o.on_truth) o.on_truth(truth);
        t0 = Clock::now();
        recording.recordTruth(truth);
        res.times.trajectories_s += since(t0);
        t0 = Clock::now();
        const double helped_before = helping_s;
        queue.push(std::move(it), help_one);
        res.times.producer_wait_s += since(t0) - (helping_s - helped_before);
        if (o.progress) progress.update(static_cast<double>(truth.step));
      }
      simulation.close();
      progress.finish();
    } catch (...) {
      error = std::current_exception();
    }
    StepItem end;
    end.stop = true;
    queue.push(std::move(end), help_one);
    // The queue's last steps are predicted after SUMO is done.
    prediction.helpUntilClosed(help_one);
  }
};

}  // namespace

OnlineRunResult runOnline(const sim::Scenario& scenario,
                          const std::vector<predictor::Predictor*>& models,
                          const std::vector<std::string>& specs, const OnlineRunOptions& o) {
  const auto t_start = Clock::now();
  OnlineRunResult res;
  for (auto* m : models) res.models.push_back(m->name());
  res.times.model_s.assign(models.size(), 0.0);

  const online::StepPlan plan(scenario, o.cadence_s);
  auto simulation = sim::makeSimulation(o.sim);
  simulation->start(scenario);
  const sim::SensorSpec sensor_spec{o.sensor_profile, o.noise_scale, o.sensor_overrides};
  online::ObservationStage observation(scenario, sensor_spec, o, plan);
  online::PredictionStage prediction(models, res.models, o.parallel_models);
  res.lanes = prediction.lanes();
  OnlineScorer scorer(res.models, plan.horizon, sim::windowSpecOf(scenario).agents, plan.dt);
  online::RecordingStage recording(scenario, res.models, specs, o, plan, *simulation);
  scorer.on_complete = [&recording](const ScoredWindow& w) { recording.addWindow(w); };
  online::VideoStage video(scenario, sensor_spec, res.models, o, plan, *simulation, res);

  // The prediction never feeds back into SUMO, so the simulation runs ahead
  // on its own thread; the model thread consumes the steps in order. Results
  // equal a serial loop.
  online::BoundedQueue<StepItem> queue(64);
  ModelThread model_thread{plan,  observation, prediction,        scorer,  recording,
                           video, queue,       o.parallel_models, t_start, res, HeapTrimmer()};
  SimulationThread sim_thread{scenario,   o,      plan, *simulation,          recording,
                              prediction, queue,  res,  predictor::threads(), {false},
                              0.0,        nullptr};
  std::thread simulation_thread([&] { sim_thread.run(); });
  try {
    while (true) {
      StepItem it = queue.pop();
      if (it.stop) break;
      model_thread.step(it);
    }
  } catch (...) {
    sim_thread.failed = true;
    queue.close();  // unblocks the simulation thread
    prediction.close();
    simulation_thread.join();
    throw;
  }
  prediction.close();
  simulation_thread.join();
  res.times.sumo_thread_models_s = sim_thread.helping_s;
  if (sim_thread.error) std::rethrow_exception(sim_thread.error);
  if (scorer.pending() != 0) {
    throw std::logic_error("online scorer: predictions still pending at the end of the run");
  }
  const auto t0 = Clock::now();
  recording.close();
  res.times.recording_s += since(t0);
  video.close();
  for (std::size_t m = 0; m < models.size(); ++m) res.metrics.push_back(scorer.metrics(m));
  res.counts = scorer.counts();
  res.simulated_s = res.steps * plan.dt;
  res.times.total_s = since(t_start);
  return res;
}

}  // namespace iaknn::eval
