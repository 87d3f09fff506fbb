// Training: the loss falls on a tiny dataset, train() is deterministic for a
// seed on one thread, batch-norm recalibration, the learned state correction.
#include "predictor/trainer.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <random>

#include "core/dataset.h"
#include "core/error.h"
#include "predictor/checkpoint.h"
#include "predictor/models.h"
#include "predictor/predictor.h"
#include "predictor/runtime.h"
#include "tests/common/temp_dir.h"
#include "tests/common/windows.h"

namespace iaknn::predictor {
namespace {

constexpr int kH = 6, kL = 8, kN = 3;

// Every agent moves with its own constant acceleration; observations are the
// truth plus a little noise (seeded).
std::vector<SceneWindow> motionWindows(int count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.05);
  const double dt = 0.1;
  std::vector<SceneWindow> out;
  for (int i = 0; i < count; ++i) {
    SceneWindow w = test::blankWindow(kH, kL, kN);
    w.host_id = i;
    w.agent_ids = {i, 1000 + i, 2000 + i};
    for (int n = 0; n < kN; ++n) {
      const double x0 = 3.7 * (n - 1) + 0.3 * u(rng), y0 = 15.0 * n * u(rng);
      const double vx = 0.5 * u(rng), vy = 20.0 + 8.0 * u(rng), ax = 0.3 * u(rng),
                   ay = 1.5 * u(rng);
      auto at = [&](double t, double p, double v, double a) { return p + v * t + 0.5 * a * t * t; };
      for (int h = 0; h < kH; ++h) {
        const double t = (h - (kH - 1)) * dt;
        w.input(h, n, kPx) = static_cast<float>(at(t, x0, vx, ax) + noise(rng));
        w.input(h, n, kPy) = static_cast<float>(at(t, y0, vy, ay) + noise(rng));
        w.input(h, n, kVx) = static_cast<float>(vx + ax * t);
        w.input(h, n, kVy) = static_cast<float>(vy + ay * t);
        w.input(h, n, kAx) = static_cast<float>(ax);
        w.input(h, n, kAy) = static_cast<float>(ay);
        w.history_truth[(h * kN + n) * 2 + 0] = static_cast<float>(at(t, x0, vx, ax));
        w.history_truth[(h * kN + n) * 2 + 1] = static_cast<float>(at(t, y0, vy, ay));
      }
      for (int k = 0; k < kL; ++k) {
        const double t = (k + 1) * dt;
        w.target(k, n, 0) = static_cast<float>(at(t, x0, vx, ax));
        w.target(k, n, 1) = static_cast<float>(at(t, y0, vy, ay));
      }
    }
    out.push_back(std::move(w));
  }
  return out;
}

ModelConfig configFor(const std::string& model) {
  ModelConfig c;
  c.model = model;
  c.history = kH;
  c.horizon = kL;
  c.agents = kN;
  c.features = featureCount(kN);
  c.feature_mean.assign(c.features, 0.0f);
  c.feature_std.assign(c.features, 10.0f);
  return c;
}

std::vector<const SceneWindow*> pointers(const std::vector<SceneWindow>& v) {
  std::vector<const SceneWindow*> p;
  for (const auto& w : v) p.push_back(&w);
  return p;
}

class LossFalls : public ::testing::TestWithParam<std::string> {};

TEST_P(LossFalls, WithinAFewDozenAdamSteps) {
  torch::manual_seed(2);
  setThreads(1);
  const ModelConfig cfg = configFor(GetParam());
  auto model = makeLearnedModel(cfg);
  const auto windows = motionWindows(32, 4);
  const BatchTensors b = toTensors(pointers(windows), cfg);
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(1e-2).betas({0.9, 0.99}));
  model->train();
  double first = 0, last = 0;
  for (int step = 0; step < 40; ++step) {
    opt.zero_grad();
    torch::Tensor loss = model->loss(b, 0);
    if (step == 0) first = loss.item<double>();
    last = loss.item<double>();
    loss.backward();
    torch::nn::utils::clip_grad_norm_(model->parameters(), 5.0);
    opt.step();
  }
  EXPECT_LT(last, 0.5 * first) << GetParam() << ": loss " << first << " -> " << last;
}

INSTANTIATE_TEST_SUITE_P(AllLearnedModels, LossFalls,
                         ::testing::Values("iaknn", "iaknn-nofl", "v-lstm", "s-lstm", "cs-lstm"));

