#include "predictor/checkpoint.h"

#include <unistd.h>

#include <filesystem>
#include <map>
#include <vector>

#include "core/checksum.h"
#include "core/error.h"
#include "core/scene_window.h"
#include "predictor/baselines.h"
#include "predictor/predictor.h"

namespace iaknn::predictor {

namespace {

constexpr const char* kChecksumKey = "iaknn.checksum";

// SHA-256 over everything the loader uses: the three metadata strings and
// every parameter and buffer (name, dtype, shape, bytes), in the module's
// registration order, so any flipped byte or edit changes it.
std::string contentChecksum(const LearnedModel& model, const std::string& config_json,
                            const std::string& data_card, const std::string& train_info) {
  Sha256 h;
  auto field = [&](const std::string& s) {
    const std::uint64_t n = s.size();
    h.update(&n, sizeof n).update(s);
  };
  field(config_json);
  field(data_card);
  field(train_info);
  auto tensor = [&](const std::string& name, const torch::Tensor& t) {
    field(name);
    field(std::string(c10::toString(t.scalar_type())));
    for (const auto d : t.sizes()) h.update(&d, sizeof d);
    const torch::Tensor c = t.detach().to(torch::kCPU).contiguous();
    h.update(c.data_ptr(), c.numel() * c.element_size());
  };
  for (const auto& p : model.named_parameters()) tensor(p.key(), p.value());
  for (const auto& b : model.named_buffers()) tensor(b.key(), b.value());
  return "sha256:" + h.hex();
}

}  // namespace

void saveCheckpoint(const std::string& path, const Checkpoint& c) {
  torch::serialize::OutputArchive archive;
  c.model->save(archive);
  const std::string config_json = toJson(c.config);
  archive.write("iaknn.config", c10::IValue(config_json));
  archive.write("iaknn.data_card", c10::IValue(c.data_card));
  archive.write("iaknn.train_info", c10::IValue(c.train_info));
  archive.write(kChecksumKey, c10::IValue(contentChecksum(*c.model, config_json, c.data_card, c.train_info)));
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  try {
    archive.save_to(tmp);
  } catch (const c10::Error& e) {
    throw InputError("cannot write checkpoint '" + path + "': " + e.what_without_backtrace());
  }
  std::filesystem::rename(tmp, path);
}

Checkpoint loadCheckpoint(const std::string& path, const LoadOptions& options) {
  if (!std::filesystem::exists(path)) throw InputError("checkpoint '" + path + "' does not exist");
  Checkpoint c;
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(path);
    c10::IValue v;
    if (!archive.try_read("iaknn.config", v)) {
      throw InputError("'" + path + "' is a torch archive but not an iaknn checkpoint (no iaknn.config)");
    }
    const std::string config_json = v.toStringRef();
    c.config = modelConfigFromJson(config_json);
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
    if (!archive.try_read(kChecksumKey, v) || !v.isString()) {
      if (!options.allow_missing_checksum) {
        throw InputError("checkpoint '" + path + "' carries no content checksum (written by an earlier build); " +
                         "if you trust it, add one with 'iaknn verify --upgrade " + path + "'");
      }
      c.checksum_missing = true;
    } else {
      const std::string want = v.toStringRef();
      const std::string got = contentChecksum(*c.model, config_json, c.data_card, c.train_info);
      if (got != want) {
        throw InputError("checkpoint '" + path + "': checksum mismatch: its weights and metadata hash to " +
                         got.substr(0, 23) + "..., the file records " + want.substr(0, 23) +
                         "... (flipped bytes or an edit; the checkpoint is refused)");
      }
      c.checksum = want;
    }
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

std::string verifyCheckpoint(const std::string& path, bool upgrade, bool* upgraded) {
  if (std::filesystem::path(path).extension() == ".json") return verifyCvKf(path, upgrade, upgraded);
  LoadOptions o;
  o.allow_missing_checksum = upgrade;
  Checkpoint c = loadCheckpoint(path, o);
  if (upgraded) *upgraded = c.checksum_missing;
  if (!c.checksum_missing) return c.checksum;
  saveCheckpoint(path, c);
  return loadCheckpoint(path).checksum;
}

}  // namespace iaknn::predictor
