#include "core/write_failure.h"

#include <hdf5.h>
#include <sys/statvfs.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "core/error.h"

namespace iaknn {
namespace {

// kB below 10 MB, so that "free" and "needed" on a small disk differ.
std::string megabytes(std::uintmax_t bytes) {
  char text[48];
  const double b = static_cast<double>(bytes);
  if (b < 1e7) {
    std::snprintf(text, sizeof text, "%.0f kB", b / 1e3);
  } else {
    std::snprintf(text, sizeof text, "%.1f MB", b / 1e6);
  }
  return text;
}

// The file's directory, or the nearest parent that exists.
std::filesystem::path existingDir(const std::filesystem::path& file) {
  std::filesystem::path dir = file.parent_path().empty() ? "." : file.parent_path();
  std::error_code ec;
  while (!std::filesystem::exists(dir, ec) && dir.has_parent_path() && dir != dir.parent_path()) {
    dir = dir.parent_path();
  }
  return dir;
}

}  // namespace

std::uintmax_t freeBytes(const std::filesystem::path& path) {
  struct statvfs s {};
  if (::statvfs(existingDir(path).c_str(), &s) != 0) return UINTMAX_MAX;
  return static_cast<std::uintmax_t>(s.f_bavail) * s.f_frsize;
}

bool outOfSpace(const std::filesystem::path& file, int err, std::uintmax_t needed_bytes) {
  if (err == ENOSPC || err == EDQUOT) return true;
  if (err != 0) return false;
  return freeBytes(file) < std::max<std::uintmax_t>(needed_bytes, 1u << 20);
}

std::string writeFailureMessage(const std::filesystem::path& file, const std::string& what, int err,
                                const std::string& detail, const std::filesystem::path& partial,
                                std::uintmax_t needed_bytes) {
  if (outOfSpace(file, err, needed_bytes)) {
    std::string m = "no space left on the device: cannot write " + what + " '" + file.string() +
                    "' (" + megabytes(freeBytes(file)) + " free on the filesystem holding '" +
                    existingDir(file).string() + "'";
    std::error_code ec;
    if (!partial.empty() && std::filesystem::exists(partial, ec)) {
      m += "; " + megabytes(std::filesystem::file_size(partial, ec)) + " written before it filled";
    }
    if (needed_bytes > 0) m += "; about " + megabytes(needed_bytes) + " needed";
    return m + "). Free some space or write elsewhere; " +
           (partial.empty() ? "nothing of it was written" : "the unfinished file was removed");
  }
  std::string m = "cannot write " + what + " '" + file.string() + "'";
  if (err != 0) m += ": " + std::string(std::strerror(err));
  if (!detail.empty()) m += (err != 0 ? " (" : ": ") + detail + (err != 0 ? ")" : "");
  return m;
}

void throwWriteFailure(const std::filesystem::path& file, const std::string& what, int err,
                       const std::string& detail, const std::filesystem::path& partial,
                       std::uintmax_t needed_bytes) {
  throw RuntimeFailure(writeFailureMessage(file, what, err, detail, partial, needed_bytes));
}

void requireSpace(const std::filesystem::path& file, const std::string& what,
                  std::uintmax_t needed_bytes) {
  if (freeBytes(file) < needed_bytes) throwWriteFailure(file, what, ENOSPC, "", {}, needed_bytes);
}

int hdf5Errno(std::string* innermost) {
  struct Found {
    int err = 0;
    std::string last;
  } found;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_DOWNWARD,
      [](unsigned, const H5E_error2_t* e, void* data) -> herr_t {
        auto* f = static_cast<Found*>(data);
        if (e->desc == nullptr) return 0;
        f->last = e->desc;
        // The sec2 driver: "... errno = 28, error message = 'No space left on device' ..."
        if (const char* at = std::strstr(e->desc, "errno = ")) {
          const int n = std::atoi(at + 8);
          if (n > 0 && f->err == 0) f->err = n;
        }
        return 0;
      },
      &found);
  if (innermost) *innermost = found.last;
  return found.err;
}

}  // namespace iaknn
