// The HDF5 window-dataset reader: attributes, shapes, checksums, NaNs.
#include "core/dataset.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto p = iaknn::fuzz::writeInput("windows.h5", data, size);
  return iaknn::fuzz::expectOnlyInputErrors([&] {
    iaknn::DatasetInfo info;
    (void)iaknn::readDataset(p, &info);
  });
}
