// `iaknn verify FILE...`: checks the content checksums of checkpoints (.pt)
// and datasets (.h5) without running anything, e.g. after a download.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "core/dataset.h"
#include "core/error.h"
#include "predictor/predictor.h"

namespace iaknn::apps {
namespace {

struct VerifyArgs {
  std::vector<std::string> files;
  bool upgrade = false;
};

// Re-writes a dataset that predates checksums; the arrays and the recorded
// provenance attributes are kept.
void upgradeDataset(const std::filesystem::path& path, const std::vector<SceneWindow>& windows,
                    const DatasetInfo& info) {
  WindowSpec spec;
  spec.dt_s = info.dt_s;
  spec.history_frames = info.history;
  spec.horizon_frames = info.horizon;
  spec.agents = info.agents;
  writeDataset(path, windows, spec, info.attributes);
}

int verifyAll(const VerifyArgs& a) {
  int failed = 0;
  for (const std::string& f : a.files) {
    const std::filesystem::path p(f);
    try {
      if (p.extension() == ".pt" || p.extension() == ".json") {
        bool upgraded = false;
        const std::string sum = predictor::verifyCheckpoint(f, a.upgrade, &upgraded);
        std::printf("%-8s %s  checkpoint  %s\n", upgraded ? "UPGRADED" : "OK", f.c_str(), sum.c_str());
      } else if (p.extension() == ".h5") {
        DatasetInfo info;
        DatasetReadOptions o;
        o.allow_unverified = a.upgrade;  // a present but wrong checksum is refused regardless
        const auto windows = readDataset(p, &info, o);
        const bool upgraded = !info.verified;
        if (upgraded) {
          upgradeDataset(p, windows, info);
          readDataset(p, &info);
        }
        std::printf("%-8s %s  dataset  %lld windows, sha256 of the file and of every array\n",
                    upgraded ? "UPGRADED" : "OK", f.c_str(), static_cast<long long>(info.windows));
      } else {
        throw InputError("'" + f + "': verify checks checkpoints (.pt, .json for cv-kf) and datasets (.h5)");
      }
    } catch (const InputError& e) {
      std::printf("FAILED   %s\n", f.c_str());
      std::fprintf(stderr, "error: %s\n", e.what());
      ++failed;
    }
  }
  return failed ? kExitInputError : kExitOk;
}

}  // namespace

Command addVerifyCommand(CLI::App& app) {
  auto a = std::make_shared<VerifyArgs>();
  CLI::App* cmd = app.add_subcommand(
      "verify", "Check the content checksums of checkpoints (.pt, cv-kf .json) and datasets (.h5); exit 2 if any fails");
  cmd->add_option("files", a->files, "Checkpoints and datasets")->required();
  cmd->add_flag("--upgrade", a->upgrade,
                "Add a checksum to a file written before checksums existed (trusts its current contents)");
  return {cmd, [a] { return verifyAll(*a); }};
}

}  // namespace iaknn::apps
