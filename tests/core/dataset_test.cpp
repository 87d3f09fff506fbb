// HDF5 window datasets: round trip, damaged and foreign files, and the
// `iaknn generate` pipeline on the smoke suite.
#include "core/dataset.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <hdf5.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <zlib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>

#include "core/build_config.h"
#include "core/checksum.h"
#include "core/error.h"
#include "tests/common/temp_dir.h"

namespace iaknn {
namespace {

using test::inputErrorOf;
using test::readFile;
using test::TempDir;
using ::testing::HasSubstr;

WindowSpec tinySpec() {
  WindowSpec s;
  s.dt_s = 0.1;
  s.history_frames = 3;
  s.horizon_frames = 4;
  s.agents = 3;
  return s;
}

std::vector<SceneWindow> randomWindows(const WindowSpec& spec, int count, std::uint64_t seed = 1) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-50.0f, 50.0f);
  const int H = spec.history_frames, L = spec.horizon_frames, N = spec.agents, F = featureCount(N);
  std::vector<SceneWindow> out;
  for (int i = 0; i < count; ++i) {
    SceneWindow w;
    w.scenario = "scenario-" + std::to_string(i % 3);
    w.seed =
        i == 0 ? std::numeric_limits<std::uint64_t>::max() - 7 : 1000 + i;  // full 64-bit range
    w.sensor_profile = i % 2 ? "ngsim-like" : "gps";
    w.noise_scale = 0.25 * i;
    w.frame = 600 + 10 * i;
    w.time_s = 60.0 + i + 1.0 / 3.0;
    w.host_id = 42 + i;
    w.origin_x_m = 123.456789012345 + i;
    w.origin_y_m = -7.4 - i;
    w.history = H;
    w.horizon = L;
    w.agents = N;
    w.features = F;
    w.agent_ids = {42 + i, i % 2 ? -1 : 7 + i, 9000000000LL + i};
    for (auto id : w.agent_ids) w.agent_mask.push_back(id >= 0);
    for (int k = 0; k < H * N * F; ++k) w.inputs.push_back(u(rng));
    for (int k = 0; k < H * N; ++k) w.input_mask.push_back(static_cast<std::uint8_t>(rng() % 2));
    for (int k = 0; k < H * N * 2; ++k) w.history_truth.push_back(u(rng));
    for (int k = 0; k < L * N * 2; ++k) w.targets.push_back(u(rng));
    for (int k = 0; k < L * N; ++k) w.target_mask.push_back(static_cast<std::uint8_t>(rng() % 2));
    for (int k = 0; k < L * N * 2; ++k) w.targets_observed.push_back(u(rng));
    out.push_back(std::move(w));
  }
  return out;
}

void expectSame(const SceneWindow& a, const SceneWindow& b) {
  EXPECT_EQ(a.scenario, b.scenario);
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(a.sensor_profile, b.sensor_profile);
  EXPECT_EQ(a.noise_scale, b.noise_scale);
  EXPECT_EQ(a.frame, b.frame);
  EXPECT_EQ(a.time_s, b.time_s);
  EXPECT_EQ(a.host_id, b.host_id);
  EXPECT_EQ(a.origin_x_m, b.origin_x_m);
  EXPECT_EQ(a.origin_y_m, b.origin_y_m);
  EXPECT_EQ(a.history, b.history);
  EXPECT_EQ(a.horizon, b.horizon);
  EXPECT_EQ(a.agents, b.agents);
  EXPECT_EQ(a.features, b.features);
  EXPECT_EQ(a.agent_ids, b.agent_ids);
  EXPECT_EQ(a.agent_mask, b.agent_mask);
  EXPECT_EQ(a.inputs, b.inputs);
  EXPECT_EQ(a.input_mask, b.input_mask);
  EXPECT_EQ(a.history_truth, b.history_truth);
  EXPECT_EQ(a.targets, b.targets);
  EXPECT_EQ(a.target_mask, b.target_mask);
  EXPECT_EQ(a.targets_observed, b.targets_observed);
}

