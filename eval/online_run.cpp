#include "eval/online_run.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>

#include "core/build_config.h"
#include "core/error.h"
#include "core/progress.h"
#include "eval/frame_builder.h"
#include "eval/prediction_log.h"
#include "predictor/runtime.h"
#include "sim/network.h"
#include "sim/sensor.h"
#include "sim/trajectory_recorder.h"
#include "sim/window_builder.h"
#include "sim/window_export.h"

namespace iaknn::eval {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Vehicles drawn and logged: the study area plus a margin, so the follow
// camera and the edges of the fixed view are populated; the sensor observes
// as far.
constexpr double kViewMarginM = sim::kSensorReachM;

// A blocking FIFO of at most `capacity` items; close() wakes everybody and
// makes push() a no-op and pop() return a default item with stop set.
template <class T>
class BoundedQueue {
 public:
  explicit BoundedQueue(std::size_t capacity) : capacity_(capacity) {}
  // While the queue is full, `help` is offered the wait: it runs one task
  // and returns true, or returns false when there is none; then push()
  // sleeps until there is room or poke() says there may be work.
  template <class Help>
  void push(T item, Help&& help) {
    std::unique_lock<std::mutex> lock(mu_);
    while (!closed_ && q_.size() >= capacity_) {
      const std::uint64_t pokes = pokes_;
      lock.unlock();
      const bool ran = help();
      lock.lock();
      if (!ran && pokes == pokes_ && !closed_ && q_.size() >= capacity_) not_full_.wait(lock);
    }
    if (closed_) return;
    q_.push_back(std::move(item));
    not_empty_.notify_one();
  }
  // Wakes a push() waiting on a full queue, so that it can help.
  void poke() {
    std::lock_guard<std::mutex> lock(mu_);
    ++pokes_;
    not_full_.notify_all();
  }
  T pop() {
    std::unique_lock<std::mutex> lock(mu_);
    not_empty_.wait(lock, [&] { return closed_ || !q_.empty(); });
    if (q_.empty()) {
      T stop;
      stop.stop = true;
      return stop;
    }
    T item = std::move(q_.front());
    q_.pop_front();
    not_full_.notify_one();
    return item;
  }
  void close() {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
    not_full_.notify_all();
    not_empty_.notify_all();
  }

 private:
  std::size_t capacity_;
  std::mutex mu_;
  std::condition_variable not_full_, not_empty_;
  std::deque<T> q_;
  std::uint64_t pokes_ = 0;
  bool closed_ = false;
};

// The model work of one prediction time, shared by the two threads of the
// loop: the model thread posts it and runs tasks from the front; the SUMO
// thread, whenever it would otherwise wait (a full queue, or the end of the
// simulation), takes tasks from the back. A task's output does not depend
// on the thread that runs it, so the sharing follows the load without
// touching the results: while SUMO sets the pace the models keep to one
// core, and while the models do, they get both.
class SharedTasks {
 public:
  // lane 0: the model thread, 1: the SUMO thread.
  using Task = std::function<void(int lane)>;

  // Model thread: makes the tasks available, calls `announce` (which wakes
  // the other thread), runs tasks until none is left, waits for those the
  // other thread took and rethrows the first failure.
  void run(std::vector<Task> tasks, const std::function<void()>& announce) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      tasks_ = std::move(tasks);
      front_ = 0;
      back_ = tasks_.size();
      done_ = 0;
      failure_ = nullptr;
    }
    cv_.notify_all();
    announce();
    while (runOne(true, 0)) {
    }
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return done_ == tasks_.size(); });
    if (failure_) std::rethrow_exception(failure_);
  }
  // SUMO thread: runs the last task not yet taken; false when there is none.
  bool help() { return runOne(false, 1); }
  // SUMO thread, its simulation over: helps until close(), each task
  // through `help_one` (which calls help() and may time it).
  template <class HelpOne>
  void helpUntilClosed(HelpOne&& help_one) {
    while (true) {
      if (help_one()) continue;
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return closed_ || front_ < back_; });
      if (closed_) return;
    }
  }
  void close() {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
    cv_.notify_all();
  }

 private:
  bool runOne(bool from_front, int lane) {
    std::unique_lock<std::mutex> lock(mu_);
    if (front_ >= back_) return false;
    const std::size_t i = from_front ? front_++ : --back_;
    lock.unlock();
    std::exception_ptr failure;
    try {
      tasks_[i](lane);
    } catch (...) {
      failure = std::current_exception();
    }
    lock.lock();
    if (failure && !failure_) failure_ = failure;
    ++done_;
    cv_.notify_all();
    return true;
  }
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<Task> tasks_;
  std::size_t front_ = 0, back_ = 0, done_ = 0;
  std::exception_ptr failure_;
  bool closed_ = false;
};

}  // namespace

