#include "core/h5_table.h"

#include <unistd.h>

#include <cstring>
#include <deque>

#include "core/chunk_worker.h"
#include "core/error.h"
#include "core/hdf5_util.h"
#include "core/write_failure.h"

namespace iaknn {
namespace {

using h5::Id;
using h5::nativeType;
using h5::QuietHdf5;
using h5::typeSize;

// HDF5's shuffle filter, byte for byte: byte j of element i goes to
// j * n + i, so the high (slowly varying) bytes of floats sit together.
std::vector<std::uint8_t> shuffled(const std::vector<std::uint8_t>& in, std::size_t elem) {
  if (elem <= 1) return in;
  const std::size_t n = in.size() / elem;
  std::vector<std::uint8_t> out(in.size());
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < elem; ++j) out[j * n + i] = in[i * elem + j];
  std::memcpy(out.data() + n * elem, in.data() + n * elem, in.size() - n * elem);
  return out;
}

constexpr int kDeflateLevel = 4;
// Chunks handed to the compressor before the writer waits for the oldest:
// a fixed lag, so the order of HDF5 calls (and the file's bytes) never
// depends on how fast the worker is.
constexpr std::size_t kLagChunks = 512;  // up to 32 MiB of raw rows

}  // namespace

// Rows collect per array until a chunk is full; the chunk is shuffled and
// deflated (HDF5's own filters, same streams) on a worker thread, and the
// calling thread stores it with H5Dwrite_chunk kLagChunks chunks later. HDF5
// itself is called from the writer's thread only (the library is not built
// thread-safe). The online loop's model thread used to spend its deflate
// time here.
struct H5TableWriter::Impl {
  struct Array {
    Id ds;
    H5Type type;
    std::vector<hsize_t> row_dims;
    std::size_t rows = 0;
    hsize_t chunk_rows = 0;
    std::size_t row_bytes = 0;
    std::vector<std::uint8_t> pending;  // rows not yet in a submitted chunk
    std::size_t chunks = 0;             // chunks submitted
  };
  // A chunk on its way: raw rows in, once its task has run shuffled and
  // deflated bytes out.
  struct Job {
    Array* array = nullptr;
    std::size_t index = 0;  // chunk number along the rows
    std::vector<std::uint8_t> bytes;
    std::uint64_t ticket = 0;
  };
  std::filesystem::path path, tmp;
  Id file;
  std::map<std::string, Array> arrays;
  bool committed = false;
  std::deque<std::shared_ptr<Job>> in_flight;  // submission order, until stored
  std::unique_ptr<SerialWorker> worker = std::make_unique<SerialWorker>();

  void fail(const std::string& what) const {
    throw RuntimeFailure("HDF5 '" + path.string() + "': " + what);
  }
  // A write that HDF5 refused: a full disk says so (writeFailureMessage).
  [[noreturn]] void failWrite(const std::string& what) const {
    std::string inner;
    const int err = hdf5Errno(&inner);
    throwWriteFailure(path, "HDF5 file", err, what + (inner.empty() ? "" : ": " + inner), tmp);
  }
  hid_t object(const std::string& name) {
    if (name.empty() || name == "/") return file;
    const auto it = arrays.find(name);
    if (it != arrays.end()) return it->second.ds;
    return -1;
  }

  void submit(Array& a, std::vector<std::uint8_t> bytes) {
    auto job = std::make_shared<Job>();
    job->array = &a;
    job->index = a.chunks++;
    job->bytes = std::move(bytes);
    const std::string where = "'" + path.string() + "'";
    job->ticket = worker->post([job, where] {
      const std::vector<std::uint8_t> in = shuffled(job->bytes, typeSize(job->array->type));
      job->bytes = deflateChunk(in.data(), in.size(), kDeflateLevel, where.c_str());
    });
    in_flight.push_back(std::move(job));
    while (in_flight.size() > kLagChunks) storeOldest();
  }

