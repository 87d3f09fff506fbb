#include "core/ngsim.h"

#include <algorithm>
#include <random>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>
#include <tuple>
#include <unordered_map>

#include "core/atomic_file.h"
#include "core/error.h"

namespace iaknn::ngsim {
namespace {

enum Col {
  kVehicleId, kFrameId, kTotalFrames, kGlobalTime, kLocalX, kLocalY, kGlobalX, kGlobalY,
  kLength, kWidth, kClass, kVel, kAcc, kLane, kPreceding, kFollowing, kSpaceHeadway,
  kTimeHeadway, kNumCols
};

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

// Header aliases seen in the wild, lower-cased.
int columnForHeader(const std::string& name) {
  static const std::map<std::string, int> kAliases = {
      {"vehicle_id", kVehicleId},   {"frame_id", kFrameId},
      {"total_frames", kTotalFrames}, {"global_time", kGlobalTime},
      {"local_x", kLocalX},         {"local_y", kLocalY},
      {"global_x", kGlobalX},       {"global_y", kGlobalY},
      {"v_length", kLength},        {"v_width", kWidth},
      {"v_class", kClass},          {"v_vel", kVel},
      {"v_acc", kAcc},              {"lane_id", kLane},
      {"preceding", kPreceding},    {"preceeding", kPreceding},
      {"following", kFollowing},    {"space_headway", kSpaceHeadway},
      {"space_hdwy", kSpaceHeadway}, {"time_headway", kTimeHeadway},
      {"time_hdwy", kTimeHeadway}};
  const auto it = kAliases.find(lower(trim(name)));
  return it == kAliases.end() ? -1 : it->second;
}

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == ',') {
      out.push_back(trim(cur));
      cur.clear();
    } else {
      cur.push_back(c);
    }
  }
  out.push_back(trim(cur));
  return out;
}

std::vector<std::string> splitWhitespace(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  std::string tok;
  while (in >> tok) out.push_back(tok);
  return out;
}

struct Ctx {
  const std::filesystem::path& path;
  std::size_t line;
};

[[noreturn]] void fail(const Ctx& ctx, const std::string& column, const std::string& what) {
  throw InputError(ctx.path.string() + ":" + std::to_string(ctx.line) + ": column '" + column +
                   "': " + what);
}

double parseDouble(const Ctx& ctx, const std::string& col, const std::string& s, bool required) {
  if (s.empty()) {
    if (required) fail(ctx, col, "is empty; a number is required");
    return 0.0;
  }
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end == s.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
    fail(ctx, col, "value '" + s + "' is not a finite number");
  }
  return v;
}

// Integers pass through a double (NGSIM files write "2.0" for class 2), so
// they are bounded by what a double holds exactly, 2^53.
std::int64_t parseInt(const Ctx& ctx, const std::string& col, const std::string& s, bool required,
                      double lo = -9007199254740992.0, double hi = 9007199254740992.0) {
  const double v = parseDouble(ctx, col, s, required);
  if (std::floor(v) != v) fail(ctx, col, "value '" + s + "' is not an integer");
  if (v < lo || v > hi) {
    char range[96];
    std::snprintf(range, sizeof range, "[%.0f, %.0f]", lo, hi);
    fail(ctx, col, "value '" + s + "' is out of range; allowed: integers in " + range);
  }
  return static_cast<std::int64_t>(v);
}

// A row with more fields than the header: refused, naming the vehicle and
// frame where the fields before the extra one give them.
[[noreturn]] void tooManyFields(const Ctx& ctx, const std::vector<std::string>& fields,
                                const std::vector<int>& col_of_field, bool csv) {
  std::string vehicle = "?", frame = "?";
  for (std::size_t i = 0; i < col_of_field.size(); ++i) {
    if (col_of_field[i] == kVehicleId) vehicle = fields[i];
    if (col_of_field[i] == kFrameId) frame = fields[i];
  }
  throw InputError(ctx.path.string() + ":" + std::to_string(ctx.line) + ": row has " +
                   std::to_string(fields.size()) + " fields, " +
                   (csv ? "the header has " : "the NGSIM .txt layout has ") +
                   std::to_string(col_of_field.size()) + " (vehicle " + vehicle + ", frame " +
                   frame + " as read): " +
                   (csv ? "a decimal comma or a stray ',' shifts every column after it"
                        : "a stray field shifts every column after it") +
                   "; the file cannot be read safely");
}

}  // namespace

