// The checkpoint loader: torch archive, configuration JSON, tensor shapes,
// content checksum; and the CV-KF parameter file.
#include "predictor/baselines.h"
#include "predictor/checkpoint.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // Small JSON-looking inputs go to the CV-KF reader, the rest to torch.
  const bool json = size > 0 && data[0] == '{';
  const auto p = iaknn::fuzz::writeInput(json ? "kf.json" : "model.pt", data, size);
  return iaknn::fuzz::expectOnlyInputErrors([&] {
    if (json) {
      (void)iaknn::predictor::loadCvKf(p.string());
    } else {
      (void)iaknn::predictor::loadCheckpoint(p.string());
    }
  });
}
