#include "kinmocap/io/calibration_file.h"

#include "kinmocap/io/file_util.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <string>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using Json = nlohmann::json;

Rigid3d MakeRigid(double angle_deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& translation_mm) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle_deg * M_PI / 180.0, axis.normalized())),
                 translation_mm);
}

FactoryCalibration RealFactoryCalibration() {
  const StatusOr<std::string> text =
      ReadFileToString(fs::path(KINMOCAP_TEST_DATA_DIR) / "pyk4a-recording" / "calibration.json");
  EXPECT_TRUE(text.ok()) << text.status().ToString();
  StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(text.ok() ? *text : "");
  EXPECT_TRUE(calibration.ok()) << calibration.status().ToString();
  return calibration.ok() ? *calibration : FactoryCalibration{};
}

RigCalibration MakeRig() {
  RigCalibration rig;
  DeviceExtrinsics& master = rig.devices.emplace_back();
  master.serial = "001514394512";
  master.role = DeviceRole::kMaster;
  master.method = "identity";
  DeviceExtrinsics& sub1 = rig.devices.emplace_back();
  sub1.serial = "000222";
  sub1.role = DeviceRole::kSubordinate;
  sub1.method = "joints";
  sub1.master_depth_from_device_depth = MakeRigid(117.3, {0.1, 1.0, -0.05}, {2412.5, -35.25, 1830.125});
  sub1.residual_rms_mm = 3.217;
  sub1.residual_median_mm = 2.5;
  sub1.frames_used = 1790;
  sub1.joint_pairs_used = 41234;
  sub1.joint_pairs_rejected = 812;
  DeviceExtrinsics& sub2 = rig.devices.emplace_back();
  sub2.serial = "000333";
  sub2.role = DeviceRole::kSubordinate;
  sub2.method = "joints";
  sub2.master_depth_from_device_depth = MakeRigid(-178.9, {0.0, 1.0, 0.02}, {-150.0, 10.0, 4100.75});
  sub2.residual_rms_mm = 4.0;
  sub2.residual_median_mm = 3.75;
  sub2.frames_used = 1500;
  sub2.joint_pairs_used = 39000;
  sub2.joint_pairs_rejected = 2000;
  sub2.method = "charuco";
  sub2.reprojection_rms_px = 0.41;
  sub2.views_used = 37;
  sub2.views_rejected = 3;
  sub2.rotation_sigma_deg = 0.05;
  sub2.translation_sigma_mm = 1.25;
  sub2.depth_offset_mm = -17.25;
  sub2.depth_offset_sigma_mm = 1.5;
  rig.master_color_from_master_depth = MakeRigid(5.8, {1.0, 0.0, 0.0}, {-32.1, -2.2, 3.9});
  return rig;
}

void ExpectSameTransform(const Rigid3d& a, const Rigid3d& b) {
  EXPECT_EQ(a.rotation.w(), b.rotation.w());
  EXPECT_EQ(a.rotation.x(), b.rotation.x());
  EXPECT_EQ(a.rotation.y(), b.rotation.y());
  EXPECT_EQ(a.rotation.z(), b.rotation.z());
  EXPECT_EQ(a.translation_mm, b.translation_mm);
}

// The rig's JSON, edited by `edit`, parsed back.
StatusOr<RigCalibration> ParseEdited(const std::function<void(Json&)>& edit) {
  Json json = Json::parse(RigCalibrationToJson(MakeRig()));
  edit(json);
  return ParseRigCalibrationJson(json.dump(2), "calib.json");
}