// Writes train.h5 / val.h5 of these windows the way `iaknn generate` does.
void writeTrainVal(const std::filesystem::path& dir, const std::vector<SceneWindow>& train,
                   const std::vector<SceneWindow>& val) {
  WindowSpec spec;
  spec.history_frames = kH;
  spec.horizon_frames = kL;
  spec.agents = kN;
  writeDataset(dir / "train.h5", train, spec, {{"software_version", "test"}});
  writeDataset(dir / "val.h5", val, spec, {{"software_version", "test"}});
}

// ... of motion windows.
void writeSplits(const std::filesystem::path& dir, int train_windows = 48, int val_windows = 16,
                 std::uint64_t seed = 11) {
  writeTrainVal(dir, motionWindows(train_windows, seed), motionWindows(val_windows, seed + 1));
}

TEST(Train, IsDeterministicForASeedOnOneThread) {
  test::TempDir dir;
  writeSplits(dir.path());
  auto run = [&](std::uint64_t seed, const std::string& name) {
    TrainOptions o;
    o.model = "iaknn";
    o.data_dir = dir.path().string();
    o.out = (dir / name).string();
    o.epochs = 2;
    o.seed = seed;
    o.threads = 1;
    o.batch_size = 16;
    o.nll_weight = 1.0;
    o.state_correction = "learned";
    o.last_step_weight = 1.0;
    train(o);
    return o.out;
  };
  const auto a = run(7, "a.pt"), b = run(7, "b.pt"), c = run(8, "c.pt");
  const auto probe = motionWindows(4, 99);
  const auto pa = makePredictor(a)->predict(pointers(probe));
  const auto pb = makePredictor(b)->predict(pointers(probe));
  const auto pc = makePredictor(c)->predict(pointers(probe));
  EXPECT_EQ(pa.mean, pb.mean);
  EXPECT_EQ(pa.cov, pb.cov);
  EXPECT_NE(pa.mean, pc.mean);
  const Checkpoint ck = loadCheckpoint(a);
  EXPECT_EQ(ck.config.state_correction, "learned");
  EXPECT_EQ(ck.config.last_step_weight, 1.0);
  const auto info = nlohmann::json::parse(ck.train_info);
  EXPECT_EQ(info["seed"].get<int>(), 7);
  EXPECT_TRUE(info["recalibrate_bn"].get<bool>());
}

// --resume continues a run from the state its last epoch left: 3 epochs in
// one go and 1 epoch, then --resume to 3, give the same weights to the bit
// (optimiser moments, shuffling and dropout generators restored), on an
// in-memory and a streamed split. A changed option or a finished
// checkpoint is refused.
TEST(Train, ResumeContinuesARunExactlyAsIfUninterrupted) {
  test::TempDir dir, big;
  writeSplits(dir.path());
  writeSplits(big.path(), 4200, 50, 21);
  auto options = [&](const test::TempDir& data, const std::string& model, const std::string& name,
                     int epochs, std::int64_t memory_mb) {
    TrainOptions o;
    o.model = model;
    o.data_dir = data.path().string();
    o.out = (data / name).string();
    o.epochs = epochs;
    o.seed = 5;
    o.threads = 1;
    o.batch_size = model == "iaknn" ? 16 : 500;
    o.patience = 100;
    o.memory_mb = memory_mb;
    o.nll_weight = model == "iaknn" ? 1.0 : 0.0;
    // Mirrored windows are drawn from (seed, epoch, place), not a generator.
    o.augment = model == "iaknn" ? "none" : "mirror";
    return o;
  };
  const auto probe = motionWindows(4, 99);
  // In memory (IaKNN, 3 epochs) and streamed in blocks (NoFL under 1 MiB,
  // 2 epochs, --augment mirror).
  for (const bool streamed : {false, true}) {
    SCOPED_TRACE(streamed ? "streamed" : "in memory");
    const test::TempDir& data = streamed ? big : dir;
    const std::string model = streamed ? "iaknn-nofl" : "iaknn";
    const int epochs = streamed ? 2 : 3;
    const std::int64_t memory_mb = streamed ? 1 : 4096;
    train(options(data, model, "whole.pt", epochs, memory_mb));
    train(options(data, model, "part.pt", 1, memory_mb));
    TrainOptions more = options(data, model, "part.pt", epochs, memory_mb);
    more.resume = (data / "part.pt.state").string();
    EXPECT_EQ(train(more).epochs_run, epochs);
    const auto whole = makePredictor((data / "whole.pt").string())->predict(pointers(probe));
    const auto part = makePredictor((data / "part.pt").string())->predict(pointers(probe));
    EXPECT_EQ(whole.mean, part.mean);
    EXPECT_EQ(whole.cov, part.cov);
    const auto a = nlohmann::json::parse(loadCheckpoint((data / "whole.pt").string()).train_info);
    const auto b = nlohmann::json::parse(loadCheckpoint((data / "part.pt").string()).train_info);
    EXPECT_EQ(a["history"], b["history"]);
  }
  auto options_small = [&](const std::string& name, int epochs, std::int64_t memory_mb) {
    return options(dir, "iaknn", name, epochs, memory_mb);
  };
  TrainOptions other = options_small("other.pt", 3, 4096);
  other.lr = 3e-4;
  other.resume = (dir / "part.pt.state").string();
  try {
    train(other);
    ADD_FAILURE() << "a changed learning rate was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("lr"), std::string::npos) << e.what();
  }
  TrainOptions finished = options_small("f.pt", 3, 4096);
  finished.resume = (dir / "whole.pt").string();
  try {
    train(finished);
    ADD_FAILURE() << "a finished checkpoint was accepted as a training state";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--init"), std::string::npos) << e.what();
  }
}

