// H5TableWriter: appended rows come back unchanged through HDF5's own
// filter pipeline, whatever the append sizes, and the file is deterministic.
#include "core/h5_table.h"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstdint>
#include <random>
#include <vector>

#include "core/error.h"
#include "tests/common/temp_dir.h"

namespace iaknn {
namespace {

using test::readFile;
using test::TempDir;

struct Data {
  std::vector<float> f;             // rows of [3, 7]
  std::vector<double> d;            // scalar rows
  std::vector<std::int64_t> i;      // rows of [2]
  std::vector<std::uint8_t> u;      // rows of [5]
  std::vector<std::size_t> pieces;  // rows per append
};

Data makeData(std::size_t rows, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0.0f, 30.0f);
  Data x;
  for (std::size_t r = 0; r < rows; ++r) {
    for (int k = 0; k < 21; ++k) x.f.push_back(g(rng));
    x.d.push_back(0.1 * static_cast<double>(r));
    x.i.push_back(static_cast<std::int64_t>(rng()));
    x.i.push_back(-static_cast<std::int64_t>(r));
    for (int k = 0; k < 5; ++k) x.u.push_back(static_cast<std::uint8_t>(rng()));
  }
  // Irregular appends: single rows, a few, and pieces longer than a chunk.
  std::size_t left = rows;
  while (left > 0) {
    const std::size_t n = std::min<std::size_t>(left, rng() % 4 == 0 ? 1500 : 1 + rng() % 40);
    x.pieces.push_back(n);
    left -= n;
  }
  return x;
}

void write(const std::filesystem::path& path, const Data& x) {
  H5TableWriter w(path);
  w.create("group/f", H5Type::kFloat32, {3, 7});
  w.create("d", H5Type::kFloat64);
  w.create("i", H5Type::kInt64, {2});
  w.create("u", H5Type::kUInt8, {5});
  std::size_t at = 0;
  for (std::size_t n : x.pieces) {
    w.append("group/f", &x.f[at * 21], n);
    w.append("d", &x.d[at], n);
    w.append("i", &x.i[at * 2], n);
    w.append("u", &x.u[at * 5], n);
    at += n;
  }
  w.attribute("/", "rows", static_cast<std::int64_t>(at));
  EXPECT_EQ(w.rows("d"), at);
  w.commit();
}

TEST(H5Table, AppendsOfAnySizeReadBackExactlyAcrossManyChunks) {
  // 64 KiB chunks: 780 rows of f, 8192 of d; 20,000 rows are 26 chunks of
  // f, more than the writer keeps in flight, and every array ends in a
  // partial chunk.
  for (std::size_t rows : {0, 1, 779, 780, 781, 20000}) {
    SCOPED_TRACE("rows: " + std::to_string(rows));
    TempDir dir;
    const Data x = makeData(rows, 3 + rows);
    const auto path = dir / "t.h5";
    write(path, x);
    const H5TableReader r(path);
    EXPECT_EQ(r.dims("group/f"), (std::vector<std::size_t>{rows, 3, 7}));
    EXPECT_EQ(r.floats("group/f"), x.f);
    EXPECT_EQ(r.doubles("d"), x.d);
    EXPECT_EQ(r.int64s("i"), x.i);
    EXPECT_EQ(r.bytes("u"), x.u);
    EXPECT_EQ(r.numberAttribute("/", "rows"), static_cast<double>(rows));
    // Through plain HDF5: chunked with shuffle and deflate, as documented.
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t ds = H5Dopen2(file, "group/f", H5P_DEFAULT);
    const hid_t dcpl = H5Dget_create_plist(ds);
    auto has = [&](H5Z_filter_t f) {
      unsigned flags = 0, cd[8] = {};
      std::size_t n = 8;
      return H5Pget_filter_by_id2(dcpl, f, &flags, &n, cd, 0, nullptr, nullptr) >= 0;
    };
    EXPECT_TRUE(has(H5Z_FILTER_SHUFFLE));
    EXPECT_TRUE(has(H5Z_FILTER_DEFLATE));
    std::vector<float> plain(x.f.size());
    if (!plain.empty()) {
      EXPECT_GE(H5Dread(ds, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, plain.data()), 0);
    }
    EXPECT_EQ(plain, x.f);
    H5Pclose(dcpl);
    H5Dclose(ds);
    H5Fclose(file);
  }
}

TEST(H5Table, TheSameAppendsGiveTheSameBytesAndNoCommitLeavesNoFile) {
  TempDir dir;
  const Data x = makeData(20000, 5);
  write(dir / "a.h5", x);
  write(dir / "b.h5", x);
  EXPECT_EQ(readFile(dir / "a.h5"), readFile(dir / "b.h5"));
  {
    H5TableWriter w(dir / "c.h5");
    w.create("d", H5Type::kFloat64);
    w.append("d", x.d.data(), x.d.size());
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "c.h5"));
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 2u);
}

}  // namespace
}  // namespace iaknn
