#include "core/ngsim.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "core/error.h"
#include "tests/common/temp_dir.h"

namespace iaknn::ngsim {
namespace {

using test::inputErrorOf;
using test::TempDir;
using ::testing::HasSubstr;

const std::filesystem::path kSample =
    std::filesystem::path(IAKNN_TEST_DATA_DIR) / "ngsim" / "us101-0750am-sample.csv";

const std::string kHeader =
    "Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,Global_Y,v_length,"
    "v_Width,v_Class,v_Vel,v_Acc,Lane_ID,Preceding,Following,Space_Headway,Time_Headway\n";
const std::string kGoodRow =
    "8,129,448,1118846991800,39.973,441.395,6451408.651,1873038.558,15.5,5.4,2,35.38,-4.61,4,5,21,"
    "58.17,1.64\n";

TEST(NgsimColumns, AreTheEighteenOriginalColumnsInOrder) {
  const std::vector<std::string> expected = {
      "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X",  "Local_Y",
      "Global_X",   "Global_Y", "v_length",     "v_Width",     "v_Class",  "v_Vel",
      "v_Acc",      "Lane_ID",  "Preceding",    "Following",   "Space_Headway", "Time_Headway"};
  EXPECT_EQ(columnNames(), expected);
}

TEST(NgsimRoundTrip, WriterOutputReadsBackWithinPrintedPrecision) {
  TempDir dir;
  std::vector<Row> rows;
  for (int i = 0; i < 25; ++i) {
    Row r;
    r.vehicle_id = 100 + i / 5;
    r.frame_id = 1000 + i;
    r.total_frames = 5;
    r.global_time_ms = 1118847000000 + 100 * i;
    r.local_x_ft = 6.123456 + 0.37 * i;
    r.local_y_ft = -3.98765 + 11.111 * i;  // negative values too
    r.global_x_ft = 6451408.65149 + i;
    r.global_y_ft = 1873038.55851 - i;
    r.length_ft = 15.46 + 0.03 * i;
    r.width_ft = 5.44;
    r.vclass = 1 + i % 3;
    r.vel_ftps = 35.377 + 0.1 * i;
    r.acc_ftps2 = -11.2 + 0.9 * i;
    r.lane_id = 1 + i % 8;
    r.preceding = i % 4 == 0 ? 0 : 99;
    r.following = i % 3 == 0 ? 0 : 77;
    r.space_headway_ft = 58.1749 * i;
    r.time_headway_s = i % 5 == 0 ? 9999.99 : 1.6449;
    rows.push_back(r);
  }
  const auto file = dir / "out.csv";
  writeCsv(file, rows);

  // The header is the original column order.
  const std::string text = test::readFile(file);
  EXPECT_EQ(text.substr(0, kHeader.size()), kHeader);

  const std::vector<Row> back = read(file);
  ASSERT_EQ(back.size(), rows.size());
  // writeCsv prints positions with 3 decimals, sizes with 1, kinematics and
  // headways with 2: a value may move by at most half a unit in the last place.
  const double p3 = 0.0005 + 1e-9, p1 = 0.05 + 1e-9, p2 = 0.005 + 1e-9;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    SCOPED_TRACE("row " + std::to_string(i));
    const Row& a = rows[i];
    const Row& b = back[i];
    EXPECT_EQ(b.vehicle_id, a.vehicle_id);
    EXPECT_EQ(b.frame_id, a.frame_id);
    EXPECT_EQ(b.total_frames, a.total_frames);
    EXPECT_EQ(b.global_time_ms, a.global_time_ms);
    EXPECT_NEAR(b.local_x_ft, a.local_x_ft, p3);
    EXPECT_NEAR(b.local_y_ft, a.local_y_ft, p3);
    EXPECT_NEAR(b.global_x_ft, a.global_x_ft, p3);
    EXPECT_NEAR(b.global_y_ft, a.global_y_ft, p3);
    EXPECT_NEAR(b.length_ft, a.length_ft, p1);
    EXPECT_NEAR(b.width_ft, a.width_ft, p1);
    EXPECT_EQ(b.vclass, a.vclass);
    EXPECT_NEAR(b.vel_ftps, a.vel_ftps, p2);
    EXPECT_NEAR(b.acc_ftps2, a.acc_ftps2, p2);
    EXPECT_EQ(b.lane_id, a.lane_id);
    EXPECT_EQ(b.preceding, a.preceding);
    EXPECT_EQ(b.following, a.following);
    EXPECT_NEAR(b.space_headway_ft, a.space_headway_ft, p2);
    EXPECT_NEAR(b.time_headway_s, a.time_headway_s, p2);
  }
}

TEST(NgsimRoundTrip, EmptyRowListWritesHeaderOnlyAndReadsBackEmpty) {
  TempDir dir;
  const auto file = dir / "empty-rows.csv";
  writeCsv(file, {});
  EXPECT_EQ(test::readFile(file), kHeader);
  EXPECT_TRUE(read(file).empty());
}

TEST(NgsimRealSample, ReadsAllRowsVehiclesAndFrames) {
  ASSERT_TRUE(std::filesystem::exists(kSample)) << kSample;
  const std::vector<Row> rows = read(kSample);
  EXPECT_EQ(rows.size(), 150u);
  std::set<std::int64_t> vehicles;
  std::int64_t fmin = INT64_MAX, fmax = INT64_MIN;
  for (const Row& r : rows) {
    vehicles.insert(r.vehicle_id);
    fmin = std::min(fmin, r.frame_id);
    fmax = std::max(fmax, r.frame_id);
    EXPECT_EQ(r.vclass, 2);
    EXPECT_GE(r.lane_id, 3);
    EXPECT_LE(r.lane_id, 5);
    // Global_Time is Frame_ID-locked at 10 Hz in this period.
    EXPECT_EQ(r.global_time_ms, 1118846991800 + (r.frame_id - 129) * 100);
  }
  EXPECT_EQ(vehicles, (std::set<std::int64_t>{8, 18, 20, 21, 25, 31}));
  EXPECT_EQ(fmin, 129);
  EXPECT_EQ(fmax, 158);
}

TEST(NgsimRealSample, SpotCheckRowsMatchTheFile) {
  const std::vector<Row> rows = read(kSample);
  auto find = [&](std::int64_t vid, std::int64_t frame) -> const Row* {
    for (const Row& r : rows) {
      if (r.vehicle_id == vid && r.frame_id == frame) return &r;
    }
    return nullptr;
  };
  // Line 2 of the file:
  // 1921239,8,129,448,1118846991800,39.973,441.395,6451408.651,1873038.558,15.5,5.4,2,35.38,
  // -4.61,4,,,,,,,5,21,58.17,1.64,us-101,72.09328591484784
  const Row* a = find(8, 129);
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->total_frames, 448);
  EXPECT_EQ(a->global_time_ms, 1118846991800);
  EXPECT_DOUBLE_EQ(a->local_x_ft, 39.973);
  EXPECT_DOUBLE_EQ(a->local_y_ft, 441.395);
  EXPECT_DOUBLE_EQ(a->global_x_ft, 6451408.651);
  EXPECT_DOUBLE_EQ(a->global_y_ft, 1873038.558);
  EXPECT_DOUBLE_EQ(a->length_ft, 15.5);
  EXPECT_DOUBLE_EQ(a->width_ft, 5.4);
  EXPECT_EQ(a->vclass, 2);
  EXPECT_DOUBLE_EQ(a->vel_ftps, 35.38);
  EXPECT_DOUBLE_EQ(a->acc_ftps2, -4.61);
  EXPECT_EQ(a->lane_id, 4);
  EXPECT_EQ(a->preceding, 5);
  EXPECT_EQ(a->following, 21);
  EXPECT_DOUBLE_EQ(a->space_headway_ft, 58.17);
  EXPECT_DOUBLE_EQ(a->time_headway_s, 1.64);

