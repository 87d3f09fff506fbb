// The online loop: delayed scoring against SUMO's future, checked against
// closed-form expectations (constant speed, an oracle, a road end).
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <set>
#include <thread>

#include "core/build_config.h"
#include "core/error.h"
#include "core/h5_table.h"
#include "eval/online_run.h"
#include "eval/online_scorer.h"
#include "eval/online_stages.h"
#include "eval/prediction_log.h"
#include "predictor/predictor.h"
#include "predictor/runtime.h"
#include "sim/scenario.h"
#include "sim/window_builder.h"
#include "tests/common/temp_dir.h"
#include "tests/common/windows.h"

namespace iaknn {
namespace {

using test::TempDir;

std::filesystem::path fixture(const std::string& name) {
  return std::filesystem::path(kSourceDir) / "tests" / "fixtures" / name;
}

// Reads the future from a table recorded in an earlier run of the same
// (deterministic) scenario: the prediction is the ground truth, if and only
// if the scorer aligns future frame k with step frame + 1 + k.
class Oracle : public predictor::Predictor {
 public:
  using Table = std::map<std::pair<std::int64_t, std::int64_t>,
                         std::pair<double, double>>;  // (step, id) -> centre
  Oracle(const Table* table, int horizon, int shift)
      : table_(table), horizon_(horizon), shift_(shift) {}
  std::string name() const override { return shift_ == 0 ? "oracle" : "oracle-shifted"; }
  predictor::Predictions predict(const std::vector<const SceneWindow*>& batch) override {
    predictor::Predictions p;
    p.batch = static_cast<int>(batch.size());
    p.horizon = horizon_;
    p.agents = batch.empty() ? 6 : batch[0]->agents;
    p.mean.assign(static_cast<std::size_t>(p.batch) * p.horizon * p.agents * 2, 0.0f);
    for (int b = 0; b < p.batch; ++b) {
      const SceneWindow& w = *batch[b];
      for (int k = 0; k < horizon_; ++k) {
        for (int n = 0; n < w.agents; ++n) {
          const auto it = table_->find({w.frame + 1 + k + shift_, w.agent_ids[n]});
          if (w.agent_ids[n] < 0 || it == table_->end()) continue;
          float* m = &p.mean[((static_cast<std::size_t>(b) * horizon_ + k) * p.agents + n) * 2];
          sim::toScene(it->second.first, it->second.second, w.origin_x_m, w.origin_y_m, &m[0],
                       &m[1]);
        }
      }
    }
    return p;
  }

