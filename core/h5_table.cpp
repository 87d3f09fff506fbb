#include "core/h5_table.h"

#include <unistd.h>

#include <cstring>

#include "core/error.h"
#include "core/hdf5_util.h"

namespace iaknn {
namespace {

using h5::Id;
using h5::QuietHdf5;

hid_t nativeType(H5Type t) {
  switch (t) {
    case H5Type::kFloat32:
      return H5T_NATIVE_FLOAT;
    case H5Type::kFloat64:
      return H5T_NATIVE_DOUBLE;
    case H5Type::kInt64:
      return H5T_NATIVE_INT64;
    case H5Type::kUInt8:
      return H5T_NATIVE_UINT8;
  }
  return H5T_NATIVE_FLOAT;
}

std::size_t typeSize(H5Type t) {
  switch (t) {
    case H5Type::kFloat32:
      return 4;
    case H5Type::kFloat64:
      return 8;
    case H5Type::kInt64:
      return 8;
    case H5Type::kUInt8:
      return 1;
  }
  return 4;
}

}  // namespace

struct H5TableWriter::Impl {
  struct Array {
    Id ds;
    H5Type type;
    std::vector<hsize_t> row_dims;
    std::size_t rows = 0;
  };
  std::filesystem::path path, tmp;
  Id file;
  std::map<std::string, Array> arrays;
  bool committed = false;

  void fail(const std::string& what) const {
    throw RuntimeFailure("HDF5 '" + path.string() + "': " + what);
  }
  hid_t object(const std::string& name) {
    if (name.empty() || name == "/") return file;
    const auto it = arrays.find(name);
    if (it != arrays.end()) return it->second.ds;
    return -1;
  }
};

H5TableWriter::H5TableWriter(std::filesystem::path path) : impl_(std::make_unique<Impl>()) {
  QuietHdf5 quiet;
  impl_->path = std::move(path);
  impl_->tmp = impl_->path.string() + ".tmp-" + std::to_string(::getpid());
  impl_->file =
      Id(H5Fcreate(impl_->tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
  if (impl_->file < 0) {
    throw InputError("cannot create '" + impl_->path.string() + "' (is the directory writable?)");
  }
}

H5TableWriter::~H5TableWriter() {
  if (!impl_->committed) {
    impl_->arrays.clear();
    impl_->file.reset();
    std::error_code ec;
    std::filesystem::remove(impl_->tmp, ec);
  }
}

void H5TableWriter::create(const std::string& name, H5Type type,
                           const std::vector<std::size_t>& row_dims) {
  QuietHdf5 quiet;
  Impl::Array a;
  a.type = type;
  for (auto d : row_dims) a.row_dims.push_back(d);
  std::vector<hsize_t> dims = {0}, maxdims = {H5S_UNLIMITED}, chunk;
  hsize_t row_elems = 1;
  for (auto d : a.row_dims) {
    dims.push_back(d);
    maxdims.push_back(d);
    row_elems *= d;
  }
  // ~64 KiB chunks: big enough for deflate, small enough to stream.
  const hsize_t chunk_rows = std::max<hsize_t>(1, (64 * 1024) / (row_elems * typeSize(type)));
  chunk = dims;
  chunk[0] = chunk_rows;
  Id space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims.data()), H5Sclose);
  Id plist(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  H5Pset_chunk(plist, static_cast<int>(chunk.size()), chunk.data());
  H5Pset_shuffle(plist);
  H5Pset_deflate(plist, 4);
  H5Pset_obj_track_times(plist, false);  // the same log gives the same bytes
  Id lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(lcpl, 1);
  a.ds =
      Id(H5Dcreate2(impl_->file, name.c_str(), nativeType(type), space, lcpl, plist, H5P_DEFAULT),
         H5Dclose);
  if (a.ds < 0) impl_->fail("cannot create array '" + name + "'");
  impl_->arrays[name] = std::move(a);
}

void H5TableWriter::append(const std::string& name, const void* data, std::size_t rows) {
  if (rows == 0) return;
  QuietHdf5 quiet;
  const auto it = impl_->arrays.find(name);
  if (it == impl_->arrays.end()) impl_->fail("append to unknown array '" + name + "'");
  Impl::Array& a = it->second;
  std::vector<hsize_t> dims = {static_cast<hsize_t>(a.rows + rows)};
  dims.insert(dims.end(), a.row_dims.begin(), a.row_dims.end());
  if (H5Dset_extent(a.ds, dims.data()) < 0) impl_->fail("cannot extend '" + name + "'");
  Id file_space(H5Dget_space(a.ds), H5Sclose);
  std::vector<hsize_t> start(dims.size(), 0), count = dims;
  start[0] = a.rows;
  count[0] = rows;
  H5Sselect_hyperslab(file_space, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
  Id mem_space(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr), H5Sclose);
  if (H5Dwrite(a.ds, nativeType(a.type), mem_space, file_space, H5P_DEFAULT, data) < 0) {
    impl_->fail("cannot write '" + name + "' (disk full?)");
  }
  a.rows += rows;
}

std::size_t H5TableWriter::rows(const std::string& name) const {
  const auto it = impl_->arrays.find(name);
  return it == impl_->arrays.end() ? 0 : it->second.rows;
}

void H5TableWriter::attribute(const std::string& object, const std::string& name,
                              const std::string& value) {
  QuietHdf5 quiet;
  const hid_t obj = impl_->object(object);
  if (obj < 0) impl_->fail("attribute on unknown object '" + object + "'");
  Id type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type, std::max<std::size_t>(1, value.size()));
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  const std::string v = value.empty() ? std::string(1, '\0') : value;
  if (attr < 0 || H5Awrite(attr, type, v.data()) < 0)
    impl_->fail("cannot write attribute '" + name + "'");
}

void H5TableWriter::attribute(const std::string& object, const std::string& name, double value) {
  QuietHdf5 quiet;
  const hid_t obj = impl_->object(object);
  if (obj < 0) impl_->fail("attribute on unknown object '" + object + "'");
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(obj, name.c_str(), H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT),
          H5Aclose);
  if (attr < 0 || H5Awrite(attr, H5T_NATIVE_DOUBLE, &value) < 0)
    impl_->fail("cannot write attribute '" + name + "'");
}