TEST(Dataset, RoundTripKeepsEveryFieldAndTheAttributes) {
  TempDir dir;
  const WindowSpec spec = tinySpec();
  const auto windows = randomWindows(spec, 5);
  const auto path = dir / "windows.h5";
  writeDataset(path, windows, spec, {{"software_version", "9.9.9-test"}, {"card", "{\"a\": 1}"}});
  ASSERT_TRUE(std::filesystem::exists(path));
  // Written atomically: no temp file left next to it.
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    EXPECT_EQ(e.path().filename(), "windows.h5");
  }

  DatasetInfo info;
  const auto back = readDataset(path, &info);
  ASSERT_EQ(back.size(), windows.size());
  for (std::size_t i = 0; i < back.size(); ++i) {
    SCOPED_TRACE("window " + std::to_string(i));
    expectSame(back[i], windows[i]);
  }
  EXPECT_DOUBLE_EQ(info.dt_s, 0.1);
  EXPECT_EQ(info.history, 3);
  EXPECT_EQ(info.horizon, 4);
  EXPECT_EQ(info.agents, 3);
  EXPECT_EQ(info.features, 8 + 2 * 2);
  EXPECT_EQ(info.feature_layout_version, kFeatureLayoutVersion);
  EXPECT_EQ(info.windows, 5);
  EXPECT_EQ(info.feature_names, (std::vector<std::string>{"px", "py", "vx", "vy", "ax", "ay", "w",
                                                          "l", "d1", "d2", "e1", "e2"}));
  EXPECT_EQ(info.attributes.at("software_version"), "9.9.9-test");
  EXPECT_EQ(info.attributes.at("card"), "{\"a\": 1}");

  const DatasetInfo only = readDatasetInfo(path);
  EXPECT_EQ(only.windows, 5);
  EXPECT_EQ(only.feature_names, info.feature_names);
}

// Streaming: slices of any size and offset give the windows that were
// written, in order, across the file's 256-window chunks.
TEST(DatasetReader, SlicesOfAnySizeGiveTheWrittenWindows) {
  TempDir dir;
  const WindowSpec spec = tinySpec();
  const auto windows = randomWindows(spec, 1000, 7);
  const auto path = dir / "windows.h5";
  writeDataset(path, windows, spec, {{"software_version", "x"}});
  for (const std::int64_t slice : {std::int64_t{1}, std::int64_t{255}, std::int64_t{256},
                                   std::int64_t{300}, std::int64_t{4096}}) {
    SCOPED_TRACE("slice " + std::to_string(slice));
    DatasetReader reader(path);
    ASSERT_EQ(reader.windows(), 1000);
    std::size_t next = 0;
    for (std::int64_t first = 0; first < reader.windows(); first += slice) {
      const auto part = reader.read(first, slice);
      ASSERT_EQ(part.size(), static_cast<std::size_t>(std::min<std::int64_t>(slice, 1000 - first)));
      for (const auto& w : part) {
        if (slice == 300 || next % 97 == 0) expectSame(w, windows[next]);
        ++next;
      }
    }
    EXPECT_EQ(next, windows.size());
    EXPECT_TRUE(reader.read(1000, 10).empty());  // past the end: nothing
    EXPECT_EQ(reader.read(995, 10).size(), 5u);
  }
}

TEST(Dataset, DefaultSpecFeatureNamesFollowTheLayout) {
  // N = 6: px py vx vy ax ay w l d1..d5 e1..e5.
  const auto names = featureNames(6);
  ASSERT_EQ(names.size(), 18u);
  EXPECT_EQ(static_cast<int>(names.size()), featureCount(6));
  EXPECT_EQ(names[kPx], "px");
  EXPECT_EQ(names[kLength], "l");
  EXPECT_EQ(names[kFirstDistance], "d1");
  EXPECT_EQ(names[kFirstDistance + 4], "d5");
  EXPECT_EQ(names[kFirstDistance + 5], "e1");
  EXPECT_EQ(names[17], "e5");
}

