#include "core/dataset.h"

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>

#include "core/checksum.h"
#include "core/chunk_worker.h"
#include "core/error.h"
#include "core/hdf5_util.h"
#include "core/write_failure.h"

namespace iaknn {
namespace {

constexpr std::size_t kStringLen = 48;
// File attribute that promises a "sha256" attribute on every array: the
// SHA-256 of its elements in native (little-endian) order, row-major.
constexpr const char* kIntegrityAttr = "integrity";
constexpr const char* kIntegrityScheme = "sha256-per-array-v1";
constexpr const char* kArrayChecksumAttr = "sha256";
// The whole file's checksum lives in HDF5's user block, which the library
// skips: "iaknn-sha256:<hex>\n" over every byte after the block. It is
// checked before HDF5 parses anything, because HDF5 1.10's parser has
// memory errors on some corrupt files (heap overflows and SIGSEGV, found by
// tests/fuzz/fuzz_dataset) instead of failing cleanly.
constexpr hsize_t kUserBlockBytes = 512;
constexpr char kFileTag[] = "iaknn-sha256:";
constexpr std::size_t kFileTagLen = sizeof kFileTag - 1;

// Returns the file's recorded digest and whether it matches; "" when the
// file carries none.
std::string fileChecksum(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("dataset '" + path.string() + "' cannot be opened");
  std::string head(kUserBlockBytes, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  if (in.gcount() != static_cast<std::streamsize>(kUserBlockBytes) ||
      head.compare(0, kFileTagLen, kFileTag) != 0) {
    return "";
  }
  const std::string want = head.substr(kFileTagLen, 64);
  Sha256 h;
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h.update(buf.data(), static_cast<std::size_t>(in.gcount()));
  }
  const std::string got = h.hex();
  if (got != want) {
    throw InputError("dataset '" + path.string() +
                     "': checksum mismatch: its contents hash to sha256:" + got.substr(0, 16) +
                     "..., the file records sha256:" + want.substr(0, 16) +
                     "... (flipped bytes, cut short or edited; the file is refused)");
  }
  return want;
}

// A failed HDF5 write, with the errno its file driver recorded; finish()
// turns it into a message about the file (writeFailureMessage).
struct Hdf5WriteError : RuntimeFailure {
  int err;
  Hdf5WriteError(const std::string& what, int e) : RuntimeFailure(what), err(e) {}
};

void writeFileChecksum(const std::filesystem::path& path) {
  std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
  f.seekg(static_cast<std::streamoff>(kUserBlockBytes));
  Sha256 h;
  std::vector<char> buf(1 << 20);
  while (f) {
    f.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h.update(buf.data(), static_cast<std::size_t>(f.gcount()));
  }
  f.clear();
  f.seekp(0);
  const std::string tag = kFileTag + h.hex() + "\n";
  f.write(tag.data(), static_cast<std::streamsize>(tag.size()));
  if (!f.flush()) throw Hdf5WriteError("cannot write the checksum", errno);
}

using h5::Id;
using h5::QuietHdf5;

void check(herr_t rc, const std::string& what) {
  if (rc < 0) {
    std::string inner;
    const int err = hdf5Errno(&inner);
    throw Hdf5WriteError("HDF5: " + what + (inner.empty() ? "" : ": " + inner), err);
  }
}

void writeAttr(hid_t obj, const char* name, const std::string& value);

void writeAttr(hid_t obj, const char* name, const std::string& value) {
  Id type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type, std::max<std::size_t>(1, value.size()));
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  check(H5Awrite(attr, type, value.data()), name);
}

void writeAttr(hid_t obj, const char* name, double value) {
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(obj, name, H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  check(H5Awrite(attr, H5T_NATIVE_DOUBLE, &value), name);
}

void writeAttr(hid_t obj, const char* name, std::int64_t value) {
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(obj, name, H5T_NATIVE_INT64, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  check(H5Awrite(attr, H5T_NATIVE_INT64, &value), name);
}

struct Reader {
  const std::filesystem::path& path;
  hid_t file;
  bool promised = false;                     // check the per-array checksums
  mutable bool has_array_checksums = false;  // the file carries kIntegrityAttr
  std::uintmax_t file_bytes = 0;

  [[noreturn]] void fail(const std::string& what) const {
    throw InputError("dataset '" + path.string() + "': " + what);
  }

  bool hasAttr(const char* name) const { return H5Aexists(file, name) > 0; }

  std::string strAttr(const char* name) const {
    if (!hasAttr(name))
      fail(std::string("missing attribute '") + name + "' (not an iaknn dataset?)");
    Id attr(H5Aopen(file, name, H5P_DEFAULT), H5Aclose);
    Id type(H5Aget_type(attr), H5Tclose);
    if (H5Tget_class(type) != H5T_STRING)
      fail(std::string("attribute '") + name + "' is not a string");
    std::string s;
    if (!h5::readStringAttribute(attr, type, &s))
      fail(std::string("cannot read attribute '") + name + "'");
    return s;
  }

  // Range-checked before narrowing: a huge value must not wrap into a valid one.
  int intAttr(const char* name, std::int64_t lo, std::int64_t hi) const {
    const auto v = numAttr<std::int64_t>(name, H5T_NATIVE_INT64);
    if (v < lo || v > hi) {
      fail(std::string("attribute '") + name + "' is " + std::to_string(v) +
           "; allowed: " + std::to_string(lo) + " to " + std::to_string(hi));
    }
    return static_cast<int>(v);
  }

  template <class T>
  T numAttr(const char* name, hid_t type) const {
    if (!hasAttr(name))
      fail(std::string("missing attribute '") + name + "' (not an iaknn dataset?)");
    Id attr(H5Aopen(file, name, H5P_DEFAULT), H5Aclose);
    T v{};
    if (H5Aread(attr, type, &v) < 0) fail(std::string("cannot read attribute '") + name + "'");
    return v;
  }

  // Rows [first, first + count) of an array whose shape was checked (see
  // checkShape), read by hyperslab.
  template <class T>
  std::vector<T> rows(const char* name, hid_t type, hsize_t per_row, hsize_t first,
                      hsize_t count) const {
    std::vector<T> out(count * per_row);
    if (count > 0) readRows(name, type, first, count, out.data());
    return out;
  }

  void readRows(const char* name, hid_t type, hsize_t first, hsize_t count, void* buf) const {
    Id ds(open(name));
    Id space(H5Dget_space(ds), H5Sclose);
    const int rank = H5Sget_simple_extent_ndims(space);
    std::vector<hsize_t> dims(rank), start(rank, 0), n(rank);
    H5Sget_simple_extent_dims(space, dims.data(), nullptr);
    n = dims;
    start[0] = first;
    n[0] = count;
    H5Sselect_hyperslab(space, H5S_SELECT_SET, start.data(), nullptr, n.data(), nullptr);
    Id mem(H5Screate_simple(rank, n.data(), nullptr), H5Sclose);
    if (H5Dread(ds, type, mem, space, H5P_DEFAULT, buf) < 0) {
      fail(std::string("cannot read dataset '") + name + "' (file truncated or corrupt?)");
    }
  }

  // The array's shape is {W, tail...}, and it is not larger than the file
  // could hold.
  void checkShape(const char* name, const std::vector<hsize_t>& expect,
                  std::size_t element_bytes) const {
    Id ds(open(name));
    Id space(H5Dget_space(ds), H5Sclose);
    const int rank = H5Sget_simple_extent_ndims(space);
    std::vector<hsize_t> dims(rank > 0 ? rank : 0);
    if (rank > 0) H5Sget_simple_extent_dims(space, dims.data(), nullptr);
    if (dims != expect) {
      std::string got, want;
      for (auto d : dims) got += (got.empty() ? "" : "x") + std::to_string(d);
      for (auto d : expect) want += (want.empty() ? "" : "x") + std::to_string(d);
      fail(std::string("dataset '") + name + "' has shape " + got + ", expected " + want);
    }
    hsize_t total = 1;
    for (auto d : dims) total *= d;
    checkSize(name, total, element_bytes);
  }

  // The per-array checksum of a file read without the whole-file one,
  // computed over the array read in slices of `rows_per_read` rows.
  void verifyStreamed(const char* name, hid_t type, std::size_t row_bytes, hsize_t W,
                      hsize_t rows_per_read) const {
    if (!promised) return;
    Sha256 sha;
    std::vector<unsigned char> buf;
    for (hsize_t first = 0; first < W; first += rows_per_read) {
      const hsize_t n = std::min(rows_per_read, W - first);
      buf.resize(n * row_bytes);
      readRows(name, type, first, n, buf.data());
      sha.update(buf.data(), buf.size());
    }
    Id ds(open(name));
    expectChecksum(ds, name, sha.hex());
  }

  Id open(const char* name) const {
    if (H5Lexists(file, name, H5P_DEFAULT) <= 0)
      fail(std::string("missing dataset '") + name + "'");
    Id ds(H5Dopen2(file, name, H5P_DEFAULT), H5Dclose);
    if (ds < 0) fail(std::string("dataset '") + name + "' cannot be opened (corrupt file?)");
    return ds;
  }

  // Shapes come from the file: a corrupt one must not make us allocate
  // without bound. Deflate packs at most ~1032:1, so no file of ours holds
  // more than that times its size.
  void checkSize(const char* name, hsize_t elements, std::size_t element_bytes) const {
    const double bytes = static_cast<double>(elements) * static_cast<double>(element_bytes);
    const double limit = 1100.0 * static_cast<double>(file_bytes) + (1 << 20);
    if (bytes > limit) {
      fail(std::string("dataset '") + name + "' declares " + std::to_string(elements) +
           " elements (" + std::to_string(static_cast<long long>(bytes / (1 << 20))) +
           " MiB), more than a file of " + std::to_string(file_bytes) +
           " bytes can hold (corrupt file?)");
    }
  }

  // With the file's integrity promise, every array must carry its checksum
  // and match it (verifyStreamed); a file without the promise (h5py, an
  // older build) is read unverified, which readDataset reports.
  void expectChecksum(hid_t ds, const char* name, const std::string& got) const {
    if (H5Aexists(ds, kArrayChecksumAttr) <= 0)
      fail(std::string("dataset '") + name + "' has no '" + kArrayChecksumAttr +
           "' attribute although the file promises " + kIntegrityScheme + " (edited?)");
    Id attr(H5Aopen(ds, kArrayChecksumAttr, H5P_DEFAULT), H5Aclose);
    Id type(H5Aget_type(attr), H5Tclose);
    std::string want;
    if (H5Tget_class(type) != H5T_STRING || !h5::readStringAttribute(attr, type, &want)) {
      fail(std::string("dataset '") + name + "': checksum attribute is unreadable");
    }
    if (got != want) {
      fail(std::string("checksum mismatch in array '") + name + "': contents hash to sha256 " +
           got.substr(0, 16) + "..., the file records " + want.substr(0, 16) +
           "... (flipped bytes or an edit; the file is refused)");
    }
  }
};

// Every per-window array of the file, in the order it is written: its name,
// element type (or a fixed-length string), and elements per window (the
// trailing dimensions).
struct ArrayDesc {
  const char* name;
  H5Type type;
  std::vector<hsize_t> tail;  // dimensions after W
  bool string = false;        // kStringLen-byte null-padded strings (type unused)
};

std::size_t elemBytes(const ArrayDesc& a) { return a.string ? kStringLen : h5::typeSize(a.type); }

hid_t fileType(const ArrayDesc& a, Id& string_type) {
  if (!a.string) return h5::nativeType(a.type);
  string_type = Id(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(string_type, kStringLen);
  H5Tset_strpad(string_type, H5T_STR_NULLPAD);
  return string_type;
}

// Windows per chunk along W (smaller files get one chunk of W windows).
constexpr std::size_t kChunkWindows = 256;
// DatasetReader's slices when it hashes an array: whole chunks.
constexpr hsize_t kReadWindows = 16 * kChunkWindows;
// HDF5's deflate level for every array.
constexpr int kDeflateLevel = 4;

}  // namespace

// Rows accumulate per array; each full chunk of kChunkWindows windows goes to
// a worker thread that hashes and deflates it while the caller produces the
// next ones (in `generate` the caller is the SUMO thread, and the second core
// was idle). The compressed chunks wait in a spill file beside the output,
// so memory holds a few chunks however large the split (a 10 M-window split
// is ~74 GB compressed). finish() writes them with H5Dwrite_chunk:
// the streams HDF5's own deflate filter would write (compress2 at the same
// level over the same chunk, zeros past W in the edge chunk), so any HDF5
// reader decodes them; only where HDF5 places a few metadata blocks differs
// from a file written through H5Dwrite.
struct DatasetWriter::Impl {
  std::filesystem::path path;
  WindowSpec spec;
  std::map<std::string, std::string> attributes;
  hsize_t H = 0, L = 0, N = 0, F = 0;
  std::vector<ArrayDesc> arrays;
  std::vector<std::size_t> row_bytes;  // bytes per window, per array
  std::int64_t windows = 0;
  bool finished = false;
  // targets_observed is written when the windows carry it (all or none:
  // the first window decides), so a file upgraded from one without it does
  // not claim the truth as what the sensor saw.
  static constexpr std::size_t kObserved = 14;
  bool with_observed = false;
  bool written(std::size_t i) const { return i != kObserved || with_observed; }

  // Caller side: the rows of the chunk being filled.
  std::vector<std::vector<std::uint8_t>> pending;
  std::size_t pending_rows = 0;

  // Worker side: each full chunk is hashed (in order: the per-array
  // SHA-256 runs over the rows as they come) and deflated on the worker.
  std::vector<std::unique_ptr<Sha256>> sha;
  struct Spilled {
    std::uint64_t offset, size;
  };
  std::vector<std::vector<Spilled>> compressed;  // [array][chunk] in the spill file
  std::filesystem::path spill_path;
  std::FILE* spill = nullptr;
  std::uint64_t spill_bytes = 0;
  int spill_errno = 0;  // the first failed spill write's errno; nothing spills after it
  // A bounded queue: a producer faster than deflate waits instead of
  // holding every raw chunk in memory. Declared last: destroyed first, so
  // its tasks finish while what they touch is alive.
  SerialWorker worker{4};

  Impl(std::filesystem::path p, const WindowSpec& s, std::map<std::string, std::string> attrs)
      : path(std::move(p)), spec(s), attributes(std::move(attrs)) {
    H = spec.history_frames;
    L = spec.horizon_frames;
    N = spec.agents;
    F = featureCount(spec.agents);
    arrays = {{"inputs", H5Type::kFloat32, {H, N, F}},
              {"input_mask", H5Type::kUInt8, {H, N}},
              {"history_truth", H5Type::kFloat32, {H, N, 2}},
              {"targets", H5Type::kFloat32, {L, N, 2}},
              {"target_mask", H5Type::kUInt8, {L, N}},
              {"agent_ids", H5Type::kInt64, {N}},
              {"host_id", H5Type::kInt64, {}},
              {"frame", H5Type::kInt64, {}},
              {"time_s", H5Type::kFloat64, {}},
              {"noise_scale", H5Type::kFloat64, {}},
              {"origin", H5Type::kFloat64, {2}},
              {"seed", H5Type::kUInt64, {}},
              {"scenario", H5Type::kUInt8, {}, true},
              {"sensor_profile", H5Type::kUInt8, {}, true},
              {"targets_observed", H5Type::kFloat32, {L, N, 2}}};
    for (const auto& a : arrays) {
      std::size_t n = elemBytes(a);
      for (auto d : a.tail) n *= d;
      row_bytes.push_back(n);
      sha.push_back(std::make_unique<Sha256>());
    }
    pending.resize(arrays.size());
    compressed.resize(arrays.size());
  }

  void submit(std::size_t chunk_rows) {
    auto rows = std::make_shared<std::vector<std::vector<std::uint8_t>>>(std::move(pending));
    pending.assign(arrays.size(), {});
    pending_rows = 0;
    worker.post([this, rows, chunk_rows] {
      for (std::size_t i = 0; i < arrays.size(); ++i) {
        if (!written(i)) continue;
        std::vector<std::uint8_t>& r = (*rows)[i];
        sha[i]->update(r.data(), r.size());
        r.resize(chunk_rows * row_bytes[i], 0);  // edge chunk: zeros past W
        spillChunk(i, deflateChunk(r.data(), r.size(), kDeflateLevel, arrays[i].name));
        std::vector<std::uint8_t>().swap(r);
      }
    });
  }

  // Worker side, in chunk order.
  void spillChunk(std::size_t i, const std::vector<std::uint8_t>& bytes) {
    if (spill_errno != 0) return;
    if (!spill) {
      spill_path = path.string() + ".spill-" + std::to_string(::getpid());
      spill = std::fopen(spill_path.c_str(), "w+b");
      if (!spill) {
        spill_errno = errno ? errno : EIO;
        return;
      }
    }
    if (std::fwrite(bytes.data(), 1, bytes.size(), spill) != bytes.size()) {
      spill_errno = errno ? errno : EIO;
      return;
    }
    compressed[i].push_back({spill_bytes, bytes.size()});
    spill_bytes += bytes.size();
  }

  ~Impl() {
    try {
      worker.finish();  // its tasks write the spill file
    } catch (...) {
      // reported by finish() already, or the writer is abandoned
    }
    closeSpill();
  }
  void closeSpill() {
    if (!spill) return;
    std::fclose(spill);
    spill = nullptr;
    std::error_code ec;
    std::filesystem::remove(spill_path, ec);
  }

  template <class T>
  void put(std::size_t i, const T* data, std::size_t count) {
    const auto* b = reinterpret_cast<const std::uint8_t*>(data);
    pending[i].insert(pending[i].end(), b, b + count * sizeof(T));
  }
  template <class T>
  void put(std::size_t i, const T& value) {
    put(i, &value, 1);
  }
  void putString(std::size_t i, const std::string& v) {
    const std::size_t at = pending[i].size();
    pending[i].resize(at + kStringLen, 0);
    std::memcpy(&pending[i][at], v.data(), std::min(kStringLen, v.size()));
  }

  void add(const SceneWindow& w) {
    if (finished) throw RuntimeFailure("DatasetWriter: add() after finish()");
    if (w.history != static_cast<int>(H) || w.horizon != static_cast<int>(L) ||
        w.agents != static_cast<int>(N) || w.features != static_cast<int>(F) ||
        w.inputs.size() != H * N * F || w.input_mask.size() != H * N ||
        w.history_truth.size() != H * N * 2 || w.targets.size() != L * N * 2 ||
        w.target_mask.size() != L * N || w.agent_ids.size() != N ||
        (!w.targets_observed.empty() && w.targets_observed.size() != L * N * 2)) {
      throw RuntimeFailure("writeDataset: a window's shape does not match the WindowSpec");
    }
    if (windows == 0) with_observed = !w.targets_observed.empty();
    if (with_observed == w.targets_observed.empty()) {
      throw RuntimeFailure("writeDataset: some windows carry targets_observed and others do not");
    }
    if (pending_rows == 0) {
      for (std::size_t i = 0; i < arrays.size(); ++i)
        pending[i].reserve(kChunkWindows * row_bytes[i]);
    }
    put(0, w.inputs.data(), w.inputs.size());
    put(1, w.input_mask.data(), w.input_mask.size());
    put(2, w.history_truth.data(), w.history_truth.size());
    put(3, w.targets.data(), w.targets.size());
    put(4, w.target_mask.data(), w.target_mask.size());
    put(5, w.agent_ids.data(), w.agent_ids.size());
    put(6, w.host_id);
    put(7, w.frame);
    put(8, w.time_s);
    put(9, w.noise_scale);
    put(10, w.origin_x_m);
    put(10, w.origin_y_m);
    put(11, w.seed);
    putString(12, w.scenario);
    putString(13, w.sensor_profile);
    if (with_observed) put(kObserved, w.targets_observed.data(), w.targets_observed.size());
    ++windows;
    if (++pending_rows == kChunkWindows) submit(kChunkWindows);
  }

  void finish() {
    if (finished) throw RuntimeFailure("DatasetWriter: finish() called twice");
    finished = true;
    const auto W = static_cast<hsize_t>(windows);
    const hsize_t chunk_rows = std::min<hsize_t>(W, kChunkWindows);
    if (pending_rows > 0) submit(chunk_rows);
    worker.finish();

    const QuietHdf5 quiet;
    const std::filesystem::path tmp = path.string() + ".tmp-" + std::to_string(::getpid());
    // The chunks are compressed already: refuse a file the disk cannot hold
    // before writing any of it.
    std::uintmax_t needed = kUserBlockBytes;
    for (const auto& chunks : compressed) {
      for (const auto& c : chunks) needed += c.size;
    }
    if (spill_errno != 0 || (spill && std::fflush(spill) != 0)) {
      const int err = spill_errno ? spill_errno : errno;
      const std::filesystem::path partial = spill_path;
      closeSpill();
      throwWriteFailure(path, "dataset", err, "cannot keep its compressed chunks", partial, needed);
    }
    requireSpace(path, "dataset", needed);
    try {  // a failed write leaves no temp file behind
      Id fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
      check(H5Pset_userblock(fcpl, kUserBlockBytes), "user block");
      H5Pset_obj_track_times(fcpl, false);  // the root group, too
      Id file(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl, H5P_DEFAULT), H5Fclose);
      if (file < 0) {
        throw InputError("cannot create '" + path.string() +
                         "': directory missing or not writable");
      }
      // Until it is closed below, a failure closes it as abandoned.
      struct Abandon {
        Id& file;
        const std::filesystem::path& tmp;
        ~Abandon() { h5::closeAbandoned(file, tmp); }
      } abandon{file, tmp};
      for (std::size_t i = 0; i < arrays.size(); ++i)
        if (written(i)) writeArray(file, i, W, chunk_rows);
      writeAttributes(file);
      check(H5Fflush(file, H5F_SCOPE_GLOBAL), "flush " + tmp.string());
      const hid_t id = file.id;
      file.id = -1;
      check(H5Fclose(id), "close " + tmp.string());
      closeSpill();
      writeFileChecksum(tmp);  // before the rename: no reader sees the file without it
    } catch (const Hdf5WriteError& e) {
      const std::string message =
          writeFailureMessage(path, "dataset", e.err, e.what(), tmp, needed);
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw RuntimeFailure(message);
    } catch (...) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw;
    }
    std::filesystem::rename(tmp, path);
  }

  void writeArray(hid_t file, std::size_t i, hsize_t W, hsize_t chunk_rows) {
    const ArrayDesc& a = arrays[i];
    std::vector<hsize_t> dims{W};
    dims.insert(dims.end(), a.tail.begin(), a.tail.end());
    Id string_type;
    const hid_t type = fileType(a, string_type);
    Id space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
    Id plist(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    // No modification times in the file: the same windows give the same bytes.
    H5Pset_obj_track_times(plist, false);
    hsize_t per_window = 1;
    for (auto d : a.tail) per_window *= d;
    const bool chunked = W * per_window > 0;
    if (chunked) {
      std::vector<hsize_t> chunk = dims;
      chunk[0] = chunk_rows;
      H5Pset_chunk(plist, static_cast<int>(chunk.size()), chunk.data());
      H5Pset_deflate(plist, kDeflateLevel);
    }
    Id ds(H5Dcreate2(file, a.name, type, space, H5P_DEFAULT, plist, H5P_DEFAULT), H5Dclose);
    if (ds < 0) check(-1, std::string("cannot create dataset ") + a.name);
    if (chunked) {
      std::vector<hsize_t> offset(dims.size(), 0);
      std::vector<std::uint8_t> bytes;
      for (std::size_t c = 0; c < compressed[i].size(); ++c) {
        offset[0] = c * chunk_rows;
        const Spilled& at = compressed[i][c];
        bytes.resize(at.size);
        if (fseeko(spill, static_cast<off_t>(at.offset), SEEK_SET) != 0 ||
            std::fread(bytes.data(), 1, bytes.size(), spill) != bytes.size()) {
          throw RuntimeFailure("dataset '" + path.string() +
                               "': cannot read back its spill file '" + spill_path.string() + "'");
        }
        check(H5Dwrite_chunk(ds, H5P_DEFAULT, 0, offset.data(), bytes.size(), bytes.data()),
              a.name);
      }
    }
    writeAttr(ds, kArrayChecksumAttr, sha[i]->hex());
  }

  void writeAttributes(hid_t file) {
    writeAttr(file, "format", std::string("iaknn-windows"));
    writeAttr(file, kIntegrityAttr, std::string(kIntegrityScheme));
    writeAttr(file, "dt_s", spec.dt_s);
    writeAttr(file, "history_s", spec.dt_s * spec.history_frames);
    writeAttr(file, "horizon_s", spec.dt_s * spec.horizon_frames);
    writeAttr(file, "history_frames", static_cast<std::int64_t>(H));
    writeAttr(file, "horizon_frames", static_cast<std::int64_t>(L));
    writeAttr(file, "agents", static_cast<std::int64_t>(N));
    writeAttr(file, "features", static_cast<std::int64_t>(F));
    writeAttr(file, "feature_layout_version", static_cast<std::int64_t>(kFeatureLayoutVersion));
    std::string names;
    for (const auto& n : featureNames(spec.agents)) names += (names.empty() ? "" : ",") + n;
    writeAttr(file, "feature_names", names);
    for (const auto& [k, v] : attributes) writeAttr(file, k.c_str(), v);
  }
};

DatasetWriter::DatasetWriter(std::filesystem::path path, const WindowSpec& spec,
                             std::map<std::string, std::string> attributes)
    : impl_(std::make_unique<Impl>(std::move(path), spec, std::move(attributes))) {}
DatasetWriter::~DatasetWriter() = default;
void DatasetWriter::add(const SceneWindow& window) { impl_->add(window); }
void DatasetWriter::setAttribute(const std::string& key, std::string value) {
  impl_->attributes[key] = std::move(value);
}
void DatasetWriter::finish() { impl_->finish(); }
std::int64_t DatasetWriter::windows() const { return impl_->windows; }

void writeDataset(const std::filesystem::path& path, const std::vector<SceneWindow>& windows,
                  const WindowSpec& spec, const std::map<std::string, std::string>& attributes) {
  DatasetWriter writer(path, spec, attributes);
  for (const SceneWindow& w : windows) writer.add(w);
  writer.finish();
}

namespace {

DatasetInfo readInfo(const Reader& r) {
  if (!r.hasAttr("format") || r.strAttr("format") != "iaknn-windows") {
    r.fail("not an iaknn windows file (attribute 'format' is missing or not 'iaknn-windows')");
  }
  DatasetInfo info;
  info.dt_s = r.numAttr<double>("dt_s", H5T_NATIVE_DOUBLE);
  info.history = r.intAttr("history_frames", 1, 100000);
  info.horizon = r.intAttr("horizon_frames", 1, 100000);
  info.agents = r.intAttr("agents", 1, 64);
  info.features = r.intAttr("features", 1, 100000);
  info.feature_layout_version = r.intAttr("feature_layout_version", 0, 1000000);
  if (info.feature_layout_version != kFeatureLayoutVersion) {
    r.fail("feature_layout_version " + std::to_string(info.feature_layout_version) +
           " is not supported; this build reads version " + std::to_string(kFeatureLayoutVersion));
  }
  if (info.agents < 1 || info.agents > 64 || info.history < 1 || info.history > 100000 ||
      info.horizon < 1 || info.horizon > 100000 || info.features != featureCount(info.agents)) {
    r.fail("inconsistent shape attributes (agents " + std::to_string(info.agents) + ", features " +
           std::to_string(info.features) + ")");
  }
  const std::string names = r.strAttr("feature_names");
  std::size_t start = 0;
  while (start <= names.size()) {
    const auto comma = names.find(',', start);
    info.feature_names.push_back(names.substr(start, comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (r.hasAttr(kIntegrityAttr)) {
    const std::string scheme = r.strAttr(kIntegrityAttr);
    if (scheme != kIntegrityScheme) {
      r.fail(std::string("attribute '") + kIntegrityAttr + "' is '" + scheme +
             "'; this build checks '" + kIntegrityScheme + "'");
    }
    r.has_array_checksums = true;
  }
  for (const char* key : {"software_version", "card", "suite"}) {
    if (r.hasAttr(key)) info.attributes[key] = r.strAttr(key);
  }
  Id ds(r.open("host_id"));
  Id space(H5Dget_space(ds), H5Sclose);
  hsize_t n = 0;
  if (H5Sget_simple_extent_ndims(space) != 1) r.fail("dataset 'host_id' must be one-dimensional");
  H5Sget_simple_extent_dims(space, &n, nullptr);
  info.windows = static_cast<std::int64_t>(n);
  return info;
}

// The whole-file checksum, before any HDF5 call. Files without one are
// refused unless the caller trusts them (verify --upgrade, tests).
bool checkBeforeParsing(const std::filesystem::path& path, const DatasetReadOptions& options) {
  if (!std::filesystem::exists(path))
    throw InputError("dataset '" + path.string() + "' does not exist");
  if (!fileChecksum(path).empty()) return true;
  if (!options.allow_unverified) {
    throw InputError("dataset '" + path.string() +
                     "' carries no checksum (not written by iaknn, written before checksums, or "
                     "rewritten by a tool "
                     "that dropped it), so it is not read; if you trust it, add one with 'iaknn "
                     "verify --upgrade " +
                     path.string() + "'");
  }
  return false;
}

hid_t openOrFail(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path))
    throw InputError("dataset '" + path.string() + "' does not exist");
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    throw InputError("dataset '" + path.string() +
                     "' is not an HDF5 file (truncated or another format)");
  }
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0)
    throw InputError("dataset '" + path.string() + "' cannot be opened (truncated or corrupt)");
  return f;
}

}  // namespace

DatasetInfo readDatasetInfo(const std::filesystem::path& path, const DatasetReadOptions& options) {
  const bool verified = checkBeforeParsing(path, options);
  const QuietHdf5 quiet;
  Id file(openOrFail(path), H5Fclose);
  DatasetInfo info = readInfo(Reader{path, file, false, false, std::filesystem::file_size(path)});
  info.verified = verified;
  return info;
}

struct DatasetReader::Impl {
  std::filesystem::path path;
  Id file;
  Reader r;
  DatasetInfo info;
  Id string_type;
  bool has_observed = false;  // targets_observed (files since it was added)

