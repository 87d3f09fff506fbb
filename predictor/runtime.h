#pragma once
#include <string>

// Torch-free facade over the LibTorch runtime, so that apps and other
// libraries never include torch headers (each such TU costs ~20 s to build).
namespace iaknn::predictor {

// Sets LibTorch's intra-op thread count; <= 0 means one per hardware core.
// Debian's libtorch starts with a single thread otherwise.
void setThreads(int threads);
int threads();
std::string torchVersion();

}  // namespace iaknn::predictor