TEST(Dataset, ObservedTargetsAreWrittenWhenEveryWindowCarriesThemAndOnlyThen) {
  TempDir dir;
  const WindowSpec spec = tinySpec();
  auto windows = randomWindows(spec, 3);
  for (auto& w : windows) w.targets_observed.clear();  // as a file from before they existed
  writeDataset(dir / "without.h5", windows, spec, {});
  const auto back = readDataset(dir / "without.h5");
  ASSERT_EQ(back.size(), 3u);
  for (std::size_t i = 0; i < back.size(); ++i) {
    SCOPED_TRACE(i);
    expectSame(back[i], windows[i]);  // targets_observed stays empty: no truth passed off as seen
  }
  windows[1].targets_observed = windows[1].targets;
  try {
    writeDataset(dir / "mixed.h5", windows, spec, {});
    FAIL() << "a file of windows with and without observed targets was written";
  } catch (const RuntimeFailure& e) {
    EXPECT_NE(std::string(e.what()).find("targets_observed"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "mixed.h5"));
}

TEST(Dataset, EmptyDatasetRoundTrips) {
  TempDir dir;
  const auto path = dir / "empty.h5";
  writeDataset(path, {}, tinySpec(), {{"software_version", "x"}});
  DatasetInfo info;
  EXPECT_TRUE(readDataset(path, &info).empty());
  EXPECT_EQ(info.windows, 0);
  EXPECT_EQ(info.history, 3);
}

TEST(Dataset, MissingFileIsAnInputError) {
  TempDir dir;
  const auto path = dir / "missing.h5";
  const std::string msg = inputErrorOf([&] { readDataset(path); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr("does not exist"));
  EXPECT_THAT(inputErrorOf([&] { readDatasetInfo(path); }), HasSubstr("does not exist"));
}

TEST(Dataset, TruncatedFileIsAnInputErrorNamingTheFile) {
  TempDir dir;
  const WindowSpec spec = tinySpec();
  const auto full = dir / "full.h5";
  writeDataset(full, randomWindows(spec, 400), spec, {{"software_version", "x"}});
  const std::string bytes = readFile(full);
  ASSERT_GT(bytes.size(), 10000u);
  for (double keep : {0.5, 0.9, 0.01}) {
    SCOPED_TRACE("keep " + std::to_string(keep));
    const auto cut =
        dir.write("cut.h5", bytes.substr(0, static_cast<std::size_t>(bytes.size() * keep)));
    const std::string msg = inputErrorOf([&] { readDataset(cut); });
    EXPECT_THAT(msg, HasSubstr(cut.string()));
  }
}

// Integrity. The whole-file checksum catches any change before HDF5 parses
// the file. Under it, for files read without one (allow_unverified), arrays
// are deflate-compressed, so a raw flipped byte usually fails decompression,
// and an edit through HDF5 (h5py) keeps the file valid, which only the
// per-array checksum catches.
DatasetReadOptions trusting() {
  DatasetReadOptions o;
  o.allow_unverified = true;
  return o;
}

// Removes the whole-file checksum, as a tool that rewrites the file would.
void untag(const std::filesystem::path& path) {
  std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
  const std::string zeros(512, '\0');
  f.write(zeros.data(), 512);
}

void editOneByte(const std::filesystem::path& path, const char* array, std::size_t byte_index) {
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const hid_t ds = H5Dopen2(f, array, H5P_DEFAULT);
  const hid_t type = H5Dget_type(ds);
  const hid_t space = H5Dget_space(ds);
  const std::size_t bytes = H5Sget_simple_extent_npoints(space) * H5Tget_size(type);
  std::vector<unsigned char> buf(bytes);
  ASSERT_GE(H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()), 0);
  buf.at(byte_index) ^= 0x01;
  ASSERT_GE(H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()), 0);
  H5Sclose(space);
  H5Tclose(type);
  H5Dclose(ds);
  H5Fclose(f);
}

TEST(DatasetIntegrity, WrittenFilesCarryAndPassTheirChecksums) {
  TempDir dir;
  const WindowSpec spec = tinySpec();
  const auto path = dir / "ok.h5";
  writeDataset(path, randomWindows(spec, 50), spec, {{"software_version", "x"}});
  DatasetInfo info;
  EXPECT_EQ(readDataset(path, &info).size(), 50u);
  EXPECT_TRUE(info.verified);
}

TEST(DatasetIntegrity, OneFlippedByteInAnArrayIsRefused) {
  TempDir dir;
  const WindowSpec spec = tinySpec();
  const auto path = dir / "edited.h5";
  for (const char* array : {"inputs", "targets", "agent_ids", "input_mask", "scenario"}) {
    SCOPED_TRACE(array);
    writeDataset(path, randomWindows(spec, 50), spec, {{"software_version", "x"}});
    editOneByte(path, array, 37);
    const std::string msg = inputErrorOf([&] { readDataset(path); });
    EXPECT_THAT(msg, HasSubstr(path.string()));
    EXPECT_THAT(msg, HasSubstr("checksum mismatch: its contents hash to"));
    EXPECT_THAT(inputErrorOf([&] { readDataset(path, nullptr, trusting()); }),
                HasSubstr("checksum mismatch"));
    untag(path);  // and with the file's checksum gone, the array's still holds
    EXPECT_THAT(inputErrorOf([&] { readDataset(path, nullptr, trusting()); }),
                HasSubstr(std::string("checksum mismatch in array '") + array + "'"));
  }
}

