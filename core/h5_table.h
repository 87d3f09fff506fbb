#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace iaknn {

// Element types of the arrays below.
enum class H5Type { kFloat32, kFloat64, kInt64, kUInt64, kUInt8 };

// An HDF5 file of named arrays whose first dimension grows as rows are
// appended (chunked, deflate-compressed), so a long run streams its records
// instead of holding them. Names may contain '/' (groups are created). The
// file is written under a temporary name and renamed by commit(); a writer
// destroyed without commit() removes it, so no partial file looks complete.
// HDF5 stays out of this header.
// Call first in main(): HDF5 installs no exit handler. Every file kept is
// closed explicitly; one a full disk kept HDF5 from closing would make its
// exit handler crash (SIGSEGV in H5F__close_cb) after the message.
void skipHdf5ExitCleanup();

class H5TableWriter {
 public:
  explicit H5TableWriter(std::filesystem::path path);
  ~H5TableWriter();
  H5TableWriter(const H5TableWriter&) = delete;
  H5TableWriter& operator=(const H5TableWriter&) = delete;

  // row_dims: the shape of one row (empty = scalar rows).
  void create(const std::string& name, H5Type type, const std::vector<std::size_t>& row_dims = {});
  // Appends `rows` rows from `data` (row-major, the array's element type).
  void append(const std::string& name, const void* data, std::size_t rows);
  // String / number attributes on the file ("" or "/") or on a group/array.
  void attribute(const std::string& object, const std::string& name, const std::string& value);
  void attribute(const std::string& object, const std::string& name, double value);
  void attribute(const std::string& object, const std::string& name, std::int64_t value);
  void commit();

  std::size_t rows(const std::string& name) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Reads whole arrays back. Every failure is an InputError naming the file
// and the array or attribute.
class H5TableReader {
 public:
  explicit H5TableReader(std::filesystem::path path);
  ~H5TableReader();
  H5TableReader(const H5TableReader&) = delete;
  H5TableReader& operator=(const H5TableReader&) = delete;

  bool has(const std::string& name) const;
  // Shape of an array (first dimension = rows).
  std::vector<std::size_t> dims(const std::string& name) const;
  std::vector<float> floats(const std::string& name) const;
  std::vector<double> doubles(const std::string& name) const;
  std::vector<std::int64_t> int64s(const std::string& name) const;
  std::vector<std::uint8_t> bytes(const std::string& name) const;
  bool hasAttribute(const std::string& object, const std::string& name) const;
  std::string stringAttribute(const std::string& object, const std::string& name) const;
  double numberAttribute(const std::string& object, const std::string& name) const;
  // Names of the direct members of a group.
  std::vector<std::string> members(const std::string& group) const;
  const std::filesystem::path& path() const { return path_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::filesystem::path path_;
};

}  // namespace iaknn
