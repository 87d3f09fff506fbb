// The scenario parser and validator (YAML, duplicate keys, every field).
#include "sim/scenario.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto p = iaknn::fuzz::writeInput("scenario.yaml", data, size);
  return iaknn::fuzz::expectOnlyInputErrors([&] {
    const iaknn::sim::Scenario s = iaknn::sim::loadScenario(p);
    (void)iaknn::sim::toYaml(s);  // what every output records must not fail either
  });
}