Json Rows(const Eigen::Matrix4d& m) {
  Json rows = Json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

TEST(CalibrationFileTest, Nominal) {
  RigCalibration rig = MakeRig();
  rig.master_factory = RealFactoryCalibration();
  const std::string text = RigCalibrationToJson(rig);
  StatusOr<RigCalibration> back = ParseRigCalibrationJson(text, "calib.json");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->devices.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const DeviceExtrinsics& a = rig.devices[i];
    const DeviceExtrinsics& b = back->devices[i];
    EXPECT_EQ(a.serial, b.serial);
    EXPECT_EQ(a.role, b.role);
    EXPECT_EQ(a.method, b.method);
    ExpectSameTransform(a.master_depth_from_device_depth, b.master_depth_from_device_depth);
    EXPECT_EQ(a.residual_rms_mm, b.residual_rms_mm);
    EXPECT_EQ(a.residual_median_mm, b.residual_median_mm);
    EXPECT_EQ(a.frames_used, b.frames_used);
    EXPECT_EQ(a.joint_pairs_used, b.joint_pairs_used);
    EXPECT_EQ(a.joint_pairs_rejected, b.joint_pairs_rejected);
    EXPECT_EQ(a.reprojection_rms_px, b.reprojection_rms_px);
    EXPECT_EQ(a.views_used, b.views_used);
    EXPECT_EQ(a.views_rejected, b.views_rejected);
    EXPECT_EQ(a.rotation_sigma_deg, b.rotation_sigma_deg);
    EXPECT_EQ(a.translation_sigma_mm, b.translation_sigma_mm);
    EXPECT_EQ(a.depth_offset_mm, b.depth_offset_mm);
    EXPECT_EQ(a.depth_offset_sigma_mm, b.depth_offset_sigma_mm);
  }
  EXPECT_EQ(back->devices[2].views_used, 37);
  ExpectSameTransform(rig.master_color_from_master_depth, back->master_color_from_master_depth);
  ASSERT_TRUE(back->master_factory.has_value());
  EXPECT_EQ(back->master_factory->serial, rig.master_factory->serial);
  EXPECT_LT(
      TranslationDistanceMm(back->master_factory->color_from_depth, rig.master_factory->color_from_depth),
      1e-9);
  EXPECT_NEAR(back->master_factory->ColorIntrinsics(ColorResolution::k720p).fx, 611.80, 0.01);
  // Writing what was read gives the same text (the factory blob aside: its own parser
  // re-orthonormalizes rotations, which may change last digits).
  RigCalibration without_factory = *back;
  without_factory.master_factory.reset();
  rig.master_factory.reset();
  EXPECT_EQ(RigCalibrationToJson(without_factory), RigCalibrationToJson(rig));
}

TEST(CalibrationFileTest, HumanReadableLayout) {
  const std::string text = RigCalibrationToJson(MakeRig());
  // Matrix rows on one line each; the master's transform is the identity.
  EXPECT_THAT(text, HasSubstr("\"master_depth_from_device_depth_mm\": [\n"));
  EXPECT_THAT(text, HasSubstr("[1.0, 0.0, 0.0, 0.0],"));
  EXPECT_THAT(text, HasSubstr("[0.0, 0.0, 0.0, 1.0]"));
  EXPECT_THAT(text, HasSubstr("\"residual_rms_mm\": 3.217"));
  EXPECT_THAT(text, HasSubstr("\"role\": \"SUBORDINATE\""));
  EXPECT_THAT(text, HasSubstr("\"master_factory_calibration\": null"));
  EXPECT_EQ(text.back(), '\n');
  const Json json = Json::parse(text);
  EXPECT_EQ(json["format_version"], 1);
  EXPECT_EQ(json["units"], "mm");
}

TEST(CalibrationFileTest, MatrixIsTargetFromSourceRowMajor) {
  // The 4x4 written for sub1 maps a point in sub1's depth frame into the master depth frame.
  const RigCalibration rig = MakeRig();
  const Json json = Json::parse(RigCalibrationToJson(rig));
  const Json& rows = json["devices"][1]["master_depth_from_device_depth_mm"];
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = rows[r][c].get<double>();
  const Eigen::Vector3d point_in_device(100.0, -250.0, 2000.0);
  const Eigen::Vector3d expected = rig.devices[1].master_depth_from_device_depth * point_in_device;
  const Eigen::Vector3d got = (m * point_in_device.homogeneous()).head<3>();
  EXPECT_LT((got - expected).norm(), 1e-9);
  EXPECT_EQ(m(0, 3), 2412.5);  // translation in the last column, mm
  const Json& q = json["devices"][1]["master_depth_from_device_depth_rotation_wxyz"];
  EXPECT_EQ(q[0].get<double>(), rig.devices[1].master_depth_from_device_depth.rotation.w());
  const Json& rodrigues = json["devices"][1]["master_depth_from_device_depth_rodrigues_rad"];
  EXPECT_NEAR(Eigen::Vector3d(rodrigues[0], rodrigues[1], rodrigues[2]).norm(), 117.3 * M_PI / 180.0, 1e-12);
}

