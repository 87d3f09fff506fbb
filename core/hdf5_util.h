#pragma once
// RAII and error silencing for the HDF5 C API; included only by core/*.cpp
// that use HDF5 (hdf5.h stays out of public headers).
#include <hdf5.h>

#include <cstring>
#include <filesystem>
#include <string>

#include "core/h5_table.h"  // H5Type

namespace iaknn::h5 {

// The HDF5 memory type and the size of one element of each H5Type.
inline hid_t nativeType(H5Type t) {
  switch (t) {
    case H5Type::kFloat32:
      return H5T_NATIVE_FLOAT;
    case H5Type::kFloat64:
      return H5T_NATIVE_DOUBLE;
    case H5Type::kInt64:
      return H5T_NATIVE_INT64;
    case H5Type::kUInt64:
      return H5T_NATIVE_UINT64;
    case H5Type::kUInt8:
      return H5T_NATIVE_UINT8;
  }
  return H5T_NATIVE_FLOAT;
}
inline std::size_t typeSize(H5Type t) {
  switch (t) {
    case H5Type::kUInt8:
      return 1;
    case H5Type::kFloat32:
      return 4;
    case H5Type::kFloat64:
    case H5Type::kInt64:
    case H5Type::kUInt64:
      return 8;
  }
  return 4;
}

// Owns an HDF5 id and closes it with the matching H5?close.
struct Id {
  hid_t id = -1;
  herr_t (*close)(hid_t) = nullptr;
  Id() = default;
  Id(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  ~Id() { reset(); }
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  Id(Id&& o) noexcept : id(o.id), close(o.close) { o.id = -1; }
  Id& operator=(Id&& o) noexcept {
    reset();
    id = o.id;
    close = o.close;
    o.id = -1;
    return *this;
  }
  void reset() {
    if (id >= 0 && close) close(id);
    id = -1;
  }
  operator hid_t() const { return id; }
};

// Closes a file that is being abandoned after a failed write, truncated
// first: on a full disk HDF5's closing flush fails too, and a file it could
// not close makes the library crash when it shuts down at exit. The caller
// removes the file.
inline void closeAbandoned(Id& file, const std::filesystem::path& path) {
  if (file.id < 0) return;
  std::error_code ec;
  std::filesystem::resize_file(path, 0, ec);
  file.reset();
}

// Silences HDF5's own error-stack printing while alive; we report errors
// ourselves, naming the file.
struct QuietHdf5 {
  H5E_auto2_t func = nullptr;
  void* data = nullptr;
  QuietHdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func, &data);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, func, data); }
};

// Reads a string attribute of any layout: fixed-length null-terminated (as
// we write them), fixed-length null-padded without room for a terminator
// (h5py's bytes), or variable-length (h5py's str). False on failure.
inline bool readStringAttribute(hid_t attr, hid_t file_type, std::string* out) {
  if (H5Tis_variable_str(file_type) > 0) {
    Id mem(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(mem, H5T_VARIABLE);
    char* p = nullptr;
    if (H5Aread(attr, mem, &p) < 0) return false;
    *out = p ? p : "";
    if (p) H5free_memory(p);
    return true;
  }
  // One byte more than the file's size keeps a full-length padded string whole.
  const std::size_t n = H5Tget_size(file_type) + 1;
  std::string s(n, '\0');
  Id mem(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(mem, n);
  if (H5Aread(attr, mem, s.data()) < 0) return false;
  s.resize(std::strlen(s.c_str()));
  *out = std::move(s);
  return true;
}

}  // namespace iaknn::h5