  // Last line (151):
  // 6824130,31,158,465,1118846994700,52.77,384.633,6451358.232,1873067.62,15.5,6.9,2,39.99,0.0,5,
  // ,,,,,,18,35,64.22,1.61,us-101,102.54005590499749
  const Row* b = find(31, 158);
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->total_frames, 465);
  EXPECT_EQ(b->global_time_ms, 1118846994700);
  EXPECT_DOUBLE_EQ(b->local_x_ft, 52.77);
  EXPECT_DOUBLE_EQ(b->local_y_ft, 384.633);
  EXPECT_DOUBLE_EQ(b->width_ft, 6.9);
  EXPECT_DOUBLE_EQ(b->vel_ftps, 39.99);
  EXPECT_DOUBLE_EQ(b->acc_ftps2, 0.0);
  EXPECT_EQ(b->lane_id, 5);
  EXPECT_EQ(b->preceding, 18);
  EXPECT_EQ(b->following, 35);
  EXPECT_DOUBLE_EQ(b->space_headway_ft, 64.22);
  EXPECT_DOUBLE_EQ(b->time_headway_s, 1.61);
}

TEST(NgsimCsv, ExtraColumnsAnyOrderAliasesCaseAndBlankOptionalFields) {
  TempDir dir;
  // Columns shuffled, lower/upper case mixed, aliases (Space_Hdwy,
  // Time_Hdwy, v_Length), extra text columns, blank optional fields and
  // CRLF line endings.
  const auto file = dir.write(
      "shuffled.csv",
      "extra,LANE_ID,vehicle_id,Frame_ID,Total_Frames,Global_Time,Local_Y,Local_X,Global_X,"
      "Global_Y,v_Length,V_WIDTH,v_Class,v_Vel,v_Acc,Space_Hdwy,Time_Hdwy,Preceding,Following,"
      "Location\r\n"
      "abc,3,17,5,9,1000,12.5,2.25,1.0,2.0,14.0,6.0,3,20.5,-1.5,,,,,i-80\r\n"
      "\r\n"
      "xyz,7,18,6,9,1100,13.5,3.25,1.5,2.5,15.0,6.5,1,21.5,1.5,40.0,1.9,17,0,i-80\r\n");
  const auto rows = read(file);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].vehicle_id, 17);
  EXPECT_EQ(rows[0].lane_id, 3);
  EXPECT_DOUBLE_EQ(rows[0].local_y_ft, 12.5);
  EXPECT_DOUBLE_EQ(rows[0].local_x_ft, 2.25);
  EXPECT_DOUBLE_EQ(rows[0].length_ft, 14.0);
  EXPECT_DOUBLE_EQ(rows[0].width_ft, 6.0);
  EXPECT_EQ(rows[0].vclass, 3);
  EXPECT_EQ(rows[0].preceding, 0);
  EXPECT_EQ(rows[0].following, 0);
  EXPECT_DOUBLE_EQ(rows[0].space_headway_ft, 0.0);
  EXPECT_DOUBLE_EQ(rows[0].time_headway_s, 0.0);
  EXPECT_EQ(rows[1].vehicle_id, 18);
  EXPECT_EQ(rows[1].lane_id, 7);
  EXPECT_EQ(rows[1].vclass, 1);
  EXPECT_DOUBLE_EQ(rows[1].space_headway_ft, 40.0);
  EXPECT_DOUBLE_EQ(rows[1].time_headway_s, 1.9);
  EXPECT_EQ(rows[1].preceding, 17);
}

