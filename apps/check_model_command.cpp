// iaknn check-model: loads models and checks the TorchScript contract on a
// dummy batch. Run and suite also start it as a child process for every .ts
// they are given, so a file that crashes libtorch ends in a message.
#include <cstdio>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/error.h"
#include "predictor/predictor.h"

namespace iaknn::apps {
namespace {

struct CheckModelArgs {
  std::vector<std::string> models;
  bool in_process = false;  // the child that loadModels starts
};

int checkModels(const CheckModelArgs& a) {
  int failed = 0;
  for (const auto& m : a.models) {
    try {
      if (!a.in_process) checkTorchScriptInChild(m);
      const auto p = predictor::makePredictor(m);
      std::printf(
          "OK       %s  model '%s'%s\n", m.c_str(), p->name().c_str(),
          predictor::isTorchScriptPath(m) ? ", TorchScript contract met on a dummy batch" : "");
    } catch (const InputError& e) {
      std::printf("FAILED   %s\n", m.c_str());
      std::fprintf(stderr, "error: %s\n", e.what());
      ++failed;
    }
  }
  return failed ? kExitInputError : kExitOk;
}

}  // namespace

Command addCheckModelCommand(CLI::App& app) {
  auto a = std::make_shared<CheckModelArgs>();
  CLI::App* cmd = app.add_subcommand("check-model",
                                     "Load models (names, checkpoints, TorchScript .ts) and check "
                                     "the TorchScript contract on a dummy "
                                     "batch; exit 2 if any fails");
  cmd->add_option("models", a->models, "Model names or files")->required();
  cmd->add_flag("--in-process", a->in_process)->group("");  // no child process (that child itself)
  return {cmd, [a] { return checkModels(*a); }};
}

}  // namespace iaknn::apps
