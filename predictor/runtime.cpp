#include "predictor/runtime.h"

#include <torch/torch.h>

#include <thread>

namespace iaknn::predictor {

void setThreads(int n) {
  if (n <= 0) n = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  torch::set_num_threads(n);
}

int threads() { return torch::get_num_threads(); }

std::string torchVersion() { return TORCH_VERSION; }

}  // namespace iaknn::predictor