TEST(NgsimCsv, OptionalColumnsMayBeAbsent) {
  TempDir dir;
  const auto file = dir.write(
      "no-optional.csv",
      "Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,Global_Y,v_length,"
      "v_Width,v_Class,v_Vel,v_Acc,Lane_ID\n"
      "1,2,3,4,5.5,6.5,7.5,8.5,9.5,5.5,2,11.5,-0.5,2\n");
  const auto rows = read(file);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].lane_id, 2);
  EXPECT_DOUBLE_EQ(rows[0].acc_ftps2, -0.5);
  EXPECT_EQ(rows[0].preceding, 0);
}

const std::filesystem::path kSubsetSlice =
    std::filesystem::path(IAKNN_TEST_DATA_DIR) / "ngsim" / "us101-0750am-frames1200-1799.csv";

bool mentions(const std::vector<std::string>& list, const std::string& what) {
  return std::any_of(list.begin(), list.end(), [&](const std::string& s) { return s.find(what) != std::string::npos; });
}

TEST(NgsimSubset, TenColumnRealSubsetReadsWithDerivedLanesAndDefaultedSizes) {
  ReadInfo info;
  const auto rows = read(kSubsetSlice, &info);
  ASSERT_EQ(rows.size(), 11146u);
  EXPECT_EQ(info.present.size(), 10u);
  EXPECT_TRUE(mentions(info.derived, "Lane_ID"));
  EXPECT_FALSE(mentions(info.derived, "v_Vel"));  // present: used as it is
  EXPECT_TRUE(mentions(info.defaulted, "v_length"));
  EXPECT_TRUE(mentions(info.defaulted, "v_Width"));
  EXPECT_TRUE(mentions(info.defaulted, "v_Class"));
  std::set<int> lanes;
  for (const Row& r : rows) {
    // 12 ft lanes from the left edge, lane 1 leftmost.
    EXPECT_EQ(r.lane_id, std::clamp(static_cast<int>(std::floor(r.local_x_ft / 12.0)) + 1, 1, 8));
    EXPECT_DOUBLE_EQ(r.length_ft, kDefaultLengthFt);
    EXPECT_DOUBLE_EQ(r.width_ft, kDefaultWidthFt);
    EXPECT_EQ(r.vclass, 2);
    lanes.insert(r.lane_id);
  }
  EXPECT_GE(lanes.size(), 5u);  // the five mainline lanes are all there
  // A spot row from the file: vehicle, frame, position and speed as written.
  const auto it = std::find_if(rows.begin(), rows.end(), [](const Row& r) { return r.frame_id == 1200; });
  ASSERT_NE(it, rows.end());
  EXPECT_GT(it->vel_ftps, 0.0);
}

TEST(NgsimSubset, LowerCaseNamesReadAsTheCanonicalOnes) {
  TempDir dir;
  const std::string body = "7,100,1118846988900,30.5,100.25,40.0,1.5,4\n7,101,1118846989000,30.6,104.25,40.0,1.5,4\n";
  const auto upper = dir.write("upper.csv", "Vehicle_ID,Frame_ID,Global_Time,Local_X,Local_Y,v_Vel,v_Acc,Lane_ID\n" + body);
  const auto lower = dir.write("lower.csv", "vehicle_id,frame_id,global_time,local_x,local_y,v_vel,v_acc,lane_id\n" + body);
  const auto a = read(upper), b = read(lower);
  ASSERT_EQ(a.size(), 2u);
  ASSERT_EQ(b.size(), 2u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].vehicle_id, b[i].vehicle_id);
    EXPECT_EQ(a[i].frame_id, b[i].frame_id);
    EXPECT_EQ(a[i].global_time_ms, b[i].global_time_ms);
    EXPECT_EQ(a[i].local_y_ft, b[i].local_y_ft);
    EXPECT_EQ(a[i].vel_ftps, b[i].vel_ftps);
    EXPECT_EQ(a[i].lane_id, 4);
    EXPECT_EQ(b[i].lane_id, 4);
    EXPECT_EQ(a[i].total_frames, 2);  // derived: rows per vehicle
  }
}

