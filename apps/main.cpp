#include <spdlog/spdlog.h>

#include <iostream>
#include <vector>

#include "apps/commands.h"
#include "core/error.h"

int main(int argc, char** argv) {
  CLI::App app{"iaknn: interaction-aware trajectory prediction on simulated highways"};
  app.require_subcommand(1);
  app.set_version_flag("--version", [] { return std::string("iaknn"); });
  const std::vector<iaknn::apps::Command> commands = {
      iaknn::apps::addSimulateCommand(app),
      iaknn::apps::addGenerateCommand(app),
      iaknn::apps::addGenerateCellCommand(app),
      iaknn::apps::addInspectCommand(app),
      iaknn::apps::addNgsimWindowsCommand(app),
      iaknn::apps::addVersionCommand(app),
  };
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : iaknn::kExitInputError;
  }
  spdlog::set_pattern("[%H:%M:%S] %^%l%$ %v");
  for (const auto& cmd : commands) {
    if (!cmd.app->parsed()) continue;
    try {
      return cmd.run();
    } catch (const iaknn::InputError& e) {
      std::cerr << "error: " << e.what() << "\n";
      return iaknn::kExitInputError;
    } catch (const iaknn::RuntimeFailure& e) {
      std::cerr << "error: " << e.what() << "\n";
      return iaknn::kExitRuntimeError;
    } catch (const std::exception& e) {
      std::cerr << "error: " << e.what() << "\n";
      return iaknn::kExitRuntimeError;
    }
  }
  return iaknn::kExitInputError;
}