  Impl(std::filesystem::path p, const DatasetReadOptions& options)
      : path(std::move(p)), file(-1, H5Fclose), r{path, -1, false, false, 0} {
    const bool verified = checkBeforeParsing(path, options);
    const QuietHdf5 quiet;
    file = Id(openOrFail(path), H5Fclose);
    r.file = file;
    r.file_bytes = std::filesystem::file_size(path);
    info = readInfo(r);
    // The file's checksum already covers every array; hashing each again is
    // only worth it for a file read without one.
    r.promised = r.has_array_checksums && !verified;
    info.verified = verified;
    string_type = Id(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(string_type, kStringLen);
    H5Tset_strpad(string_type, H5T_STR_NULLPAD);
    const hsize_t W = info.windows, H = info.history, L = info.horizon, N = info.agents,
                  F = info.features;
    struct Shape {
      const char* name;
      std::vector<hsize_t> dims;
      hid_t type;
      std::size_t bytes;
    };
    const std::vector<Shape> shapes = {{"inputs", {W, H, N, F}, H5T_NATIVE_FLOAT, 4},
                                       {"input_mask", {W, H, N}, H5T_NATIVE_UINT8, 1},
                                       {"history_truth", {W, H, N, 2}, H5T_NATIVE_FLOAT, 4},
                                       {"targets", {W, L, N, 2}, H5T_NATIVE_FLOAT, 4},
                                       {"target_mask", {W, L, N}, H5T_NATIVE_UINT8, 1},
                                       {"agent_ids", {W, N}, H5T_NATIVE_INT64, 8},
                                       {"host_id", {W}, H5T_NATIVE_INT64, 8},
                                       {"frame", {W}, H5T_NATIVE_INT64, 8},
                                       {"time_s", {W}, H5T_NATIVE_DOUBLE, 8},
                                       {"noise_scale", {W}, H5T_NATIVE_DOUBLE, 8},
                                       {"origin", {W, 2}, H5T_NATIVE_DOUBLE, 8},
                                       {"seed", {W}, H5T_NATIVE_UINT64, 8},
                                       {"scenario", {W}, string_type, kStringLen},
                                       {"sensor_profile", {W}, string_type, kStringLen}};
    std::vector<Shape> present = shapes;
    has_observed = H5Lexists(file, "targets_observed", H5P_DEFAULT) > 0;
    if (has_observed) present.push_back({"targets_observed", {W, L, N, 2}, H5T_NATIVE_FLOAT, 4});
    for (const Shape& a : present) {
      r.checkShape(a.name, a.dims, a.bytes);
      std::size_t row = a.bytes;
      for (std::size_t d = 1; d < a.dims.size(); ++d) row *= a.dims[d];
      r.verifyStreamed(a.name, a.type, row, W, kReadWindows);
    }
  }

  std::vector<SceneWindow> read(hsize_t first, hsize_t count) {
    const QuietHdf5 quiet;
    const hsize_t H = info.history, L = info.horizon, N = info.agents, F = info.features;
    const auto inputs = r.rows<float>("inputs", H5T_NATIVE_FLOAT, H * N * F, first, count);
    const auto input_mask =
        r.rows<std::uint8_t>("input_mask", H5T_NATIVE_UINT8, H * N, first, count);
    const auto history_truth =
        r.rows<float>("history_truth", H5T_NATIVE_FLOAT, H * N * 2, first, count);
    const auto targets = r.rows<float>("targets", H5T_NATIVE_FLOAT, L * N * 2, first, count);
    const auto target_mask =
        r.rows<std::uint8_t>("target_mask", H5T_NATIVE_UINT8, L * N, first, count);
    const auto agent_ids = r.rows<std::int64_t>("agent_ids", H5T_NATIVE_INT64, N, first, count);
    const auto host_id = r.rows<std::int64_t>("host_id", H5T_NATIVE_INT64, 1, first, count);
    const auto frame = r.rows<std::int64_t>("frame", H5T_NATIVE_INT64, 1, first, count);
    const auto time_s = r.rows<double>("time_s", H5T_NATIVE_DOUBLE, 1, first, count);
    const auto noise = r.rows<double>("noise_scale", H5T_NATIVE_DOUBLE, 1, first, count);
    const auto origin = r.rows<double>("origin", H5T_NATIVE_DOUBLE, 2, first, count);
    const auto seed = r.rows<std::uint64_t>("seed", H5T_NATIVE_UINT64, 1, first, count);
    const auto scenario = r.rows<char>("scenario", string_type, kStringLen, first, count);
    const auto profile = r.rows<char>("sensor_profile", string_type, kStringLen, first, count);
    const auto observed =
        has_observed ? r.rows<float>("targets_observed", H5T_NATIVE_FLOAT, L * N * 2, first, count)
                     : std::vector<float>{};
    const auto str = [](const std::vector<char>& raw, hsize_t i) {
      return std::string(&raw[i * kStringLen], strnlen(&raw[i * kStringLen], kStringLen));
    };
    std::vector<SceneWindow> out(count);
    for (hsize_t i = 0; i < count; ++i) {
      SceneWindow& w = out[i];
      w.history = static_cast<int>(H);
      w.horizon = static_cast<int>(L);
      w.agents = static_cast<int>(N);
      w.features = static_cast<int>(F);
      auto slice = [i](const auto& v, hsize_t per) {
        using T = typename std::decay_t<decltype(v)>::value_type;
        return std::vector<T>(v.begin() + static_cast<std::ptrdiff_t>(i * per),
                              v.begin() + static_cast<std::ptrdiff_t>((i + 1) * per));
      };
      w.inputs = slice(inputs, H * N * F);
      w.input_mask = slice(input_mask, H * N);
      w.history_truth = slice(history_truth, H * N * 2);
      w.targets = slice(targets, L * N * 2);
      w.target_mask = slice(target_mask, L * N);
      if (has_observed) w.targets_observed = slice(observed, L * N * 2);
      w.agent_ids = slice(agent_ids, N);
      w.agent_mask.resize(N);
      for (hsize_t n = 0; n < N; ++n) w.agent_mask[n] = w.agent_ids[n] >= 0;
      w.host_id = host_id[i];
      w.frame = frame[i];
      w.time_s = time_s[i];
      w.noise_scale = noise[i];
      w.origin_x_m = origin[2 * i];
      w.origin_y_m = origin[2 * i + 1];
      w.seed = seed[i];
      w.scenario = str(scenario, i);
      w.sensor_profile = str(profile, i);
      for (float v : w.inputs) {
        if (!std::isfinite(v))
          r.fail("window " + std::to_string(first + i) + " has a non-finite input (NaN/inf)");
      }
    }
    return out;
  }
};

DatasetReader::DatasetReader(const std::filesystem::path& path, const DatasetReadOptions& options)
    : impl_(std::make_unique<Impl>(path, options)) {}
DatasetReader::~DatasetReader() = default;
const DatasetInfo& DatasetReader::info() const { return impl_->info; }
std::int64_t DatasetReader::windows() const { return impl_->info.windows; }

std::vector<SceneWindow> DatasetReader::read(std::int64_t first, std::int64_t count) {
  const std::int64_t W = impl_->info.windows;
  first = std::clamp<std::int64_t>(first, 0, W);
  count = std::clamp<std::int64_t>(count, 0, W - first);
  return impl_->read(static_cast<hsize_t>(first), static_cast<hsize_t>(count));
}

std::vector<SceneWindow> readDataset(const std::filesystem::path& path, DatasetInfo* info_out,
                                     const DatasetReadOptions& options) {
  DatasetReader reader(path, options);
  std::vector<SceneWindow> out = reader.read(0, reader.windows());
  if (info_out) *info_out = reader.info();
  return out;
}

}  // namespace iaknn
