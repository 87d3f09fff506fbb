#include "predictor/model_config.h"

#include <nlohmann/json.hpp>

#include "core/error.h"

namespace iaknn::predictor {

std::string toJson(const ModelConfig& c) {
  nlohmann::json j = {{"model", c.model},
                      {"history", c.history},
                      {"horizon", c.horizon},
                      {"agents", c.agents},
                      {"features", c.features},
                      {"dt_s", c.dt_s},
                      {"feature_layout_version", c.feature_layout_version},
                      {"feature_mean", c.feature_mean},
                      {"feature_std", c.feature_std},
                      {"conv_channels", c.conv_channels},
                      {"mixer_size", c.mixer_size},
                      {"encoder_hidden", c.encoder_hidden},
                      {"decoder_hidden", c.decoder_hidden},
                      {"noise_hidden", c.noise_hidden},
                      {"dropout", c.dropout},
                      {"nll_weight", c.nll_weight},
                      {"control", c.control},
                      {"state_correction", c.state_correction},
                      {"last_step_weight", c.last_step_weight},
                      {"noise_input", c.noise_input},
                      {"filter_steps", c.filter_steps}};
  return j.dump();
}

void validate(const ModelConfig& c) {
  if (c.control != "measured" && c.control != "none") {
    throw InputError("model config: control '" + c.control +
                     "' is not allowed; allowed: measured, none");
  }
  if (c.state_correction != "none" && c.state_correction != "learned") {
    throw InputError("model config: state_correction '" + c.state_correction +
                     "' is not allowed; allowed: none, learned");
  }
  if (c.noise_input != "trajectory" && c.noise_input != "innovation") {
    throw InputError("model config: noise_input '" + c.noise_input +
                     "' is not allowed; allowed: trajectory, innovation");
  }
  if (c.filter_steps < 0 || c.filter_steps > c.history) {
    throw InputError("model config: filter_steps " + std::to_string(c.filter_steps) +
                     " is not allowed; allowed: 0 (every history frame) to history (" +
                     std::to_string(c.history) + ")");
  }
  if (c.encoder_hidden <= 0 || c.decoder_hidden != c.encoder_hidden || c.dropout < 0 ||
      c.dropout >= 1) {
    throw InputError(
        "model config: encoder_hidden must equal decoder_hidden (> 0) and dropout lie in [0, 1)");
  }
  if (static_cast<int>(c.feature_mean.size()) != c.features ||
      static_cast<int>(c.feature_std.size()) != c.features) {
    throw InputError("model config: feature normalisation has the wrong length");
  }
}

std::string learnedModelName(const ModelConfig& c) {
  const bool iaknn = c.model == "iaknn" || c.model == "iaknn-nofl";  // the only users of K
  if (iaknn && c.filter_steps > 0 && c.filter_steps < c.history)
    return c.model + "-k" + std::to_string(c.filter_steps);
  return c.model;
}

ModelConfig modelConfigFromJson(const std::string& text) {
  ModelConfig c;
  try {
    const auto j = nlohmann::json::parse(text);
    c.model = j.at("model").get<std::string>();
    c.history = j.at("history").get<int>();
    c.horizon = j.at("horizon").get<int>();
    c.agents = j.at("agents").get<int>();
    c.features = j.at("features").get<int>();
    c.dt_s = j.at("dt_s").get<double>();
    c.feature_layout_version = j.at("feature_layout_version").get<int>();
    c.feature_mean = j.at("feature_mean").get<std::vector<float>>();
    c.feature_std = j.at("feature_std").get<std::vector<float>>();
    c.conv_channels = j.at("conv_channels").get<int>();
    c.mixer_size = j.at("mixer_size").get<int>();
    c.encoder_hidden = j.at("encoder_hidden").get<int>();
    c.decoder_hidden = j.at("decoder_hidden").get<int>();
    c.noise_hidden = j.at("noise_hidden").get<int>();
    c.dropout = j.at("dropout").get<double>();
    c.nll_weight = j.at("nll_weight").get<double>();
    c.control = j.value("control", std::string("measured"));
    c.state_correction = j.value("state_correction", std::string("none"));
    c.last_step_weight = j.value("last_step_weight", 0.0);
    c.noise_input = j.value("noise_input", std::string("trajectory"));
    c.filter_steps = j.value("filter_steps", 0);
  } catch (const std::exception& e) {
    throw InputError(std::string("model config is not valid: ") + e.what());
  }
  validate(c);
  return c;
}

}  // namespace iaknn::predictor
