#pragma once
#include <cstddef>

namespace iaknn {

// The process's resident set size, from /proc/self/statm; 0 where it cannot
// be read.
std::size_t residentBytes();

// Hands freed heap memory back to the kernel once the resident set has grown
// by `slack_bytes` since the check after the last trim. glibc returns only the top of a heap
// on free(); blocks freed in its middle stay resident. A long online run
// frees torch's temporaries between long-lived windows and SUMO objects, so
// without this its RSS climbs for hours (measured: +3 MB per prediction time
// on a 4 km corridor) while the memory in use stays flat. malloc_trim costs
// milliseconds and the pages it releases fault back in when reused, so it
// runs only when the growth is worth it.
class HeapTrimmer {
 public:
  HeapTrimmer() : HeapTrimmer(std::size_t{32} << 20) {}
  explicit HeapTrimmer(std::size_t slack_bytes);
  // Reads the RSS and trims if it grew by the slack; true when it trimmed.
  bool maybeTrim();
  int trims() const { return trims_; }

 private:
  std::size_t slack_, reference_ = 0;  // 0: set at the next check
  int trims_ = 0;
};

}  // namespace iaknn