 private:
  const Table* table_;
  int horizon_, shift_;
};

eval::OnlineRunOptions quietOptions(const std::string& profile) {
  eval::OnlineRunOptions o;
  o.sensor_profile = profile;
  o.noise_scale = 1.0;
  o.cadence_s = 1.0;
  o.progress = false;
  return o;
}

TEST(OnlineRunTest, ConstantVelocityIsExactOnConstantSpeedSingleLaneWithoutNoise) {
  TempDir dir;
  const sim::Scenario s = sim::loadScenario(fixture("lane1-constant.yaml"));
  auto cv = predictor::makePredictor("cv");
  auto o = quietOptions("none");
  o.sim.work_dir = dir / "sumo";
  const auto r = eval::runOnline(s, {cv.get()}, {"cv"}, o);
  ASSERT_GT(r.counts.windows, 100);
  for (int t = 1; t <= 5; ++t) {
    EXPECT_LT(r.metrics[0].rmse(true, t), 1e-3) << t << " s";
    EXPECT_LT(r.metrics[0].rmse(false, t), 1e-3) << t << " s";
  }
  // With noise the same traffic is no longer predicted exactly: the test
  // above is not vacuous.
  auto noisy = quietOptions("gps");
  noisy.sim.work_dir = dir / "sumo2";
  const auto rn = eval::runOnline(s, {cv.get()}, {"cv"}, noisy);
  EXPECT_GT(rn.metrics[0].rmse(true, 5), 0.05);
}

TEST(OnlineRunTest, ConstantVelocityHoldsInTheRoadFrameOfTheThreeLaneCurve) {
  // On the S-curve every lane moves along x at the car's speed, because x is
  // distance as SUMO measures it (each edge's length, for all its lanes):
  // CV stays close through both arcs, in every lane. What remains comes from
  // the junctions, whose internal lanes SUMO gives lengths of their own
  // (measured: 0.036 m at 1 s, 0.126 m at 5 s). Measured as arc length along
  // the left edge instead, x ran 1.4-1.9 % fast or slow per edge and CV
  // missed by 0.41 m at 1 s and 1.76 m at 5 s.
  TempDir dir;
  const sim::Scenario s = sim::loadScenario(fixture("curve-constant.yaml"));
  auto cv = predictor::makePredictor("cv");
  auto o = quietOptions("none");
  o.sim.work_dir = dir / "sumo";
  const auto r = eval::runOnline(s, {cv.get()}, {"cv"}, o);
  ASSERT_GT(r.counts.windows, 300);
  for (int t = 1; t <= 5; ++t) {
    EXPECT_LT(r.metrics[0].rmse(true, t), 0.04 * t) << t << " s";
  }
}

// The fixed view: unset, the study area (0-800 m on the curve); a range that
// is given is drawn, even 0-640 m, the old default that used to be taken as
// "unset" and replaced by the study area.
TEST(OnlineRunTest, AnUnsetFixedViewIsTheStudyAreaAndAGivenOneIsHonoured) {
  TempDir dir;
  const sim::Scenario s = sim::loadScenario(fixture("curve-constant.yaml"));
  ASSERT_EQ(s.study_area.end_m, 800.0);
  auto cv = predictor::makePredictor("cv");
  std::vector<std::string> png;
  for (const bool given : {false, true}) {
    auto o = quietOptions("none");
    o.sim.work_dir = dir / (given ? "given" : "unset");
    o.video.snapshot_s = s.warmup_s + 10.0;
    o.video.snapshot_path = dir / (given ? "given.png" : "unset.png");
    if (given) o.video.fixed_view_m = std::make_pair(0.0, 640.0);
    const auto r = eval::runOnline(s, {cv.get()}, {"cv"}, o);
    ASSERT_TRUE(r.video_error.empty()) << r.video_error;
    EXPECT_EQ(r.video_view_m, given ? std::make_pair(0.0, 640.0) : std::make_pair(0.0, 800.0));
    png.push_back(test::readFile(o.video.snapshot_path));
  }
  EXPECT_NE(png[0], png[1]) << "the given view drew the same frame as the study area";
}

TEST(OnlineRunTest, OracleScoresZeroSoFramesAlignExactly) {
  TempDir dir;
  sim::Scenario s = sim::loadScenario(sim::resolveScenarioPath("us101-moderate"));
  s.warmup_s = 40;
  s.duration_s = 20;
  Oracle::Table table;
  auto record = quietOptions("ngsim-like");
  record.sim.work_dir = dir / "record";
  record.on_truth = [&table](const WorldSnapshot& truth) {
    // The scorer scores against centres rounded to float32, as recorded.
    for (const auto& v : truth.vehicles) table[{truth.step, v.id}] = sim::recordedCentreOf(v);
  };
  auto cv = predictor::makePredictor("cv");
  const auto first = eval::runOnline(s, {cv.get()}, {"cv"}, record);
  ASSERT_GT(first.counts.windows, 200);

  Oracle exact(&table, 50, 0), late(&table, 50, 1);
  auto o = quietOptions("ngsim-like");
  o.sim.work_dir = dir / "oracle";
  const auto r =
      eval::runOnline(s, {&exact, &late, cv.get()}, {"oracle", "oracle-shifted", "cv"}, o);
  EXPECT_EQ(r.counts.windows, first.counts.windows);  // the rerun is the same traffic
  for (int t = 1; t <= 5; ++t) {
    EXPECT_EQ(r.metrics[0].rmse(true, t), 0.0) << t << " s";
    EXPECT_EQ(r.metrics[0].rmse(false, t), 0.0) << t << " s";
    // One frame off is visible: at highway speed a vehicle moves metres per step.
    EXPECT_GT(r.metrics[1].rmse(true, t), 0.3) << t << " s";
  }
  EXPECT_NEAR(r.metrics[2].rmse(true, 5), first.metrics[0].rmse(true, 5), 1e-12);
}

TEST(OnlineRunTest, VehiclesLeavingEarlyAreScoredForTheFramesTheyReachedAndCounted) {
  TempDir dir;
  const sim::Scenario s = sim::loadScenario(fixture("lane1-constant.yaml"));
  auto cv = predictor::makePredictor("cv");
  auto o = quietOptions("none");
  o.sim.work_dir = dir / "sumo";
  o.predictions_path = dir / "predictions.h5";
  const auto r = eval::runOnline(s, {cv.get()}, {"cv"}, o);
  const eval::PredictionLog log = eval::readPredictionLog(o.predictions_path);
  ASSERT_EQ(static_cast<std::int64_t>(log.windows.size()), r.counts.windows);
  // The road ends at x = 700 m and SUMO removes a vehicle once its front
  // passes the end; at 25 m/s the front moves 2.5 m per frame. A 4.5 m car
  // whose centre is at x0 is still there at future frame k (time +(k+1) dt)
  // while x0 + 2.25 + 2.5 (k + 1) <= 700.
  std::int64_t expected_left = 0;
  for (const auto& w : log.windows) {
    int expected = 0;
    for (int k = 0; k < 50; ++k) expected += w.origin_x_m + 2.25 + 2.5 * (k + 1) <= 700.0 + 1e-6;
    int reached = 0;
    for (int k = 0; k < 50; ++k) reached += w.truth_mask[k * 6] != 0;
    EXPECT_EQ(reached, expected) << "host " << w.host_id << " at x " << w.origin_x_m;
    expected_left += expected < 50;
  }
  EXPECT_GT(expected_left, 10);
  EXPECT_EQ(r.counts.host_left_early, expected_left);
  const auto j = r.metrics[0].toJson();
  EXPECT_EQ(j["host"]["predictions"].get<std::int64_t>(), r.counts.windows);
  EXPECT_EQ(j["host"]["complete_predictions"].get<std::int64_t>(),
            r.counts.windows - expected_left);
  // Points at 5 s come only from hosts that stayed; at 1 s also from those
  // that left later than 1 s.
  EXPECT_EQ(j["host"]["points"]["5"].get<std::int64_t>(), r.counts.windows - expected_left);
  EXPECT_GT(j["host"]["points"]["1"].get<std::int64_t>(),
            j["host"]["points"]["5"].get<std::int64_t>());
}

TEST(OnlineRunTest, PredictionsFileRescoresToTheOnlineMetrics) {
  TempDir dir;
  sim::Scenario s = sim::loadScenario(sim::resolveScenarioPath("us101-moderate"));
  s.warmup_s = 30;
  s.duration_s = 15;
  auto cv = predictor::makePredictor("cv");
  auto kf = predictor::makePredictor("cv-kf");  // has a covariance: NLL and coverage too
  auto o = quietOptions("ngsim-like");
  o.sim.work_dir = dir / "sumo";
  o.predictions_path = dir / "predictions.h5";
  const auto r = eval::runOnline(s, {cv.get(), kf.get()}, {"cv", "cv-kf"}, o);
  const auto log = eval::readPredictionLog(o.predictions_path);
  EXPECT_EQ(log.header.models, (std::vector<std::string>{"cv", "cv-kf"}));
  EXPECT_EQ(log.header.seed, s.seed);
  EXPECT_FALSE(log.lanes.lanes.empty());
  EXPECT_FALSE(log.truth.empty());
  // On disk each agent's coordinate runs over the horizon ([W, N, C, L]);
  // in memory the scorer's [L, N, C]. Indexed here by hand. The truth is
  // not stored: the reader builds it from frames/truth.
  {
    H5TableReader raw(o.predictions_path);
    const std::size_t W = log.windows.size(), L = 50, N = 6;
    ASSERT_GT(W, 10u);
    EXPECT_EQ(raw.numberAttribute("", "format_version"), 3);
    EXPECT_EQ(raw.stringAttribute("", "record"), "full");
    EXPECT_FALSE(raw.has("windows/truth"));
    EXPECT_EQ(raw.dims("models/1/mean"), (std::vector<std::size_t>{W, N, 2, L}));
    EXPECT_EQ(raw.dims("models/1/cov"), (std::vector<std::size_t>{W, N, 3, L}));
    EXPECT_EQ(raw.dims("windows/truth_mask"), (std::vector<std::size_t>{W, N, L}));
    const auto mean = raw.floats("models/1/mean"), cov = raw.floats("models/1/cov");
    const auto mask = raw.bytes("windows/truth_mask");
    std::size_t differ = 0, masked = 0;
    for (std::size_t i = 0; i < W; ++i) {
      const auto& w = log.windows[i];
      for (std::size_t k = 0; k < L; ++k) {
        for (std::size_t n = 0; n < N; ++n) {
          const std::size_t p = k * N + n;
          differ += mask[(i * N + n) * L + k] != w.truth_mask[p];
          masked += w.truth_mask[p] == 0;
          for (std::size_t c = 0; c < 2; ++c)
            differ += mean[((i * N + n) * 2 + c) * L + k] != w.mean[1][p * 2 + c];
          for (std::size_t c = 0; c < 3; ++c)
            differ += cov[((i * N + n) * 3 + c) * L + k] != w.cov[1][p * 3 + c];
        }
      }
    }
    EXPECT_EQ(differ, 0u);
    EXPECT_GT(masked, 0u);  // some agents leave or are missing: the mask is not trivial
  }
  // The rebuilt truth and the replayed order give the run's metrics to the
  // bit, every one of them.
  const auto again = eval::rescore(log);
  for (int m = 0; m < 2; ++m) {
    EXPECT_EQ(r.metrics[m].toJson().dump(), again[m].toJson().dump()) << m;
    EXPECT_GT(again[m].rmse(false, 5), 0.5);
  }

  // --record host: each window's host only, a sixth of the predictions;
  // re-scored, the host metrics of the run to the bit.
  auto ho = quietOptions("ngsim-like");
  ho.sim.work_dir = dir / "sumo-host";
  ho.predictions_path = dir / "host.h5";
  ho.record_host_only = true;
  const auto rh = eval::runOnline(s, {cv.get(), kf.get()}, {"cv", "cv-kf"}, ho);
  const auto host_log = eval::readPredictionLog(ho.predictions_path);
  ASSERT_EQ(host_log.windows.size(), log.windows.size());
  EXPECT_TRUE(host_log.header.host_only);
  {
    H5TableReader raw(ho.predictions_path);
    EXPECT_EQ(raw.stringAttribute("", "record"), "host");
    EXPECT_EQ(raw.dims("models/1/cov"), (std::vector<std::size_t>{log.windows.size(), 1, 3, 50}));
  }
  EXPECT_LT(std::filesystem::file_size(ho.predictions_path),
            std::filesystem::file_size(o.predictions_path));
  std::size_t differ = 0;
  for (std::size_t i = 0; i < log.windows.size(); ++i) {
    const auto& f = log.windows[i];
    const auto& h = host_log.windows[i];
    ASSERT_EQ(h.agent_ids.size(), 1u);
    ASSERT_EQ(h.agent_ids[0], f.host_id);
    for (std::size_t k = 0; k < 50; ++k) {
      differ += h.truth_mask[k] != f.truth_mask[k * 6];
      for (int c = 0; c < 2; ++c) {
        differ += h.truth[k * 2 + c] != f.truth[k * 6 * 2 + c];
        differ += h.mean[1][k * 2 + c] != f.mean[1][k * 6 * 2 + c];
      }
    }
  }
  EXPECT_EQ(differ, 0u);
  const auto host_again = eval::rescore(host_log);
  for (int m = 0; m < 2; ++m) {
    EXPECT_EQ(rh.metrics[m].toJson()["host"].dump(), host_again[m].toJson()["host"].dump()) << m;
    EXPECT_EQ(rh.metrics[m].toJson().dump(), r.metrics[m].toJson().dump());  // same run
  }
}

// predictions.h5 files of format_version 1 ([W, L, N, C] window arrays)
// still read: a 12 s run of lane1-constant with CV and CS-LSTM written by
// the binary before version 2 (software_version 0.1.0+b1d02bc-dirty, the
// online-loop change of 71663fb not yet committed). Its run reported host RMSE
// at 5 s of 0 for CV and 0.5687973246532593 m for CS-LSTM.
TEST(OnlineRunTest, PredictionsFileOfFormatVersionOneStillReadsAndRescores) {
  const auto path = fixture("predictions/v1-lane1-cv-cslstm.h5");
  const auto log = eval::readPredictionLog(path);
  ASSERT_EQ(log.windows.size(), 5u);
  EXPECT_EQ(log.header.models, (std::vector<std::string>{"cv", "cs-lstm"}));
  H5TableReader raw(path);
  EXPECT_EQ(raw.numberAttribute("", "format_version"), 1);
  const std::size_t L = 50, N = 6;
  EXPECT_EQ(raw.dims("models/1/cov"), (std::vector<std::size_t>{5, L, N, 3}));
  const auto cov = raw.floats("models/1/cov");
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_TRUE(std::equal(log.windows[i].cov[1].begin(), log.windows[i].cov[1].end(),
                           cov.begin() + i * L * N * 3));
  }
  const auto again = eval::rescore(log);
  EXPECT_EQ(again[0].toJson()["host"]["rmse_m"]["5"].get<double>(), 0.0);
  EXPECT_NEAR(again[1].toJson()["host"]["rmse_m"]["5"].get<double>(), 0.5687973246532593, 1e-12);
}

class Throwing : public predictor::Predictor {
 public:
  std::string name() const override { return "throwing"; }
  predictor::Predictions predict(const std::vector<const SceneWindow*>&) override {
    throw InputError("throwing: this model refuses every batch");
  }
};

// Constant velocity that records the threads it ran on and the torch thread
// count it saw there; slow enough that the SUMO thread has to wait for it.
// A copyable probe hands out a copy for the SUMO thread, whose record it
// keeps in `copy` (the loop destroys the copy itself).
class ThreadProbe : public predictor::Predictor {
 public:
  struct Record {
    std::set<std::thread::id> threads;
    std::set<int> torch_threads;
    std::int64_t windows = 0;
  };
  explicit ThreadProbe(bool copyable = false) : copyable_(copyable) {}
  std::string name() const override { return "probe"; }
  predictor::Predictions predict(const std::vector<const SceneWindow*>& batch) override {
    // One thread at a time per instance: the loop hands each task to one.
    record->threads.insert(std::this_thread::get_id());
    record->torch_threads.insert(predictor::threads());
    record->windows += static_cast<std::int64_t>(batch.size());
    std::this_thread::sleep_for(std::chrono::milliseconds(40));
    return cv_->predict(batch);
  }
  std::unique_ptr<predictor::Predictor> clone() const override {
    if (!copyable_) return nullptr;
    auto c = std::make_unique<ThreadProbe>(true);
    copy = c->record;
    return c;
  }
  std::shared_ptr<Record> record = std::make_shared<Record>();
  mutable std::shared_ptr<Record> copy;

