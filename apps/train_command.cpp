// iaknn train: fit a model on generate's train/val splits.
#include <cstdio>

#include "apps/commands.h"
#include "core/error.h"
#include "predictor/predictor.h"
#include "predictor/trainer.h"

namespace iaknn::apps {

Command addTrainCommand(CLI::App& app) {
  auto o = std::make_shared<predictor::TrainOptions>();
  CLI::App* cmd = app.add_subcommand("train", "Train a model on a generated dataset (train.h5 + val.h5)");
  cmd->add_option("--model", o->model, "iaknn, iaknn-nofl, v-lstm, s-lstm, cs-lstm or cv-kf")
      ->required()
      ->check(CLI::IsMember({"iaknn", "iaknn-nofl", "v-lstm", "s-lstm", "cs-lstm", "cv-kf"}));
  cmd->add_option("--data", o->data_dir,
                  "Dataset directory (train.h5, val.h5) written by `iaknn generate` or "
                  "`iaknn ngsim-windows --split`")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--out", o->out, "Checkpoint to write (.pt; .json for cv-kf)")->required();
  cmd->add_option("--epochs", o->epochs, "Maximum epochs")->check(CLI::Range(1, 10000));
  cmd->add_option("--seed", o->seed, "Seed (weights, shuffling)");
  CLI::Option* init =
      cmd->add_option("--init", o->init,
                      "Fine-tune: start from this checkpoint's (or shipped model's) weights and "
                      "configuration, with a new optimiser at --lr for --epochs epochs");
  cmd->add_option("--resume", o->resume,
                  "Continue a run from the training state it left, OUT.state (optimiser, generators "
                  "and early-stopping record kept): after an interruption, or with more --epochs")
      ->check(CLI::ExistingFile)
      ->excludes(init);
  cmd->add_option("--batch-size", o->batch_size, "Windows per batch")->check(CLI::Range(2, 65536));
  cmd->add_option("--patience", o->patience, "Early stopping: epochs without improvement")->check(CLI::Range(1, 1000));
  cmd->add_option("--threads", o->threads, "Torch threads (0 = all cores; 1 = bit-reproducible)")->check(CLI::Range(0, 256));
  cmd->add_option("--lr", o->lr, "Adam learning rate")->check(CLI::PositiveNumber);
  cmd->add_option("--max-train-windows", o->max_train_windows, "Use at most this many training windows (0 = all)");
  cmd->add_option("--memory-mb", o->memory_mb,
                  "Decoded windows held in memory at most (MiB): a larger split is streamed in "
                  "shuffled blocks")
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{1} << 24));
  cmd->add_option("--nll-weight", o->nll_weight, "IaKNN: weight of the Gaussian NLL term")->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--control", o->control,
                  "IaKNN filter control U: measured (the paper: measured acceleration held) or none (U = 0)")
      ->check(CLI::IsMember({"measured", "none"}));
  cmd->add_option("--state-correction", o->state_correction,
                  "IaKNN(-NoFL): none (the paper: integrate from the measured state) or learned (the interaction "
                  "layer adds a learned correction to the measured position and velocity)")
      ->check(CLI::IsMember({"none", "learned"}));
  cmd->add_option("--noise-input", o->noise_input,
                  "IaKNN: LSTM_R's input, trajectory (the paper: the interaction layer's T) or innovation (also "
                  "T - S- and the measured track's one-step residuals, which carry the observation noise)")
      ->check(CLI::IsMember({"trajectory", "innovation"}));
  cmd->add_option("--last-step-weight", o->last_step_weight,
                  "IaKNN(-NoFL): extra loss weight on the last filter step, the one that predicts")
      ->check(CLI::Range(0.0, 100.0));
  cmd->add_option(
         "--filter-steps", o->filter_steps,
         "IaKNN(-NoFL): decode and filter only the last K history frames (0 = all, the paper)")
      ->check(CLI::Range(0, 1000));
  cmd->add_option("--hidden", o->hidden, "IaKNN(-NoFL): encoder and decoder LSTM size")->check(CLI::Range(4, 1024));
  cmd->add_option("--dropout", o->dropout, "IaKNN(-NoFL): dropout on the mixer")->check(CLI::Range(0.0, 0.95));
  cmd->add_option(
         "--filter-backward", o->filter_backward,
         "IaKNN: the filter step's training backward, fused (one kernel, 1.3x faster; the shipped "
         "weights) or reference (autograd through the tensor algebra; equal to float rounding)")
      ->check(CLI::IsMember(predictor::kFilterBackwards));
  cmd->add_option("--target", o->target,
                  "What the loss compares with: truth (the simulated ground truth) or observed (the "
                  "future as the sensor reported it, as in a real file)")
      ->check(CLI::IsMember(predictor::kTrainTargets));
  cmd->add_option("--augment", o->augment,
                  "Training windows: none, or mirror (half of each epoch's windows reflected "
                  "laterally, drawn from the seed; validation unchanged)")
      ->check(CLI::IsMember(predictor::kAugments));
  cmd->add_flag("!--no-bn-recalibration", o->recalibrate_bn,
               "Keep the batch-norm running averages from training instead of re-estimating them with dropout off");
  return {cmd, [o] {
            if (!o->init.empty()) o->init = predictor::checkpointPath(o->init);
            const auto r = predictor::train(*o);
            std::printf("%s: %d epochs, best val loss %.4f, %.0f windows/s (%lld train, %lld val windows); wrote %s\n",
                        o->model.c_str(), r.epochs_run, r.best_val_loss, r.windows_per_s,
                        static_cast<long long>(r.train_windows), static_cast<long long>(r.val_windows), o->out.c_str());
            return 0;
          }};
}

}  // namespace iaknn::apps