TEST(DatasetIntegrity, RawFlippedBytesInTheFileAreRefused) {
  TempDir dir;
  const WindowSpec spec = tinySpec();
  const auto good = dir / "good.h5";
  writeDataset(good, randomWindows(spec, 400), spec, {{"software_version", "x"}});
  // Flip a byte in the middle of the first stored chunk of 'inputs'.
  haddr_t addr = 0;
  hsize_t size = 0;
  {
    const hid_t f = H5Fopen(good.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t ds = H5Dopen2(f, "inputs", H5P_DEFAULT);
    const hid_t space = H5Dget_space(ds);
    unsigned mask = 0;
    ASSERT_GE(H5Dget_chunk_info(ds, space, 0, nullptr, &mask, &addr, &size), 0);
    H5Sclose(space);
    H5Dclose(ds);
    H5Fclose(f);
  }
  ASSERT_GT(size, 100u);
  std::string b = readFile(good);
  b.at(addr + size / 2) ^= 0x10;
  const auto bad = dir.write("flipped.h5", b);
  const std::string msg = inputErrorOf([&] { readDataset(bad); });
  EXPECT_THAT(msg, HasSubstr(bad.string()));
  EXPECT_THAT(msg, HasSubstr("checksum mismatch"));
  untag(bad);  // HDF5 itself then fails on the chunk
  EXPECT_THAT(inputErrorOf([&] { readDataset(bad, nullptr, trusting()); }), HasSubstr("inputs"));
}

TEST(DatasetIntegrity, AStrippedChecksumIsRefusedAndAFileWithoutAnyIsReadUnverified) {
  TempDir dir;
  const WindowSpec spec = tinySpec();
  const auto path = dir / "stripped.h5";
  writeDataset(path, randomWindows(spec, 20), spec, {{"software_version", "x"}});
  auto strip = [&](const char* array) {
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    if (array == nullptr) {
      H5Adelete(f, "integrity");
    } else {
      const hid_t ds = H5Dopen2(f, array, H5P_DEFAULT);
      H5Adelete(ds, "sha256");
      H5Dclose(ds);
    }
    H5Fclose(f);
  };
  strip("targets");
  untag(path);
  EXPECT_THAT(inputErrorOf([&] { readDataset(path); }), HasSubstr("carries no checksum"));
  EXPECT_THAT(inputErrorOf([&] { readDataset(path); }), HasSubstr("iaknn verify --upgrade"));
  EXPECT_THAT(inputErrorOf([&] { readDataset(path, nullptr, trusting()); }),
              HasSubstr("'targets' has no 'sha256'"));
  // Without any checksum (h5py output, earlier builds) it is read only when
  // trusted, and says it was not verified.
  strip(nullptr);
  DatasetInfo info;
  EXPECT_EQ(readDataset(path, &info, trusting()).size(), 20u);
  EXPECT_FALSE(info.verified);
}

// Fuzz findings (fuzz_dataset): shapes and sizes come from the file. An
// int64 attribute beyond int was narrowed (2^32 + 6 agents read as 6), and a
// file of a few kilobytes could declare arrays of terabytes (unwritten
// chunks read as fill values), which the reader then allocated.
void writeHeaderOnly(const std::filesystem::path& path, std::int64_t agents, hsize_t windows) {
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  auto str = [&](const char* name, const std::string& v) {
    const hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, v.size());
    const hid_t sp = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(f, name, t, sp, H5P_DEFAULT, H5P_DEFAULT);
    H5Awrite(a, t, v.data());
    H5Aclose(a), H5Sclose(sp), H5Tclose(t);
  };
  auto num = [&](const char* name, std::int64_t v) {
    const hid_t sp = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(f, name, H5T_NATIVE_INT64, sp, H5P_DEFAULT, H5P_DEFAULT);
    H5Awrite(a, H5T_NATIVE_INT64, &v);
    H5Aclose(a), H5Sclose(sp);
  };
  str("format", "iaknn-windows");
  const double dt = 0.1;
  const hid_t sp = H5Screate(H5S_SCALAR);
  const hid_t a = H5Acreate2(f, "dt_s", H5T_NATIVE_DOUBLE, sp, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(a, H5T_NATIVE_DOUBLE, &dt);
  H5Aclose(a), H5Sclose(sp);
  num("history_frames", 3);
  num("horizon_frames", 4);
  num("agents", agents);
  num("features", featureCount(3));
  num("feature_layout_version", kFeatureLayoutVersion);
  std::string names;
  for (const auto& n : featureNames(3)) names += (names.empty() ? "" : ",") + n;
  str("feature_names", names);
  // Declared, never written: HDF5 stores no chunk for them.
  auto declare = [&](const char* name, hid_t type, std::vector<hsize_t> dims) {
    const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
    const hid_t plist = H5Pcreate(H5P_DATASET_CREATE);
    std::vector<hsize_t> chunk(dims.size(), 1);
    H5Pset_chunk(plist, static_cast<int>(chunk.size()), chunk.data());
    const hid_t ds = H5Dcreate2(f, name, type, space, H5P_DEFAULT, plist, H5P_DEFAULT);
    H5Dclose(ds), H5Pclose(plist), H5Sclose(space);
  };
  declare("host_id", H5T_NATIVE_INT64, {windows});
  declare("inputs", H5T_NATIVE_FLOAT, {windows, 3, 3, static_cast<hsize_t>(featureCount(3))});
  H5Fclose(f);
}

TEST(Dataset, FuzzFindingsAttributesAndShapesAreBoundedByTheFile) {
  TempDir dir;
  const auto wrapped = dir / "wrapped.h5";
  writeHeaderOnly(wrapped, (std::int64_t{1} << 32) + 3, 10);
  EXPECT_THAT(inputErrorOf([&] { readDataset(wrapped, nullptr, trusting()); }),
              HasSubstr("attribute 'agents' is 4294967299; allowed: 1 to 64"));
  const auto huge = dir / "huge.h5";
  writeHeaderOnly(huge, 3, hsize_t{1} << 36);
  ASSERT_LT(std::filesystem::file_size(huge), 100000u);
  const std::string msg = inputErrorOf([&] { readDataset(huge, nullptr, trusting()); });
  EXPECT_THAT(msg, HasSubstr(huge.string()));
  EXPECT_THAT(msg, HasSubstr("dataset 'inputs' declares"));
  EXPECT_THAT(msg, HasSubstr("more than a file of"));
}

TEST(Dataset, ForeignHdf5FileIsNotAnIaknnDataset) {
  TempDir dir;
  const auto path = dir / "foreign.h5";
  {
    const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    const hsize_t dims[1] = {4};
    const hid_t space = H5Screate_simple(1, dims, nullptr);
    const hid_t ds = H5Dcreate2(f, "temperature", H5T_NATIVE_DOUBLE, space, H5P_DEFAULT,
                                H5P_DEFAULT, H5P_DEFAULT);
    const double v[4] = {1, 2, 3, 4};
    ASSERT_GE(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v), 0);
    H5Dclose(ds);
    H5Sclose(space);
    H5Fclose(f);
  }
  EXPECT_THAT(inputErrorOf([&] { readDataset(path); }), HasSubstr("carries no checksum"));
  const std::string msg = inputErrorOf([&] { readDataset(path, nullptr, trusting()); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr("not an iaknn"));
  EXPECT_THAT(inputErrorOf([&] { readDatasetInfo(path, trusting()); }), HasSubstr("not an iaknn"));
}

TEST(Dataset, NullPaddedStringAttributesFromH5pyRead) {
  // h5py writes Python bytes as fixed-length, null-padded strings with no
  // room for a terminator; a file a user rewrote in Python must still read.
  TempDir dir;
  const WindowSpec spec = tinySpec();
  const auto path = dir / "h5py.h5";
  writeDataset(path, randomWindows(spec, 3), spec, {{"software_version", "x"}});
  {
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    ASSERT_GE(H5Adelete(f, "format"), 0);
    const std::string v = "iaknn-windows";
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, v.size());
    H5Tset_strpad(type, H5T_STR_NULLPAD);
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(f, "format", type, space, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(H5Awrite(a, type, v.data()), 0);
    H5Aclose(a);
    H5Sclose(space);
    H5Tclose(type);
    H5Fclose(f);
  }
  untag(path);  // a file rewritten in Python carries no checksum of ours
  EXPECT_EQ(readDataset(path, nullptr, trusting()).size(), 3u);
  {  // and as a variable-length string (h5py's str)
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(H5Adelete(f, "format"), 0);
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, H5T_VARIABLE);
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(f, "format", type, space, H5P_DEFAULT, H5P_DEFAULT);
    const char* v = "iaknn-windows";
    ASSERT_GE(H5Awrite(a, type, &v), 0);
    H5Aclose(a);
    H5Sclose(space);
    H5Tclose(type);
    H5Fclose(f);
  }
  EXPECT_EQ(readDataset(path, nullptr, trusting()).size(), 3u);
}

