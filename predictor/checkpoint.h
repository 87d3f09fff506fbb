#pragma once
// Checkpoint files (torch archives). Included only by predictor/*.cpp.
#include <memory>
#include <string>

#include "predictor/model_config.h"
#include "predictor/models.h"

namespace iaknn::predictor {

struct Checkpoint {
  ModelConfig config;
  std::shared_ptr<LearnedModel> model;
  std::string data_card;   // dataset.json of the training data
  std::string train_info;  // JSON: seed, epochs, losses, software version
  // Only in a trainer's `<out>.state`: the serialised state of the run
  // (predictor/trainer.cpp), empty in a finished checkpoint.
  std::string train_state;
  std::string checksum;    // "sha256:<hex>" of the file's bytes (its zip comment), verified on load
  bool checksum_missing = false;  // only with LoadOptions::allow_missing_checksum
};

struct LoadOptions {
  // Accept a checkpoint written before checksums existed (`iaknn verify
  // --upgrade` re-saves it with one); every other path refuses it.
  bool allow_missing_checksum = false;
};

// Bytes as a uint8 tensor and back: how archives carry binary blobs (an
// IValue string is pickled as text).
torch::Tensor bytesTensor(const std::string& bytes);
std::string tensorBytes(const torch::Tensor& t);

// Written atomically (temp file + rename), with its content checksum.
void saveCheckpoint(const std::string& path, const Checkpoint& c);
// InputError naming the file for a missing, corrupt, incompatible or
// checksum-failing file.
Checkpoint loadCheckpoint(const std::string& path, const LoadOptions& options = {});

}  // namespace iaknn::predictor
