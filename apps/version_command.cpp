#include <cstdio>

#include "apps/commands.h"
#include "core/build_config.h"
#include "predictor/runtime.h"

namespace iaknn::apps {

Command addVersionCommand(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand("version", "Print the software versions");
  return {cmd, [] {
            std::printf("iaknn %s\nlibtorch %s\nsumo %s\n", kVersion,
                        predictor::torchVersion().c_str(), kSumoBinary);
            return 0;
          }};
}

}  // namespace iaknn::apps
