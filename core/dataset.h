#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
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
//   agent_ids     int64   [W, N]         -1 = padding
//   host_id, frame int64 [W]; time_s float64 [W]; seed uint64 [W];
//   noise_scale float64 [W]; origin float64 [W, 2] (network frame)
//   scenario, sensor_profile  fixed-length strings [W]
// Every array carries a "sha256" attribute of its contents, and the file an
// "integrity" attribute saying so.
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
  // The file promises a SHA-256 per array (every file this build writes);
  // readDataset then checks each one and refuses a mismatch. Files without
  // the promise (h5py, older builds) are read unverified.
  bool verified = false;
};

// Writes atomically (temp file + rename) so an interrupted write never
// leaves a file that looks complete.
void writeDataset(const std::filesystem::path& path, const std::vector<SceneWindow>& windows,
                  const WindowSpec& spec, const std::map<std::string, std::string>& attributes);

DatasetInfo readDatasetInfo(const std::filesystem::path& path);
// Throws InputError naming the file and what is wrong for a missing,
// truncated, foreign (not ours), inconsistent or checksum-failing file.
std::vector<SceneWindow> readDataset(const std::filesystem::path& path, DatasetInfo* info = nullptr);

}  // namespace iaknn
