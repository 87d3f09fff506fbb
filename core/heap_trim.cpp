#include "core/heap_trim.h"

#include <malloc.h>
#include <unistd.h>

#include <cstdio>

namespace iaknn {

std::size_t residentBytes() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (f == nullptr) return 0;
  unsigned long size_pages = 0, resident_pages = 0;
  const int n = std::fscanf(f, "%lu %lu", &size_pages, &resident_pages);
  std::fclose(f);
  if (n != 2) return 0;
  return static_cast<std::size_t>(resident_pages) * static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
}

HeapTrimmer::HeapTrimmer(std::size_t slack_bytes) : slack_(slack_bytes) {}

bool HeapTrimmer::maybeTrim() {
  const std::size_t rss = residentBytes();
  if (rss == 0) return false;
  // The reference is the RSS at a check, not just after a trim: the pages a
  // trim releases that the next batch needs again come back at once, and
  // counting them as growth would trim every time.
  if (reference_ == 0) {
    reference_ = rss;
    return false;
  }
  if (rss < reference_ + slack_) return false;
  malloc_trim(0);
  reference_ = 0;
  ++trims_;
  return true;
}

}  // namespace iaknn