const std::vector<std::string>& columnNames() {
  static const std::vector<std::string> kNames = {
      "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y",
      "Global_X",   "Global_Y", "v_length",     "v_Width",     "v_Class", "v_Vel",
      "v_Acc",      "Lane_ID",  "Preceding",    "Following",   "Space_Headway", "Time_Headway"};
  return kNames;
}

void writeCsv(const std::filesystem::path& path, const std::vector<Row>& rows) {
  AtomicFile file(path);
  auto& out = file.stream();
  const auto& names = columnNames();
  for (std::size_t i = 0; i < names.size(); ++i) out << (i ? "," : "") << names[i];
  out << '\n';
  // snprintf into one buffer: iostream formatting of every field was the
  // slowest part of `simulate` after SUMO itself (measured).
  std::string buf;
  buf.reserve(1 << 20);
  char line[512];
  for (const Row& r : rows) {
    const int n = std::snprintf(
        line, sizeof line, "%lld,%lld,%lld,%lld,%.3f,%.3f,%.3f,%.3f,%.1f,%.1f,%d,%.2f,%.2f,%d,%lld,%lld,%.2f,%.2f\n",
        static_cast<long long>(r.vehicle_id), static_cast<long long>(r.frame_id),
        static_cast<long long>(r.total_frames), static_cast<long long>(r.global_time_ms), r.local_x_ft,
        r.local_y_ft, r.global_x_ft, r.global_y_ft, r.length_ft, r.width_ft, r.vclass, r.vel_ftps, r.acc_ftps2,
        r.lane_id, static_cast<long long>(r.preceding), static_cast<long long>(r.following), r.space_headway_ft,
        r.time_headway_s);
    buf.append(line, static_cast<std::size_t>(std::max(0, std::min(n, static_cast<int>(sizeof line) - 1))));
    if (buf.size() > (1 << 20) - 512) {
      out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
      buf.clear();
    }
  }
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  file.commit();
}