// --augment mirror: on windows whose histories are mirror-symmetric in
// distribution but whose futures all drift right (a lateral acceleration
// the history does not show), a model trained without it learns the drift,
// and one trained with it learns none (half its windows drift left). The
// choice is recorded; an unknown one is refused.
TEST(Train, MirrorAugmentationMakesALateralBiasSymmetric) {
  constexpr double kDrift = 3.0;  // m/s^2, to the right, future only
  const auto drifting = [](int count, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::uniform_int_distribution<int> lane(-1, 1);
    std::vector<SceneWindow> out;
    for (int i = 0; i < count; ++i) {
      SceneWindow w = test::blankWindow(kH, kL, kN);
      w.agent_ids = {i, 1000 + i, 2000 + i};
      // Neighbours in the builder's order: by lane, then along the road.
      std::vector<std::pair<int, double>> at = {{0, 0.0}};
      for (int n = 1; n < kN; ++n) at.emplace_back(lane(rng), 20.0 * u(rng));
      std::sort(at.begin() + 1, at.end());
      for (int n = 0; n < kN; ++n) {
        const double x0 = 3.7 * at[n].first + 0.3 * u(rng), y0 = at[n].second;
        const double vy = 20.0 + 5.0 * u(rng);
        for (int h = 0; h < kH; ++h) {
          const double t = (h - (kH - 1)) * 0.1;
          w.input(h, n, kPx) = static_cast<float>(x0);
          w.input(h, n, kPy) = static_cast<float>(y0 + vy * t);
          w.input(h, n, kVy) = static_cast<float>(vy);
          w.history_truth[(h * kN + n) * 2] = static_cast<float>(x0);
          w.history_truth[(h * kN + n) * 2 + 1] = static_cast<float>(y0 + vy * t);
        }
        for (int k = 0; k < kL; ++k) {
          const double t = (k + 1) * 0.1;
          w.target(k, n, 0) = static_cast<float>(x0 + 0.5 * kDrift * t * t);
          w.target(k, n, 1) = static_cast<float>(y0 + vy * t);
        }
      }
      out.push_back(std::move(w));
    }
    return out;
  };
  test::TempDir dir;
  writeTrainVal(dir.path(), drifting(400, 31), drifting(50, 32));
  const auto probe = drifting(64, 33);
  const double end_m = 0.5 * kDrift * (kL * 0.1) * (kL * 0.1);
  auto hostEnd = [&](const std::string& augment) {
    TrainOptions o;
    o.model = "iaknn-nofl";
    o.data_dir = dir.path().string();
    o.out = (dir / (augment + ".pt")).string();
    o.epochs = 12;
    o.patience = 100;
    o.seed = 4;
    o.threads = 1;
    o.batch_size = 32;
    o.hidden = 16;
    o.dropout = 0.0;
    o.lr = 3e-3;
    o.augment = augment;
    train(o);
    EXPECT_EQ(nlohmann::json::parse(loadCheckpoint(o.out).train_info)["augment"], augment);
    const Predictions p = makePredictor(o.out)->predict(pointers(probe));
    double sum = 0;
    for (int b = 0; b < p.batch; ++b)
      sum += p.meanAt(b, kL - 1, 0, 0) - probe[b].input(kH - 1, 0, kPx);
    return sum / static_cast<double>(probe.size());
  };
  const double plain = hostEnd("none"), mirrored = hostEnd("mirror");
  EXPECT_GT(plain, 0.6 * end_m) << "drift at the horizon " << end_m << " m";
  EXPECT_LT(std::abs(mirrored), 0.2 * end_m) << "drift at the horizon " << end_m << " m";
  TrainOptions bad;
  bad.model = "iaknn-nofl";
  bad.data_dir = dir.path().string();
  bad.out = (dir / "bad.pt").string();
  bad.augment = "flip";
  EXPECT_NE(test::inputErrorOf([&] { train(bad); }).find("allowed: none, mirror"),
            std::string::npos);
}