TEST(NgsimSubset, MinimalFileDerivesTimeKinematicsAndLanes) {
  // Only the four required columns. Y = 10 + 30 t + 2 t² ft (t = 0.1 s per
  // frame): centred differences are exact on a quadratic, v = 30 + 4 t and
  // a = 4 ft/s² inside the run; a gap splits the run.
  TempDir dir;
  std::string text = "vehicle_id,global_time,local_x,local_y\n";
  const std::int64_t t0 = 1118846978900;
  for (int k = 0; k < 30; ++k) {
    if (k == 20) continue;  // a missed frame
    const double t = 0.1 * k;
    char line[128];
    std::snprintf(line, sizeof line, "3,%lld,%.6f,%.6f\n", static_cast<long long>(t0 + 100 * k),
                  5.0 + 12.0 * (k / 10), 10.0 + 30.0 * t + 2.0 * t * t);
    text += line;
  }
  ReadInfo info;
  const auto rows = read(dir.write("minimal.csv", text), &info);
  ASSERT_EQ(rows.size(), 29u);
  EXPECT_TRUE(mentions(info.derived, "Frame_ID"));
  EXPECT_TRUE(mentions(info.derived, "v_Vel"));
  EXPECT_TRUE(mentions(info.derived, "v_Acc"));
  EXPECT_TRUE(mentions(info.derived, "Lane_ID"));
  for (const Row& r : rows) {
    const int k = static_cast<int>(r.frame_id) - 1;  // first frame is 1
    SCOPED_TRACE("frame " + std::to_string(k));
    EXPECT_EQ(r.global_time_ms, t0 + 100 * k);
    EXPECT_EQ(r.lane_id, 1 + k / 10);  // Local_X 5, 17, 29 ft: lanes 1, 2, 3
    const bool interior = (k >= 2 && k <= 17) || (k >= 23 && k <= 27);
    if (interior) {
      EXPECT_NEAR(r.vel_ftps, 30.0 + 4.0 * 0.1 * k, 1e-4);
      EXPECT_NEAR(r.acc_ftps2, 4.0, 1e-3);
    }
  }
}

TEST(NgsimSubset, DerivedAccelerationIsClippedAsNgsimClipsIt) {
  std::vector<Row> rows(9);
  for (int k = 0; k < 9; ++k) {
    rows[k].vehicle_id = 1;
    rows[k].frame_id = k;
    rows[k].local_y_ft = k == 4 ? 3.0 : 0.0;  // a 3 ft spike: |a| = 3 / 0.04 s² ≫ 11.2
  }
  deriveKinematics(rows, true, true);
  EXPECT_DOUBLE_EQ(rows[4].acc_ftps2, -kAccelLimitFtps2);
  EXPECT_DOUBLE_EQ(rows[2].acc_ftps2, kAccelLimitFtps2);
  EXPECT_DOUBLE_EQ(rows[6].acc_ftps2, kAccelLimitFtps2);
  EXPECT_DOUBLE_EQ(rows[4].vel_ftps, 0.0);
}

TEST(NgsimErrors, SubsetWithoutLocalYOrTimeFailsClearly) {
  TempDir dir;
  const auto no_y = dir.write("no-y.csv", "Vehicle_ID,Frame_ID,Local_X,v_Vel\n1,2,3,4\n");
  std::string msg = inputErrorOf([&] { read(no_y); });
  EXPECT_THAT(msg, HasSubstr(no_y.string() + ":1:"));
  EXPECT_THAT(msg, HasSubstr("'Local_Y'"));
  EXPECT_THAT(msg, HasSubstr("Frame_ID or Global_Time"));
  const auto no_time = dir.write("no-time.csv", "Vehicle_ID,Local_X,Local_Y\n1,2,3\n");
  msg = inputErrorOf([&] { read(no_time); });
  EXPECT_THAT(msg, HasSubstr("'Frame_ID' or 'Global_Time'"));
}

TEST(NgsimTxt, OriginalWhitespaceLayoutParses) {
  TempDir dir;
  // The original trajectories-0750am-0805am.txt layout: 18 columns, no
  // header, runs of spaces (and a tab) between fields.
  const auto file = dir.write(
      "trajectories.txt",
      "    8   129   448 1118846991800   39.973  441.395 6451408.651 1873038.558  15.5   5.4  2  "
      "35.38  -4.61  4     5    21    58.17     1.64\n"
      "   31   158   465 1118846994700\t52.770  384.633 6451358.232 1873067.620  15.5   6.9  2  "
      "39.99   0.00  5    18    35    64.22     1.61\n"
      "\n"
      "   40   158    10 1118846994700   12.000  100.000 1.0 2.0  12.0   6.0  3  "
      "0.00   0.00  7     0     0     0.00  9999.99\n");
  const auto rows = read(file);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].vehicle_id, 8);
  EXPECT_EQ(rows[0].frame_id, 129);
  EXPECT_EQ(rows[0].total_frames, 448);
  EXPECT_EQ(rows[0].global_time_ms, 1118846991800);
  EXPECT_DOUBLE_EQ(rows[0].local_x_ft, 39.973);
  EXPECT_DOUBLE_EQ(rows[0].local_y_ft, 441.395);
  EXPECT_DOUBLE_EQ(rows[0].acc_ftps2, -4.61);
  EXPECT_EQ(rows[0].lane_id, 4);
  EXPECT_EQ(rows[0].following, 21);
  EXPECT_DOUBLE_EQ(rows[0].time_headway_s, 1.64);
  EXPECT_EQ(rows[1].vehicle_id, 31);
  EXPECT_DOUBLE_EQ(rows[1].local_x_ft, 52.77);
  EXPECT_EQ(rows[1].preceding, 18);
  EXPECT_EQ(rows[2].vclass, 3);
  EXPECT_EQ(rows[2].lane_id, 7);
  EXPECT_DOUBLE_EQ(rows[2].time_headway_s, 9999.99);
}