namespace {

std::string requiredText() {
  return "required: Vehicle_ID, Local_X, Local_Y, and Frame_ID or Global_Time";
}

// Fills what the file did not hold, and says what was filled.
void deriveFrameIds(std::vector<Row>& rows, const std::vector<bool>& seen, ReadInfo& info) {
  if (seen[kFrameId]) return;
  std::int64_t t0 = INT64_MAX;
  for (const Row& r : rows) t0 = std::min(t0, r.global_time_ms);
  for (Row& r : rows) r.frame_id = (r.global_time_ms - t0 + 50) / 100 + 1;
  info.derived.push_back("Frame_ID (from Global_Time at 10 Hz, first frame 1)");
}

bool sameValues(const Row& a, const Row& b) {
  return a.vehicle_id == b.vehicle_id && a.frame_id == b.frame_id &&
         a.total_frames == b.total_frames && a.global_time_ms == b.global_time_ms &&
         a.local_x_ft == b.local_x_ft && a.local_y_ft == b.local_y_ft &&
         a.global_x_ft == b.global_x_ft && a.global_y_ft == b.global_y_ft &&
         a.length_ft == b.length_ft && a.width_ft == b.width_ft && a.vclass == b.vclass &&
         a.vel_ftps == b.vel_ftps && a.acc_ftps2 == b.acc_ftps2 && a.lane_id == b.lane_id &&
         a.preceding == b.preceding && a.following == b.following &&
         a.space_headway_ft == b.space_headway_ft && a.time_headway_s == b.time_headway_s;
}

std::string where(std::int64_t vehicle, std::int64_t frame) {
  return "vehicle " + std::to_string(vehicle) + ", frame " + std::to_string(frame);
}

// Rows that repeat a (Vehicle_ID, Frame_ID) pair: refused, or with
// o.repair exact repeats dropped (the first kept) and conflicting ones
// refused. `line` holds each row's line number and is kept in step.
void checkRepeats(const std::filesystem::path& path, std::vector<Row>& rows,
                  std::vector<std::size_t>& line, const ReadOptions& o, ReadInfo& info) {
  std::vector<std::size_t> order(rows.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return std::tie(rows[a].vehicle_id, rows[a].frame_id, line[a]) <
           std::tie(rows[b].vehicle_id, rows[b].frame_id, line[b]);
  });
  std::vector<bool> drop(rows.size(), false);
  std::size_t exact = 0, conflicting = 0;
  std::string exact_example, conflict_example;
  for (std::size_t k = 1; k < order.size(); ++k) {
    const Row& first = rows[order[k - 1]];
    const std::size_t i = order[k];
    if (rows[i].vehicle_id != first.vehicle_id || rows[i].frame_id != first.frame_id) continue;
    // The first row of the pair's group is the one kept.
    std::size_t g = k - 1;
    while (g > 0 && rows[order[g - 1]].vehicle_id == first.vehicle_id &&
           rows[order[g - 1]].frame_id == first.frame_id) {
      --g;
    }
    const std::size_t kept = order[g];
    const std::string pair = "lines " + std::to_string(line[kept]) + " and " +
                             std::to_string(line[i]) + " (" +
                             where(rows[i].vehicle_id, rows[i].frame_id) + ")";
    if (sameValues(rows[i], rows[kept])) {
      ++exact;
      drop[i] = true;
      if (exact_example.empty()) exact_example = pair;
    } else {
      ++conflicting;
      if (conflict_example.empty()) conflict_example = pair;
    }
  }
  if (conflicting > 0) {
    throw InputError(path.string() + ": " + std::to_string(conflicting) +
                     " row(s) give a (Vehicle_ID, Frame_ID) pair that an earlier row gives with "
                     "other values, first at " +
                     conflict_example +
                     "; a vehicle has one position per frame, so the file cannot be scored "
                     "(--repair drops exact repeats only)");
  }
  if (exact == 0) return;
  if (!o.repair) {
    throw InputError(path.string() + ": " + std::to_string(exact) +
                     " row(s) repeat an earlier row exactly, first at " + exact_example +
                     "; give --repair to drop the repeats");
  }
  std::vector<Row> kept_rows;
  std::vector<std::size_t> kept_lines;
  kept_rows.reserve(rows.size() - exact);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (drop[i]) continue;
    kept_rows.push_back(rows[i]);
    kept_lines.push_back(line[i]);
  }
  rows = std::move(kept_rows);
  line = std::move(kept_lines);
  info.dropped_duplicates = exact;
  info.repaired.push_back("dropped " + std::to_string(exact) +
                          " row(s) that repeat an earlier row exactly (first at " + exact_example +
                          ")");
}

// A vehicle that moves more than kMaxMovePerFrameM per frame between two of
// its rows: a broken track (a stray digit, two vehicles under one id).
void checkJumps(const std::filesystem::path& path, const std::vector<Row>& rows,
                const std::vector<std::size_t>& line) {
  std::vector<std::size_t> order(rows.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return std::tie(rows[a].vehicle_id, rows[a].frame_id) <
           std::tie(rows[b].vehicle_id, rows[b].frame_id);
  });
  std::size_t jumps = 0;
  std::string first;
  for (std::size_t k = 1; k < order.size(); ++k) {
    const Row& a = rows[order[k - 1]];
    const Row& b = rows[order[k]];
    if (a.vehicle_id != b.vehicle_id) continue;
    const double frames = static_cast<double>(b.frame_id - a.frame_id);
    const double move_m =
        std::hypot(b.local_x_ft - a.local_x_ft, b.local_y_ft - a.local_y_ft) * 0.3048;
    if (!(frames > 0) || move_m <= kMaxMovePerFrameM * frames) continue;
    if (jumps++ == 0) {
      char metres[32], text[240];
      std::snprintf(metres, sizeof metres, move_m < 1e6 ? "%.1f" : "%.3g", move_m);
      std::snprintf(text, sizeof text,
                    "vehicle %lld moves %s m from frame %lld (line %zu) to frame %lld (line %zu)",
                    static_cast<long long>(a.vehicle_id), metres,
                    static_cast<long long>(a.frame_id), line[order[k - 1]],
                    static_cast<long long>(b.frame_id), line[order[k]]);
      first = text;
    }
  }
  if (jumps > 0) {
    char limit[64];
    std::snprintf(limit, sizeof limit, "%.0f m per 0.1 s frame", kMaxMovePerFrameM);
    throw InputError(path.string() + ": " + std::to_string(jumps) +
                     " position jump(s) further than a vehicle can move (" + limit +
                     "), first: " + first +
                     "; the track is broken (a mistyped Local_X/Local_Y, or two vehicles "
                     "under one Vehicle_ID)");
  }
}