 private:
  bool copyable_;
  std::unique_ptr<predictor::Predictor> cv_ = predictor::makePredictor("cv");
};

TEST(OnlineRunTest, ModelsOnTwoThreadsKeepTheTorchThreadCountAndTheOutputs) {
  sim::Scenario s = sim::loadScenario(sim::resolveScenarioPath("us101-moderate"));
  s.warmup_s = 30;
  s.duration_s = 8;
  TempDir dir;
  // A copyable model predicts every batch in two halves, models that cannot
  // be copied whole; the model thread runs these tasks and the SUMO thread
  // takes some while it would wait (here the slow probes make it wait, and
  // the run's last batches come after its simulation). The model itself
  // only ever predicts on the model thread, its copy only on the SUMO
  // thread. OpenMP's thread count is per thread: a SUMO thread left at its
  // default would run torch on every core (2 here) and change the last bits
  // of the outputs. Two on the caller here, where a new thread starts at one.
  const int saved = predictor::threads();
  predictor::setThreads(2);
  {
    ThreadProbe even, odd, split(true);
    auto o = quietOptions("ngsim-like");
    o.sim.work_dir = dir / "sumo-probe";
    const auto r = eval::runOnline(s, {&even, &split, &odd}, {"even", "split", "odd"}, o);
    using Lane = eval::OnlineRunResult::Lane;
    EXPECT_EQ(r.lanes, (std::vector<Lane>{Lane::kEitherThread, Lane::kSplit, Lane::kEitherThread}));
    const std::thread::id caller = std::this_thread::get_id();
    EXPECT_EQ(split.record->threads, std::set<std::thread::id>{caller});
    ASSERT_NE(split.copy, nullptr);
    ASSERT_EQ(split.copy->threads.size(), 1u);
    const std::thread::id sumo = *split.copy->threads.begin();
    EXPECT_NE(sumo, caller);
    EXPECT_GT(r.times.sumo_thread_models_s, 0.0);
    for (const auto* rec :
         {even.record.get(), odd.record.get(), split.record.get(), split.copy.get()}) {
      EXPECT_EQ(rec->torch_threads, std::set<int>{2});
      for (const auto& t : rec->threads) EXPECT_TRUE(t == caller || t == sumo);
    }
    // Every window once: each batch's first ceil(B/2) in one half, the rest
    // in the other.
    EXPECT_GT(split.copy->windows, 0);
    EXPECT_EQ(split.record->windows + split.copy->windows, even.record->windows);
    EXPECT_EQ(odd.record->windows, even.record->windows);
  }
  predictor::setThreads(saved);

  // Serial and parallel give the same windows and predictions: CV to the
  // bit (per window), the learned models to #13's 1e-5 relative (a
  // window's prediction moves by ~1e-7 with the size of its batch, as
  // OpenBLAS blocks the products by shape).
  auto iaknn = predictor::makePredictor("iaknn");
  auto cs = predictor::makePredictor("cs-lstm");
  auto cv = predictor::makePredictor("cv");
  eval::PredictionLog logs[3];  // serial, parallel, parallel again
  for (int run = 0; run < 3; ++run) {
    const int parallel = run > 0;
    auto o = quietOptions("ngsim-like");
    o.parallel_models = parallel == 1;
    o.sim.work_dir = dir / ("sumo" + std::to_string(run));
    o.predictions_path = dir / ("p" + std::to_string(run) + ".h5");
    const auto r =
        eval::runOnline(s, {iaknn.get(), cs.get(), cv.get()}, {"iaknn", "cs-lstm", "cv"}, o);
    // Every shipped model and CV can be copied: each predicts half of
    // every batch on each thread.
    using Lane = eval::OnlineRunResult::Lane;
    EXPECT_EQ(r.lanes, std::vector<Lane>(3, parallel ? Lane::kSplit : Lane::kModelThread));
    logs[run] = eval::readPredictionLog(o.predictions_path);
  }
  // Which thread ran which half depends on timing, the outputs do not: a
  // second parallel run repeats every bit.
  ASSERT_EQ(logs[1].windows.size(), logs[2].windows.size());
  for (std::size_t w = 0; w < logs[1].windows.size(); ++w) {
    for (int m = 0; m < 3; ++m) {
      EXPECT_EQ(logs[1].windows[w].mean[m], logs[2].windows[w].mean[m])
          << "model " << m << ", window " << w;
    }
  }
  ASSERT_EQ(logs[0].windows.size(), logs[1].windows.size());
  EXPECT_GT(logs[0].windows.size(), 5u);
  for (std::size_t w = 0; w < logs[0].windows.size(); ++w) {
    const auto &a = logs[0].windows[w], &b = logs[1].windows[w];
    ASSERT_EQ(a.host_id, b.host_id);
    EXPECT_EQ(a.mean[2], b.mean[2]) << "cv, window " << w;
    for (int m = 0; m < 2; ++m) {
      ASSERT_EQ(a.mean[m].size(), b.mean[m].size());
      for (std::size_t q = 0; q < a.mean[m].size(); ++q) {
        EXPECT_NEAR(a.mean[m][q], b.mean[m][q], 1e-5 * (1.0 + std::abs(a.mean[m][q])))
            << "model " << m << ", window " << w;
      }
    }
  }

  // A model failing, on whichever thread, fails the run with its message.
  Throwing bad;
  ThreadProbe whole;
  auto o = quietOptions("ngsim-like");
  o.sim.work_dir = dir / "sumo-bad";
  try {
    eval::runOnline(s, {cv.get(), &whole, &bad}, {"cv", "probe", "throwing"}, o);
    ADD_FAILURE() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("refuses every batch"), std::string::npos);
  }
}