// --init fine-tunes: the start is the given weights (zero epochs of
// training would change nothing; a fine-tune at a tiny learning rate stays
// close to them, far closer than a fresh model), the configuration and
// normalisation are the checkpoint's even when the options say otherwise,
// and the checkpoint records where it started. CS-LSTM's loss schedule goes
// on from the initial run's epochs.
TEST(Train, InitFineTunesFromTheGivenWeights) {
  test::TempDir dir;
  writeSplits(dir.path());
  TrainOptions base;
  base.model = "iaknn-nofl";
  base.data_dir = dir.path().string();
  base.out = (dir / "base.pt").string();
  base.epochs = 2;
  base.seed = 5;
  base.threads = 1;
  base.batch_size = 16;
  base.hidden = 16;
  train(base);
  TrainOptions tune = base;
  tune.out = (dir / "tuned.pt").string();
  tune.init = base.out;
  tune.epochs = 1;
  tune.lr = 1e-7;
  tune.hidden = 32;  // ignored: the architecture is the checkpoint's
  tune.seed = 9;
  train(tune);
  TrainOptions fresh = tune;
  fresh.init.clear();
  fresh.hidden = 16;
  fresh.out = (dir / "fresh.pt").string();
  train(fresh);
  const auto probe = motionWindows(8, 99);
  const auto pb = makePredictor(base.out)->predict(pointers(probe));
  const auto pt = makePredictor(tune.out)->predict(pointers(probe));
  const auto pf = makePredictor(fresh.out)->predict(pointers(probe));
  double d_tuned = 0, d_fresh = 0;
  for (std::size_t i = 0; i < pb.mean.size(); ++i) {
    d_tuned = std::max(d_tuned, double(std::abs(pt.mean[i] - pb.mean[i])));
    d_fresh = std::max(d_fresh, double(std::abs(pf.mean[i] - pb.mean[i])));
  }
  EXPECT_LT(d_tuned, 0.05);
  EXPECT_GT(d_fresh, 20 * d_tuned);
  const Checkpoint ck = loadCheckpoint(tune.out);
  EXPECT_EQ(ck.config.encoder_hidden, 16);
  EXPECT_EQ(ck.config.feature_mean, loadCheckpoint(base.out).config.feature_mean);
  const auto info = nlohmann::json::parse(ck.train_info);
  EXPECT_EQ(info["start"]["init"], base.out);
  EXPECT_EQ(info["start"]["init_checksum"], loadCheckpoint(base.out).checksum);
  EXPECT_EQ(info["start"]["loss_epoch_offset"], 2);
  EXPECT_EQ(info["seed"], 9);
  EXPECT_EQ(info["history"][0]["epoch"], 0);  // the initial weights, validated
  // Without batch-norm recalibration, that first validation loss is the
  // checkpoint's own: the one its run recorded for the weights it kept.
  TrainOptions same = tune;
  same.out = (dir / "same.pt").string();
  same.recalibrate_bn = false;
  train(same);
  const auto same_info = nlohmann::json::parse(loadCheckpoint(same.out).train_info);
  const auto base_info = nlohmann::json::parse(loadCheckpoint(base.out).train_info);
  EXPECT_DOUBLE_EQ(same_info["history"][0]["val_loss"].get<double>(),
                   base_info["best_val_loss"].get<double>());
  // A fine-tune that never beats its start on validation gives the start
  // back: at a learning rate far too large, every epoch is worse.
  TrainOptions wild = tune;
  wild.out = (dir / "wild.pt").string();
  wild.lr = 0.3;
  train(wild);
  const auto wild_info = nlohmann::json::parse(loadCheckpoint(wild.out).train_info);
  for (std::size_t e = 1; e < wild_info["history"].size(); ++e) {
    EXPECT_GT(wild_info["history"][e]["val_loss"].get<double>(),
              wild_info["history"][0]["val_loss"].get<double>());
  }
  const auto pw = makePredictor(wild.out)->predict(pointers(probe));
  for (std::size_t i = 0; i < pb.mean.size(); ++i) ASSERT_NEAR(pw.mean[i], pb.mean[i], 1e-4) << i;
  TrainOptions wrong = tune;
  wrong.model = "iaknn";
  EXPECT_THROW(train(wrong), InputError);
}

