// In-process backend: SUMO linked as a library. One per process (libsumo is
// a singleton and not thread-safe).
#include <libsumo/libsumo.h>
#include <unistd.h>

#include <algorithm>

#define IAKNN_SUMO_NS libsumo
#define IAKNN_BACKEND_CLASS LibsumoSimulation
// In process, per-vehicle getters beat subscriptions (see sumo_backend.inc);
// over a socket they would be one round trip each, so TraCI subscribes.
#define IAKNN_SUMO_DIRECT_GETTERS 1
#include "sim/sumo_backend.inc"

namespace iaknn::sim {

Backend LibsumoSimulation::backend() const { return Backend::kLibsumo; }

void LibsumoSimulation::connect(const std::vector<std::string>& args,
                                const std::filesystem::path&) {
  // Sequential load/close in one process works; concurrent simulations do
  // not (libsumo is a singleton), so parallel runs are separate processes.
  libsumo::Simulation::load(args);
}

void LibsumoSimulation::afterClose() {}

std::unique_ptr<Simulation> makeLibsumoSimulation(const SimulationOptions& options) {
  return std::make_unique<LibsumoSimulation>(options);
}

}  // namespace iaknn::sim