void completeRows(std::vector<Row>& rows, const std::vector<bool>& seen, const ReadOptions& o,
                  ReadInfo& info) {
  if (!seen[kGlobalTime]) {
    for (Row& r : rows) r.global_time_ms = 100 * r.frame_id;
    info.derived.push_back("Global_Time (100 ms x Frame_ID, epoch unknown)");
  }
  if (!seen[kTotalFrames]) {
    std::map<std::int64_t, std::int64_t> n;
    for (const Row& r : rows) ++n[r.vehicle_id];
    for (Row& r : rows) r.total_frames = n[r.vehicle_id];
    info.derived.push_back("Total_Frames (rows per vehicle)");
  }
  if (!seen[kVel] || !seen[kAcc]) {
    deriveKinematics(rows, !seen[kVel], !seen[kAcc]);
    if (!seen[kVel]) info.derived.push_back("v_Vel (centred difference of Local_Y over +-2 frames)");
    if (!seen[kAcc]) {
      info.derived.push_back("v_Acc (centred second difference of Local_Y over +-2 frames, clipped at +-11.2 ft/s2)");
    }
  }
  if (!seen[kLane]) {
    for (Row& r : rows) {
      // Clamped as a double: a huge Local_X must not overflow the int.
      const double lane = std::floor(r.local_x_ft / o.lane_width_ft) + 1.0;
      r.lane_id = static_cast<int>(std::clamp(lane, 1.0, static_cast<double>(o.max_lane_id)));
    }
    char text[160];
    std::snprintf(text, sizeof text, "Lane_ID (from Local_X: %.1f ft lanes, lane 1 leftmost, at most %d)",
                  o.lane_width_ft, o.max_lane_id);
    info.derived.push_back(text);
  }
  char text[96];
  if (!seen[kLength]) {
    for (Row& r : rows) r.length_ft = kDefaultLengthFt;
    std::snprintf(text, sizeof text, "v_length = %.1f ft", kDefaultLengthFt);
    info.defaulted.push_back(text);
  }
  if (!seen[kWidth]) {
    for (Row& r : rows) r.width_ft = kDefaultWidthFt;
    std::snprintf(text, sizeof text, "v_Width = %.1f ft", kDefaultWidthFt);
    info.defaulted.push_back(text);
  }
  if (!seen[kClass]) {
    for (Row& r : rows) r.vclass = kDefaultClass;
    info.defaulted.push_back("v_Class = 2 (auto)");
  }
  if (!seen[kGlobalX] || !seen[kGlobalY]) info.defaulted.push_back("Global_X, Global_Y = 0 (not in the file)");
}

}  // namespace

