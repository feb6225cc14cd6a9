// The small tables of io/tables.h against their documented layout (docs/formats.md, "Joint angles
// (angles.csv)" and "2-D projections (projections.csv)"): the exact header lines, hand-made rows with
// the documented decimals (angles 3, pixels 2) and empty cells for undefined values, the whole table as
// header + rows; and the sync report's JSON keys.
#include "kinmocap/io/tables.h"

#include <algorithm>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <string>

namespace kinmocap {
namespace {

using std::chrono::microseconds;

// docs/formats.md: `timestamp_us,person_id`, then `<letter>_<name>` for the paper's Table 2.
constexpr char kAnglesHeader[] =
    "timestamp_us,person_id,A_right_elbow,B_left_elbow,C_right_shoulder,D_left_shoulder,E_pelvis_right_hip,"
    "F_pelvis_left_hip,G_right_hip,H_left_hip,I_right_knee,J_left_knee,K_right_ankle,L_left_ankle,"
    "hip_flexion_left,hip_adduction_left,hip_internal_rotation_left,knee_flexion_left,ankle_dorsiflexion_"
    "left,"
    "elbow_flexion_left,shoulder_elevation_left,shoulder_plane_of_elevation_left,hip_flexion_right,"
    "hip_adduction_right,hip_internal_rotation_right,knee_flexion_right,ankle_dorsiflexion_right,"
    "elbow_flexion_right,shoulder_elevation_right,shoulder_plane_of_elevation_right\n";

// The 32 Azure Kinect Body Tracking joints in SDK index order (k4abt_joint_id_t).
constexpr const char* kSdkJointNames[32] = {
    "PELVIS",         "SPINE_NAVEL", "SPINE_CHEST", "NECK",         "CLAVICLE_LEFT", "SHOULDER_LEFT",
    "ELBOW_LEFT",     "WRIST_LEFT",  "HAND_LEFT",   "HANDTIP_LEFT", "THUMB_LEFT",    "CLAVICLE_RIGHT",
    "SHOULDER_RIGHT", "ELBOW_RIGHT", "WRIST_RIGHT", "HAND_RIGHT",   "HANDTIP_RIGHT", "THUMB_RIGHT",
    "HIP_LEFT",       "KNEE_LEFT",   "ANKLE_LEFT",  "FOOT_LEFT",    "HIP_RIGHT",     "KNEE_RIGHT",
    "ANKLE_RIGHT",    "FOOT_RIGHT",  "HEAD",        "NOSE",         "EYE_LEFT",      "EAR_LEFT",
    "EYE_RIGHT",      "EAR_RIGHT"};

// --- angles.csv
// ---------------------------------------------------------------------------------------------

TEST(AnglesCsv, Header) { EXPECT_EQ(AnglesCsvHeader(), kAnglesHeader); }

TEST(AnglesCsv, RowWithThreeDecimalsAndEmptyCells) {
  AngleRow row;
  row.timestamp = microseconds(1234567);
  row.person_id = 3;
  row.angles_deg = {90.0,           // A
                    std::nullopt,   // B undefined
                    12.3456,        // C -> 12.346
                    179.9999,       // D -> 180.000 (rounded, not truncated)
                    0.0,            // E
                    std::nullopt,   // F undefined
                    45.5,           // G
                    1e-4,           // H -> 0.000
                    100.0004,       // I -> 100.000
                    7.0626,         // J -> 7.063
                    135.0,          // K
                    std::nullopt};  // L undefined: the line ends with an empty cell
  std::string out;
  AppendAngleRow(row, &out);
  EXPECT_EQ(out,
            "1234567,3,90.000,,12.346,180.000,0.000,,45.500,0.000,100.000,7.063,135.000,,,,,,,,,,,,,,,,,\n");
}

TEST(AnglesCsv, AllUndefinedLargeIdAndNegativeTime) {
  AngleRow row;
  row.timestamp = microseconds(-250);
  row.person_id = 4294967295u;
  std::string out = "previous\n";
  AppendAngleRow(row, &out);  // appends, keeps what was there
  EXPECT_EQ(out, "previous\n-250,4294967295,,,,,,,,,,,,,,,,,,,,,,,,,,,,\n");
}

TEST(AnglesCsv, TableIsHeaderThenOneLinePerRow) {
  AngleRow first;
  first.timestamp = microseconds(0);
  first.person_id = 1;
  first.angles_deg.fill(30.0);
  first.clinical_deg.fill(-12.5);
  first.clinical_deg[Index(ClinicalAngle::kShoulderPlaneRight)] = std::nullopt;
  AngleRow second = first;
  second.timestamp = microseconds(33333);
  second.person_id = 2;
  second.angles_deg.fill(std::nullopt);
  second.clinical_deg.fill(std::nullopt);
  second.angles_deg[0] = 0.0004;  // rounds to 0.000
  EXPECT_EQ(AnglesToCsv({first, second}),
            std::string(kAnglesHeader) +
                "0,1,30.000,30.000,30.000,30.000,30.000,30.000,30.000,30.000,30.000,30.000,30.000,30.000," +
                "-12.500,-12.500,-12.500,-12.500,-12.500,-12.500,-12.500,-12.500,-12.500,-12.500,-12.500,-12."
                "500,-12.500,-12.500,-12.500,\n" +
                "33333,2,0.000,,,,,,,,,,," + std::string(16, ',') + "\n");
  EXPECT_EQ(AnglesToCsv({}), kAnglesHeader);
}

// --- projections.csv
// ----------------------------------------------------------------------------------------

std::string ProjectionColumns() {
  std::string out = "timestamp_us,person_id";
  for (const char* name : kSdkJointNames) out += std::string(",") + name + "_u," + name + "_v";
  return out + "\n";
}

TEST(ProjectionsCsv, HeaderIsACommentNamingTheModelThenTheColumns) {
  for (const bool zero_distortion : {false, true}) {
    SCOPED_TRACE(zero_distortion ? "zero distortion" : "factory model");
    const std::string header = ProjectionsCsvHeader(zero_distortion);
    const std::size_t end_of_comment = header.find('\n');
    ASSERT_NE(end_of_comment, std::string::npos);
    const std::string comment = header.substr(0, end_of_comment);
    EXPECT_EQ(comment.rfind("# kinmocap projections v1", 0), 0u) << comment;
    EXPECT_NE(comment.find("centre of the top-left pixel"), std::string::npos) << comment;
    if (zero_distortion) {
      EXPECT_NE(comment.find("zero distortion"), std::string::npos) << comment;
      EXPECT_EQ(comment.find("factory"), std::string::npos) << comment;
    } else {
      EXPECT_NE(comment.find("factory distortion model"), std::string::npos) << comment;
      EXPECT_EQ(comment.find("zero distortion"), std::string::npos) << comment;
    }
    EXPECT_EQ(header.substr(end_of_comment + 1), ProjectionColumns());
  }
  // 2 + 2 x 32 = 66 columns.
  const std::string columns = ProjectionColumns();
  EXPECT_EQ(std::count(columns.begin(), columns.end(), ','), 65);
}

TEST(ProjectionsCsv, RowWithTwoDecimalsAndEmptyPairs) {
  ProjectionRow row;
  row.timestamp = microseconds(66667);
  row.person_id = 12;
  row.pixel[0] = Eigen::Vector2d(640.0, 360.0);         // PELVIS
  row.pixel[3] = Eigen::Vector2d(-12.3449, 0.126);      // NECK: negative u (left of the image) is kept
  row.pixel[31] = Eigen::Vector2d(1279.996, 719.5049);  // EAR_RIGHT: rounded, 1280.00 and 719.50
  std::string out;
  AppendProjectionRow(row, &out);
  std::string expected = "66667,12,640.00,360.00";  // joint 0
  expected += ",,,,";                               // joints 1, 2: empty
  expected += ",-12.34,0.13";                       // joint 3
  for (int j = 4; j < 31; ++j) expected += ",,";    // joints 4..30: empty
  expected += ",1280.00,719.50\n";                  // joint 31
  EXPECT_EQ(out, expected);
  // 66 cells: 65 commas.
  EXPECT_EQ(std::count(out.begin(), out.end(), ','), 65);
}

TEST(ProjectionsCsv, TableIsHeaderThenRows) {
  ProjectionRow row;
  row.timestamp = microseconds(5);
  row.person_id = 0;
  std::string empty_row = "5,0";
  for (int j = 0; j < 32; ++j) empty_row += ",,";
  empty_row += "\n";
  EXPECT_EQ(ProjectionsToCsv({row, row}, true), ProjectionsCsvHeader(true) + empty_row + empty_row);
  EXPECT_EQ(ProjectionsToCsv({}, false), ProjectionsCsvHeader(false));
}

// --- sync_report.json
// ---------------------------------------------------------------------------------------

TEST(SyncReportJson, DocumentedKeysAndPerDeviceValues) {
  SyncReport report;
  report.sets_made = 1800;
  report.sets_with_all_devices = 1790;
  report.max_residual_us = 16;
  report.frames_per_device = {1800, 1795};
  report.frames_matched_per_device = {1798, 1790};
  report.frames_dropped_per_device = {0, 5};
  report.frames_unmatched_per_device = {2, 5};
  report.frames_out_of_order_per_device = {0, 1};
  report.warnings = {"device 000222: 5 frames dropped"};
  ClockAlignmentReport clock;
  clock.method = "constant_offset";
  clock.clock_offset_us = {0, -160};
  clock.lines = {"000111: reference", "000222: constant offset -160 us"};
  // A third serial beyond the per-device vectors: zeros.
  const nlohmann::json j =
      nlohmann::json::parse(SyncReportToJson(report, {"000111", "000222", "000333"}, clock));
  EXPECT_EQ(j["format"], "kinmocap-sync-report");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["sets_made"], 1800);
  EXPECT_EQ(j["sets_with_all_devices"], 1790);
  EXPECT_EQ(j["max_residual_us"], 16);
  ASSERT_EQ(j["devices"].size(), 3u);
  const nlohmann::json& sub = j["devices"][1];
  EXPECT_EQ(sub["serial"], "000222");
  EXPECT_EQ(sub["frames"], 1795);
  EXPECT_EQ(sub["frames_matched"], 1790);
  EXPECT_EQ(sub["frames_dropped"], 5);
  EXPECT_EQ(sub["frames_unmatched"], 5);
  EXPECT_EQ(sub["frames_out_of_order"], 1);
  EXPECT_EQ(sub["clock_offset_us"], -160);
  const nlohmann::json& third = j["devices"][2];
  EXPECT_EQ(third["serial"], "000333");
  for (const char* key : {"frames",
                          "frames_matched",
                          "frames_dropped",
                          "frames_unmatched",
                          "frames_out_of_order",
                          "clock_offset_us"}) {
    EXPECT_EQ(third[key], 0) << key;
  }
  EXPECT_EQ(j["clock_alignment"]["method"], "constant_offset");
  EXPECT_EQ(j["clock_alignment"]["lines"], nlohmann::json(clock.lines));
  EXPECT_EQ(j["warnings"], nlohmann::json(report.warnings));
}

}  // namespace
}  // namespace kinmocap
