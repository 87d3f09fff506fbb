#include "predictor/checkpoint.h"

#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <vector>

#include "core/checksum.h"
#include "core/error.h"
#include "core/scene_window.h"
#include "core/write_failure.h"
#include "predictor/baselines.h"
#include "predictor/predictor.h"

namespace iaknn::predictor {

namespace {

// The checksum is a zip comment that torch's reader accepts and ignores:
// "iaknn-sha256:<hex>" over every byte of the file before it. It is checked
// before torch parses anything, because libtorch's archive and TorchScript
// readers crash (SIGSEGV, found by tests/fuzz/fuzz_checkpoint) on some
// corrupt files instead of throwing.
constexpr char kTrailerTag[] = "iaknn-sha256:";
constexpr std::size_t kTagLen = sizeof kTrailerTag - 1;
constexpr std::size_t kTrailerLen = kTagLen + 64;
constexpr std::size_t kEocdLen = 22;  // zip end-of-central-directory record, no comment

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("checkpoint '" + path + "' cannot be opened");
  return std::string(std::istreambuf_iterator<char>(in), {});
}

bool isEocd(const std::string& b, std::size_t at) {
  return b.compare(at, 4, "PK\x05\x06", 4) == 0;
}

std::uint16_t commentLength(const std::string& b, std::size_t eocd) {
  return static_cast<std::uint16_t>(static_cast<unsigned char>(b[eocd + 20]) |
                                    (static_cast<unsigned char>(b[eocd + 21]) << 8));
}

// Adds the trailer to a file torch has just written (its zip ends with an
// EOCD record without comment).
void addTrailer(const std::string& path) {
  std::string b = readAll(path);
  if (b.size() < kEocdLen || !isEocd(b, b.size() - kEocdLen) || commentLength(b, b.size() - kEocdLen) != 0) {
    throw RuntimeFailure("checkpoint '" + path + "': torch wrote an archive without a plain zip end record");
  }
  b[b.size() - 2] = static_cast<char>(kTrailerLen & 0xff);
  b[b.size() - 1] = static_cast<char>(kTrailerLen >> 8);
  b += kTrailerTag + sha256Hex(b.data(), b.size());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  errno = 0;
  out << b;
  if (!out.flush()) throwWriteFailure(path, "checkpoint", errno, "", path);
}

// "sha256:<hex>" when the trailer is present and matches; "" when the file
// has none (an earlier build's, or cut short); InputError on a mismatch.
std::string checkTrailer(const std::string& path) {
  const std::string b = readAll(path);
  if (b.size() < kTrailerLen + kEocdLen) return "";
  const std::size_t eocd = b.size() - kTrailerLen - kEocdLen;
  if (!isEocd(b, eocd) || commentLength(b, eocd) != kTrailerLen ||
      b.compare(b.size() - kTrailerLen, kTagLen, kTrailerTag) != 0) {
    return "";
  }
  const std::string want = b.substr(b.size() - 64);
  const std::string got = sha256Hex(b.data(), b.size() - kTrailerLen);
  if (got != want) {
    throw InputError("checkpoint '" + path + "': checksum mismatch: its bytes hash to sha256:" + got.substr(0, 16) +
                     "..., the file records sha256:" + want.substr(0, 16) +
                     "... (flipped bytes or an edit; the checkpoint is refused)");
  }
  return "sha256:" + want;
}

}  // namespace

torch::Tensor bytesTensor(const std::string& bytes) {
  torch::Tensor t = torch::empty({static_cast<std::int64_t>(bytes.size())}, torch::kUInt8);
  std::copy(bytes.begin(), bytes.end(), reinterpret_cast<char*>(t.data_ptr<std::uint8_t>()));
  return t;
}

std::string tensorBytes(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kUInt8).contiguous();
  const char* p = reinterpret_cast<const char*>(c.data_ptr<std::uint8_t>());
  return std::string(p, p + c.numel());
}

void saveCheckpoint(const std::string& path, const Checkpoint& c) {
  torch::serialize::OutputArchive archive;
  c.model->save(archive);
  archive.write("iaknn.config", c10::IValue(toJson(c.config)));
  archive.write("iaknn.data_card", c10::IValue(c.data_card));
  archive.write("iaknn.train_info", c10::IValue(c.train_info));
  if (!c.train_state.empty()) archive.write("iaknn.train_state", bytesTensor(c.train_state));
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  try {
    archive.save_to(tmp);
    addTrailer(tmp);  // before the rename: a reader never sees the file without it
  } catch (const c10::Error& e) {
    // libtorch's stream writer gives no errno; a full disk is told by the
    // filesystem's free space.
    const bool full = outOfSpace(path, 0);
    const std::string message =
        full ? writeFailureMessage(path, "checkpoint", 0, e.what_without_backtrace(), tmp)
             : "cannot write checkpoint '" + path + "': " + e.what_without_backtrace();
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    if (full) throw RuntimeFailure(message);
    throw InputError(message);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
  std::filesystem::rename(tmp, path);
}

Checkpoint loadCheckpoint(const std::string& path, const LoadOptions& options) {
  if (!std::filesystem::exists(path)) throw InputError("checkpoint '" + path + "' does not exist");
  Checkpoint c;
  c.checksum = checkTrailer(path);  // before torch reads a byte
  if (c.checksum.empty()) {
    if (!options.allow_missing_checksum) {
      throw InputError("checkpoint '" + path + "' carries no checksum (cut short, or written by an earlier build); " +
                       "if you trust it, add one with 'iaknn verify --upgrade " + path + "'");
    }
    c.checksum_missing = true;
  }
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
    torch::Tensor state;
    if (archive.try_read("iaknn.train_state", state)) c.train_state = tensorBytes(state);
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