void deriveKinematics(std::vector<Row>& rows, bool speed, bool accel) {
  if (!speed && !accel) return;
  std::map<std::int64_t, std::vector<Row*>> by_vehicle;
  for (Row& r : rows) by_vehicle[r.vehicle_id].push_back(&r);
  for (auto& entry : by_vehicle) {
    std::vector<Row*>& track = entry.second;  // a named reference: lambdas cannot capture bindings in C++17
    std::sort(track.begin(), track.end(), [](const Row* a, const Row* b) { return a->frame_id < b->frame_id; });
    // Runs of consecutive frames; differences never span a gap.
    std::size_t begin = 0;
    while (begin < track.size()) {
      std::size_t end = begin + 1;
      while (end < track.size() && track[end]->frame_id == track[end - 1]->frame_id + 1) ++end;
      const auto n = static_cast<std::ptrdiff_t>(end - begin);
      const auto y = [&](std::ptrdiff_t k) { return track[begin + static_cast<std::size_t>(k)]->local_y_ft; };
      for (std::ptrdiff_t k = 0; k < n; ++k) {
        Row& r = *track[begin + static_cast<std::size_t>(k)];
        // ±2 frames where the run allows, narrower (one-sided) near its ends.
        const std::ptrdiff_t lo = std::max<std::ptrdiff_t>(0, k - 2), hi = std::min<std::ptrdiff_t>(n - 1, k + 2);
        if (speed) r.vel_ftps = hi > lo ? (y(hi) - y(lo)) / (0.1 * static_cast<double>(hi - lo)) : 0.0;
        if (accel) {
          const std::ptrdiff_t h = std::min(k - lo, hi - k);
          double a = 0.0;
          if (h > 0) {
            a = (y(k + h) - 2.0 * y(k) + y(k - h)) / std::pow(0.1 * static_cast<double>(h), 2);
          } else if (hi - lo >= 2) {
            // At an end: the second difference of the three frames nearest it.
            const std::ptrdiff_t m = k == lo ? lo + 1 : hi - 1;
            a = (y(m + 1) - 2.0 * y(m) + y(m - 1)) / 0.01;
          }
          r.acc_ftps2 = std::clamp(a, -kAccelLimitFtps2, kAccelLimitFtps2);
        }
      }
      begin = end;
    }
  }
}

namespace {

// The file's layout, from its first non-empty line: which column each field
// is (-1: ignored), and which columns are there.
struct Layout {
  bool csv = false;
  std::vector<int> col_of_field;
  std::vector<bool> seen = std::vector<bool>(kNumCols, false);
};

// True when `line` was the header (a CSV); false for the positional .txt
// layout, whose first line is already a row.
bool readLayout(const Ctx& ctx, const std::string& line, Layout& l, ReadInfo& info) {
  l.csv = line.find(',') != std::string::npos;
  const auto fields = l.csv ? splitCsv(line) : splitWhitespace(line);
  bool header = false;
  for (const auto& f : fields) {
    if (!f.empty() && std::isalpha(static_cast<unsigned char>(f[0]))) header = true;
  }
  const std::string where = ctx.path.string() + ":" + std::to_string(ctx.line);
  if (!header) {
    l.col_of_field.resize(kNumCols);
    for (int c = 0; c < kNumCols; ++c) {
      l.col_of_field[c] = c;
      l.seen[c] = true;
      info.present.push_back(columnNames()[c]);
    }
    return false;
  }
  l.col_of_field.assign(fields.size(), -1);
  for (std::size_t i = 0; i < fields.size(); ++i) {
    const int c = columnForHeader(fields[i]);
    if (c >= 0 && !l.seen[c]) {
      l.col_of_field[i] = c;
      l.seen[c] = true;
      info.present.push_back(columnNames()[c]);
    }
  }
  for (int c : {kVehicleId, kLocalX, kLocalY}) {
    if (!l.seen[c]) {
      throw InputError(where + ": missing required NGSIM column '" + columnNames()[c] + "' (" +
                       requiredText() + ")");
    }
  }
  if (!l.seen[kFrameId] && !l.seen[kGlobalTime]) {
    throw InputError(where + ": missing required NGSIM column 'Frame_ID' or 'Global_Time' (" +
                     requiredText() + ")");
  }
  return true;
}

// One value into its column of the row.
void setField(const Ctx& ctx, int c, const std::string& v, Row& r) {
  const std::string& name = columnNames()[c];
  // A column that is there must be filled, except the neighbour and headway
  // columns (blank where undefined in real files).
  const bool required = c < kPreceding;
  switch (c) {
    case kVehicleId: r.vehicle_id = parseInt(ctx, name, v, required); break;
    case kFrameId: r.frame_id = parseInt(ctx, name, v, required); break;
    case kTotalFrames: r.total_frames = parseInt(ctx, name, v, required); break;
    case kGlobalTime: r.global_time_ms = parseInt(ctx, name, v, required); break;
    case kLocalX: r.local_x_ft = parseDouble(ctx, name, v, required); break;
    case kLocalY: r.local_y_ft = parseDouble(ctx, name, v, required); break;
    case kGlobalX: r.global_x_ft = parseDouble(ctx, name, v, required); break;
    case kGlobalY: r.global_y_ft = parseDouble(ctx, name, v, required); break;
    case kLength: r.length_ft = parseDouble(ctx, name, v, required); break;
    case kWidth: r.width_ft = parseDouble(ctx, name, v, required); break;
    case kClass: {
      const std::int64_t vclass = parseInt(ctx, name, v, required);
      if (vclass < 1 || vclass > 3) {
        fail(ctx, name, "value '" + v + "' is not an NGSIM class (1 motorcycle, 2 auto, 3 truck)");
      }
      r.vclass = static_cast<int>(vclass);
      break;
    }
    case kVel: r.vel_ftps = parseDouble(ctx, name, v, required); break;
    case kAcc: r.acc_ftps2 = parseDouble(ctx, name, v, required); break;
    case kLane: r.lane_id = static_cast<int>(parseInt(ctx, name, v, required, -1000.0, 1000.0)); break;
    case kPreceding: r.preceding = parseInt(ctx, name, v, false); break;
    case kFollowing: r.following = parseInt(ctx, name, v, false); break;
    case kSpaceHeadway: r.space_headway_ft = parseDouble(ctx, name, v, false); break;
    case kTimeHeadway: r.time_headway_s = parseDouble(ctx, name, v, false); break;
  }
}

Row readRow(const Ctx& ctx, const std::string& line, const Layout& l) {
  auto fields = l.csv ? splitCsv(line) : splitWhitespace(line);
  if (!l.csv && fields.size() < static_cast<std::size_t>(kNumCols)) {
    fail(ctx, columnNames()[fields.size()],
         "row has " + std::to_string(fields.size()) + " fields, the NGSIM .txt layout needs 18");
  }
  if (l.csv && fields.size() < l.col_of_field.size()) {
    fail(ctx, "(row)", "row has " + std::to_string(fields.size()) + " fields, header has " +
                           std::to_string(l.col_of_field.size()));
  }
  // Empty fields past the header's (a trailing comma) say nothing; any other
  // extra field shifts the columns after it.
  while (fields.size() > l.col_of_field.size() && fields.back().empty()) fields.pop_back();
  if (fields.size() > l.col_of_field.size()) tooManyFields(ctx, fields, l.col_of_field, l.csv);
  Row r;
  r.vclass = kDefaultClass;
  for (std::size_t i = 0; i < l.col_of_field.size(); ++i) {
    if (l.col_of_field[i] >= 0) setField(ctx, l.col_of_field[i], fields[i], r);
  }
  return r;
}

}  // namespace