TEST(CalibrationFileTest, HandWrittenMatrixOnly) {
  // 90 degrees about +Z, then 100, 200, 300 mm: x_in_master = R x_in_device + t.
  const std::string text = R"({
    "format_version": 1,
    "master_color_from_master_depth_mm": [1, 0, 0, -32, 0, 1, 0, -2, 0, 0, 1, 4, 0, 0, 0, 1],
    "devices": [
      {"serial": "A", "role": "master", "master_depth_from_device_depth_mm": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"serial": "B", "role": "SUBORDINATE",
       "master_depth_from_device_depth_mm": [[0,-1,0,100],[1,0,0,200],[0,0,1,300],[0,0,0,1]]}
    ]
  })";
  StatusOr<RigCalibration> rig = ParseRigCalibrationJson(text, "hand.json");
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  const Eigen::Vector3d mapped = rig->devices[1].master_depth_from_device_depth * Eigen::Vector3d(10, 0, 0);
  EXPECT_LT((mapped - Eigen::Vector3d(100, 210, 300)).norm(), 1e-12);
  EXPECT_EQ(rig->devices[1].method, "");
  EXPECT_EQ(rig->devices[1].frames_used, 0);
  EXPECT_EQ(rig->master_color_from_master_depth.translation_mm, Eigen::Vector3d(-32, -2, 4));
  EXPECT_FALSE(rig->master_factory.has_value());
  EXPECT_EQ(rig->FindSerial("B"), 1);
}

struct ErrorCase {
  std::string name;
  std::function<void(Json&)> edit;
  std::string expected;  // substring of the message
};

