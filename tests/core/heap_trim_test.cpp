// HeapTrimmer against the kernel's own count of resident pages.
#include "core/heap_trim.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

namespace iaknn {
namespace {

constexpr std::size_t kMiB = std::size_t{1} << 20;

// VmRSS from /proc/self/status, parsed independently of residentBytes().
std::size_t vmRssBytes() {
  std::ifstream f("/proc/self/status");
  std::string key;
  while (f >> key) {
    if (key == "VmRSS:") {
      std::size_t kb = 0;
      f >> kb;
      return kb * 1024;
    }
    std::getline(f, key);
  }
  return 0;
}

// Blocks below the mmap threshold, each followed by a small block that stays
// allocated: freeing the large ones leaves holes that free() cannot return.
struct Fragments {
  std::vector<void*> pins;
  void make(std::size_t total_bytes) {
    constexpr std::size_t kBlock = 32 * 1024;
    std::vector<void*> big;
    for (std::size_t i = 0; i < total_bytes / kBlock; ++i) {
      big.push_back(std::malloc(kBlock));
      std::memset(big.back(), 1, kBlock);  // resident
      pins.push_back(std::malloc(64));
      std::memset(pins.back(), 1, 64);
    }
    for (void* p : big) std::free(p);
  }
  ~Fragments() {
    for (void* p : pins) std::free(p);
  }
};

TEST(HeapTrim, ResidentBytesAgreesWithTheKernelsStatus) {
  const std::size_t a = residentBytes(), b = vmRssBytes();
  ASSERT_GT(a, 0u);
  EXPECT_NEAR(static_cast<double>(a), static_cast<double>(b), 4.0 * kMiB);
}

TEST(HeapTrim, ReturnsFreedHolesOnlyOnceTheGrowthExceedsTheSlack) {
  HeapTrimmer trimmer(16 * kMiB);
  EXPECT_FALSE(trimmer.maybeTrim());  // sets the reference
  EXPECT_FALSE(trimmer.maybeTrim());  // no growth
  Fragments f;
  f.make(128 * kMiB);
  const std::size_t before = residentBytes();
  ASSERT_TRUE(trimmer.maybeTrim());
  const std::size_t after = residentBytes();
  // The 128 MiB of holes go back; the 4,096 small blocks (a few pages) stay.
  EXPECT_LT(after + 100 * kMiB, before) << before / kMiB << " MiB -> " << after / kMiB;
  EXPECT_EQ(trimmer.trims(), 1);
  // The check after a trim sets the next reference: no second trim.
  EXPECT_FALSE(trimmer.maybeTrim());
  EXPECT_FALSE(trimmer.maybeTrim());
}

TEST(HeapTrim, GrowthBelowTheSlackIsLeftAlone) {
  HeapTrimmer trimmer(512 * kMiB);
  EXPECT_FALSE(trimmer.maybeTrim());
  Fragments f;
  f.make(64 * kMiB);
  const std::size_t before = residentBytes();
  EXPECT_FALSE(trimmer.maybeTrim());
  EXPECT_GT(residentBytes() + 8 * kMiB, before);  // nothing was handed back
  EXPECT_EQ(trimmer.trims(), 0);
}

}  // namespace
}  // namespace iaknn
