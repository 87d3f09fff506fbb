#pragma once
#include <CLI/CLI.hpp>

#include <functional>

namespace iaknn::apps {

// Each subcommand registers itself on the app and returns the action that
// runs it; the action returns the process exit code.
struct Command {
  CLI::App* app;
  std::function<int()> run;
};

Command addSimulateCommand(CLI::App& app);
Command addInspectCommand(CLI::App& app);
Command addGenerateCommand(CLI::App& app);
Command addGenerateCellCommand(CLI::App& app);
Command addNgsimWindowsCommand(CLI::App& app);
Command addTrainCommand(CLI::App& app);
Command addEvaluateCommand(CLI::App& app);
Command addVersionCommand(CLI::App& app);
Command addRunCommand(CLI::App& app);
Command addDriveCommand(CLI::App& app);
Command addSuiteCommand(CLI::App& app);
Command addRenderCommand(CLI::App& app);
Command addRealismCommand(CLI::App& app);
Command addCalibrateCommand(CLI::App& app);
Command addVerifyCommand(CLI::App& app);
Command addCheckModelCommand(CLI::App& app);
Command addNetworksCommand(CLI::App& app);
Command addSensorsCommand(CLI::App& app);
Command addNoiseResponseCommand(CLI::App& app);

}  // namespace iaknn::apps
