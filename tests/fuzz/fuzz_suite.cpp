// The suite parser and validator; scenarios it names are presets or files
// beside it (none exist in the scratch directory, which is an error too).
#include "sim/suite.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto p = iaknn::fuzz::writeInput("suite.yaml", data, size);
  return iaknn::fuzz::expectOnlyInputErrors([&] {
    const iaknn::sim::Suite s = iaknn::sim::loadSuite(p);
    (void)s.cells();
  });
}
