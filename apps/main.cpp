#include <malloc.h>
#include <signal.h>
#include <spdlog/spdlog.h>

#include <iostream>
#include <vector>

#include "apps/commands.h"
#include "core/error.h"
#include "core/h5_table.h"

int main(int argc, char** argv) {
  // Keep freed tensor buffers in the heap instead of returning them to the
  // kernel: glibc's default mmap threshold makes every mid-sized torch
  // allocation a fresh mmap + page-fault storm (training 2-3x slower,
  // measured).
  // No HDF5 clean-up at exit: every file we keep is closed explicitly, and
  // one that a full disk kept HDF5 from closing (a dataset whose last chunk
  // could not be written) would crash the library's exit handler.
  iaknn::skipHdf5ExitCleanup();
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 64 << 20);
  // A TraCI server that dies makes the next send() raise SIGPIPE, which would
  // kill us silently (exit 141); ignored, the send fails and the backend
  // reports the lost connection (exit 3, a message naming SUMO's log).
  ::signal(SIGPIPE, SIG_IGN);
  CLI::App app{"iaknn: interaction-aware trajectory prediction on simulated highways"};
  app.require_subcommand(1);
  app.set_version_flag("--version", [] { return std::string("iaknn"); });
  const std::vector<iaknn::apps::Command> commands = {
      iaknn::apps::addSimulateCommand(app),     iaknn::apps::addGenerateCommand(app),
      iaknn::apps::addGenerateCellCommand(app), iaknn::apps::addInspectCommand(app),
      iaknn::apps::addNgsimWindowsCommand(app), iaknn::apps::addTrainCommand(app),
      iaknn::apps::addEvaluateCommand(app),     iaknn::apps::addRunCommand(app),
      iaknn::apps::addDriveCommand(app),
      iaknn::apps::addSuiteCommand(app),        iaknn::apps::addRenderCommand(app),
      iaknn::apps::addRealismCommand(app),      iaknn::apps::addCalibrateCommand(app),
      iaknn::apps::addVerifyCommand(app),
      iaknn::apps::addCheckModelCommand(app),   iaknn::apps::addNetworksCommand(app),
      iaknn::apps::addSensorsCommand(app),      iaknn::apps::addNoiseResponseCommand(app),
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