void H5TableWriter::attribute(const std::string& object, const std::string& name,
                              std::int64_t value) {
  QuietHdf5 quiet;
  const hid_t obj = impl_->object(object);
  if (obj < 0) impl_->fail("attribute on unknown object '" + object + "'");
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(obj, name.c_str(), H5T_NATIVE_INT64, space, H5P_DEFAULT, H5P_DEFAULT),
          H5Aclose);
  if (attr < 0 || H5Awrite(attr, H5T_NATIVE_INT64, &value) < 0)
    impl_->fail("cannot write attribute '" + name + "'");
}

void H5TableWriter::commit() {
  QuietHdf5 quiet;
  impl_->arrays.clear();
  if (H5Fflush(impl_->file, H5F_SCOPE_GLOBAL) < 0) impl_->fail("cannot flush");
  impl_->file.reset();
  std::error_code ec;
  std::filesystem::rename(impl_->tmp, impl_->path, ec);
  if (ec) impl_->fail("cannot rename the finished file into place: " + ec.message());
  impl_->committed = true;
}

struct H5TableReader::Impl {
  std::filesystem::path path;
  Id file;
  [[noreturn]] void fail(const std::string& what) const {
    throw InputError("'" + path.string() + "': " + what);
  }

  template <class T>
  std::vector<T> read(const std::string& name, hid_t type, H5T_class_t klass) const {
    QuietHdf5 quiet;
    if (H5Lexists(file, name.c_str(), H5P_DEFAULT) <= 0) fail("missing array '" + name + "'");
    Id ds(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
    if (ds < 0) fail("'" + name + "' is not an array");
    Id ftype(H5Dget_type(ds), H5Tclose);
    if (H5Tget_class(ftype) != klass) fail("array '" + name + "' has the wrong element type");
    Id space(H5Dget_space(ds), H5Sclose);
    const hssize_t n = H5Sget_simple_extent_npoints(space);
    std::vector<T> out(n > 0 ? static_cast<std::size_t>(n) : 0);
    if (n > 0 && H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) {
      fail("cannot read array '" + name + "' (truncated or corrupt file?)");
    }
    return out;
  }
  hid_t open(const std::string& object, Id* holder) const {
    if (object.empty() || object == "/") return file;
    if (H5Lexists(file, object.c_str(), H5P_DEFAULT) <= 0) fail("missing object '" + object + "'");
    *holder = Id(H5Oopen(file, object.c_str(), H5P_DEFAULT), H5Oclose);
    return *holder;
  }
  Id attr(const std::string& object, const std::string& name, Id* holder) const {
    const hid_t obj = open(object, holder);
    if (H5Aexists(obj, name.c_str()) <= 0) {
      fail("missing attribute '" + name + "'" + (object.empty() ? "" : " on '" + object + "'"));
    }
    return Id(H5Aopen(obj, name.c_str(), H5P_DEFAULT), H5Aclose);
  }
};

H5TableReader::H5TableReader(std::filesystem::path path)
    : impl_(std::make_unique<Impl>()), path_(path) {
  QuietHdf5 quiet;
  impl_->path = path;
  if (!std::filesystem::exists(path)) impl_->fail("no such file");
  if (H5Fis_hdf5(path.c_str()) <= 0) impl_->fail("not an HDF5 file (truncated or corrupt?)");
  impl_->file = Id(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (impl_->file < 0) impl_->fail("cannot open as HDF5");
}

H5TableReader::~H5TableReader() = default;

bool H5TableReader::has(const std::string& name) const {
  QuietHdf5 quiet;
  // H5Lexists needs every intermediate link to exist.
  std::string prefix;
  for (std::size_t pos = 0; pos != std::string::npos;) {
    const std::size_t next = name.find('/', pos);
    prefix = name.substr(0, next);
    if (!prefix.empty() && H5Lexists(impl_->file, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    pos = next == std::string::npos ? next : next + 1;
  }
  return true;
}

std::vector<std::size_t> H5TableReader::dims(const std::string& name) const {
  QuietHdf5 quiet;
  if (!has(name)) impl_->fail("missing array '" + name + "'");
  Id ds(H5Dopen2(impl_->file, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (ds < 0) impl_->fail("'" + name + "' is not an array");
  Id space(H5Dget_space(ds), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space);
  std::vector<hsize_t> d(rank > 0 ? rank : 0);
  if (rank > 0) H5Sget_simple_extent_dims(space, d.data(), nullptr);
  return std::vector<std::size_t>(d.begin(), d.end());
}

std::vector<float> H5TableReader::floats(const std::string& n) const {
  return impl_->read<float>(n, H5T_NATIVE_FLOAT, H5T_FLOAT);
}
std::vector<double> H5TableReader::doubles(const std::string& n) const {
  return impl_->read<double>(n, H5T_NATIVE_DOUBLE, H5T_FLOAT);
}
std::vector<std::int64_t> H5TableReader::int64s(const std::string& n) const {
  return impl_->read<std::int64_t>(n, H5T_NATIVE_INT64, H5T_INTEGER);
}
std::vector<std::uint8_t> H5TableReader::bytes(const std::string& n) const {
  return impl_->read<std::uint8_t>(n, H5T_NATIVE_UINT8, H5T_INTEGER);
}

bool H5TableReader::hasAttribute(const std::string& object, const std::string& name) const {
  QuietHdf5 quiet;
  Id holder;
  const hid_t obj = impl_->open(object, &holder);
  return H5Aexists(obj, name.c_str()) > 0;
}

std::string H5TableReader::stringAttribute(const std::string& object,
                                           const std::string& name) const {
  QuietHdf5 quiet;
  Id holder;
  Id a = impl_->attr(object, name, &holder);
  Id type(H5Aget_type(a), H5Tclose);
  if (H5Tget_class(type) != H5T_STRING) impl_->fail("attribute '" + name + "' is not a string");
  std::string s;
  if (!h5::readStringAttribute(a, type, &s)) impl_->fail("cannot read attribute '" + name + "'");
  return s;
}

double H5TableReader::numberAttribute(const std::string& object, const std::string& name) const {
  QuietHdf5 quiet;
  Id holder;
  Id a = impl_->attr(object, name, &holder);
  Id type(H5Aget_type(a), H5Tclose);
  const H5T_class_t c = H5Tget_class(type);
  if (c != H5T_FLOAT && c != H5T_INTEGER) impl_->fail("attribute '" + name + "' is not a number");
  double v = 0;
  if (H5Aread(a, H5T_NATIVE_DOUBLE, &v) < 0) impl_->fail("cannot read attribute '" + name + "'");
  return v;
}

std::vector<std::string> H5TableReader::members(const std::string& group) const {
  QuietHdf5 quiet;
  if (!has(group)) impl_->fail("missing group '" + group + "'");
  Id g(H5Gopen2(impl_->file, group.c_str(), H5P_DEFAULT), H5Gclose);
  if (g < 0) impl_->fail("'" + group + "' is not a group");
  H5G_info_t info;
  H5Gget_info(g, &info);
  std::vector<std::string> out;
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    const ssize_t n =
        H5Lget_name_by_idx(g, ".", H5_INDEX_CRT_ORDER, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
    if (n < 0) {
      // Creation order is not tracked: fall back to name order.
      const ssize_t m =
          H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
      std::string s(static_cast<std::size_t>(std::max<ssize_t>(m, 0)) + 1, '\0');
      H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, i, s.data(), s.size(), H5P_DEFAULT);
      s.resize(std::strlen(s.c_str()));
      out.push_back(s);
      continue;
    }
    std::string s(static_cast<std::size_t>(n) + 1, '\0');
    H5Lget_name_by_idx(g, ".", H5_INDEX_CRT_ORDER, H5_ITER_INC, i, s.data(), s.size(), H5P_DEFAULT);
    s.resize(std::strlen(s.c_str()));
    out.push_back(s);
  }
  return out;
}

}  // namespace iaknn