std::vector<Row> read(const std::filesystem::path& path, ReadInfo* info_out, const ReadOptions& options) {
  std::ifstream in(path);
  if (!in) throw InputError("cannot open NGSIM file '" + path.string() + "'");
  std::string line;
  std::size_t line_no = 0;
  Layout layout;
  std::vector<Row> rows;
  std::vector<std::size_t> row_lines;  // each row's line number, for messages
  ReadInfo info;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    const Ctx ctx{path, line_no};
    // The first non-empty line decides the layout.
    if (layout.col_of_field.empty() && readLayout(ctx, line, layout, info)) continue;
    rows.push_back(readRow(ctx, line, layout));
    row_lines.push_back(line_no);
  }
  if (layout.col_of_field.empty()) throw InputError("NGSIM file '" + path.string() + "' is empty");
  deriveFrameIds(rows, layout.seen, info);
  checkRepeats(path, rows, row_lines, options, info);
  checkJumps(path, rows, row_lines);
  completeRows(rows, layout.seen, options, info);
  if (info_out) *info_out = std::move(info);
  return rows;
}

namespace {

// The sorted Vehicle_IDs in a seeded order. Fisher–Yates with a fixed
// generator: std::shuffle's use of the generator is not specified, so its
// order could change with the library.
std::vector<std::int64_t> shuffledIds(const std::vector<Row>& rows, std::uint64_t seed) {
  std::vector<std::int64_t> ids;
  for (const auto& r : rows) ids.push_back(r.vehicle_id);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  std::mt19937_64 rng(seed);
  for (std::size_t i = ids.size(); i > 1; --i) {
    const std::size_t j = static_cast<std::size_t>(rng() % i);
    std::swap(ids[i - 1], ids[j]);
  }
  return ids;
}

std::size_t shareEnd(double cumulative, std::size_t n) {
  return static_cast<std::size_t>(
      std::llround(std::clamp(cumulative, 0.0, 1.0) * static_cast<double>(n)));
}

}  // namespace

