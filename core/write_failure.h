#pragma once
// Why a write failed, said so that a user can act on it: a full disk is
// named as such, with the file, the free space and, where known, how much
// was needed.
#include <cstdint>
#include <filesystem>
#include <string>

namespace iaknn {

// Bytes free for this process on the filesystem holding `path` (or its
// nearest existing parent); UINTMAX_MAX when that cannot be told.
std::uintmax_t freeBytes(const std::filesystem::path& path);

// True when a write of `file` failed for lack of space: `err` is ENOSPC or
// EDQUOT, or (err unknown, 0) the filesystem has less than
// max(needed_bytes, 1 MiB) left.
bool outOfSpace(const std::filesystem::path& file, int err, std::uintmax_t needed_bytes = 0);

// The message for a failed write of `file` (`what`: e.g. "HDF5 dataset";
// `detail`: the library's own words). Out of space: "no space left on the
// device: cannot write FILE (...MB free on the filesystem holding DIR; ...
// written before it filled; about ... needed)". Otherwise the error's text.
// `partial` is the temporary file being written (its size is reported).
std::string writeFailureMessage(const std::filesystem::path& file, const std::string& what, int err,
                                const std::string& detail = "",
                                const std::filesystem::path& partial = {},
                                std::uintmax_t needed_bytes = 0);

// Throws RuntimeFailure with writeFailureMessage(...).
[[noreturn]] void throwWriteFailure(const std::filesystem::path& file, const std::string& what,
                                    int err, const std::string& detail = "",
                                    const std::filesystem::path& partial = {},
                                    std::uintmax_t needed_bytes = 0);

// Refuses, before writing anything, a file of `needed_bytes` that the
// filesystem holding `file` has no room for (the same message).
void requireSpace(const std::filesystem::path& file, const std::string& what,
                  std::uintmax_t needed_bytes);

// The errno that HDF5's error stack records for its last failed call (its
// file driver writes "errno = N" into the message), 0 if none; and the
// innermost message, for reports. Call right after the failing call.
int hdf5Errno(std::string* innermost = nullptr);

}  // namespace iaknn