TEST(Dataset, TextFileIsNotAnHdf5File) {
  TempDir dir;
  const auto path = dir.write("windows.h5", "px,py\n1,2\n");
  const std::string msg = inputErrorOf([&] { readDataset(path, nullptr, trusting()); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr("not an HDF5"));
}

TEST(Dataset, NonFiniteInputIsRejected) {
  TempDir dir;
  const WindowSpec spec = tinySpec();
  auto windows = randomWindows(spec, 2);
  windows[1].inputs[5] = std::numeric_limits<float>::quiet_NaN();
  const auto path = dir / "nan.h5";
  writeDataset(path, windows, spec, {});
  const std::string msg = inputErrorOf([&] { readDataset(path); });
  EXPECT_THAT(msg, HasSubstr("window 1"));
  EXPECT_THAT(msg, HasSubstr("non-finite"));
}

TEST(Dataset, WindowShapeMustMatchTheSpec) {
  TempDir dir;
  WindowSpec other = tinySpec();
  other.agents = 4;
  EXPECT_THROW(writeDataset(dir / "x.h5", randomWindows(tinySpec(), 1), other, {}), RuntimeFailure);
  // Nothing is left behind, not even the temp file.
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

// Reads one array of the file with plain HDF5 calls, and the chunk rows and
// whether deflate is on, independently of readDataset.
struct RawArray {
  std::vector<std::uint8_t> bytes;
  hsize_t chunk_rows = 0;
  bool deflate = false;
  std::string sha256;
  std::vector<std::uint8_t> last_chunk;  // the last stored chunk, inflated
};

RawArray readRaw(const std::filesystem::path& path, const char* name, hid_t mem_type) {
  RawArray r;
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl);
  const hid_t ds = H5Dopen2(file, name, H5P_DEFAULT);
  const hid_t space = H5Dget_space(ds);
  const auto n = static_cast<std::size_t>(H5Sget_simple_extent_npoints(space));
  r.bytes.resize(n * H5Tget_size(mem_type));
  if (n > 0) {
    EXPECT_GE(H5Dread(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, r.bytes.data()), 0);
  }
  const hid_t dcpl = H5Dget_create_plist(ds);
  if (H5Pget_layout(dcpl) == H5D_CHUNKED) {
    hsize_t dims[8] = {};
    H5Pget_chunk(dcpl, 8, dims);
    r.chunk_rows = dims[0];
    unsigned flags = 0;
    std::size_t nelem = 0;
    r.deflate = H5Pget_filter_by_id2(dcpl, H5Z_FILTER_DEFLATE, &flags, &nelem, nullptr, 0, nullptr,
                                     nullptr) >= 0;
    // HDF5 stores an edge chunk whole (its own writer pads it), so readers
    // may expect a full chunk's bytes from it.
    const int rank = H5Sget_simple_extent_ndims(space);
    std::vector<hsize_t> extent(rank), offset(rank, 0);
    H5Sget_simple_extent_dims(space, extent.data(), nullptr);
    offset[0] = (extent[0] - 1) / r.chunk_rows * r.chunk_rows;
    hsize_t stored = 0;
    H5Dget_chunk_storage_size(ds, offset.data(), &stored);
    std::vector<std::uint8_t> packed(stored);
    std::uint32_t mask = 0;
    EXPECT_GE(H5Dread_chunk(ds, H5P_DEFAULT, offset.data(), &mask, packed.data()), 0);
    uLongf size = static_cast<uLongf>(r.bytes.size() + (1 << 20));
    r.last_chunk.resize(size);
    EXPECT_EQ(uncompress(r.last_chunk.data(), &size, packed.data(), static_cast<uLong>(stored)),
              Z_OK);
    r.last_chunk.resize(size);
  }
  const hid_t attr = H5Aopen(ds, "sha256", H5P_DEFAULT);
  const hid_t at = H5Aget_type(attr);
  r.sha256.resize(H5Tget_size(at));
  H5Aread(attr, at, r.sha256.data());
  H5Tclose(at);
  H5Aclose(attr);
  H5Pclose(dcpl);
  H5Sclose(space);
  H5Dclose(ds);
  H5Fclose(file);
  H5Pclose(fapl);
  return r;
}

template <class T>
void appendBytes(std::vector<std::uint8_t>& out, const T* p, std::size_t n) {
  const auto* b = reinterpret_cast<const std::uint8_t*>(p);
  out.insert(out.end(), b, b + n * sizeof(T));
}

TEST(DatasetWriter, ChunksAroundTheChunkSizeDecodeToTheWindowsThroughPlainHdf5) {
  // Chunks of 256 windows are deflated on the writer's worker thread and
  // stored with H5Dwrite_chunk; HDF5's own filter pipeline must decode them,
  // including the zero-padded edge chunk. The expected bytes are the
  // windows' fields laid out row-major, built here from the windows.
  const WindowSpec spec = tinySpec();
  for (int count : {1, 255, 256, 257, 600}) {
    SCOPED_TRACE("windows: " + std::to_string(count));
    TempDir dir;
    const auto windows = randomWindows(spec, count, 7 + count);
    const auto path = dir / "w.h5";
    {
      DatasetWriter writer(path, spec, {{"software_version", "x"}});
      for (const auto& w : windows) writer.add(w);
      EXPECT_EQ(writer.windows(), count);
      EXPECT_FALSE(std::filesystem::exists(path));  // nothing before finish()
      writer.finish();
    }
    std::vector<std::uint8_t> inputs, targets, ids, origin;
    for (const auto& w : windows) {
      appendBytes(inputs, w.inputs.data(), w.inputs.size());
      appendBytes(targets, w.targets.data(), w.targets.size());
      appendBytes(ids, w.agent_ids.data(), w.agent_ids.size());
      const double o[2] = {w.origin_x_m, w.origin_y_m};
      appendBytes(origin, o, 2);
    }
    const std::pair<const char*, const std::vector<std::uint8_t>*> expected[] = {
        {"inputs", &inputs}, {"targets", &targets}, {"agent_ids", &ids}, {"origin", &origin}};
    for (const auto& [name, want] : expected) {
      SCOPED_TRACE(name);
      const hid_t type = std::string(name) == "agent_ids" ? H5T_NATIVE_INT64
                         : std::string(name) == "origin"  ? H5T_NATIVE_DOUBLE
                                                          : H5T_NATIVE_FLOAT;
      const RawArray raw = readRaw(path, name, type);
      EXPECT_TRUE(raw.bytes == *want);
      EXPECT_EQ(raw.chunk_rows, static_cast<hsize_t>(std::min(count, 256)));
      EXPECT_TRUE(raw.deflate);
      EXPECT_EQ(raw.sha256, sha256Hex(want->data(), want->size()));
      const std::size_t row = want->size() / count, rows = raw.chunk_rows;
      ASSERT_EQ(raw.last_chunk.size(), rows * row);
      const std::size_t first = (count - 1) / rows * rows, used = (count - first) * row;
      EXPECT_TRUE(std::equal(raw.last_chunk.begin(), raw.last_chunk.begin() + used,
                             want->begin() + first * row));
      EXPECT_TRUE(std::all_of(raw.last_chunk.begin() + used, raw.last_chunk.end(),
                              [](std::uint8_t b) { return b == 0; }));
    }
    const auto back = readDataset(path);
    ASSERT_EQ(back.size(), windows.size());
    for (std::size_t i = 0; i < back.size(); ++i) {
      SCOPED_TRACE("window " + std::to_string(i));
      expectSame(back[i], windows[i]);
    }
  }
}

TEST(DatasetWriter, WritesTheSameBytesEveryTimeAndNothingWithoutFinish) {
  const WindowSpec spec = tinySpec();
  const auto windows = randomWindows(spec, 300);
  TempDir dir;
  writeDataset(dir / "a.h5", windows, spec, {{"software_version", "x"}});
  writeDataset(dir / "b.h5", windows, spec, {{"software_version", "x"}});
  EXPECT_EQ(readFile(dir / "a.h5"), readFile(dir / "b.h5"));
  {
    DatasetWriter abandoned(dir / "c.h5", spec, {});
    for (const auto& w : windows) abandoned.add(w);
  }  // e.g. the simulation threw: no file, no temp file
  EXPECT_FALSE(std::filesystem::exists(dir / "c.h5"));
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 2u);
  DatasetWriter twice(dir / "d.h5", spec, {});
  twice.finish();
  EXPECT_THROW(twice.finish(), RuntimeFailure);
  EXPECT_THROW(twice.add(windows[0]), RuntimeFailure);
}

