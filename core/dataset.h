#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/scene_window.h"

namespace iaknn {

// Windows as written to / read from one HDF5 split file. Arrays are dense
// and row-major; W = number of windows.
//   inputs        float32 [W, H, N, F]   model input (scene frame)
//   input_mask    uint8   [W, H, N]
//   history_truth float32 [W, H, N, 2]   ground truth over the history
//   targets       float32 [W, L, N, 2]   ground-truth future positions
//   target_mask   uint8   [W, L, N]
//   targets_observed float32 [W, L, N, 2]  the future as the sensor reported
//                 it (the truth where it reported nothing; a copy of targets
//                 for real data); optional on read, absent in older files
//   agent_ids     int64   [W, N]         -1 = padding
//   host_id, frame int64 [W]; time_s float64 [W]; seed uint64 [W];
//   noise_scale float64 [W]; origin float64 [W, 2] (network frame)
//   scenario, sensor_profile  fixed-length strings [W]
// The file starts with a 512-byte HDF5 user block holding the SHA-256 of
// everything after it, checked before HDF5 parses the file. Every array also
// carries a "sha256" attribute of its contents, and the file an "integrity"
// attribute saying so.
// File attributes: dt_s, history_s, horizon_s, history_frames,
// horizon_frames, agents, features, feature_names, feature_layout_version,
// software_version, and any extra string attributes given.
struct DatasetInfo {
  double dt_s = 0.1;
  int history = 0, horizon = 0, agents = 0, features = 0;
  int feature_layout_version = 0;
  std::vector<std::string> feature_names;
  std::map<std::string, std::string> attributes;  // software_version, card, ...
  std::int64_t windows = 0;
  // The whole file's SHA-256 (in its HDF5 user block) matched; false only
  // for a file read with DatasetReadOptions::allow_unverified.
  bool verified = false;
};

struct DatasetReadOptions {
  // Read a file that carries no checksum (h5py output, older builds): only
  // `iaknn verify --upgrade` and tests of the HDF5 layer do. A checksum
  // that is present and wrong is refused regardless.
  bool allow_unverified = false;
};

// Writes atomically (temp file + rename) so an interrupted write never
// leaves a file that looks complete.
void writeDataset(const std::filesystem::path& path, const std::vector<SceneWindow>& windows,
                  const WindowSpec& spec, const std::map<std::string, std::string>& attributes);

// The same file written window by window, for producers that should not
// hold every window (generate's runs): full chunks are deflated on a
// worker thread while add() goes on. Nothing is written until finish(); a
// writer destroyed without it leaves no file. add() throws RuntimeFailure
// for a window whose shape does not match the spec.
class DatasetWriter {
 public:
  DatasetWriter(std::filesystem::path path, const WindowSpec& spec,
                std::map<std::string, std::string> attributes);
  ~DatasetWriter();
  DatasetWriter(const DatasetWriter&) = delete;
  DatasetWriter& operator=(const DatasetWriter&) = delete;

  void add(const SceneWindow& window);
  // Sets or replaces a string attribute; any time before finish(), which
  // writes them (a card that counts what was added).
  void setAttribute(const std::string& key, std::string value);
  void finish();
  std::int64_t windows() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

DatasetInfo readDatasetInfo(const std::filesystem::path& path,
                            const DatasetReadOptions& options = {});
// A split file read a slice at a time, so that its size does not bound
// what can be scored or trained on: memory holds one slice. The file's
// checksum and every array's shape are checked on opening (and, for a file
// read without the whole-file checksum, every array's own checksum, in
// slices); read() gives the windows readDataset() would, to the bit.
class DatasetReader {
 public:
  explicit DatasetReader(const std::filesystem::path& path, const DatasetReadOptions& options = {});
  ~DatasetReader();
  DatasetReader(const DatasetReader&) = delete;
  DatasetReader& operator=(const DatasetReader&) = delete;
  const DatasetInfo& info() const;
  std::int64_t windows() const;
  // Windows [first, first + count), cut to the file's. Reads are fastest in
  // multiples of kDatasetChunkWindows from a multiple of it (the file's
  // compressed chunks).
  std::vector<SceneWindow> read(std::int64_t first, std::int64_t count);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};
inline constexpr std::int64_t kDatasetChunkWindows = 256;

// Throws InputError naming the file and what is wrong for a missing,
// truncated, foreign (not ours), inconsistent or checksum-failing file.
std::vector<SceneWindow> readDataset(const std::filesystem::path& path, DatasetInfo* info = nullptr,
                                     const DatasetReadOptions& options = {});

}  // namespace iaknn