// ---- malformed input ----

TEST(NgsimErrors, NonNumericFieldNamesFileLineAndColumn) {
  TempDir dir;
  const auto file = dir.write(
      "bad-number.csv",
      kHeader + kGoodRow +
          "8,130,448,1118846991900,39.973,4x1.3,6451408.651,1873038.558,15.5,5.4,2,35.38,-4.61,4,5,"
          "21,58.17,1.64\n");
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string() + ":3:"));
  EXPECT_THAT(msg, HasSubstr("Local_Y"));
  EXPECT_THAT(msg, HasSubstr("4x1.3"));
}

TEST(NgsimErrors, NonIntegerIdIsRejected) {
  TempDir dir;
  const auto file = dir.write(
      "bad-int.csv", kHeader + "8.5,129,448,1118846991800,1,2,3,4,15.5,5.4,2,35.38,-4.61,4,5,21,58.17,1.64\n");
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string() + ":2:"));
  EXPECT_THAT(msg, HasSubstr("Vehicle_ID"));
}

// Fuzz findings (tests/fuzz, fuzz_ngsim): an integer field beyond 2^53 was
// converted from double to int64 with undefined behaviour, a huge class or
// lane id was truncated to int (and could land on a valid value), and a
// huge Local_X overflowed the int of the derived lane.
TEST(NgsimErrors, FuzzFindingsHugeIntegersAreRangeErrors) {
  TempDir dir;
  const auto time = dir.write("time.csv", "Vehicle_ID,Global_Time,Local_X,Local_Y\n1,111884691118846980000,10.5,100.0\n");
  EXPECT_THAT(inputErrorOf([&] { read(time); }), HasSubstr("column 'Global_Time': value '111884691118846980000' is out of range"));
  const auto vclass = dir.write(
      "class.csv", kHeader + "8,129,448,1118846991800,1,2,3,4,15.5,5.4,4294967298,35.38,-4.61,4,5,21,58.17,1.64\n");
  EXPECT_THAT(inputErrorOf([&] { read(vclass); }), HasSubstr("is not an NGSIM class"));
  const auto lane = dir.write(
      "lane.csv", kHeader + "8,129,448,1118846991800,1,2,3,4,15.5,5.4,2,35.38,-4.61,4294967300,5,21,58.17,1.64\n");
  EXPECT_THAT(inputErrorOf([&] { read(lane); }), HasSubstr("column 'Lane_ID'"));
  // Two vehicles: one vehicle there would be a 2e300 m jump, refused as such.
  const auto wide =
      dir.write("wide.csv", "Vehicle_ID,Frame_ID,Local_X,Local_Y\n1,1,1e300,5\n2,2,-1e300,6\n");
  const auto rows = read(wide);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].lane_id, 8);
  EXPECT_EQ(rows[1].lane_id, 1);
}

TEST(NgsimErrors, BlankRequiredFieldIsRejected) {
  TempDir dir;
  const auto file = dir.write(
      "blank-required.csv",
      kHeader + "8,129,448,1118846991800,39.973,,6451408.651,1873038.558,15.5,5.4,2,35.38,-4.61,4,5,21,"
                "58.17,1.64\n");
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string() + ":2:"));
  EXPECT_THAT(msg, HasSubstr("Local_Y"));
}

TEST(NgsimErrors, MissingRequiredColumnNamesFileAndColumn) {
  TempDir dir;
  // Header without Local_Y.
  const auto file = dir.write(
      "no-local-y.csv",
      "Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Global_X,Global_Y,v_length,v_Width,"
      "v_Class,v_Vel,v_Acc,Lane_ID\n"
      "1,2,3,4,5,7,8,9,5,2,11,0,2\n");
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string() + ":1:"));
  EXPECT_THAT(msg, HasSubstr("'Local_Y'"));
}

TEST(NgsimErrors, MissingColumnReportsTheHeaderLineAfterBlankLines) {
  TempDir dir;
  // Leading blank lines are skipped; the error must point at the header's
  // real line (3), not line 1.
  const auto file = dir.write("late-header.csv",
                              "\n\nFrame_ID,Total_Frames,Global_Time,Local_X,Local_Y,"
                              "Global_X,Global_Y,v_length,v_Width,v_Class,v_Vel,v_Acc\n"
                              "2,3,4,5,6,7,8,9,5,2,11,0\n");
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string() + ":3:"));
  EXPECT_THAT(msg, HasSubstr("'Vehicle_ID'"));
}