TEST(Dataset, UnwritableDirectoryIsAnInputError) {
  TempDir dir;
  const auto path = dir / "no" / "such" / "dir" / "x.h5";
  const std::string msg = inputErrorOf([&] { writeDataset(path, {}, tinySpec(), {}); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
}

// ---------------------------------------------------------------------------
// iaknn generate on the smoke suite (three short SUMO runs).

struct Cmd {
  int rc = -1;
  std::string out;
};

Cmd runCmd(const std::string& cmd) {
  Cmd r;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = ::pclose(p);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::map<std::filesystem::path, std::int64_t> mtimesNs(const std::filesystem::path& dir) {
  std::map<std::filesystem::path, std::int64_t> out;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    struct stat st {};
    if (::stat(e.path().c_str(), &st) == 0) {
      out[e.path().filename()] =
          static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
    }
  }
  return out;
}

TEST(DatasetGenerate, SmokeSuiteSplitsByRunAndResumes) {
  TempDir dir;
  const std::filesystem::path suite =
      std::filesystem::path(kSourceDir) / "scenarios" / "suites" / "smoke.yaml";
  const auto out = dir / "smoke";
  const std::string cmd = std::string("SUMO_HOME=/usr/share/sumo '") + IAKNN_BINARY +
                          "' generate --suite '" + suite.string() + "' --out '" + out.string() +
                          "' --jobs 2";
  const auto t0 = std::chrono::steady_clock::now();
  const Cmd first = runCmd(cmd);
  const double first_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(first.rc, 0) << first.out;
  EXPECT_THAT(first.out, HasSubstr("0 already done"));

  for (const char* f : {"train.h5", "val.h5", "test.h5", "dataset.json"}) {
    EXPECT_TRUE(std::filesystem::exists(out / f)) << f;
  }
  // One file per run, no leftovers (work directories, temp files).
  std::set<std::string> run_files;
  for (const auto& e : std::filesystem::directory_iterator(out / "runs"))
    run_files.insert(e.path().filename());
  EXPECT_EQ(run_files.size(), 3u) << testing::PrintToString(run_files);

  // No run (scenario + seed) in two splits.
  std::map<std::string, std::set<std::pair<std::string, std::uint64_t>>> runs;
  std::map<std::string, std::int64_t> windows;
  for (const char* split : {"train", "val", "test"}) {
    DatasetInfo info;
    const auto ws = readDataset(out / (std::string(split) + ".h5"), &info);
    windows[split] = static_cast<std::int64_t>(ws.size());
    EXPECT_GT(ws.size(), 0u) << split;
    EXPECT_EQ(info.history, 20);
    EXPECT_EQ(info.horizon, 50);
    EXPECT_EQ(info.agents, 6);
    EXPECT_EQ(info.attributes.at("suite"), "smoke");
    EXPECT_EQ(info.attributes.at("software_version"), kVersion);
    for (const auto& w : ws) {
      runs[split].insert({w.scenario, w.seed});
      EXPECT_EQ(w.sensor_profile, "ngsim-like");
      // Windows after the 120 s warm-up, horizon inside the 150 s run.
      EXPECT_GT(w.frame, 1200);
      EXPECT_LE(w.frame + 50, 1500);
      EXPECT_EQ(w.agent_ids[0], w.host_id);
    }
  }
  std::map<std::pair<std::string, std::uint64_t>, std::string> split_of;
  for (const auto& [split, set] : runs) {
    EXPECT_EQ(set.size(), 1u) << split;  // three seeds, one per split
    for (const auto& r : set) {
      const auto [it, fresh] = split_of.emplace(r, split);
      EXPECT_TRUE(fresh) << r.first << " seed " << r.second << " in " << it->second << " and "
                         << split;
    }
  }
  EXPECT_EQ(split_of.size(), 3u);

  // Each split is its run's file, window for window (the merge streams the
  // run files through the writer rather than holding the split).
  for (const auto& e : std::filesystem::directory_iterator(out / "runs")) {
    const auto run = readDataset(e.path());
    ASSERT_FALSE(run.empty()) << e.path();
    const std::string split = split_of.at({run[0].scenario, run[0].seed});
    const auto merged = readDataset(out / (split + ".h5"));
    ASSERT_EQ(merged.size(), run.size()) << split;
    for (std::size_t i = 0; i < run.size(); ++i) {
      EXPECT_EQ(merged[i].inputs, run[i].inputs) << split << " window " << i;
      EXPECT_EQ(merged[i].targets, run[i].targets) << split << " window " << i;
      EXPECT_EQ(merged[i].frame, run[i].frame) << split << " window " << i;
    }
  }

  // The card's counts add up to the windows in the files.
  const auto card = nlohmann::json::parse(readFile(out / "dataset.json"));
  EXPECT_EQ(card["suite"], "smoke");
  std::int64_t card_total = 0;
  for (const auto& [split, by_scenario] : card["counts"].items()) {
    std::int64_t split_total = 0;
    for (const auto& [scenario, by_profile] : by_scenario.items()) {
      for (const auto& [profile, by_scale] : by_profile.items()) {
        for (const auto& [scale, e] : by_scale.items())
          split_total += e["windows"].get<std::int64_t>();
      }
    }
    EXPECT_EQ(split_total, windows[split]) << split;
    EXPECT_EQ(card["windows"][split].get<std::int64_t>(), windows[split]) << split;
    card_total += split_total;
  }
  EXPECT_EQ(card_total, windows["train"] + windows["val"] + windows["test"]);
  // The same card is stored in every split file.
  EXPECT_EQ(nlohmann::json::parse(readDatasetInfo(out / "train.h5").attributes.at("card")), card);

  // Second call: every run is reused, nothing is simulated again.
  const auto before = mtimesNs(out / "runs");
  const auto t1 = std::chrono::steady_clock::now();
  const Cmd second = runCmd(cmd);
  const double second_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  ASSERT_EQ(second.rc, 0) << second.out;
  EXPECT_THAT(second.out, HasSubstr("3 already done"));
  EXPECT_EQ(mtimesNs(out / "runs"), before);
  EXPECT_LT(second_s, 0.5 * first_s) << "first " << first_s << " s, second " << second_s << " s";
  for (const char* split : {"train", "val", "test"}) {
    EXPECT_EQ(readDatasetInfo(out / (std::string(split) + ".h5")).windows, windows[split]) << split;
  }
}

}  // namespace
}  // namespace iaknn