// Hand-built snapshots: one host moving 1 m per step, one neighbour that
// vanishes after two future frames.
WorldSnapshot snapshot(std::int64_t step, bool with_neighbour) {
  WorldSnapshot s;
  s.step = step;
  s.time_s = step * 0.1;
  VehicleState h;
  h.id = 1;
  h.x_m = 100.0 + step;
  h.length_m = 4.0;
  h.width_m = 2.0;
  s.vehicles.push_back(h);
  if (with_neighbour) {
    VehicleState n = h;
    n.id = 2;
    n.y_m = -3.7;
    s.vehicles.push_back(n);
  }
  return s;
}

// A corridor's batch (1,300 hosts) goes in parts of at most 256 windows,
// their sizes set by the batch's size alone; the merged predictions equal
// each part predicted on its own, to the bit, on whichever thread it ran.
TEST(OnlinePredictionStage, LargeBatchesSplitIntoEqualPartsThatMergeInOrder) {
  using Stage = eval::online::PredictionStage;
  std::vector<SceneWindow> windows;
  for (int b = 0; b < 1300; ++b) {
    SceneWindow w = test::blankWindow(20, 50, 6);
    for (int n = 0; n < 6; ++n) {
      w.agent_ids[n] = b * 6 + n;
      for (int h = 0; h < 20; ++h) {
        w.input(h, n, kPy) = static_cast<float>(0.37 * b + 2.0 * h + n);
        w.input(h, n, kVy) = static_cast<float>(10.0 + 0.01 * b + n);
        w.input(h, n, kPx) = static_cast<float>(3.7 * (n % 3));
      }
    }
    windows.push_back(std::move(w));
  }
  std::vector<const SceneWindow*> batch;
  for (const auto& w : windows) batch.push_back(&w);
  for (const std::size_t B : {1u, 300u, 512u, 513u, 1300u}) {
    const std::vector<const SceneWindow*> sub(batch.begin(), batch.begin() + B);
    const auto parts = Stage::parts(sub);
    std::size_t expect_parts = B <= 2 * Stage::kPartWindows ? 2 : (B + 255) / 256;
    ASSERT_EQ(parts.size(), expect_parts) << B;
    std::size_t next = 0, smallest = B, largest = 0;
    for (const auto& p : parts) {
      for (const SceneWindow* w : p) EXPECT_EQ(w, sub[next++]) << B;
      smallest = std::min(smallest, p.size());
      largest = std::max(largest, p.size());
    }
    EXPECT_EQ(next, B);
    EXPECT_LE(largest - smallest, 1u) << B;
    if (B > 2 * Stage::kPartWindows) {
      EXPECT_LE(largest, Stage::kPartWindows);
    }
  }

  auto iaknn = predictor::makePredictor("iaknn");
  auto cv = predictor::makePredictor("cv");
  Stage stage({iaknn.get(), cv.get()}, {"iaknn", "cv"}, true);
  std::vector<double> busy(2, 0.0);
  // The simulation thread's side: it takes parts from the back meanwhile.
  std::atomic<bool> done{false};
  std::thread helper([&] {
    while (!done) {
      if (!stage.help()) std::this_thread::yield();
    }
  });
  const auto preds = stage.predict(batch, 1.0, busy, [] {});
  done = true;
  helper.join();
  ASSERT_EQ(preds[0].batch, 1300);
  std::vector<float> mean, cov;
  for (const auto& p : Stage::parts(batch)) {
    const auto q = iaknn->predict(p);
    mean.insert(mean.end(), q.mean.begin(), q.mean.end());
    cov.insert(cov.end(), q.cov.begin(), q.cov.end());
  }
  EXPECT_EQ(preds[0].mean, mean);
  EXPECT_EQ(preds[0].cov, cov);
  EXPECT_EQ(preds[1].mean, cv->predict(batch).mean);
  EXPECT_GT(busy[0], 0.0);
}