TEST(NgsimErrors, CsvRowWithTooFewFields) {
  TempDir dir;
  const auto file = dir.write("short-row.csv",
                              kHeader + kGoodRow + kGoodRow + "8,131,448,1118846992000,39.9,441.3\n");
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string() + ":4:"));
  EXPECT_THAT(msg, HasSubstr("6 fields"));
  EXPECT_THAT(msg, HasSubstr("header has 18"));
}

TEST(NgsimErrors, TxtRowWithTooFewFieldsNamesFirstMissingColumn) {
  TempDir dir;
  const auto file = dir.write(
      "short.txt",
      "8 129 448 1118846991800 39.973 441.395 6451408.651 1873038.558 15.5 5.4 2 35.38 -4.61 4 5 21 "
      "58.17 1.64\n"
      "8 130 448 1118846991900 39.973 441.395 6451408.651 1873038.558 15.5 5.4\n");
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string() + ":2:"));
  EXPECT_THAT(msg, HasSubstr("'v_Class'"));  // field 11 of 18 is the first missing one
  EXPECT_THAT(msg, HasSubstr("10 fields"));
}

TEST(NgsimErrors, BadVehicleClass) {
  TempDir dir;
  for (const std::string cls : {"0", "4", "-1"}) {
    SCOPED_TRACE("v_Class " + cls);
    const auto file = dir.write(
        "bad-class.csv",
        kHeader + kGoodRow + "8,130,448,1118846991900,39.973,441.3,6451408.651,1873038.558,15.5,5.4," +
            cls + ",35.38,-4.61,4,5,21,58.17,1.64\n");
    const std::string msg = inputErrorOf([&] { read(file); });
    EXPECT_THAT(msg, HasSubstr(file.string() + ":3:"));
    EXPECT_THAT(msg, HasSubstr("v_Class"));
    EXPECT_THAT(msg, HasSubstr("'" + cls + "'"));
  }
}

TEST(NgsimErrors, MissingFileNamesTheFile) {
  TempDir dir;
  const auto file = dir / "does-not-exist.csv";
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string()));
}

TEST(NgsimErrors, EmptyFileNamesTheFile) {
  TempDir dir;
  for (const std::string content : {"", "\n\n  \n"}) {
    const auto file = dir.write("empty.csv", content);
    const std::string msg = inputErrorOf([&] { read(file); });
    EXPECT_THAT(msg, HasSubstr(file.string()));
    EXPECT_THAT(msg, HasSubstr("empty"));
  }
}

// A row of kHeader's layout for vehicle v at frame f, at Local_Y = y ft.
std::string rowAt(int v, int f, double y, double x = 39.973) {
  char line[256];
  std::snprintf(line, sizeof line,
                "%d,%d,448,%lld,%.3f,%.3f,6451408.651,1873038.558,15.5,5.4,2,35.38,-4.61,4,5,21,"
                "58.17,1.64\n",
                v, f, 1118846978900LL + 100LL * f, x, y);
  return line;
}

// Three vehicles over ten frames at 3.5 ft per frame, lines 2..31.
std::string cleanRows() {
  std::string rows;
  for (int v = 1; v <= 3; ++v) {
    for (int f = 100; f < 110; ++f) rows += rowAt(v, f, 100.0 * v + 3.5 * (f - 100));
  }
  return rows;
}

TEST(NgsimStructure, RepeatedVehicleFrameRowsAreRefusedNamingLinesVehicleAndFrame) {
  TempDir dir;
  // Lines 2..31 clean; line 32 repeats line 14 (vehicle 2, frame 102)
  // exactly, line 33 repeats line 25 (vehicle 3, frame 103).
  const std::string rows = cleanRows();
  const auto file =
      dir.write("repeated.csv", kHeader + rows + rowAt(2, 102, 207.0) + rowAt(3, 103, 310.5));
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string()));
  EXPECT_THAT(msg, HasSubstr("2 row(s) repeat an earlier row exactly"));
  EXPECT_THAT(msg, HasSubstr("lines 14 and 32 (vehicle 2, frame 102)"));
  EXPECT_THAT(msg, HasSubstr("--repair"));
}

TEST(NgsimStructure, RepairDropsExactRepeatsReportsThemAndKeepsEverythingElse) {
  TempDir dir;
  const auto clean = dir.write("clean.csv", kHeader + cleanRows());
  const auto file = dir.write("repeated.csv", kHeader + cleanRows() + rowAt(2, 102, 207.0) +
                                                  rowAt(3, 103, 310.5) + rowAt(3, 103, 310.5));
  ReadOptions o;
  o.repair = true;
  ReadInfo info;
  const std::vector<Row> repaired = read(file, &info, o);
  const std::vector<Row> expected = read(clean);
  ASSERT_EQ(repaired.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(repaired[i].vehicle_id, expected[i].vehicle_id);
    EXPECT_EQ(repaired[i].frame_id, expected[i].frame_id);
    EXPECT_EQ(repaired[i].local_y_ft, expected[i].local_y_ft);
  }
  EXPECT_EQ(info.dropped_duplicates, 3u);
  ASSERT_EQ(info.repaired.size(), 1u);
  EXPECT_THAT(info.repaired[0], HasSubstr("dropped 3 row(s)"));
  EXPECT_THAT(info.repaired[0], HasSubstr("lines 14 and 32"));
  // A clean file under --repair: nothing reported.
  ReadInfo clean_info;
  read(clean, &clean_info, o);
  EXPECT_EQ(clean_info.dropped_duplicates, 0u);
  EXPECT_TRUE(clean_info.repaired.empty());
}

