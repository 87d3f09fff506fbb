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

// How a file without Lane_ID gets one: Local_X against the site's lane
// boundaries (NGSIM US-101 and I-80: 12 ft lanes, lane 1 leftmost).
struct ReadOptions {
  double lane_width_ft = 12.0;
  int max_lane_id = 8;  // US-101: 5 mainline, 6 auxiliary, 7 on-ramp, 8 off-ramp
  // Drop rows that repeat another row exactly (same vehicle, frame and
  // values) instead of refusing the file; conflicting repeats are refused
  // either way. Reported in ReadInfo::repaired.
  bool repair = false;
};

// A vehicle moving further than this between consecutive frames (0.1 s) is
// a broken track (360 km/h), not driving: the file is refused.
inline constexpr double kMaxMovePerFrameM = 10.0;

// What a read found: the columns present, and what it derived or
// defaulted for the columns that were absent (reported by `inspect`).
struct ReadInfo {
  std::vector<std::string> present;    // canonical names, file order
  std::vector<std::string> derived;    // e.g. "v_Vel (centred difference of Local_Y)"
  std::vector<std::string> defaulted;  // e.g. "v_length = 15.0 ft"
  std::vector<std::string> repaired;   // what ReadOptions::repair changed, e.g. "dropped 3 ..."
  std::size_t dropped_duplicates = 0;  // rows dropped by ReadOptions::repair
};

// Reads either layout:
//  - the original whitespace-separated .txt (18 columns, no header);
//  - a CSV with a header (data.transportation.gov, or any subset of its
//    columns), extra columns ignored, columns matched by name
//    case-insensitively (vehicle_id/Vehicle_ID, Space_Hdwy/Space_Headway),
//    blank optional fields allowed.
// Required: Vehicle_ID, Local_X, Local_Y, and Frame_ID or Global_Time (one
// derives the other at 10 Hz). v_Vel and v_Acc are derived from Local_Y as
// NGSIM derived them when absent (deriveKinematics), Lane_ID from Local_X,
// sizes and class defaulted. Throws InputError naming the file, line and
// column on malformed input, and naming the lines, vehicle and frame for a
// file whose structure is broken: a row with more fields than the header (a
// decimal comma), a (Vehicle_ID, Frame_ID) pair on two rows (unless
// ReadOptions::repair and the rows are equal), or a position that jumps
// more than kMaxMovePerFrameM in one frame.
std::vector<Row> read(const std::filesystem::path& path, ReadInfo* info = nullptr,
                      const ReadOptions& options = {});

// Defaults for absent size and class columns: NGSIM's median auto.
inline constexpr double kDefaultLengthFt = 15.0;
inline constexpr double kDefaultWidthFt = 6.0;
inline constexpr int kDefaultClass = 2;
// NGSIM's acceleration clip.
inline constexpr double kAccelLimitFtps2 = 11.2;

// Speed and acceleration the way NGSIM's published v_Vel and v_Acc relate
// to its positions (measured on the real US-101 subset: residuals 0.05 m/s
// and 0.24 m/s²): centred differences of Local_Y over ±2 frames,
// v_k = (Y_{k+2} − Y_{k−2}) / 0.4 s and a_k = (Y_{k+2} − 2 Y_k + Y_{k−2}) / (0.2 s)²,
// acceleration clipped at ±11.2 ft/s²; one-sided near the ends of a run of
// consecutive frames, 0 for a run of one frame. Rows may be in any order.
void deriveKinematics(std::vector<Row>& rows, bool speed, bool accel);

// Splits rows by vehicle: round(held_share · vehicles) vehicles, drawn by a
// seeded shuffle of the sorted Vehicle_IDs, go to `held`, the others to
// `kept`; the same file, share and seed always give the same split.
struct VehicleSplit {
  std::vector<Row> kept, held;
  std::vector<std::int64_t> held_ids;  // sorted
};
VehicleSplit splitVehicles(const std::vector<Row>& rows, double held_share, std::uint64_t seed);

// Partitions rows by vehicle into named shares (`iaknn ngsim-windows
// --split`): the same seeded shuffle of the sorted Vehicle_IDs, cut in the
// order the shares are listed, share k taking the vehicles from
// round(C_{k-1} n) to round(C_k n) with C the running sum. So the first
// share's vehicles are splitVehicles' held-out ones for that share and
// seed, and a smaller later share holds the first vehicles of a larger one
// (val=0.2,train=0.08,rest=0.72 trains on a tenth of val=0.2,train=0.8's training
// vehicles). Shares must be in (0, 1], sum to 1 and give every part at
// least one vehicle; InputError otherwise.
struct VehiclePart {
  std::string name;
  double share = 0.0;
  std::vector<std::int64_t> ids;  // sorted
  std::vector<Row> rows;
};
std::vector<VehiclePart> partitionVehicles(const std::vector<Row>& rows,
                                           const std::vector<std::pair<std::string, double>>& shares,
                                           std::uint64_t seed);
// "train=0.8,val=0.2" -> {{"train", 0.8}, {"val", 0.2}}; names of letters,
// digits, '_' and '-', each once; InputError naming `where` otherwise.
std::vector<std::pair<std::string, double>> parseShares(const std::string& text,
                                                        const std::string& where);

}  // namespace iaknn::ngsim
