#pragma once
// Content checksums (SHA-256) for the files the harness trusts on load:
// datasets carry one per array, checkpoints one over their tensors and
// metadata. They catch flipped bytes and edits that the container formats
// let through (torch archives do not check their CRCs; h5py edits keep a
// file valid HDF5).
#include <cstddef>
#include <memory>
#include <string>

namespace iaknn {

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;

  Sha256& update(const void* data, std::size_t bytes);
  Sha256& update(const std::string& s) { return update(s.data(), s.size()); }
  // Lower-case hex of the digest; the object is spent afterwards.
  std::string hex();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

inline std::string sha256Hex(const void* data, std::size_t bytes) { return Sha256().update(data, bytes).hex(); }

}  // namespace iaknn