TEST(CalibrationFileTest, ErrorsNameTheKey) {
  Eigen::Matrix4d scaled = MakeRig().devices[1].master_depth_from_device_depth.ToMatrix4();
  scaled.block<3, 3>(0, 0) *= 1.01;
  Eigen::Matrix4d reflected = MakeRig().devices[1].master_depth_from_device_depth.ToMatrix4();
  reflected.col(2).head<3>() *= -1.0;
  Eigen::Matrix4d bad_last_row = MakeRig().devices[1].master_depth_from_device_depth.ToMatrix4();
  bad_last_row(3, 2) = 1.0;
  Eigen::Matrix4d slightly_off = MakeRig().devices[1].master_depth_from_device_depth.ToMatrix4();
  slightly_off(0, 1) += 5e-4;  // within the 1e-3 orthonormality tolerance: accepted

  const std::string sub1 = "calib.json: devices[1].";
  const std::vector<ErrorCase> cases = {
      {"3x4 matrix",
       [](Json& j) { j["devices"][1]["master_depth_from_device_depth_mm"].erase(3); },
       sub1 + "master_depth_from_device_depth_mm: expected 4x4 numbers"},
      {"string element",
       [](Json& j) { j["devices"][1]["master_depth_from_device_depth_mm"][1][2] = "0.5"; },
       sub1 + "master_depth_from_device_depth_mm: expected 4x4 numbers"},
      {"null element",
       [](Json& j) { j["devices"][1]["master_depth_from_device_depth_mm"][0][0] = nullptr; },
       sub1 + "master_depth_from_device_depth_mm: expected 4x4 numbers"},
      {"scaled rotation",
       [&](Json& j) { j["devices"][1]["master_depth_from_device_depth_mm"] = Rows(scaled); },
       sub1 + "master_depth_from_device_depth_mm: rotation block is not orthonormal"},
      {"reflection",
       [&](Json& j) {
         j["devices"][1]["master_depth_from_device_depth_mm"] = Rows(reflected);
         j["devices"][1].erase("master_depth_from_device_depth_rotation_wxyz");
       },
       sub1 + "master_depth_from_device_depth_mm: rotation block is a reflection"},
      {"last row",
       [&](Json& j) { j["devices"][1]["master_depth_from_device_depth_mm"] = Rows(bad_last_row); },
       sub1 + "master_depth_from_device_depth_mm: last row must be 0 0 0 1"},
      {"quaternion disagrees",
       [](Json& j) {
         j["devices"][1]["master_depth_from_device_depth_rotation_wxyz"] = {1.0, 0.0, 0.0, 0.0};
       },
       sub1 +
           "master_depth_from_device_depth_rotation_wxyz: disagrees with master_depth_from_device_depth_mm"},
      {"quaternion not unit",
       [](Json& j) {
         j["devices"][1]["master_depth_from_device_depth_rotation_wxyz"] = {2.0, 0.0, 0.0, 0.0};
       },
       sub1 + "master_depth_from_device_depth_rotation_wxyz: not a unit quaternion"},
      {"quaternion length",
       [](Json& j) {
         j["devices"][1]["master_depth_from_device_depth_rotation_wxyz"] = {1.0, 0.0, 0.0};
       },
       sub1 + "master_depth_from_device_depth_rotation_wxyz: expected 4 numbers w, x, y, z"},
      {"rodrigues disagrees",
       [](Json& j) {
         j["devices"][1]["master_depth_from_device_depth_rodrigues_rad"] = {0.0, 0.1, 0.0};
       },
       sub1 + "master_depth_from_device_depth_rodrigues_rad: disagrees"},
      {"missing matrix",
       [](Json& j) { j["devices"][1].erase("master_depth_from_device_depth_mm"); },
       sub1 + "master_depth_from_device_depth_mm: missing"},
      {"unknown device key",
       [](Json& j) { j["devices"][1]["resdual_rms_mm"] = 1.0; },
       sub1 + "resdual_rms_mm: unknown key"},
      {"unknown top key", [](Json& j) { j["extrinsics"] = 1; }, "calib.json: extrinsics: unknown key"},
      {"negative residual",
       [](Json& j) { j["devices"][1]["residual_rms_mm"] = -1.0; },
       sub1 + "residual_rms_mm: expected a non-negative number"},
      {"fractional count",
       [](Json& j) { j["devices"][1]["frames_used"] = 1.5; },
       sub1 + "frames_used: expected a non-negative integer"},
      {"negative count",
       [](Json& j) { j["devices"][1]["joint_pairs_rejected"] = -3; },
       sub1 + "joint_pairs_rejected: expected a non-negative integer"},
      {"negative sigma",
       [](Json& j) { j["devices"][1]["translation_sigma_mm"] = -0.1; },
       sub1 + "translation_sigma_mm: expected a non-negative number"},
      {"implausible depth offset",
       [](Json& j) { j["devices"][1]["depth_offset_mm"] = 250.0; },
       sub1 + "depth_offset_mm: expected a number in [-200, 200] (mm along the viewing ray)"},
      {"depth offset not a number",
       [](Json& j) { j["devices"][1]["depth_offset_mm"] = "x"; },
       sub1 + "depth_offset_mm: expected a number in [-200, 200] (mm along the viewing ray)"},
      {"string views",
       [](Json& j) { j["devices"][1]["views_used"] = "3"; },
       sub1 + "views_used: expected a non-negative integer"},
      {"bad role", [](Json& j) { j["devices"][1]["role"] = "boss"; }, sub1 + "role: expected"},
      {"empty serial",
       [](Json& j) { j["devices"][1]["serial"] = ""; },
       sub1 + "serial: expected a non-empty string"},
      {"duplicate serial",
       [](Json& j) { j["devices"][2]["serial"] = "000222"; },
       "calib.json: devices[2].serial: duplicate serial '000222'"},
      {"subordinate master",
       [](Json& j) { j["devices"][0]["role"] = "SUBORDINATE"; },
       "calib.json: devices[0].role: devices[0] is the master"},
      {"second master",
       [](Json& j) { j["devices"][2]["role"] = "MASTER"; },
       "calib.json: devices[2].role: only devices[0] may be the MASTER"},
      {"master not identity",
       [](Json& j) {
         j["devices"][0] = j["devices"][1];
         j["devices"][0]["role"] = "MASTER";
         j["devices"][0]["serial"] = "X";
       },
       "calib.json: devices[0].master_depth_from_device_depth_mm: devices[0] is the master: its transform "
       "must be "
       "identity"},
      {"no devices",
       [](Json& j) { j["devices"] = Json::array(); },
       "calib.json: devices: expected a non-empty array"},
      {"missing devices", [](Json& j) { j.erase("devices"); }, "calib.json: devices: missing"},
      {"missing colour transform",
       [](Json& j) { j.erase("master_color_from_master_depth_mm"); },
       "calib.json: master_color_from_master_depth_mm: missing"},
      {"bad colour transform",
       [](Json& j) {
         j["master_color_from_master_depth_mm"] = {1, 2, 3};
       },
       "calib.json: master_color_from_master_depth_mm: expected 4x4 numbers"},
      {"units", [](Json& j) { j["units"] = "m"; }, "calib.json: units: expected \"mm\""},
      {"format name", [](Json& j) { j["format"] = "something else"; }, "calib.json: format: expected"},
      {"missing version", [](Json& j) { j.erase("format_version"); }, "calib.json: format_version: missing"},
      {"bad factory",
       [](Json& j) { j["master_factory_calibration"] = Json::object(); },
       "calib.json: master_factory_calibration: "},
      {"factory not object",
       [](Json& j) { j["master_factory_calibration"] = 3; },
       "calib.json: master_factory_calibration: expected an object or null"},
      {"device not object",
       [](Json& j) { j["devices"][1] = 5; },
       "calib.json: devices[1]: expected an object"},
      {"top not object", [](Json& j) { j = Json::array(); }, "calib.json: expected a JSON object"},
  };
  for (const ErrorCase& c : cases) {
    const StatusOr<RigCalibration> result = ParseEdited(c.edit);
    ASSERT_FALSE(result.ok()) << c.name;
    EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument) << c.name;
    EXPECT_THAT(result.status().message(), HasSubstr(c.expected)) << c.name;
  }

  // Near-orthonormal hand edits within tolerance pass (the rotation is re-orthonormalized).
  const StatusOr<RigCalibration> near = ParseEdited([&](Json& j) {
    j["devices"][1]["master_depth_from_device_depth_mm"] = Rows(slightly_off);
    j["devices"][1].erase("master_depth_from_device_depth_rotation_wxyz");
    j["devices"][1].erase("master_depth_from_device_depth_rodrigues_rad");
  });
  ASSERT_TRUE(near.ok()) << near.status().ToString();
  EXPECT_LT(RotationDistanceDeg(near->devices[1].master_depth_from_device_depth,
                                MakeRig().devices[1].master_depth_from_device_depth),
            0.05);
}

