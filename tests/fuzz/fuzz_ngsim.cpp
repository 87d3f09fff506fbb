// The NGSIM reader (CSV with any subset of columns, and the 18-column .txt).
#include "core/ngsim.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // The extension picks the layout: every input goes through both.
  for (const char* name : {"in.csv", "in.txt"}) {
    const auto p = iaknn::fuzz::writeInput(name, data, size);
    iaknn::fuzz::expectOnlyInputErrors([&] {
      iaknn::ngsim::ReadInfo info;
      iaknn::ngsim::read(p, &info);
    });
  }
  return 0;
}