// --target observed trains against what the sensor reported: the same run
// as on a file whose truth is those reports (future and history alike),
// and not the run against the truth.
TEST(Train, ObservedTargetsTrainAsIfTheReportsWereTheTruth) {
  WindowSpec spec;
  spec.history_frames = kH;
  spec.horizon_frames = kL;
  spec.agents = kN;
  const auto reported = [](std::vector<SceneWindow> ws) {
    for (SceneWindow& w : ws) {
      w.targets_observed = w.targets;
      for (std::size_t i = 1; i < w.targets_observed.size(); i += 2) w.targets_observed[i] += 0.7f;
    }
    return ws;
  };
  const auto asTruth = [](std::vector<SceneWindow> ws) {
    for (SceneWindow& w : ws) {
      w.targets = w.targets_observed;
      w.targets_observed.clear();
      for (int h = 0; h < w.history; ++h) {
        for (int n = 0; n < w.agents; ++n) {
          if (!w.input_mask[h * w.agents + n]) continue;
          w.history_truth[(h * w.agents + n) * 2] = w.input(h, n, kPx);
          w.history_truth[(h * w.agents + n) * 2 + 1] = w.input(h, n, kPy);
        }
      }
    }
    return ws;
  };
  test::TempDir dir;
  const std::filesystem::path seen = dir / "seen", truth = dir / "truth", old = dir / "old";
  for (const auto& d : {seen, truth, old}) std::filesystem::create_directories(d);
  const auto train_w = reported(motionWindows(48, 11)), val_w = reported(motionWindows(16, 12));
  writeDataset(seen / "train.h5", train_w, spec, {});
  writeDataset(seen / "val.h5", val_w, spec, {});
  writeDataset(truth / "train.h5", asTruth(train_w), spec, {});
  writeDataset(truth / "val.h5", asTruth(val_w), spec, {});
  writeSplits(old);
  TrainOptions o;
  o.model = "iaknn-nofl";
  o.epochs = 2;
  o.threads = 1;
  o.batch_size = 16;
  o.hidden = 16;
  const auto run = [&](const std::filesystem::path& data, const std::string& target) {
    TrainOptions r = o;
    r.data_dir = data.string();
    r.target = target;
    r.out = (dir / (data.filename().string() + "-" + target + ".pt")).string();
    train(r);
    return nlohmann::json::parse(loadCheckpoint(r.out).train_info);
  };
  const auto observed = run(seen, "observed");
  const auto as_truth = run(truth, "truth");
  const auto against_truth = run(seen, "truth");
  EXPECT_EQ(observed["target"], "observed");
  ASSERT_EQ(observed["history"].size(), as_truth["history"].size());
  for (std::size_t e = 0; e < observed["history"].size(); ++e) {
    EXPECT_EQ(observed["history"][e]["val_loss"], as_truth["history"][e]["val_loss"]) << e;
    EXPECT_EQ(observed["history"][e]["train_loss"], as_truth["history"][e]["train_loss"]) << e;
  }
  EXPECT_NE(observed["history"][0]["val_loss"], against_truth["history"][0]["val_loss"]);
  // A file from before targets_observed existed is refused, by name.
  TrainOptions r = o;
  r.data_dir = old.string();
  r.target = "observed";
  r.out = (dir / "old.pt").string();
  const std::string message = test::inputErrorOf([&] { train(r); });
  EXPECT_NE(message.find("targets_observed"), std::string::npos) << message;
  EXPECT_NE(message.find((old / "train.h5").string()), std::string::npos) << message;
  r.target = "future";
  EXPECT_NE(test::inputErrorOf([&] { train(r); }).find("allowed: truth, observed"),
            std::string::npos);
}

