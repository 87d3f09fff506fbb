#pragma once
// Shared by the libFuzzer targets: the readers take paths, so each input is
// written to a per-process scratch file first. An InputError is the
// expected answer to bad input; anything else escaping (another exception,
// a crash, a sanitizer report, a leak, a hang) is a finding.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"

namespace iaknn::fuzz {

// Removed at exit (libFuzzer's -fork mode starts many processes).
struct ScratchDir {
  std::filesystem::path path;
  ScratchDir() {
    const char* shm = "/dev/shm";
    path = std::filesystem::path(std::filesystem::exists(shm) ? shm : std::filesystem::temp_directory_path()) /
           ("iaknn-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(path);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

inline std::filesystem::path scratch(const std::string& name) {
  static const ScratchDir dir;
  return dir.path / name;
}

inline std::filesystem::path writeInput(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const auto p = scratch(name);
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), size);
  return p;
}

template <class F>
int expectOnlyInputErrors(F&& f) {
  try {
    f();
  } catch (const InputError&) {
  }
  return 0;
}

}  // namespace iaknn::fuzz
