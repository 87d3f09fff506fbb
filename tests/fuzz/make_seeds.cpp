// Writes the binary seeds of the dataset and checkpoint corpora (small on
// purpose: libFuzzer mutates faster on kilobytes than on megabytes):
//   make_seeds DIR  ->  DIR/dataset/tiny.h5, DIR/checkpoint/{iaknn-tiny.pt,cv-kf.json}
#include <torch/torch.h>

#include <filesystem>
#include <string>

#include "core/dataset.h"
#include "predictor/baselines.h"
#include "predictor/checkpoint.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const std::filesystem::path dir(argv[1]);
  std::filesystem::create_directories(dir / "dataset");
  std::filesystem::create_directories(dir / "checkpoint");
  iaknn::WindowSpec spec;
  spec.history_frames = 3;
  spec.horizon_frames = 2;
  spec.agents = 2;
  std::vector<iaknn::SceneWindow> ws(2);
  for (int i = 0; i < 2; ++i) {
    auto& w = ws[i];
    w.history = 3, w.horizon = 2, w.agents = 2, w.features = iaknn::featureCount(2);
    w.inputs.assign(3 * 2 * w.features, 0.5f * i);
    w.input_mask.assign(3 * 2, 1);
    w.history_truth.assign(3 * 2 * 2, 1.0f);
    w.targets.assign(2 * 2 * 2, 2.0f);
    w.target_mask.assign(2 * 2, 1);
    w.agent_ids = {7, i ? 8 : -1};
    w.agent_mask = {true, i != 0};
    w.scenario = "seed";
    w.sensor_profile = "ngsim-like";
  }
  iaknn::writeDataset(dir / "dataset" / "tiny.h5", ws, spec, {{"software_version", "seed"}});
  torch::manual_seed(1);
  iaknn::predictor::Checkpoint c;
  c.config.model = "iaknn";  // sized by its configuration (v-lstm has fixed sizes)
  c.config.history = 3;
  c.config.horizon = 2;
  c.config.agents = 2;
  c.config.features = iaknn::featureCount(2);
  c.config.encoder_hidden = c.config.decoder_hidden = 4;
  c.config.conv_channels = 4;
  c.config.mixer_size = 4;
  c.config.noise_hidden = 4;
  c.config.feature_mean.assign(c.config.features, 0.0f);
  c.config.feature_std.assign(c.config.features, 1.0f);
  c.model = iaknn::predictor::makeLearnedModel(c.config);
  iaknn::predictor::saveCheckpoint((dir / "checkpoint" / "iaknn-tiny.pt").string(), c);
  iaknn::predictor::saveCvKf((dir / "checkpoint" / "cv-kf.json").string(), {0.5, 0.01, 0.02}, "{}");
  return 0;
}
