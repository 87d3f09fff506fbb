#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace iaknn::ngsim {

// One row of an NGSIM trajectory file, in NGSIM's own units (feet, ft/s,
// ft/s^2, Global_Time in ms since the epoch). Local_X is lateral from the
// left edge of the section, Local_Y longitudinal, both for the front centre.
struct Row {
  std::int64_t vehicle_id = 0;
  std::int64_t frame_id = 0;
  std::int64_t total_frames = 0;
  std::int64_t global_time_ms = 0;
  double local_x_ft = 0;
  double local_y_ft = 0;
  double global_x_ft = 0;
  double global_y_ft = 0;
  double length_ft = 0;
  double width_ft = 0;
  int vclass = 2;
  double vel_ftps = 0;
  double acc_ftps2 = 0;
  int lane_id = 0;
  std::int64_t preceding = 0;  // 0 = none
  std::int64_t following = 0;
  double space_headway_ft = 0;
  double time_headway_s = 0;  // NGSIM writes 9999.99 where undefined
};

// The 18 columns of the original NGSIM layout, in order, as written by
// writeCsv and as headers of the data.transportation.gov export.
const std::vector<std::string>& columnNames();

// Writes a CSV with a header row in the original column order; atomic.
void writeCsv(const std::filesystem::path& path, const std::vector<Row>& rows);

// Reads either layout:
//  - the original whitespace-separated .txt (18 columns, no header);
//  - a CSV with a header (data.transportation.gov), any extra columns
//    ignored, columns matched by name case-insensitively (v_length/v_Length,
//    Space_Hdwy/Space_Headway), blank optional fields allowed.
// Throws InputError naming the file, line and column on malformed input.
std::vector<Row> read(const std::filesystem::path& path);

}  // namespace iaknn::ngsim