OnlineRunResult runOnline(const sim::Scenario& scenario,
                          const std::vector<predictor::Predictor*>& models,
                          const std::vector<std::string>& specs, const OnlineRunOptions& o) {
  const auto t_start = Clock::now();
  OnlineRunResult res;
  for (auto* m : models) res.models.push_back(m->name());
  res.times.model_s.assign(models.size(), 0.0);

  const double dt = scenario.step_length_s;
  const WindowSpec spec = sim::windowSpecOf(scenario);
  const int L = spec.horizon_frames;
  const auto cadence_steps = std::max<std::int64_t>(1, std::llround(o.cadence_s / dt));
  const auto warmup_steps = static_cast<std::int64_t>(std::llround(scenario.warmup_s / dt));
  const auto last_step =
      static_cast<std::int64_t>(std::llround((scenario.warmup_s + scenario.duration_s) / dt));

  auto simulation = sim::makeSimulation(o.sim);
  simulation->start(scenario);
  const sim::Network& net = sim::network(scenario.network);
  const sim::SensorSpec sensor_spec{o.sensor_profile, o.noise_scale, o.sensor_overrides};
  sim::Sensor sensor = sim::makeRunSensor(scenario, sensor_spec);
  sim::WindowBuilder builder(spec);
  OnlineScorer scorer(res.models, L, spec.agents, dt);
  const double view_start = scenario.study_area.start_m - kViewMarginM;
  const double view_end = scenario.study_area.end_m + kViewMarginM;

  std::unique_ptr<PredictionLogWriter> log;
  if (!o.predictions_path.empty()) {
    PredictionLogHeader log_header;
    log_header.dt_s = dt;
    log_header.history_frames = spec.history_frames;
    log_header.horizon_frames = L;
    log_header.agents = spec.agents;
    log_header.models = res.models;
    log_header.model_specs = specs;
    log_header.scenario = scenario.name;
    log_header.network = scenario.network;
    log_header.seed = scenario.seed;
    log_header.sensor_profile = o.sensor_profile;
    log_header.noise_scale = o.noise_scale;
    log_header.sensor_overrides = o.sensor_overrides;
    log_header.cadence_s = cadence_steps * dt;
    log_header.software_version = kVersion;
    log_header.configuration = sim::toYaml(scenario);
    log_header.view_start_m = view_start;
    log_header.view_end_m = view_end;
    log = std::make_unique<PredictionLogWriter>(o.predictions_path, log_header);
    log->setLanes(simulation->laneGeometry());
  }
  // Completed windows go to predictions.h5 from inside observe(); their
  // compression counts as recording, not scoring.
  double log_windows_s = 0.0;
  scorer.on_complete = [&log, &log_windows_s](const ScoredWindow& w) {
    if (!log) return;
    const auto t0 = Clock::now();
    log->addWindow(w);
    log_windows_s += since(t0);
  };

  std::unique_ptr<sim::TrajectoryRecorder> recorder;
  if (!o.trajectories_path.empty()) {
    recorder = std::make_unique<sim::TrajectoryRecorder>(net, simulation->laneGeometry(),
                                                         scenario.study_area.start_m);
  }

  // Video: the renderer draws what the frame builder knows at each step.
  const bool video = !o.video.path.empty() || o.video.snapshot_s >= 0;
  std::unique_ptr<Renderer> renderer;
  std::unique_ptr<VideoWriter> writer;
  std::unique_ptr<FrameBuilder> frames;
  std::int64_t video_from = 0, video_to = last_step, frame_stride = 1, snapshot_step = -1;
  if (video) {
    RenderOptions ro = o.video.render;
    if (ro.view_end_m <= ro.view_start_m || (ro.view_start_m == 0.0 && ro.view_end_m == 640.0)) {
      ro.view_start_m = scenario.study_area.start_m;
      ro.view_end_m = scenario.study_area.end_m;
    }
    renderer = std::make_unique<Renderer>(simulation->laneGeometry(), ro);
    FrameBuilderOptions fo;
    fo.models = res.models;
    fo.scenario = scenario.name;
    fo.sensor = sensor_spec.label();
    fo.history_frames = spec.history_frames;
    fo.horizon_frames = L;
    fo.follow_id = o.video.follow_id;
    frames = std::make_unique<FrameBuilder>(fo);
    video_from = o.video.from_s >= 0 ? std::llround(o.video.from_s / dt) : warmup_steps + 1;
    video_to = o.video.to_s >= 0
                   ? std::min<std::int64_t>(last_step, std::llround(o.video.to_s / dt))
                   : last_step;
    frame_stride = std::max<std::int64_t>(1, std::llround(1.0 / (ro.fps * dt)));
    if (o.video.snapshot_s >= 0) snapshot_step = std::llround(o.video.snapshot_s / dt);
    if (!o.video.path.empty()) {
      try {
        writer = std::make_unique<VideoWriter>(o.video.path, ro.fps, ro.width_px, ro.height_px);
        res.video_path = writer->path().string();
        res.video_fallback = writer->fallbackUsed();
        if (writer->fallbackUsed()) {
          spdlog::warn("H.264 (avc1) is not available in this OpenCV build; writing MJPG to {}",
                       res.video_path);
        }
      } catch (const InputError& e) {
        res.video_error = e.what();
        spdlog::error("video: {}; the run continues without it", e.what());
      }
    }
  }

  // Two stages on two threads (the prediction never feeds back into SUMO):
  // one steps SUMO; the other observes, cuts windows, scores, predicts,
  // logs and draws, in step order. Results equal a serial loop.
  struct Item {
    WorldSnapshot truth, observed;
    std::vector<SceneWindow> windows;
    bool stop = false;
  };
  BoundedQueue<Item> queue(64);
  std::atomic<bool> failed{false};
  const std::int64_t H = spec.history_frames;

  // Where each model predicts (OnlineRunOptions::parallel_models): in two
  // halves, the SUMO thread's through a copy, or whole on either thread.
  using Lane = OnlineRunResult::Lane;
  std::vector<std::unique_ptr<predictor::Predictor>> copies(models.size());
  res.lanes.assign(models.size(), Lane::kModelThread);
  if (o.parallel_models) {
    for (std::size_t m = 0; m < models.size(); ++m) {
      copies[m] = models[m]->clone();
      res.lanes[m] = copies[m] ? Lane::kSplit : Lane::kEitherThread;
    }
  }
  SharedTasks shared;
  // The SUMO thread's time spent predicting (it is not waiting then).
  double helping_s = 0.0;
  // OpenMP's intra-op thread count is per thread, and a model's output
  // depends on it in the last bits: the SUMO thread takes the caller's.
  const int torch_threads = predictor::threads();

  auto consume = [&](Item& it) {
    const WorldSnapshot& truth = it.truth;
    if (truth.step == warmup_steps) res.times.warmup_done_s = since(t_start);
    // The sensor and the windows here rather than on the SUMO thread: SUMO's
    // stepping is the one part that cannot be shared, and when it sets the
    // pace this thread has time to spare (when it does not, the SUMO thread
    // helps with the models).
    auto t0 = Clock::now();
    it.observed = sensor.observe(truth);
    builder.push(truth, it.observed);
    if (truth.step > warmup_steps && truth.step % cadence_steps == 0 &&
        truth.step + L <= last_step) {
      for (std::int64_t host : builder.eligibleHosts(truth.step)) {
        auto w = builder.build(host, truth.step);
        if (!w) continue;
        w->scenario = scenario.name;
        w->seed = scenario.seed;
        w->sensor_profile = o.sensor_profile;
        w->noise_scale = o.noise_scale;
        it.windows.push_back(std::move(*w));
      }
    }
    res.times.sensor_windows_s += since(t0);

    t0 = Clock::now();
    const double logged_before = log_windows_s;
    scorer.observe(truth);
    res.times.scoring_s += since(t0) - (log_windows_s - logged_before);
    res.times.recording_s += log_windows_s - logged_before;

    const bool in_video = frames && truth.step >= video_from && truth.step <= video_to;
    // Fed from the first logged step on, so that `iaknn render` (which
    // starts there) picks the same focus and draws the same frames.
    const bool feed =
        frames && truth.step > warmup_steps - H && truth.step <= std::max(video_to, snapshot_step);
    if (feed) {
      t0 = Clock::now();
      std::vector<RenderVehicle> vs;
      for (const VehicleState& v : truth.vehicles) {
        const auto [cx, cy] = sim::centreOf(v);
        if (cx < view_start || cx > view_end) continue;
        vs.push_back({v.id, cx, cy, v.heading_rad, v.length_m, v.width_m, v.vclass, v.hov});
      }
      std::vector<ObservedPoint> observed_points;
      for (const VehicleState& v : it.observed.vehicles) {
        const auto [cx, cy] = sim::centreOf(v);
        if (cx >= view_start && cx <= view_end) observed_points.push_back({v.id, cx, cy});
      }
      frames->beginStep(truth.step, truth.time_s, std::move(vs), observed_points);
      res.times.video_s += since(t0);
    }

    if (!it.windows.empty()) {
      std::vector<const SceneWindow*> batch;
      for (const auto& w : it.windows) batch.push_back(&w);
      ++res.prediction_times;
      res.max_batch = std::max(res.max_batch, batch.size());
      std::vector<predictor::Predictions> preds(models.size());
      // Split models: the first ceil(B/2) windows and the rest, part[0]
      // and part[1], each a task of its own.
      std::vector<predictor::Predictions> part[2];
      part[0].resize(models.size());
      part[1].resize(models.size());
      const std::size_t half = (batch.size() + 1) / 2;
      const std::vector<const SceneWindow*> halves[2] = {{batch.begin(), batch.begin() + half},
                                                         {batch.begin() + half, batch.end()}};
      // Busy time per model and lane; each slot is written by one task.
      std::vector<double> busy_s[2] = {std::vector<double>(models.size() * 2, 0.0),
                                       std::vector<double>(models.size() * 2, 0.0)};
      // First halves and whole models, then the second halves: the model
      // thread takes from the front and the SUMO thread from the back, so
      // when both work each runs a half of every split model.
      std::vector<SharedTasks::Task> tasks;
      for (int h = 0; h < 2; ++h) {
        for (std::size_t m = 0; m < models.size(); ++m) {
          const bool split = res.lanes[m] == Lane::kSplit;
          if (split ? halves[h].empty() : h == 1) continue;
          tasks.push_back([&, h, m, split](int lane) {
            const auto t = Clock::now();
            // A half runs on the model itself on the model thread and on the
            // copy on the SUMO thread; a whole model is one task per batch.
            // So no instance predicts on two threads at once.
            predictor::Predictor* model = lane == 1 && split ? copies[m].get() : models[m];
            if (split) {
              part[h][m] = model->predict(halves[h]);
            } else {
              preds[m] = model->predict(batch);
            }
            busy_s[lane][m * 2 + h] = since(t);
          });
        }
      }
      shared.run(std::move(tasks), [&] {
        if (o.parallel_models) queue.poke();
      });
      for (std::size_t m = 0; m < models.size(); ++m) {
        for (int l = 0; l < 2; ++l) res.times.model_s[m] += busy_s[l][m * 2] + busy_s[l][m * 2 + 1];
        if (res.lanes[m] != Lane::kSplit) continue;
        predictor::Predictions& p = preds[m];
        p = std::move(part[0][m]);
        const predictor::Predictions& q = part[1][m];
        if (q.batch == 0) continue;
        if (p.horizon != q.horizon || p.agents != q.agents || p.has_cov() != q.has_cov()) {
          throw RuntimeFailure("model '" + res.models[m] +
                               "': its two copies predicted different shapes");
        }
        p.batch += q.batch;
        p.mean.insert(p.mean.end(), q.mean.begin(), q.mean.end());
        p.cov.insert(p.cov.end(), q.cov.begin(), q.cov.end());
      }
      for (std::size_t m = 0; m < models.size(); ++m) {
        for (float v : preds[m].mean) {
          if (!std::isfinite(v)) {
            throw RuntimeFailure("model '" + res.models[m] +
                                 "' predicted a non-finite position at t = " +
                                 std::to_string(truth.time_s) + " s (corrupt weights or inputs?)");
          }
        }
        t0 = Clock::now();
        scorer.submit(static_cast<int>(m), batch, preds[m]);
        res.times.scoring_s += since(t0);
      }
      if (feed) {
        for (const ScoredWindow* w : scorer.lastBatch()) frames->addPrediction(*w);
      }
    }

    t0 = Clock::now();
    if (log && truth.step > warmup_steps - H) log->addFrame(truth, it.observed);
    res.times.recording_s += since(t0);

    if (frames && (in_video || truth.step == snapshot_step)) {
      t0 = Clock::now();
      std::vector<ModelRmse> rmse;
      for (std::size_t m = 0; m < models.size(); ++m)
        rmse.push_back({res.models[m], scorer.metrics(m).rmseOverall(true)});
      frames->setRmse(std::move(rmse));
      if (writer && in_video && (truth.step - video_from) % frame_stride == 0) {
        try {
          writer->write(renderer->render(frames->frame()));
        } catch (const std::exception& e) {  // e.g. disk full: lose the video, keep the run
          res.video_error = e.what();
          res.video_path.clear();
          writer.reset();
        }
      }
      if (truth.step == snapshot_step) {
        try {
          renderer->writePng(frames->frame(), o.video.snapshot_path);
          res.snapshot_path = o.video.snapshot_path.string();
        } catch (const InputError& e) {
          res.video_error = e.what();
          spdlog::error("snapshot: {}", e.what());
        }
      }
      res.times.video_s += since(t0);
    }
  };

  // The producer (SUMO, the NGSIM file) runs on a worker thread and the
  // models on the calling thread: glibc gives other threads their own malloc
  // arenas, which hand torch's large buffers back to the kernel after every
  // forward pass (measured: inference 2x slower there), and OpenMP thread
  // counts set by the caller apply to the caller only. The producer helps
  // with the models only while it would otherwise wait.
  auto help = [&] {
    if (!o.parallel_models) return false;
    const auto t = Clock::now();
    const bool ran = shared.help();
    if (ran) helping_s += since(t);
    return ran;
  };
  std::exception_ptr producer_error;
  std::thread producer([&] {
    try {
      predictor::setThreads(torch_threads);
      Progress progress("run " + scenario.name, static_cast<double>(last_step), "steps");
      while (!failed) {
        auto t0 = Clock::now();
        if (!simulation->step()) break;
        Item it;
        it.truth = simulation->snapshot();
        res.times.sumo_s += since(t0);
        ++res.steps;
        const WorldSnapshot& truth = it.truth;
        if (o.on_truth) o.on_truth(truth);

        t0 = Clock::now();
        if (recorder && truth.step > warmup_steps) recorder->record(truth);
        res.times.trajectories_s += since(t0);
        t0 = Clock::now();
        const double helped_before = helping_s;
        queue.push(std::move(it), help);
        res.times.producer_wait_s += since(t0) - (helping_s - helped_before);
        if (o.progress) progress.update(static_cast<double>(truth.step));
      }
      simulation->close();
      progress.finish();
    } catch (...) {
      producer_error = std::current_exception();
    }
    Item end;
    end.stop = true;
    queue.push(std::move(end), help);
    // The queue's last steps are predicted after SUMO is done.
    if (o.parallel_models) shared.helpUntilClosed(help);
  });
  try {
    while (true) {
      Item it = queue.pop();
      if (it.stop) break;
      consume(it);
    }
  } catch (...) {
    failed = true;
    queue.close();  // unblocks the producer
    shared.close();
    producer.join();
    throw;
  }
  shared.close();
  producer.join();
  res.times.sumo_thread_models_s = helping_s;
  if (producer_error) std::rethrow_exception(producer_error);
  if (scorer.pending() != 0) {
    throw std::logic_error("online scorer: predictions still pending at the end of the run");
  }
  const auto t0 = Clock::now();
  if (log) log->close();
  if (recorder) recorder->writeCsv(o.trajectories_path);
  res.times.recording_s += since(t0);
  if (writer) {
    try {
      writer->close();
      res.video_frames = writer->frames();
    } catch (const std::exception& e) {
      res.video_error = e.what();
      res.video_path.clear();
    }
  }
  if (snapshot_step >= 0 && res.snapshot_path.empty() && res.video_error.empty()) {
    res.video_error = "--snapshot time is outside the run";
  }
  for (std::size_t m = 0; m < models.size(); ++m) res.metrics.push_back(scorer.metrics(m));
  res.counts = scorer.counts();
  res.simulated_s = res.steps * dt;
  res.times.total_s = since(t_start);
  return res;
}

}  // namespace iaknn::eval