TEST(OnlineScorerTest, ScoresEachFutureFrameAtItsStepAndCountsAgentsThatLeave) {
  const int L = 5, N = 6;
  eval::OnlineScorer scorer({"m"}, L, N, 0.1);
  std::vector<eval::ScoredWindow> done;
  scorer.on_complete = [&done](const eval::ScoredWindow& w) { done.push_back(w); };
  SceneWindow w;
  w.frame = 10;
  w.host_id = 1;
  std::tie(w.origin_x_m, w.origin_y_m) = sim::centreOf(snapshot(10, true).vehicles[0]);
  w.agents = N;
  w.agent_ids = {1, 2, -1, -1, -1, -1};
  w.agent_mask = {1, 1, 0, 0, 0, 0};
  predictor::Predictions p;
  p.batch = 1;
  p.horizon = L;
  p.agents = N;
  p.mean.assign(L * N * 2, 0.0f);
  // Host predicted to stand still: error k + 1 metres at frame k.
  // Neighbour predicted exactly (3.7 m to the right, moving 1 m per step).
  for (int k = 0; k < L; ++k) {
    p.mean[(k * N + 1) * 2] = 3.7f;
    p.mean[(k * N + 1) * 2 + 1] = static_cast<float>(k + 1);
  }
  scorer.observe(snapshot(10, true));  // the window's own step: nothing to score
  scorer.submit(0, {&w}, p);
  scorer.observe(snapshot(10, true));  // a repeated step would be k = -1: ignored
  for (std::int64_t step = 11; step <= 15; ++step) {
    EXPECT_TRUE(done.empty());
    scorer.observe(snapshot(step, step <= 12));
  }
  ASSERT_EQ(done.size(), 1u);
  EXPECT_EQ(scorer.pending(), 0u);
  const auto j = scorer.metrics(0).toJson();
  // Host: frames 0..4 with errors 1..5 m, so the RMSE over all its frames is
  // sqrt(mean(e^2)).
  EXPECT_NEAR(scorer.metrics(0).rmseOverall(true), std::sqrt((1 + 4 + 9 + 16 + 25) / 5.0), 1e-6);
  // All agents: the neighbour adds two exact points (frames 0 and 1).
  EXPECT_NEAR(scorer.metrics(0).rmseOverall(false), std::sqrt((1 + 4 + 9 + 16 + 25) / 7.0), 1e-6);
  EXPECT_EQ(scorer.counts().agents_predicted, 2);
  EXPECT_EQ(scorer.counts().agents_left_early, 1);
  EXPECT_EQ(scorer.counts().host_left_early, 0);
  EXPECT_EQ(j["all"]["predictions"].get<int>(), 2);
  EXPECT_EQ(j["all"]["complete_predictions"].get<int>(), 1);
  // The stored truth: neighbour known for two frames only.
  EXPECT_EQ(done[0].truth_mask[0 * N + 1], 1);
  EXPECT_EQ(done[0].truth_mask[1 * N + 1], 1);
  EXPECT_EQ(done[0].truth_mask[2 * N + 1], 0);
  EXPECT_FLOAT_EQ(done[0].truth[(4 * N + 0) * 2 + 1], 5.0f);  // host 5 m ahead after 5 steps
}

TEST(OnlineScorerTest, RejectsAModelWithTheWrongHorizon) {
  eval::OnlineScorer scorer({"m"}, 50, 6, 0.1);
  SceneWindow w;
  w.agents = 6;
  w.agent_ids.assign(6, -1);
  w.agent_mask.assign(6, 0);
  predictor::Predictions p;
  p.batch = 1;
  p.horizon = 30;
  p.agents = 6;
  p.mean.assign(30 * 6 * 2, 0.0f);
  try {
    scorer.submit(0, {&w}, p);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("30 frames"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace iaknn
