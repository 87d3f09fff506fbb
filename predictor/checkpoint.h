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
};

// Written atomically (temp file + rename).
void saveCheckpoint(const std::string& path, const Checkpoint& c);
// InputError naming the file for a missing, corrupt or incompatible file.
Checkpoint loadCheckpoint(const std::string& path);

}  // namespace iaknn::predictor