// The reproductions of issue 11: a translation of 1e308 or 1e30 mm used to pass (and fuse wrote every
// joint as null with confidence MEDIUM); a calibration in metres passed silently.
TEST(CalibrationFileTest, PhysicalLimits) {
  const std::string sub1 = "calib.json: devices[1].";
  const std::vector<ErrorCase> cases = {
      {"translation 1e308",
       [](Json& j) { j["devices"][1]["master_depth_from_device_depth_mm"][0][3] = 1e308; },
       sub1 + "master_depth_from_device_depth_mm: translation (1e+308, -35.25, 1830.12) mm is beyond the "
              "physical "
              "limit of 100 m (1e5 mm) per axis"},
      {"translation 1e30",
       [](Json& j) { j["devices"][2]["master_depth_from_device_depth_mm"][2][3] = 1e30; },
       "calib.json: devices[2].master_depth_from_device_depth_mm: translation (-150, 10, 1e+30) mm is "
       "beyond"},
      {"translation just beyond 100 m",
       [](Json& j) { j["devices"][1]["master_depth_from_device_depth_mm"][1][3] = -100000.5; },
       sub1 + "master_depth_from_device_depth_mm: translation (2412.5, -100000, 1830.12) mm is beyond"},
      {"colour extrinsic 1e30",
       [](Json& j) { j["master_color_from_master_depth_mm"][0][3] = 1e30; },
       "calib.json: master_color_from_master_depth_mm: translation (1e+30, -2.2, 3.9) mm is beyond"},
      {"zero quaternion",
       [](Json& j) {
         j["devices"][1]["master_depth_from_device_depth_rotation_wxyz"] = {0.0, 0.0, 0.0, 0.0};
       },
       sub1 + "master_depth_from_device_depth_rotation_wxyz: not a unit quaternion (norm 0, tolerance 1e-3)"},
      {"quaternion norm 1.002",
       [](Json& j) {
         Json& q = j["devices"][1]["master_depth_from_device_depth_rotation_wxyz"];
         for (Json& v : q) v = v.get<double>() * 1.002;
       },
       sub1 + "master_depth_from_device_depth_rotation_wxyz: not a unit quaternion (norm 1.002"},
      {"calibration in metres",
       [](Json& j) {
         for (Json& device : j["devices"]) {
           for (int r = 0; r < 3; ++r) {
             Json& t = device["master_depth_from_device_depth_mm"][r][3];
             t = t.get<double>() / 1000.0;
           }
         }
       },
       sub1 + "master_depth_from_device_depth_mm: translation 3.028326 mm off the master is below 10 mm: "
              "units look "
              "like metres: kinmocap calibrations are in mm"},
      {"subordinate at the master",
       [](Json& j) {
         j["devices"][2]["master_depth_from_device_depth_mm"] = Rows(Eigen::Matrix4d::Identity());
         j["devices"][2].erase("master_depth_from_device_depth_rotation_wxyz");
         j["devices"][2].erase("master_depth_from_device_depth_rodrigues_rad");
       },
       "calib.json: devices[2].master_depth_from_device_depth_mm: translation 0.000000 mm off the master is "
       "below 10 "
       "mm: units look like metres"},
  };
  for (const ErrorCase& c : cases) {
    const StatusOr<RigCalibration> result = ParseEdited(c.edit);
    ASSERT_FALSE(result.ok()) << c.name;
    EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument) << c.name;
    EXPECT_THAT(result.status().message(), HasSubstr(c.expected)) << c.name;
  }

  // At the limits: 100 m exactly, 10 mm off the master, a quaternion 5e-4 off unit norm (normalised).
  const StatusOr<RigCalibration> edge = ParseEdited([](Json& j) {
    j["devices"][1]["master_depth_from_device_depth_mm"][0][3] = 1e5;
    Json& q = j["devices"][1]["master_depth_from_device_depth_rotation_wxyz"];
    for (Json& v : q) v = v.get<double>() * 1.0005;
    j["devices"][2]["master_depth_from_device_depth_mm"] = Rows(Eigen::Matrix4d::Identity());
    j["devices"][2]["master_depth_from_device_depth_mm"][2][3] = 10.0;
    j["devices"][2].erase("master_depth_from_device_depth_rotation_wxyz");
    j["devices"][2].erase("master_depth_from_device_depth_rodrigues_rad");
  });
  ASSERT_TRUE(edge.ok()) << edge.status().ToString();
  EXPECT_EQ(edge->devices[1].master_depth_from_device_depth.translation_mm.x(), 1e5);
  EXPECT_NEAR(edge->devices[1].master_depth_from_device_depth.rotation.norm(), 1.0, 1e-12);
  EXPECT_EQ(edge->devices[2].master_depth_from_device_depth.translation_mm, Eigen::Vector3d(0, 0, 10));

  // The writer refuses what the reader rejects.
  RigCalibration rig = MakeRig();
  rig.devices[1].master_depth_from_device_depth.translation_mm /= 1000.0;
  const fs::path path =
      fs::temp_directory_path() / ("kinmocap_calib_metres_" + std::to_string(::getpid()) + ".json");
  const Status written = WriteRigCalibration(path, rig);
  EXPECT_THAT(written.message(), HasSubstr("units look like metres"));
  EXPECT_FALSE(fs::exists(path));
}