VehicleSplit splitVehicles(const std::vector<Row>& rows, double held_share, std::uint64_t seed) {
  const std::vector<std::int64_t> ids = shuffledIds(rows, seed);
  const std::size_t n_held = shareEnd(held_share, ids.size());
  VehicleSplit out;
  out.held_ids.assign(ids.begin(), ids.begin() + static_cast<std::ptrdiff_t>(n_held));
  std::sort(out.held_ids.begin(), out.held_ids.end());
  for (const auto& r : rows) {
    (std::binary_search(out.held_ids.begin(), out.held_ids.end(), r.vehicle_id) ? out.held
                                                                                 : out.kept)
        .push_back(r);
  }
  return out;
}

std::vector<VehiclePart> partitionVehicles(const std::vector<Row>& rows,
                                           const std::vector<std::pair<std::string, double>>& shares,
                                           std::uint64_t seed) {
  double total = 0.0;
  for (const auto& [name, share] : shares) {
    if (!(share > 0.0 && share <= 1.0)) {
      throw InputError("split share '" + name + "' is " + std::to_string(share) +
                       "; allowed: a share in (0, 1]");
    }
    total += share;
  }
  if (std::abs(total - 1.0) > 1e-6) {
    throw InputError("split shares sum to " + std::to_string(total) +
                     "; allowed: shares that sum to 1 (name the rest, e.g. rest=0.63)");
  }
  const std::vector<std::int64_t> ids = shuffledIds(rows, seed);
  std::vector<VehiclePart> parts;
  std::unordered_map<std::int64_t, std::size_t> part_of;
  double cumulative = 0.0;
  for (const auto& [name, share] : shares) {
    VehiclePart p;
    p.name = name;
    p.share = share;
    const std::size_t begin = shareEnd(cumulative, ids.size());
    cumulative += share;
    const std::size_t end = shareEnd(cumulative, ids.size());
    p.ids.assign(ids.begin() + static_cast<std::ptrdiff_t>(begin),
                 ids.begin() + static_cast<std::ptrdiff_t>(end));
    if (p.ids.empty()) {
      throw InputError("split '" + name + "' (share " + std::to_string(share) + ") gets none of the " +
                       std::to_string(ids.size()) + " vehicles; allowed: a share of at least one vehicle");
    }
    std::sort(p.ids.begin(), p.ids.end());
    for (std::int64_t id : p.ids) part_of[id] = parts.size();
    parts.push_back(std::move(p));
  }
  for (const auto& r : rows) {
    const auto it = part_of.find(r.vehicle_id);
    if (it != part_of.end()) parts[it->second].rows.push_back(r);
  }
  return parts;
}

std::vector<std::pair<std::string, double>> parseShares(const std::string& text,
                                                        const std::string& where) {
  const std::string allowed = "; allowed: NAME=SHARE[,NAME=SHARE...], e.g. train=0.8,val=0.2";
  std::vector<std::pair<std::string, double>> out;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string item = text.substr(start, comma - start);
    const std::size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0) throw InputError(where + ": '" + item + "' is not NAME=SHARE" + allowed);
    const std::string name = item.substr(0, eq), value = item.substr(eq + 1);
    for (char c : name) {
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) {
        throw InputError(where + ": split name '" + name + "' has '" + std::string(1, c) +
                         "'; allowed: letters, digits, '_' and '-'");
      }
    }
    for (const auto& [n, v] : out) {
      if (n == name) throw InputError(where + ": split '" + name + "' is given twice");
    }
    char* end = nullptr;
    const double share = std::strtod(value.c_str(), &end);
    if (value.empty() || end != value.c_str() + value.size()) {
      throw InputError(where + ": share '" + value + "' of '" + name + "' is not a number" + allowed);
    }
    out.emplace_back(name, share);
    start = comma + 1;
  }
  return out;
}

}  // namespace iaknn::ngsim