TEST(NgsimStructure, ConflictingRepeatsAreRefusedEvenWithRepair) {
  TempDir dir;
  // Vehicle 1, frame 105 again (line 32), at another Local_Y than line 7's.
  const auto file = dir.write("conflict.csv", kHeader + cleanRows() + rowAt(1, 105, 140.0));
  for (bool repair : {false, true}) {
    ReadOptions o;
    o.repair = repair;
    const std::string msg = inputErrorOf([&] { read(file, nullptr, o); });
    EXPECT_THAT(msg, HasSubstr(file.string()));
    EXPECT_THAT(msg, HasSubstr("lines 7 and 32 (vehicle 1, frame 105)"));
    EXPECT_THAT(msg, HasSubstr("other values"));
  }
}

TEST(NgsimStructure, RowWithOneFieldMoreThanTheHeaderIsRefused) {
  TempDir dir;
  // A decimal comma in Local_Y on line 5 (vehicle 1, frame 103): 19 fields.
  std::string rows = cleanRows();
  const std::string bad = rowAt(1, 103, 110.5);
  const std::size_t at = rows.find(bad);
  ASSERT_NE(at, std::string::npos);
  std::string comma = bad;
  comma.replace(comma.find("110.500"), 7, "110,500");
  rows.replace(at, bad.size(), comma);
  const auto file = dir.write("decimal-comma.csv", kHeader + rows);
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string() + ":5:"));
  EXPECT_THAT(msg, HasSubstr("row has 19 fields, the header has 18"));
  EXPECT_THAT(msg, HasSubstr("vehicle 1, frame 103"));
  EXPECT_THAT(msg, HasSubstr("decimal comma"));
  // The 10-column subset layout too, and the .txt layout with a stray field.
  const auto subset = dir.write(
      "subset.csv",
      "Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,v_Vel,v_Acc,Space_Headway,"
      "Time_Headway\n31,63,465,1118846985200,52.884,38.174,35.27,0.00,59.32,1.68\n"
      "31,64,465,1118846985300,52.863,42,174,35.27,0.00,58.59,1.66\n");
  EXPECT_THAT(inputErrorOf([&] { read(subset); }),
              HasSubstr(":3: row has 11 fields, the header has 10 (vehicle 31, frame 64"));
  const auto txt = dir.write(
      "extra.txt",
      "8 129 448 1118846991800 39.973 441.395 6451408.651 1873038.558 15.5 5.4 2 35.38 -4.61 4 5 "
      "21 58.17 1.64 7\n");
  EXPECT_THAT(inputErrorOf([&] { read(txt); }), HasSubstr(":1: row has 19 fields"));
}

TEST(NgsimStructure, TrailingEmptyFieldsAreNotExtraFields) {
  TempDir dir;
  std::string rows;
  for (int f = 100; f < 105; ++f) {
    std::string r = rowAt(1, f, 100.0 + 3.5 * (f - 100));
    r.insert(r.size() - 1, ",,");
    rows += r;
  }
  EXPECT_EQ(read(dir.write("trailing.csv", kHeader + rows)).size(), 5u);
}

TEST(NgsimStructure, PositionJumpsFurtherThanTenMetresPerFrameAreRefused) {
  TempDir dir;
  // Vehicle 2 moves 3.5 ft a frame, then 40 ft (12.2 m) from frame 104 to 105.
  std::string rows;
  for (int f = 100; f < 110; ++f)
    rows += rowAt(2, f, 200.0 + 3.5 * (f - 100) + (f >= 105 ? 36.5 : 0));
  const auto file = dir.write("jump.csv", kHeader + rows);
  const std::string msg = inputErrorOf([&] { read(file); });
  EXPECT_THAT(msg, HasSubstr(file.string()));
  EXPECT_THAT(msg,
              HasSubstr("vehicle 2 moves 12.2 m from frame 104 (line 6) to frame 105 (line 7)"));
  EXPECT_THAT(msg, HasSubstr("10 m per 0.1 s frame"));
  // A lateral jump counts too; --repair does not hide either.
  ReadOptions o;
  o.repair = true;
  const auto lateral =
      dir.write("lateral.csv", kHeader + rowAt(4, 10, 50.0, 10.0) + rowAt(4, 11, 53.5, 50.0));
  EXPECT_THAT(inputErrorOf([&] { read(lateral, nullptr, o); }),
              HasSubstr("vehicle 4 moves 12.2 m"));
  // 30 ft over a gap of 3 frames (3 m per frame) is driving, not a jump.
  const auto gap = dir.write("gap.csv", kHeader + rowAt(5, 10, 50.0) + rowAt(5, 13, 80.0));
  EXPECT_EQ(read(gap).size(), 2u);
}