// A training split larger than --memory-mb is streamed: 5,000 windows in
// two 4,096-window blocks under a 1 MiB budget. Every window is trained on
// once an epoch (the reported count), validation streams too, the run is
// deterministic for its seed, and the model learns.
TEST(Train, AStreamedSplitTrainsDeterministicallyOnEveryWindow) {
  test::TempDir dir;
  writeSplits(dir.path(), 5000, 1000, 21);
  auto run = [&](const std::string& name, std::int64_t memory_mb) {
    TrainOptions o;
    o.model = "iaknn-nofl";
    o.data_dir = dir.path().string();
    o.out = (dir / name).string();
    o.epochs = 2;
    o.seed = 3;
    o.threads = 1;
    o.batch_size = 250;
    o.memory_mb = memory_mb;
    const TrainReport r = train(o);
    EXPECT_EQ(r.train_windows, 5000);
    EXPECT_EQ(r.val_windows, 1000);
    const auto info = nlohmann::json::parse(loadCheckpoint(o.out).train_info);
    EXPECT_LT(info["history"][1]["train_loss"].get<double>(),
              info["history"][0]["train_loss"].get<double>());
    return o.out;
  };
  const auto a = run("a.pt", 1), b = run("b.pt", 1), whole = run("whole.pt", 4096);
  const auto probe = motionWindows(4, 99);
  const auto pa = makePredictor(a)->predict(pointers(probe));
  EXPECT_EQ(pa.mean, makePredictor(b)->predict(pointers(probe)).mean);
  // In memory the windows are shuffled globally: another order, another model.
  EXPECT_NE(pa.mean, makePredictor(whole)->predict(pointers(probe)).mean);
}

// The fused filter step (hand-written backward) trains the same IaKNN as
// autograd through the tensor algebra, to float rounding; the choice is
// recorded, and an unknown one refused.
TEST(Train, FusedAndReferenceFilterBackwardTrainTheSameModel) {
  test::TempDir dir;
  writeSplits(dir.path());
  auto run = [&](const std::string& backward, const std::string& name) {
    TrainOptions o;
    o.model = "iaknn";
    o.data_dir = dir.path().string();
    o.out = (dir / name).string();
    o.epochs = 2;
    o.seed = 7;
    o.threads = 1;
    o.batch_size = 16;
    o.nll_weight = 1.0;
    o.noise_input = "innovation";
    o.filter_backward = backward;
    train(o);
    return o.out;
  };
  const auto fused = run("fused", "f.pt"), reference = run("reference", "r.pt");
  const auto probe = motionWindows(4, 99);
  const auto pf = makePredictor(fused)->predict(pointers(probe));
  const auto pr = makePredictor(reference)->predict(pointers(probe));
  ASSERT_EQ(pf.mean.size(), pr.mean.size());
  double worst = 0.0, scale = 0.0;
  for (size_t i = 0; i < pr.mean.size(); ++i) {
    worst = std::max(worst, static_cast<double>(std::abs(pf.mean[i] - pr.mean[i])));
    scale = std::max(scale, static_cast<double>(std::abs(pr.mean[i])));
  }
  EXPECT_GT(scale, 1.0);
  // Not bit-identical (so the option reached the filter), equal to rounding
  // (measured: 9.5e-7 m of 47.9 m).
  EXPECT_GT(worst, 0.0);
  EXPECT_LT(worst, 1e-6 * scale);
  EXPECT_EQ(nlohmann::json::parse(loadCheckpoint(fused).train_info)["filter_backward"], "fused");
  EXPECT_EQ(nlohmann::json::parse(loadCheckpoint(reference).train_info)["filter_backward"],
            "reference");
  const std::string msg = test::inputErrorOf([&] { run("autograd", "x.pt"); });
  EXPECT_NE(msg.find("filter_backward"), std::string::npos) << msg;
  EXPECT_NE(msg.find("fused, reference"), std::string::npos) << msg;
  EXPECT_FALSE(std::filesystem::exists(dir / "x.pt"));
}

