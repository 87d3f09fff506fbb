#include "predictor/checkpoint.h"

#include <unistd.h>

#include <filesystem>
#include <map>
#include <vector>

#include "core/error.h"
#include "core/scene_window.h"

namespace iaknn::predictor {

void saveCheckpoint(const std::string& path, const Checkpoint& c) {
  torch::serialize::OutputArchive archive;
  c.model->save(archive);
  archive.write("iaknn.config", c10::IValue(toJson(c.config)));
  archive.write("iaknn.data_card", c10::IValue(c.data_card));
  archive.write("iaknn.train_info", c10::IValue(c.train_info));
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  try {
    archive.save_to(tmp);
  } catch (const c10::Error& e) {
    throw InputError("cannot write checkpoint '" + path + "': " + e.what_without_backtrace());
  }
  std::filesystem::rename(tmp, path);
}

Checkpoint loadCheckpoint(const std::string& path) {
  if (!std::filesystem::exists(path)) throw InputError("checkpoint '" + path + "' does not exist");
  Checkpoint c;
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(path);
    c10::IValue v;
    if (!archive.try_read("iaknn.config", v)) {
      throw InputError("'" + path + "' is a torch archive but not an iaknn checkpoint (no iaknn.config)");
    }
    c.config = modelConfigFromJson(v.toStringRef());
    if (c.config.feature_layout_version != kFeatureLayoutVersion) {
      throw InputError("checkpoint '" + path + "' uses feature layout v" +
                       std::to_string(c.config.feature_layout_version) + "; this build reads v" +
                       std::to_string(kFeatureLayoutVersion) + " (retrain it)");
    }
    if (archive.try_read("iaknn.data_card", v)) c.data_card = v.toStringRef();
    if (archive.try_read("iaknn.train_info", v)) c.train_info = v.toStringRef();
    c.model = makeLearnedModel(c.config);
    // torch's archive replaces a tensor of another shape without a word, so
    // check every parameter and buffer against the configured model.
    std::map<std::string, std::vector<int64_t>> expected;
    for (const auto& p : c.model->named_parameters()) expected[p.key()] = p.value().sizes().vec();
    for (const auto& b : c.model->named_buffers()) expected[b.key()] = b.value().sizes().vec();
    c.model->load(archive);
    auto check = [&](const std::string& name, const torch::Tensor& t) {
      const auto it = expected.find(name);
      if (it != expected.end() && it->second != t.sizes().vec()) {
        throw InputError("checkpoint '" + path + "': tensor '" + name + "' has shape " + c10::str(t.sizes()) +
                         " but its configuration (" + c.config.model + ") needs " + c10::str(c10::IntArrayRef(it->second)));
      }
    };
    for (const auto& p : c.model->named_parameters()) check(p.key(), p.value());
    for (const auto& b : c.model->named_buffers()) check(b.key(), b.value());
  } catch (const InputError&) {
    throw;
  } catch (const c10::Error& e) {
    throw InputError("checkpoint '" + path + "' cannot be read (corrupt or not a torch archive): " +
                     e.what_without_backtrace());
  } catch (const std::exception& e) {
    throw InputError("checkpoint '" + path + "' cannot be read: " + std::string(e.what()));
  }
  c.model->eval();
  return c;
}

}  // namespace iaknn::predictor