TEST(NgsimStructure, RealFilesHaveNoRepeatsExtraFieldsOrJumps) {
  // The real sample and the subset slice pass the structural checks as they are.
  EXPECT_EQ(read(kSample).size(), 150u);
  EXPECT_GT(read(std::filesystem::path(IAKNN_TEST_DATA_DIR) / "ngsim" /
                 "us101-0750am-frames1200-1799.csv")
                .size(),
            11000u);
}

TEST(NgsimSplit, HeldOutVehiclesAreAWholeSeededShare) {
  std::vector<Row> rows;
  for (int id = 1; id <= 40; ++id) {
    for (int k = 0; k < 3; ++k) {
      Row r;
      r.vehicle_id = id * 7;  // ids need not be dense
      r.frame_id = k;
      rows.push_back(r);
    }
  }
  const VehicleSplit a = splitVehicles(rows, 0.2, 1);
  ASSERT_EQ(a.held_ids.size(), 8u);
  EXPECT_TRUE(std::is_sorted(a.held_ids.begin(), a.held_ids.end()));
  EXPECT_EQ(a.held.size(), 8u * 3u);  // every row of a held vehicle, and only those
  EXPECT_EQ(a.kept.size(), 32u * 3u);
  for (const auto& r : a.held)
    EXPECT_TRUE(std::binary_search(a.held_ids.begin(), a.held_ids.end(), r.vehicle_id));
  for (const auto& r : a.kept)
    EXPECT_FALSE(std::binary_search(a.held_ids.begin(), a.held_ids.end(), r.vehicle_id));
  // The same seed gives the same vehicles, whatever the row order.
  std::vector<Row> reversed(rows.rbegin(), rows.rend());
  EXPECT_EQ(splitVehicles(reversed, 0.2, 1).held_ids, a.held_ids);
  EXPECT_NE(splitVehicles(rows, 0.2, 2).held_ids, a.held_ids);
  EXPECT_TRUE(splitVehicles(rows, 0.0, 1).held.empty());
}

// partitionVehicles: whole vehicles, disjoint, cut from one shuffle in the
// order listed (the first share is splitVehicles' held-out set; a smaller
// later share is the start of a larger one), and bad shares refused.
TEST(NgsimSplit, PartitionsCutOneShuffleInTheOrderListed) {
  std::vector<Row> rows;
  for (int id = 1; id <= 50; ++id) {
    for (int k = 0; k < 2; ++k) {
      Row r;
      r.vehicle_id = id;
      r.frame_id = k;
      rows.push_back(r);
    }
  }
  const auto full = partitionVehicles(rows, {{"val", 0.2}, {"train", 0.8}}, 4);
  ASSERT_EQ(full.size(), 2u);
  EXPECT_EQ(full[0].ids, splitVehicles(rows, 0.2, 4).held_ids);
  EXPECT_EQ(full[0].ids.size(), 10u);
  EXPECT_EQ(full[1].ids.size(), 40u);
  EXPECT_EQ(full[1].rows.size(), 80u);
  std::vector<std::int64_t> all = full[0].ids;
  all.insert(all.end(), full[1].ids.begin(), full[1].ids.end());
  std::sort(all.begin(), all.end());
  EXPECT_EQ(std::adjacent_find(all.begin(), all.end()), all.end());  // disjoint
  EXPECT_EQ(all.size(), 50u);
  const auto tenth = partitionVehicles(rows, {{"val", 0.2}, {"train", 0.08}, {"rest", 0.72}}, 4);
  EXPECT_EQ(tenth[0].ids, full[0].ids);
  EXPECT_EQ(tenth[1].ids.size(), 4u);
  for (std::int64_t id : tenth[1].ids) {
    EXPECT_TRUE(std::binary_search(full[1].ids.begin(), full[1].ids.end(), id)) << id;
  }
  EXPECT_THROW(partitionVehicles(rows, {{"a", 0.7}, {"b", 0.4}}, 1), InputError);
  EXPECT_THROW(partitionVehicles(rows, {{"a", 0.0}}, 1), InputError);
  EXPECT_THROW(partitionVehicles(rows, {{"a", 0.5}, {"b", 0.3}}, 1), InputError);  // sums to 0.8
  // A share too small for one of the 50 vehicles leaves its split empty.
  EXPECT_THROW(partitionVehicles(rows, {{"a", 0.995}, {"b", 0.005}}, 1), InputError);
  // Reproducible for a seed.
  EXPECT_EQ(partitionVehicles(rows, {{"val", 0.2}, {"train", 0.8}}, 4)[1].ids, full[1].ids);
  const auto shares = parseShares("train=0.8,val=0.2", "--split");
  ASSERT_EQ(shares.size(), 2u);
  EXPECT_EQ(shares[0], (std::pair<std::string, double>{"train", 0.8}));
  for (const char* bad : {"train", "train=x", "a/b=0.1", "t=0.1,t=0.2", "=0.5", "train=0.8,"}) {
    EXPECT_THROW(parseShares(bad, "--split"), InputError) << bad;
  }
}

}  // namespace
}  // namespace iaknn::ngsim
