#include "eval/online_stages.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "core/build_config.h"
#include "core/error.h"
#include "eval/frame_builder.h"
#include "eval/prediction_log.h"
#include "eval/renderer.h"
#include "sim/network.h"
#include "sim/window_export.h"

namespace iaknn::eval::online {

// Vehicles drawn and logged: the study area plus a margin, so the follow
// camera and the edges of the fixed view are populated; the sensor observes
// as far.
constexpr double kViewMarginM = sim::kSensorReachM;

StepPlan::StepPlan(const sim::Scenario& scenario, double cadence_s) {
  const WindowSpec spec = sim::windowSpecOf(scenario);
  dt = scenario.step_length_s;
  history = spec.history_frames;
  horizon = spec.horizon_frames;
  cadence_steps = std::max<std::int64_t>(1, std::llround(cadence_s / dt));
  warmup_steps = static_cast<std::int64_t>(std::llround(scenario.warmup_s / dt));
  last_step =
      static_cast<std::int64_t>(std::llround((scenario.warmup_s + scenario.duration_s) / dt));
  view_start_m = scenario.study_area.start_m - kViewMarginM;
  view_end_m = scenario.study_area.end_m + kViewMarginM;
}

// ---------------------------------------------------------------------------
// Observation and windows

ObservationStage::ObservationStage(const sim::Scenario& scenario, const sim::SensorSpec& sensor,
                                   const OnlineRunOptions& o, const StepPlan& plan)
    : scenario_(scenario),
      o_(o),
      plan_(plan),
      sensor_(sim::makeRunSensor(scenario, sensor)),
      builder_(sim::windowSpecOf(scenario)) {}

void ObservationStage::run(StepItem& it) {
  const WorldSnapshot& truth = it.truth;
  it.observed = sensor_.observe(truth);
  builder_.push(truth, it.observed);
  if (!plan_.predicts(truth.step)) return;
  for (std::int64_t host : builder_.eligibleHosts(truth.step)) {
    auto w = builder_.build(host, truth.step);
    if (!w) continue;
    w->scenario = scenario_.name;
    w->seed = scenario_.seed;
    w->sensor_profile = o_.sensor_profile;
    w->noise_scale = o_.noise_scale;
    it.windows.push_back(std::move(*w));
  }
}

// ---------------------------------------------------------------------------
// Prediction

PredictionStage::PredictionStage(const std::vector<predictor::Predictor*>& models,
                                 const std::vector<std::string>& names, bool parallel)
    : models_(models), names_(names), parallel_(parallel), copies_(models.size()) {
  using Lane = OnlineRunResult::Lane;
  lanes_.assign(models.size(), Lane::kModelThread);
  if (!parallel) return;
  for (std::size_t m = 0; m < models.size(); ++m) {
    copies_[m] = models[m]->clone();
    lanes_[m] = copies_[m] ? Lane::kSplit : Lane::kEitherThread;
  }
}

std::vector<std::vector<const SceneWindow*>> PredictionStage::parts(
    const std::vector<const SceneWindow*>& batch) {
  // Two halves up to 2 x kPartWindows (the first ceil(B/2)); beyond, as many
  // parts of at most kPartWindows as it takes, the first ones a window
  // larger. The parts depend on the batch's size only.
  const std::size_t B = batch.size();
  const std::size_t n = std::max<std::size_t>(2, (B + kPartWindows - 1) / kPartWindows);
  std::vector<std::vector<const SceneWindow*>> out;
  std::size_t begin = 0;
  for (std::size_t p = 0; p < n; ++p) {
    const std::size_t size = B / n + (p < B % n ? 1 : 0);
    out.emplace_back(batch.begin() + static_cast<std::ptrdiff_t>(begin),
                     batch.begin() + static_cast<std::ptrdiff_t>(begin + size));
    begin += size;
  }
  return out;
}

std::vector<predictor::Predictions> PredictionStage::predict(
    const std::vector<const SceneWindow*>& batch, double time_s, std::vector<double>& model_s,
    const std::function<void()>& announce) {
  const std::size_t M = models_.size();
  std::vector<predictor::Predictions> preds(M);
  const std::vector<std::vector<const SceneWindow*>> batch_parts = parts(batch);
  const std::size_t P = batch_parts.size();
  // part[p][m]: split model m's predictions of part p.
  std::vector<std::vector<predictor::Predictions>> part(P,
                                                        std::vector<predictor::Predictions>(M));
  // Busy time per lane, model and part; each slot is written by one task.
  std::vector<double> busy_s[2] = {std::vector<double>(M * P, 0.0),
                                   std::vector<double>(M * P, 0.0)};
  // Parts in order, whole models with the first: the model thread takes
  // from the front and the simulation thread from the back, so when both
  // work they share every split model's parts.
  std::vector<SharedTasks::Task> tasks;
  for (std::size_t p = 0; p < P; ++p) {
    for (std::size_t m = 0; m < M; ++m) {
      const bool split = lanes_[m] == OnlineRunResult::Lane::kSplit;
      if (split ? batch_parts[p].empty() : p != 0) continue;
      tasks.push_back([&, p, m, split](int lane) {
        const auto t = Clock::now();
        // A part runs on the model itself on the model thread and on the
        // copy on the simulation thread; a whole model is one task per
        // batch. So no instance predicts on two threads at once.
        predictor::Predictor* model = lane == 1 && split ? copies_[m].get() : models_[m];
        if (split) {
          part[p][m] = model->predict(batch_parts[p]);
        } else {
          preds[m] = model->predict(batch);
        }
        busy_s[lane][m * P + p] = since(t);
      });
    }
  }
  shared_.run(std::move(tasks), announce);
  for (std::size_t m = 0; m < M; ++m) {
    for (int l = 0; l < 2; ++l) {
      for (std::size_t p = 0; p < P; ++p) model_s[m] += busy_s[l][m * P + p];
    }
    if (lanes_[m] == OnlineRunResult::Lane::kSplit) merge(m, part, preds[m]);
    for (float v : preds[m].mean) {
      if (!std::isfinite(v)) {
        throw RuntimeFailure("model '" + names_[m] + "' predicted a non-finite position at t = " +
                             std::to_string(time_s) + " s (corrupt weights or inputs?)");
      }
    }
  }
  return preds;
}

void PredictionStage::merge(std::size_t m, std::vector<std::vector<predictor::Predictions>>& part,
                            predictor::Predictions& out) const {
  out = std::move(part[0][m]);
  for (std::size_t p = 1; p < part.size(); ++p) {
    const predictor::Predictions& q = part[p][m];
    if (q.batch == 0) continue;
    if (out.horizon != q.horizon || out.agents != q.agents || out.has_cov() != q.has_cov()) {
      throw RuntimeFailure("model '" + names_[m] + "': its two copies predicted different shapes");
    }
    out.batch += q.batch;
    out.mean.insert(out.mean.end(), q.mean.begin(), q.mean.end());
    out.cov.insert(out.cov.end(), q.cov.begin(), q.cov.end());
  }
}

// ---------------------------------------------------------------------------
// Recording

RecordingStage::RecordingStage(const sim::Scenario& scenario,
                               const std::vector<std::string>& models,
                               const std::vector<std::string>& specs, const OnlineRunOptions& o,
                               const StepPlan& plan, const sim::Simulation& simulation)
    : o_(o), plan_(plan) {
  if (!o.predictions_path.empty()) {
    PredictionLogHeader h;
    h.dt_s = plan.dt;
    h.history_frames = plan.history;
    h.horizon_frames = plan.horizon;
    h.agents = sim::windowSpecOf(scenario).agents;
    h.models = models;
    h.model_specs = specs;
    h.scenario = scenario.name;
    h.network = scenario.network;
    h.seed = scenario.seed;
    h.sensor_profile = o.sensor_profile;
    h.noise_scale = o.noise_scale;
    h.sensor_overrides = o.sensor_overrides;
    h.cadence_s = plan.cadence_steps * plan.dt;
    h.software_version = kVersion;
    h.configuration = sim::toYaml(scenario);
    h.view_start_m = plan.view_start_m;
    h.view_end_m = plan.view_end_m;
    h.host_only = o.record_host_only;
    log_ = std::make_unique<PredictionLogWriter>(o.predictions_path, h);
    log_->setLanes(simulation.laneGeometry());
  }
  if (!o.trajectories_path.empty()) {
    recorder_ = std::make_unique<sim::TrajectoryRecorder>(
        sim::network(scenario.network), simulation.laneGeometry(), scenario.study_area.start_m);
  }
}

RecordingStage::~RecordingStage() = default;

void RecordingStage::addWindow(const ScoredWindow& w) {
  if (!log_) return;
  const auto t0 = Clock::now();
  log_->addWindow(w);
  windows_s += since(t0);
}

void RecordingStage::addFrame(const WorldSnapshot& truth, const WorldSnapshot& observed) {
  if (log_ && plan_.logged(truth.step)) log_->addFrame(truth, observed);
}

void RecordingStage::recordTruth(const WorldSnapshot& truth) {
  if (recorder_ && truth.step > plan_.warmup_steps) recorder_->record(truth);
}

void RecordingStage::close() {
  if (log_) log_->close();
  if (recorder_) recorder_->writeCsv(o_.trajectories_path);
}

// ---------------------------------------------------------------------------
// Video

VideoStage::VideoStage(const sim::Scenario& scenario, const sim::SensorSpec& sensor,
                       const std::vector<std::string>& models, const OnlineRunOptions& o,
                       const StepPlan& plan, const sim::Simulation& simulation,
                       OnlineRunResult& res)
    : o_(o), plan_(plan), res_(res), to_(plan.last_step) {
  if (o.video.path.empty() && o.video.snapshot_s < 0) return;
  RenderOptions ro = o.video.render;
  // The fixed view: the range asked for, else the study area.
  const auto view = o.video.fixed_view_m.value_or(
      std::make_pair(scenario.study_area.start_m, scenario.study_area.end_m));
  ro.view_start_m = view.first;
  ro.view_end_m = view.second;
  res.video_view_m = view;
  if (ro.view == RenderView::kMap) ro.road_frame = sim::network(scenario.network).frame;
  renderer_ = std::make_unique<Renderer>(simulation.laneGeometry(), ro);
  FrameBuilderOptions fo;
  fo.models = models;
  fo.scenario = scenario.name;
  fo.sensor = sensor.label();
  fo.history_frames = plan.history;
  fo.horizon_frames = plan.horizon;
  fo.follow_id = o.video.follow_id;
  if (ro.view != RenderView::kFollow) {
    fo.view_start_m = ro.view_start_m;
    fo.view_end_m = ro.view_end_m;
  }
  frames_ = std::make_unique<FrameBuilder>(fo);
  const double dt = plan.dt;
  from_ = o.video.from_s >= 0 ? std::llround(o.video.from_s / dt) : plan.warmup_steps + 1;
  to_ = o.video.to_s >= 0 ? std::min<std::int64_t>(plan.last_step, std::llround(o.video.to_s / dt))
                          : plan.last_step;
  stride_ = std::max<std::int64_t>(1, std::llround(1.0 / (ro.fps * dt)));
  if (o.video.snapshot_s >= 0) snapshot_step_ = std::llround(o.video.snapshot_s / dt);
  if (o.video.path.empty()) return;
  try {
    writer_ = std::make_unique<VideoWriter>(o.video.path, ro.fps, ro.width_px, ro.height_px);
    res.video_path = writer_->path().string();
    res.video_fallback = writer_->fallbackUsed();
    if (writer_->fallbackUsed()) {
      spdlog::warn("H.264 (avc1) is not available in this OpenCV build; writing MJPG to {}",
                   res.video_path);
    }
  } catch (const InputError& e) {
    res.video_error = e.what();
    spdlog::error("video: {}; the run continues without it", e.what());
  }
}

VideoStage::~VideoStage() = default;

bool VideoStage::begin(const WorldSnapshot& truth, const WorldSnapshot& observed) {
  if (!frames_ || !plan_.logged(truth.step) || truth.step > std::max(to_, snapshot_step_)) {
    return false;
  }
  std::vector<RenderVehicle> vs;
  for (const VehicleState& v : truth.vehicles) {
    const auto [cx, cy] = sim::centreOf(v);
    if (cx < plan_.view_start_m || cx > plan_.view_end_m) continue;
    vs.push_back({v.id, cx, cy, v.heading_rad, v.length_m, v.width_m, v.vclass, v.hov});
  }
  std::vector<ObservedPoint> points;
  for (const VehicleState& v : observed.vehicles) {
    const auto [cx, cy] = sim::centreOf(v);
    if (cx >= plan_.view_start_m && cx <= plan_.view_end_m) points.push_back({v.id, cx, cy});
  }
  frames_->beginStep(truth.step, truth.time_s, std::move(vs), points);
  return true;
}

void VideoStage::addPredictions(const std::vector<const ScoredWindow*>& windows) {
  for (const ScoredWindow* w : windows) frames_->addPrediction(*w);
}

void VideoStage::draw(std::int64_t step, const OnlineScorer& scorer) {
  const bool in_video = frames_ && step >= from_ && step <= to_;
  if (!frames_ || !(in_video || step == snapshot_step_)) return;
  std::vector<ModelRmse> rmse;
  for (std::size_t m = 0; m < res_.models.size(); ++m)
    rmse.push_back({res_.models[m], scorer.metrics(m).rmseOverall(true)});
  frames_->setRmse(std::move(rmse));
  if (writer_ && in_video && (step - from_) % stride_ == 0) {
    try {
      writer_->write(renderer_->render(frames_->frame()));
    } catch (const std::exception& e) {  // e.g. disk full: lose the video, keep the run
      res_.video_error = e.what();
      res_.video_path.clear();
      writer_.reset();
    }
  }
  if (step == snapshot_step_) {
    try {
      renderer_->writePng(frames_->frame(), o_.video.snapshot_path);
      res_.snapshot_path = o_.video.snapshot_path.string();
    } catch (const InputError& e) {
      res_.video_error = e.what();
      spdlog::error("snapshot: {}", e.what());
    }
  }
}

void VideoStage::close() {
  if (writer_) {
    try {
      writer_->close();
      res_.video_frames = writer_->frames();
    } catch (const std::exception& e) {
      res_.video_error = e.what();
      res_.video_path.clear();
    }
  }
  if (snapshot_step_ >= 0 && res_.snapshot_path.empty() && res_.video_error.empty()) {
    res_.video_error = "--snapshot time is outside the run";
  }
}

}  // namespace iaknn::eval::online