// A configuration the checkpoint loader would refuse is refused before
// training, not written: more filter steps than the data has frames.
TEST(Train, RefusesMoreFilterStepsThanHistoryFrames) {
  test::TempDir dir;
  writeSplits(dir.path());
  TrainOptions o;
  o.model = "iaknn";
  o.data_dir = dir.path().string();
  o.out = (dir / "k.pt").string();
  o.epochs = 1;
  o.threads = 1;
  o.filter_steps = kH + 1;
  const std::string msg = test::inputErrorOf([&] { train(o); });
  EXPECT_NE(
      msg.find("filter_steps 7 is not allowed; allowed: 0 (every history frame) to history (6)"),
      std::string::npos)
      << msg;
  EXPECT_FALSE(std::filesystem::exists(o.out));
}

// After recalibration, inference (eval mode) normalises with the statistics
// that the training windows have with dropout off.
TEST(Train, BatchNormRecalibrationMatchesTheInferenceStatistics) {
  torch::manual_seed(5);
  setThreads(1);
  const ModelConfig cfg = configFor("iaknn-nofl");
  auto model = makeLearnedModel(cfg);
  const auto windows = motionWindows(256, 6);
  const BatchTensors b = toTensors(pointers(windows), cfg);
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(1e-2));
  model->train();
  for (int step = 0; step < 5; ++step) {  // running averages gathered with dropout on
    opt.zero_grad();
    model->loss(b, 0).backward();
    opt.step();
  }
  torch::NoGradGuard g;
  // Reference: batch statistics of all windows, dropout off.
  model->train();
  for (auto& m : model->modules(false)) {
    if (m->as<torch::nn::Dropout>() != nullptr) m->eval();
  }
  const torch::Tensor ref = model->predict(b).mean;
  model->eval();
  const double before = (model->predict(b).mean - ref).abs().max().item<double>();
  recalibrateBatchNorm(*model, windows, cfg, 256, 256);
  const double after = (model->predict(b).mean - ref).abs().max().item<double>();
  EXPECT_GT(before, 0.05);
  // Left over: the running variance is the unbiased one (n / (n - 1)).
  EXPECT_LT(after, 0.02 * before) << before << " -> " << after;
}

TEST(StateCorrection, ShiftsTheMotionLayerStartExactly) {
  torch::manual_seed(9);
  ModelConfig cfg = configFor("iaknn-nofl");
  cfg.state_correction = "learned";
  IaknnModel model(cfg, /*use_filter=*/false);
  model.eval();
  torch::NoGradGuard g;
  const auto windows = motionWindows(3, 8);
  const BatchTensors b = toTensors(pointers(windows), cfg);
  const torch::Tensor p0 = model.predict(b).mean;  // correction starts at zero
  // Bias of the head: (δpx, δpy, δvx, δvy) per agent; set agent 1's.
  torch::Tensor bias;
  for (auto& p : model.named_parameters()) {
    if (p.key() == "interaction.correction.bias") bias = p.value();
  }
  ASSERT_TRUE(bias.defined());
  const double dpx = 0.3, dpy = -0.2, dvx = 0.5, dvy = 1.5;
  bias.narrow(0, 4, 4).copy_(torch::tensor({dpx, dpy, dvx, dvy}));
  const torch::Tensor d = model.predict(b).mean - p0;  // [B, L, N, 2]
  for (int k = 0; k < kL; ++k) {
    const double t = (k + 1) * cfg.dt_s;
    const torch::Tensor dk = d.select(1, k);
    EXPECT_NEAR(dk.select(1, 1).select(-1, 0).abs().max().item<double>(), dpx + dvx * t, 1e-4) << k;
    EXPECT_NEAR(dk.select(1, 1).select(-1, 1).max().item<double>(), dpy + dvy * t, 1e-4) << k;
    EXPECT_NEAR(dk.select(1, 1).select(-1, 1).min().item<double>(), dpy + dvy * t, 1e-4) << k;
    EXPECT_LT(dk.select(1, 0).abs().max().item<double>(), 1e-5);  // other agents untouched
    EXPECT_LT(dk.select(1, 2).abs().max().item<double>(), 1e-5);
  }
}

