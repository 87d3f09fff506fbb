#pragma once
#include <cstdint>

namespace iaknn {

// SplitMix64's finaliser: a well-mixed 64-bit value of z, for draws that
// must not depend on a generator's state (per vehicle, per window).
inline std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

}  // namespace iaknn
