// The network descriptor (network.yaml) and the .net.xml reader. An input
// that starts with '<' is a net file read under a fixed descriptor; any
// other is a descriptor over a copy of the built US-101 net.
#include <filesystem>
#include <iterator>

#include "core/build_config.h"
#include "sim/network.h"
#include "tests/fuzz/fuzz_common.h"

namespace {

const char* kDescriptor = R"(name: fuzz
net_file: road.net.xml
reference_path: [up, study, down]
origin: {edge: study}
study_area: {start_m: 0, end_m: 640}
routes: [{id: main, edges: [up, study, down]}, {id: ramp, edges: [onramp, study, offramp], demand: onramp, offramp: true}]
)";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace fs = std::filesystem;
  static const fs::path dir = [] {
    const fs::path d = iaknn::fuzz::scratch("net");
    fs::create_directories(d);
    ::setenv("IAKNN_CACHE_DIR", (d / "cache").c_str(),
             1);  // netconvert output stays in the scratch dir
    return d;
  }();
  static const std::string us101 = [] {
    std::ifstream in(fs::path(iaknn::kNetworkDir) / "us101.net.xml", std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  const bool net = size > 0 && data[0] == '<';
  if (net) {
    iaknn::fuzz::writeInput("net/road.net.xml", data, size);
    std::ofstream(dir / "network.yaml", std::ios::trunc) << kDescriptor;
  } else {
    std::ofstream(dir / "road.net.xml", std::ios::binary | std::ios::trunc) << us101;
    iaknn::fuzz::writeInput("net/network.yaml", data, size);
  }
  return iaknn::fuzz::expectOnlyInputErrors([&] {
    const iaknn::sim::Network n = iaknn::sim::loadNetwork(dir);
    // What users then do with it: map points, look up lanes.
    (void)n.frame->toRoad(0.0, -5.0);
    (void)n.frame->toNetwork(100.0, -5.0);
    (void)n.ngsimLane("study", 0);
  });
}