// IaKNN with filter_steps K decodes and filters only the last K history
// frames: its trajectories T are the full model's last K, to float rounding
// (the same rows through the same layers), and IaKNN-NoFL, which predicts
// from the last frame's decode alone, predicts the same for any K.
TEST(FilterSteps, DecodeTheFullModelsLastFramesAndLeaveNoFlUnchanged) {
  constexpr int kK = 2;
  const auto windows = motionWindows(4, 13);
  for (const bool filter : {true, false}) {
    SCOPED_TRACE(filter ? "iaknn" : "iaknn-nofl");
    torch::manual_seed(3);
    ModelConfig cfg = configFor(filter ? "iaknn" : "iaknn-nofl");
    cfg.state_correction = "learned";
    IaknnModel full(cfg, filter);
    cfg.filter_steps = kK;
    IaknnModel cut(cfg, filter);
    {
      torch::NoGradGuard g;
      auto dst = cut.named_parameters();
      for (const auto& p : full.named_parameters()) dst[p.key()].copy_(p.value());
      auto dst_b = cut.named_buffers();
      for (const auto& p : full.named_buffers()) dst_b[p.key()].copy_(p.value());
    }
    full.eval();
    cut.eval();
    torch::NoGradGuard g;
    const BatchTensors b = toTensors(pointers(windows), cfg);
    const IaknnModel::Run rf = full.run(b), rk = cut.run(b);
    ASSERT_EQ(rk.traj_p.size(1), kK);
    EXPECT_LT((rk.traj_p - rf.traj_p.narrow(1, kH - kK, kK)).abs().max().item<double>(), 1e-5);
    const torch::Tensor pf = full.predict(b).mean, pk = cut.predict(b).mean;
    ASSERT_EQ(pk.sizes(), pf.sizes());
    if (filter) {
      EXPECT_EQ(rk.filt_p.size(1), kK);
      EXPECT_TRUE(torch::isfinite(pk).all().item<bool>());
    } else {
      EXPECT_LT((pk - pf).abs().max().item<double>(), 1e-5);
    }
  }
  // Training through K steps: the loss is finite and reaches LSTM_R.
  torch::manual_seed(4);
  ModelConfig cfg = configFor("iaknn");
  cfg.filter_steps = kK;
  IaknnModel m(cfg, true);
  m.train();
  m.loss(toTensors(pointers(windows), cfg), 0).backward();
  double grad_r = 0;
  for (const auto& p : m.named_parameters()) {
    if (p.key().find("filter.lstm_r") == 0 && p.value().grad().defined()) {
      grad_r += p.value().grad().abs().sum().item<double>();
    }
  }
  EXPECT_GT(grad_r, 0.0);
}

TEST(ModelConfigJson, CheckpointsWithoutTheNewerFieldsLoadWithThePapersDefaults) {
  ModelConfig c = configFor("iaknn");
  auto j = nlohmann::json::parse(toJson(c));
  j.erase("state_correction");
  j.erase("last_step_weight");
  j.erase("noise_input");
  j.erase("filter_steps");
  const ModelConfig back = modelConfigFromJson(j.dump());
  EXPECT_EQ(back.filter_steps, 0);
  EXPECT_EQ(back.state_correction, "none");
  EXPECT_EQ(back.last_step_weight, 0.0);
  EXPECT_EQ(back.noise_input, "trajectory");
  j["noise_input"] = "innovation";
  EXPECT_EQ(modelConfigFromJson(j.dump()).noise_input, "innovation");
  j["noise_input"] = "tea leaves";
  std::string msg = test::inputErrorOf([&] { modelConfigFromJson(j.dump()); });
  EXPECT_NE(msg.find("trajectory, innovation"), std::string::npos) << msg;
  j["noise_input"] = "trajectory";
  j["filter_steps"] = kH + 1;
  msg = test::inputErrorOf([&] { modelConfigFromJson(j.dump()); });
  EXPECT_NE(msg.find("0 (every history frame) to history (6)"), std::string::npos) << msg;
  j["filter_steps"] = kH;
  EXPECT_EQ(modelConfigFromJson(j.dump()).filter_steps, kH);
  j["state_correction"] = "magic";
  msg = test::inputErrorOf([&] { modelConfigFromJson(j.dump()); });
  EXPECT_NE(msg.find("none, learned"), std::string::npos) << msg;
}

}  // namespace
}  // namespace iaknn::predictor