TEST(CalibrationFileTest, OtherVersionAndInvalidJson) {
  const StatusOr<RigCalibration> version = ParseEdited([](Json& j) { j["format_version"] = 2; });
  EXPECT_EQ(version.status().code(), StatusCode::kUnimplemented);
  EXPECT_THAT(version.status().message(),
              HasSubstr("calib.json: format_version: version 2 is not supported"));

  const StatusOr<RigCalibration> broken = ParseRigCalibrationJson("{\n  \"devices\": [\n  }", "calib.json");
  EXPECT_EQ(broken.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(broken.status().message(), HasSubstr("calib.json: invalid JSON"));
  EXPECT_THAT(broken.status().message(), HasSubstr("line 3"));

  EXPECT_EQ(ParseRigCalibrationJson("", "empty.json").status().code(), StatusCode::kInvalidArgument);
}

TEST(CalibrationFileTest, FileRoundTripAndRefusals) {
  const fs::path dir =
      fs::temp_directory_path() / ("kinmocap_calibration_file_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  ASSERT_TRUE(EnsureDirectory(dir).ok());
  const RigCalibration rig = MakeRig();
  ASSERT_TRUE(WriteRigCalibration(dir / "calib.json", rig).ok());
  StatusOr<RigCalibration> back = ReadRigCalibration(dir / "calib.json");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSameTransform(back->devices[2].master_depth_from_device_depth,
                      rig.devices[2].master_depth_from_device_depth);

  // A rig that would not read back is not written.
  RigCalibration duplicate = rig;
  duplicate.devices[2].serial = duplicate.devices[1].serial;
  const Status status = WriteRigCalibration(dir / "dup.json", duplicate);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("duplicate serial"));
  EXPECT_FALSE(fs::exists(dir / "dup.json"));

  RigCalibration not_finite = rig;
  not_finite.devices[1].residual_rms_mm = std::nan("");
  EXPECT_FALSE(WriteRigCalibration(dir / "nan.json", not_finite).ok());
  EXPECT_FALSE(fs::exists(dir / "nan.json"));

  std::ofstream(dir / "plain") << "x";
  EXPECT_EQ(WriteRigCalibration(dir / "plain" / "calib.json", rig).code(), StatusCode::kUnavailable);

  const StatusOr<RigCalibration> missing = ReadRigCalibration(dir / "none.json");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);

  std::ofstream(dir / "bad.json") << "{\"format_version\": 1, \"devices\": 3}";
  const StatusOr<RigCalibration> bad = ReadRigCalibration(dir / "bad.json");
  EXPECT_THAT(bad.status().message(), HasSubstr((dir / "bad.json").string() + ": "));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace kinmocap

namespace kinmocap {
namespace {

RigCalibration MakeRigWithWorld(WorldUpAxis axis) {
  RigCalibration rig = MakeRig();
  WorldFrame world;
  world.world_from_master_color = MakeRigid(101.5, {1.0, 0.02, -0.1}, {15.5, 1180.25, 2490.0});
  world.up_axis = axis;
  world.up_source = "floor";
  world.origin = "rig_centre";
  world.floor_rms_mm = 6.125;
  world.floor_contacts = 1234;
  rig.world = world;
  return rig;
}

StatusOr<RigCalibration> ParseEditedWorld(const std::function<void(Json&)>& edit) {
  Json json = Json::parse(RigCalibrationToJson(MakeRigWithWorld(WorldUpAxis::kZ)));
  edit(json);
  return ParseRigCalibrationJson(json.dump(2), "calib.json");
}

// The world frame round-trips exactly (matrix, quaternion and Rodrigues written, the quaternion read), with
// its up axis and provenance; a file without it reads as before (no world frame).
TEST(CalibrationFileTest, WorldFrameRoundTrip) {
  for (const WorldUpAxis axis : {WorldUpAxis::kZ, WorldUpAxis::kY}) {
    const RigCalibration rig = MakeRigWithWorld(axis);
    const std::string text = RigCalibrationToJson(rig);
    EXPECT_THAT(text, HasSubstr("\"world_from_master_color_mm\""));
    EXPECT_THAT(text, HasSubstr("\"world_from_master_color_rotation_wxyz\""));
    EXPECT_THAT(text, HasSubstr("\"world_from_master_color_rodrigues_rad\""));
    EXPECT_THAT(text, HasSubstr(axis == WorldUpAxis::kY ? "\"up_axis\": \"y\"" : "\"up_axis\": \"z\""));
    StatusOr<RigCalibration> back = ParseRigCalibrationJson(text, "calib.json");
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    ASSERT_TRUE(back->world.has_value());
    ExpectSameTransform(back->world->world_from_master_color, rig.world->world_from_master_color);
    EXPECT_EQ(back->world->up_axis, axis);
    EXPECT_EQ(back->world->up_source, "floor");
    EXPECT_EQ(back->world->origin, "rig_centre");
    EXPECT_EQ(back->world->floor_rms_mm, 6.125);
    EXPECT_EQ(back->world->floor_contacts, 1234);
    EXPECT_EQ(RigCalibrationToJson(*back), text);
  }
  const std::string without = RigCalibrationToJson(MakeRig());
  EXPECT_THAT(without, ::testing::Not(HasSubstr("world")));
  StatusOr<RigCalibration> back = ParseRigCalibrationJson(without, "calib.json");
  ASSERT_TRUE(back.ok());
  EXPECT_FALSE(back->world.has_value());
  // Only the matrix is required.
  StatusOr<RigCalibration> matrix_only = ParseEditedWorld([](Json& j) {
    j.erase("world_from_master_color_rotation_wxyz");
    j.erase("world_from_master_color_rodrigues_rad");
    j["world_frame"].erase("up_source");
    j["world_frame"].erase("origin");
  });
  ASSERT_TRUE(matrix_only.ok()) << matrix_only.status().ToString();
  EXPECT_LT(RotationDistanceDeg(matrix_only->world->world_from_master_color,
                                MakeRigWithWorld(WorldUpAxis::kZ).world->world_from_master_color),
            1e-6);
  EXPECT_EQ(matrix_only->world->up_source, "");
}

TEST(CalibrationFileTest, WorldFrameErrorsNameTheKey) {
  Eigen::Matrix4d reflected = MakeRigWithWorld(WorldUpAxis::kZ).world->world_from_master_color.ToMatrix4();
  reflected.col(1).head<3>() *= -1.0;
  const std::vector<std::pair<std::function<void(Json&)>, std::string>> cases = {
      {[&](Json& j) {
         j["world_from_master_color_mm"] = Rows(reflected);
         j.erase("world_from_master_color_rotation_wxyz");
       },
       "calib.json: world_from_master_color_mm: rotation block is a reflection"},
      {[](Json& j) {
         j["world_from_master_color_rotation_wxyz"] = {1.0, 0.0, 0.0, 0.0};
       },
       "calib.json: world_from_master_color_rotation_wxyz: disagrees with world_from_master_color_mm"},
      {[](Json& j) { j.erase("world_frame"); },
       "calib.json: world_frame: missing (world_from_master_color_mm needs its up axis)"},
      {[](Json& j) { j.erase("world_from_master_color_mm"); },
       "calib.json: world_from_master_color_mm: missing"},
      {[](Json& j) { j["world_frame"]["up_axis"] = "x"; },
       "calib.json: world_frame.up_axis: expected \"z\" or \"y\""},
      {[](Json& j) { j["world_frame"].erase("up_axis"); }, "calib.json: world_frame.up_axis: missing"},
      {[](Json& j) { j["world_frame"]["up_source"] = "magnet"; },
       "calib.json: world_frame.up_source: expected one of"},
      {[](Json& j) { j["world_frame"]["origni"] = "pelvis"; }, "calib.json: world_frame.origni: unknown key"},
      {[](Json& j) { j["world_frame"]["floor_rms_mm"] = -1.0; },
       "calib.json: world_frame.floor_rms_mm: expected a non-negative number"},
  };
  for (const auto& [edit, expected] : cases) {
    StatusOr<RigCalibration> rig = ParseEditedWorld(edit);
    ASSERT_FALSE(rig.ok()) << expected;
    EXPECT_THAT(rig.status().message(), HasSubstr(expected));
  }
}

}  // namespace
}  // namespace kinmocap