  // Waits for the oldest submitted chunk and writes it into the file.
  void storeOldest() {
    std::shared_ptr<Job> job = std::move(in_flight.front());
    in_flight.pop_front();
    worker->waitFor(job->ticket);
    Array& a = *job->array;
    std::vector<hsize_t> offset(a.row_dims.size() + 1, 0);
    offset[0] = job->index * a.chunk_rows;
    if (H5Dwrite_chunk(a.ds, H5P_DEFAULT, 0, offset.data(), job->bytes.size(), job->bytes.data()) <
        0) {
      failWrite("cannot write a chunk");
    }
  }

  // At commit: the partial last chunks, zero-padded to full chunks as HDF5
  // stores them, then everything still in flight.
  void drain() {
    for (auto& [name, a] : arrays) {
      if (a.pending.empty()) continue;
      std::vector<std::uint8_t> last = std::move(a.pending);
      last.resize(a.chunk_rows * a.row_bytes, 0);
      submit(a, std::move(last));
    }
    while (!in_flight.empty()) storeOldest();
  }
};

void skipHdf5ExitCleanup() { H5dont_atexit(); }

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
  impl_->worker.reset();  // finishes its tasks, which read the arrays
  if (!impl_->committed) {
    const QuietHdf5 quiet;
    std::error_code ec;
    std::filesystem::resize_file(impl_->tmp, 0,
                                 ec);  // room for the closing writes (closeAbandoned)
    impl_->arrays.clear();
    h5::closeAbandoned(impl_->file, impl_->tmp);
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
  if (a.ds < 0) impl_->failWrite("cannot create array '" + name + "'");
  a.chunk_rows = chunk_rows;
  a.row_bytes = row_elems * typeSize(type);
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
  if (H5Dset_extent(a.ds, dims.data()) < 0) impl_->failWrite("cannot extend '" + name + "'");
  const auto* b = static_cast<const std::uint8_t*>(data);
  a.pending.insert(a.pending.end(), b, b + rows * a.row_bytes);
  a.rows += rows;
  const std::size_t chunk_bytes = a.chunk_rows * a.row_bytes;
  if (a.pending.size() == chunk_bytes) {  // the common case: hand the buffer over
    impl_->submit(a, std::move(a.pending));
    a.pending = {};
    return;
  }
  std::size_t from = 0;
  while (a.pending.size() - from >= chunk_bytes) {
    impl_->submit(a, std::vector<std::uint8_t>(a.pending.begin() + from,
                                               a.pending.begin() + from + chunk_bytes));
    from += chunk_bytes;
  }
  if (from > 0) a.pending.erase(a.pending.begin(), a.pending.begin() + from);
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
    impl_->failWrite("cannot write attribute '" + name + "'");
}

void H5TableWriter::attribute(const std::string& object, const std::string& name, double value) {
  QuietHdf5 quiet;
  const hid_t obj = impl_->object(object);
  if (obj < 0) impl_->fail("attribute on unknown object '" + object + "'");
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(obj, name.c_str(), H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT),
          H5Aclose);
  if (attr < 0 || H5Awrite(attr, H5T_NATIVE_DOUBLE, &value) < 0)
    impl_->failWrite("cannot write attribute '" + name + "'");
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
    impl_->failWrite("cannot write attribute '" + name + "'");
}

void H5TableWriter::commit() {
  QuietHdf5 quiet;
  impl_->drain();
  impl_->worker->finish();
  impl_->arrays.clear();
  if (H5Fflush(impl_->file, H5F_SCOPE_GLOBAL) < 0) impl_->failWrite("cannot flush");
  // Closing writes what the flush left (the superblock's end of file).
  const hid_t file = impl_->file.id;
  impl_->file.id = -1;
  if (H5Fclose(file) < 0) {
    std::string inner;
    const int err = hdf5Errno(&inner);
    // A file HDF5 could not close crashes the library at exit: truncated,
    // the retry has room (the file is removed either way).
    std::error_code ec;
    std::filesystem::resize_file(impl_->tmp, 0, ec);
    H5Fclose(file);
    throwWriteFailure(impl_->path, "HDF5 file", err, "cannot close: " + inner, impl_->tmp);
  }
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
