#include "sim/simulation.h"

#include "core/error.h"

namespace iaknn::sim {

std::unique_ptr<Simulation> makeLibsumoSimulation(const SimulationOptions& options);
std::unique_ptr<Simulation> makeTraciSimulation(const SimulationOptions& options);

Backend parseBackend(const std::string& name) {
  if (name == "libsumo") return Backend::kLibsumo;
  if (name == "traci") return Backend::kTraci;
  throw InputError("--backend: value '" + name + "' is not allowed; allowed values: libsumo, traci");
}

const char* toString(Backend b) { return b == Backend::kLibsumo ? "libsumo" : "traci"; }

std::unique_ptr<Simulation> makeSimulation(const SimulationOptions& options) {
  return options.backend == Backend::kLibsumo ? makeLibsumoSimulation(options)
                                              : makeTraciSimulation(options);
}

}  // namespace iaknn::sim
