#include "kinmocap/camera/calibration.h"

#include "real_calibration.h"

#include <cmath>
#include <fstream>
#include <functional>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>

namespace kinmocap {
namespace {

using ::testing::HasSubstr;
using Json = nlohmann::json;

using test_data::kPyk4aCalibration;
constexpr char kFactoryCopy[] =
    KINMOCAP_TEST_DATA_DIR "/azure-kinect-calibrations/factory_calibration_001514394512.json";

std::string ReadText(const std::string& path) { return test_data::ReadTestFile(path); }

const std::string& RealText() {
  static const std::string text = ReadText(kPyk4aCalibration);
  return text;
}

FactoryCalibration ParseOrDie(std::string_view text) {
  StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(text);
  if (!calibration.ok()) throw std::runtime_error(calibration.status().ToString());
  return *calibration;
}

const FactoryCalibration& Real() {
  static const FactoryCalibration calibration = ParseOrDie(RealText());
  return calibration;
}

// The real text with one edit applied to its JSON tree.
std::string EditedRealText(const std::function<void(Json&)>& edit) {
  Json json = Json::parse(RealText());
  edit(json);
  return json.dump(2);
}

Json& Camera(Json& root, int index) { return root["CalibrationInformation"]["Cameras"][index]; }

void ExpectSameRawCamera(const RawCameraCalibration& a, const RawCameraCalibration& b, double tolerance) {
  EXPECT_EQ(a.sensor_width, b.sensor_width);
  EXPECT_EQ(a.sensor_height, b.sensor_height);
  EXPECT_NEAR(a.cx, b.cx, tolerance);
  EXPECT_NEAR(a.cy, b.cy, tolerance);
  EXPECT_NEAR(a.fx, b.fx, tolerance);
  EXPECT_NEAR(a.fy, b.fy, tolerance);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(a.k[i], b.k[i], tolerance) << "k" << i + 1;
  EXPECT_NEAR(a.codx, b.codx, tolerance);
  EXPECT_NEAR(a.cody, b.cody, tolerance);
  EXPECT_NEAR(a.p1, b.p1, tolerance);
  EXPECT_NEAR(a.p2, b.p2, tolerance);
  EXPECT_NEAR(a.metric_radius, b.metric_radius, tolerance);
  EXPECT_EQ(a.model, b.model);
  EXPECT_LE(TranslationDistanceMm(a.camera_from_depth, b.camera_from_depth), tolerance);
  EXPECT_LE((a.camera_from_depth.RotationMatrix() - b.camera_from_depth.RotationMatrix()).norm(), tolerance);
}

void ExpectSameCalibration(const FactoryCalibration& a, const FactoryCalibration& b, double tolerance) {
  EXPECT_EQ(a.serial, b.serial);
  ExpectSameRawCamera(a.depth, b.depth, tolerance);
  ExpectSameRawCamera(a.color, b.color, tolerance);
  EXPECT_LE(TranslationDistanceMm(a.color_from_depth, b.color_from_depth), tolerance);
  EXPECT_LE((a.color_from_depth.RotationMatrix() - b.color_from_depth.RotationMatrix()).norm(), tolerance);
}

void ExpectSameIntrinsics(const CameraIntrinsics& a, const CameraIntrinsics& b, double tolerance) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_NEAR(a.fx, b.fx, tolerance);
  EXPECT_NEAR(a.fy, b.fy, tolerance);
  EXPECT_NEAR(a.cx, b.cx, tolerance);
  EXPECT_NEAR(a.cy, b.cy, tolerance);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(a.k[i], b.k[i], tolerance);
  EXPECT_NEAR(a.p1, b.p1, tolerance);
  EXPECT_NEAR(a.p2, b.p2, tolerance);
  EXPECT_NEAR(a.metric_radius, b.metric_radius, tolerance);
}

// --- Real calibration ------------------------------------------------------------------------------

TEST(ParseFactoryCalibrationJson, Nominal) {
  const FactoryCalibration& c = Real();
  EXPECT_EQ(c.serial, "001514394512");
  EXPECT_EQ(c.depth.sensor_width, 1024);
  EXPECT_EQ(c.depth.sensor_height, 1024);
  EXPECT_EQ(c.color.sensor_width, 4096);
  EXPECT_EQ(c.color.sensor_height, 3072);
  EXPECT_EQ(c.depth.model, DistortionModel::kBrownConrady);
  EXPECT_EQ(c.color.model, DistortionModel::kBrownConrady);
  // Normalized values straight from the file.
  EXPECT_DOUBLE_EQ(c.depth.cx, 0.51296979188919067);
  EXPECT_DOUBLE_EQ(c.depth.fy, 0.49290284514427185);
  EXPECT_DOUBLE_EQ(c.color.k[0], 0.33012130856513977);
  EXPECT_DOUBLE_EQ(c.color.k[5], 1.3751275539398193);
  // The file stores p2 at index 12 and p1 at index 13.
  EXPECT_DOUBLE_EQ(c.color.p2, -0.00012944525224156678);
  EXPECT_DOUBLE_EQ(c.color.p1, -0.00016178244550246745);
  EXPECT_DOUBLE_EQ(c.depth.p2, -7.2104157879948616E-5);
  EXPECT_DOUBLE_EQ(c.depth.p1, 2.0557534298859537E-5);
  // Depth stores its radius; colour stores 0, which becomes the SDK default 1.7.
  EXPECT_NEAR(c.depth.metric_radius, 1.7399997711181641, 1e-15);
  EXPECT_DOUBLE_EQ(c.color.metric_radius, 1.7);
  // D0 is the world frame.
  EXPECT_LT(c.depth.camera_from_depth.translation_mm.norm(), 1e-12);
  EXPECT_LT(RotationDistanceDeg(c.depth.camera_from_depth, Rigid3d::Identity()), 1e-9);
}

TEST(FactoryCalibration, PinnedDepthIntrinsics) {
  const CameraIntrinsics nfov = Real().DepthIntrinsics(DepthMode::kNfovUnbinned);
  EXPECT_EQ(nfov.width, 640);
  EXPECT_EQ(nfov.height, 576);
  EXPECT_NEAR(nfov.cx, 332.78, 0.01);
  EXPECT_NEAR(nfov.cy, 348.83, 0.01);
  EXPECT_NEAR(nfov.fx, 504.61, 0.01);
  EXPECT_NEAR(nfov.fy, 504.73, 0.01);
  EXPECT_NEAR(nfov.metric_radius, 1.74, 1e-6);
  EXPECT_NEAR(nfov.k[0], 0.548, 1e-3);
  EXPECT_NEAR(nfov.k[3], 0.890, 1e-3);

  const CameraIntrinsics wfov = Real().DepthIntrinsics(DepthMode::kWfovUnbinned);
  EXPECT_EQ(wfov.width, 1024);
  EXPECT_EQ(wfov.height, 1024);
  EXPECT_NEAR(wfov.cx, 524.78, 0.01);
  EXPECT_NEAR(wfov.cy, 528.83, 0.01);
  EXPECT_NEAR(wfov.fx, 504.61, 0.01);
  EXPECT_NEAR(wfov.fy, 504.73, 0.01);
}

TEST(FactoryCalibration, PinnedColorIntrinsics) {
  const CameraIntrinsics hd = Real().ColorIntrinsics(ColorResolution::k720p);
  EXPECT_EQ(hd.width, 1280);
  EXPECT_EQ(hd.height, 720);
  EXPECT_NEAR(hd.cx, 639.30, 0.01);
  EXPECT_NEAR(hd.cy, 365.85, 0.01);
  EXPECT_NEAR(hd.fx, 611.80, 0.01);
  EXPECT_NEAR(hd.fy, 611.93, 0.01);
  EXPECT_NEAR(hd.p2, -1.29e-4, 1e-6);
  EXPECT_NEAR(hd.p1, -1.62e-4, 1e-6);
  EXPECT_DOUBLE_EQ(hd.metric_radius, 1.7);

  const CameraIntrinsics full_hd = Real().ColorIntrinsics(ColorResolution::k1080p);
  EXPECT_EQ(full_hd.width, 1920);
  EXPECT_EQ(full_hd.height, 1080);
  EXPECT_NEAR(full_hd.cx, 959.21, 0.01);
  EXPECT_NEAR(full_hd.cy, 549.03, 0.01);
  EXPECT_NEAR(full_hd.fx, 917.69, 0.01);
  EXPECT_NEAR(full_hd.fy, 917.89, 0.01);
}

// Pixel-centre coordinates u + 0.5 scale with binning and shift with cropping.
TEST(FactoryCalibration, DepthModesFollowBinningAndCrop) {
  const CameraIntrinsics wfov = Real().DepthIntrinsics(DepthMode::kWfovUnbinned);
  struct Case {
    DepthMode mode;
    int width, height;
    double scale, crop_x, crop_y;
  };
  for (const Case& c : {Case{DepthMode::kNfov2x2Binned, 320, 288, 0.5, 96, 90},
                        Case{DepthMode::kNfovUnbinned, 640, 576, 1.0, 192, 180},
                        Case{DepthMode::kWfov2x2Binned, 512, 512, 0.5, 0, 0},
                        Case{DepthMode::kWfovUnbinned, 1024, 1024, 1.0, 0, 0},
                        Case{DepthMode::kPassiveIr, 1024, 1024, 1.0, 0, 0}}) {
    SCOPED_TRACE(std::string(DepthModeName(c.mode)));
    const CameraIntrinsics mode = Real().DepthIntrinsics(c.mode);
    EXPECT_EQ(mode.width, c.width);
    EXPECT_EQ(mode.height, c.height);
    EXPECT_EQ(DepthModeSize(c.mode).width, c.width);
    EXPECT_EQ(DepthModeSize(c.mode).height, c.height);
    EXPECT_NEAR(mode.fx, wfov.fx * c.scale, 1e-9);
    EXPECT_NEAR(mode.fy, wfov.fy * c.scale, 1e-9);
    EXPECT_NEAR(mode.cx + 0.5, (wfov.cx + 0.5) * c.scale - c.crop_x, 1e-9);
    EXPECT_NEAR(mode.cy + 0.5, (wfov.cy + 0.5) * c.scale - c.crop_y, 1e-9);
    for (int i = 0; i < 6; ++i) EXPECT_EQ(mode.k[i], wfov.k[i]);
    EXPECT_EQ(mode.p1, wfov.p1);
    EXPECT_EQ(mode.p2, wfov.p2);
  }
}

TEST(FactoryCalibration, ColorResolutionsAreScaledCropsOfTheSensor) {
  const CameraIntrinsics full = Real().ColorIntrinsics(ColorResolution::k3072p);
  EXPECT_NEAR(full.cx, 2046.874, 1e-3);
  EXPECT_NEAR(full.cy, 1555.829, 1e-3);
  struct Case {
    ColorResolution resolution;
    int width, height;
  };
  for (const Case& c : {Case{ColorResolution::k720p, 1280, 720},
                        Case{ColorResolution::k1080p, 1920, 1080},
                        Case{ColorResolution::k1440p, 2560, 1440},
                        Case{ColorResolution::k1536p, 2048, 1536},
                        Case{ColorResolution::k2160p, 3840, 2160},
                        Case{ColorResolution::k3072p, 4096, 3072}}) {
    SCOPED_TRACE(std::string(ColorResolutionName(c.resolution)));
    const CameraIntrinsics mode = Real().ColorIntrinsics(c.resolution);
    EXPECT_EQ(mode.width, c.width);
    EXPECT_EQ(mode.height, c.height);
    EXPECT_EQ(ColorResolutionSize(c.resolution).width, c.width);
    EXPECT_EQ(ColorResolutionSize(c.resolution).height, c.height);
    // Every mode is the 4096x3072 sensor scaled to the output width, cropped symmetrically in y.
    const double scale = c.width / 4096.0;
    const double crop_y = (3072.0 * scale - c.height) / 2.0;
    EXPECT_NEAR(mode.fx, full.fx * scale, 1e-9);
    EXPECT_NEAR(mode.fy, full.fy * scale, 1e-9);
    EXPECT_NEAR(mode.cx + 0.5, (full.cx + 0.5) * scale, 1e-9);
    EXPECT_NEAR(mode.cy + 0.5, (full.cy + 0.5) * scale - crop_y, 1e-9);
  }
}

TEST(FactoryCalibration, ColorFromDepthExtrinsic) {
  const Rigid3d& color_from_depth = Real().color_from_depth;
  EXPECT_NEAR(color_from_depth.translation_mm.x(), -32.08, 0.01);
  EXPECT_NEAR(color_from_depth.translation_mm.y(), -2.21, 0.01);
  EXPECT_NEAR(color_from_depth.translation_mm.z(), 3.88, 0.01);
  EXPECT_NEAR(RotationDistanceDeg(color_from_depth, Rigid3d::Identity()), 4.94, 0.01);
  const Eigen::AngleAxisd angle_axis(color_from_depth.rotation);
  EXPECT_GT(std::abs(angle_axis.axis().x()), 0.99);  // tilt about x
  // Direction: the row-major file matrix maps depth coordinates into colour coordinates.
  const Eigen::Vector3d joint_in_depth(100.0, -200.0, 2000.0);
  const Eigen::Matrix3d r{{0.99999922513961792, 0.0011817576596513391, -0.00044814043212682009},
                          {-0.0011387512786313891, 0.99628061056137085, 0.0861603245139122},
                          {0.0005482942215166986, -0.086159750819206238, 0.9962812066078186}};
  const Eigen::Vector3d t_mm(-32.083429396152496, -2.2053730208426714, 3.8836926687508821);
  EXPECT_LT((color_from_depth * joint_in_depth - (r * joint_in_depth + t_mm)).norm(), 1e-3);
  // The depth camera sits ~32 mm to the +x side of the colour camera.
  EXPECT_NEAR((color_from_depth.Inverse() * Eigen::Vector3d::Zero()).x(), 32.1, 0.1);
}

TEST(ParseFactoryCalibrationJson, BothRealCopiesParseIdentically) {
  const FactoryCalibration copy = ParseOrDie(ReadText(kFactoryCopy));
  ExpectSameCalibration(Real(), copy, 0.0);
}

// --- Writing ---------------------------------------------------------------------------------------

TEST(FactoryCalibrationToJson, RoundTripsTheRealCalibration) {
  const std::string text = FactoryCalibrationToJson(Real());
  const FactoryCalibration back = ParseOrDie(text);
  ExpectSameCalibration(Real(), back, 1e-12);
  for (const DepthMode mode : {DepthMode::kNfovUnbinned, DepthMode::kWfov2x2Binned}) {
    ExpectSameIntrinsics(Real().DepthIntrinsics(mode), back.DepthIntrinsics(mode), 1e-9);
  }
  ExpectSameIntrinsics(
      Real().ColorIntrinsics(ColorResolution::k720p), back.ColorIntrinsics(ColorResolution::k720p), 1e-9);
}

TEST(FactoryCalibrationToJson, WritesTheRawSchema) {
  const Json written = Json::parse(FactoryCalibrationToJson(Real()));
  const Json original = Json::parse(RealText());
  const Json& cameras = written["CalibrationInformation"]["Cameras"];
  ASSERT_EQ(cameras.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    SCOPED_TRACE(i);
    const Json& out = cameras[i];
    const Json& in = original["CalibrationInformation"]["Cameras"][i];
    EXPECT_EQ(out["Location"], in["Location"]);
    EXPECT_EQ(out["Purpose"], in["Purpose"]);
    EXPECT_EQ(out["SensorWidth"], in["SensorWidth"]);
    EXPECT_EQ(out["SensorHeight"], in["SensorHeight"]);
    EXPECT_EQ(out["Intrinsics"]["ModelType"], in["Intrinsics"]["ModelType"]);
    EXPECT_EQ(out["Intrinsics"]["ModelParameterCount"], 14);
    ASSERT_EQ(out["Intrinsics"]["ModelParameters"].size(), 14u);
    // Same order as the file (p2 at 12, p1 at 13), same values.
    for (int p = 0; p < 14; ++p) {
      EXPECT_DOUBLE_EQ(out["Intrinsics"]["ModelParameters"][p].get<double>(),
                       in["Intrinsics"]["ModelParameters"][p].get<double>())
          << "parameter " << p;
    }
    // Translation back in metres; rotation row-major.
    for (int t = 0; t < 3; ++t) {
      EXPECT_NEAR(out["Rt"]["Translation"][t].get<double>(), in["Rt"]["Translation"][t].get<double>(), 1e-12);
    }
    for (int r = 0; r < 9; ++r) {
      EXPECT_NEAR(out["Rt"]["Rotation"][r].get<double>(), in["Rt"]["Rotation"][r].get<double>(), 1e-6);
    }
  }
  EXPECT_NEAR(cameras[0]["MetricRadius"].get<double>(), 1.74, 1e-6);
  EXPECT_DOUBLE_EQ(cameras[1]["MetricRadius"].get<double>(), 1.7);  // the SDK's default, made explicit
  EXPECT_EQ(written["CalibrationInformation"]["Metadata"]["SerialId"], "001514394512");
}

TEST(FactoryCalibrationToJson, RoundTripsAModifiedCalibration) {
  FactoryCalibration c = Real();
  c.serial = "000123456789";
  c.depth.model = DistortionModel::kRational6KT;
  c.depth.codx = 1e-3;
  c.depth.cody = -2e-3;
  c.depth.k[2] = 0.125;
  c.color.metric_radius = 1.2;
  c.color.p1 = 3e-4;
  // A non-identity depth Rt exercises color_from_depth = Rt_color * Rt_depth^-1.
  c.depth.camera_from_depth =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.01, Eigen::Vector3d(1, 2, 3).normalized())),
              Eigen::Vector3d(1.5, -0.25, 2.0));
  c.color_from_depth = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX())),
                               Eigen::Vector3d(-30, -2, 4));
  const FactoryCalibration back = ParseOrDie(FactoryCalibrationToJson(c));
  EXPECT_EQ(back.serial, c.serial);
  EXPECT_EQ(back.depth.model, DistortionModel::kRational6KT);
  EXPECT_DOUBLE_EQ(back.depth.codx, 1e-3);
  EXPECT_DOUBLE_EQ(back.depth.cody, -2e-3);
  EXPECT_DOUBLE_EQ(back.depth.k[2], 0.125);
  EXPECT_DOUBLE_EQ(back.color.metric_radius, 1.2);
  EXPECT_DOUBLE_EQ(back.color.p1, 3e-4);
  EXPECT_LT(TranslationDistanceMm(back.depth.camera_from_depth, c.depth.camera_from_depth), 1e-12);
  EXPECT_LT(TranslationDistanceMm(back.color_from_depth, c.color_from_depth), 1e-12);
  EXPECT_LT(RotationDistanceDeg(back.color_from_depth, c.color_from_depth), 1e-6);
  // color_from_depth is authoritative: the PV0 Rt is rebuilt from it.
  EXPECT_LT(
      TranslationDistanceMm(back.color.camera_from_depth, c.color_from_depth * c.depth.camera_from_depth),
      1e-12);
}

// --- Legacy 16:9 colour calibrations ----------------------------------------------------------------

TEST(FactoryCalibration, Legacy16x9ColorCalibrationIsRemappedLikeTheSdk) {
  // Express the real 4:3 calibration as a 16:9 one (normalized by 4096x2304, 384 rows cropped at the
  // top): cy_43 * 3072 = cy_169 * 2304 + 384, fy_43 * 3072 = fy_169 * 2304.
  FactoryCalibration legacy = Real();
  legacy.color.sensor_height = 2304;
  legacy.color.cy = (Real().color.cy * 3072.0 - 384.0) / 2304.0;
  legacy.color.fy = Real().color.fy * 3072.0 / 2304.0;
  for (const ColorResolution resolution :
       {ColorResolution::k720p, ColorResolution::k1536p, ColorResolution::k3072p}) {
    SCOPED_TRACE(std::string(ColorResolutionName(resolution)));
    ExpectSameIntrinsics(legacy.ColorIntrinsics(resolution), Real().ColorIntrinsics(resolution), 1e-9);
  }
  // Parsing accepts a 16:9 colour sensor.
  const std::string text = EditedRealText([](Json& j) { Camera(j, 1)["SensorHeight"] = 2304; });
  const FactoryCalibration parsed = ParseOrDie(text);
  EXPECT_EQ(parsed.color.sensor_height, 2304);
  const CameraIntrinsics hd = parsed.ColorIntrinsics(ColorResolution::k720p);
  EXPECT_NEAR(hd.cy, (Real().color.cy * 2304.0 + 384.0) / 3072.0 * 960.0 - 120.0 - 0.5, 1e-9);
  EXPECT_NEAR(hd.fy, Real().color.fy * 2304.0 / 3072.0 * 960.0, 1e-9);
}

TEST(FactoryCalibration, RejectsModesAndSensorsTheSdkRejects) {
  EXPECT_THROW(Real().DepthIntrinsics(DepthMode::kOff), std::invalid_argument);
  EXPECT_THROW(Real().ColorIntrinsics(ColorResolution::kOff), std::invalid_argument);
  FactoryCalibration odd = Real();
  odd.depth.sensor_width = 512;
  odd.color.sensor_height = 3000;
  EXPECT_THROW(odd.DepthIntrinsics(DepthMode::kNfovUnbinned), std::invalid_argument);
  EXPECT_THROW(odd.ColorIntrinsics(ColorResolution::k720p), std::invalid_argument);
  EXPECT_THROW(FactoryCalibration().ColorIntrinsics(ColorResolution::k720p), std::invalid_argument);
}

// --- Text variants ---------------------------------------------------------------------------------

TEST(ParseFactoryCalibrationJson, AcceptsBomAndTrailingNul) {
  ExpectSameCalibration(ParseOrDie("\xEF\xBB\xBF" + RealText()), Real(), 0.0);
  ExpectSameCalibration(ParseOrDie(RealText() + std::string(3, '\0')), Real(), 0.0);
  ExpectSameCalibration(ParseOrDie("\xEF\xBB\xBF" + RealText() + std::string(1, '\0')), Real(), 0.0);
}

TEST(ParseFactoryCalibrationJson, FifteenParameters) {
  const auto add_fifteenth = [](Json& j, int camera, double radius) {
    Camera(j, camera)["Intrinsics"]["ModelParameters"].push_back(radius);
    Camera(j, camera)["Intrinsics"]["ModelParameterCount"] = 15;
  };
  // With the MetricRadius field present the SDK uses the field (the SDK's own 15-parameter test file
  // has colour 15th = 1.4, MetricRadius = 0 -> 1.7).
  const FactoryCalibration with_field = ParseOrDie(EditedRealText([&](Json& j) {
    add_fifteenth(j, 0, 1.5);
    add_fifteenth(j, 1, 1.4);
  }));
  ExpectSameCalibration(with_field, Real(), 0.0);
  // Without the field, the 15th parameter is the radius (and <= 0.0001 still means 1.7).
  const FactoryCalibration without_field = ParseOrDie(EditedRealText([&](Json& j) {
    add_fifteenth(j, 0, 1.5);
    add_fifteenth(j, 1, 0.0);
    Camera(j, 0).erase("MetricRadius");
    Camera(j, 1).erase("MetricRadius");
  }));
  EXPECT_DOUBLE_EQ(without_field.depth.metric_radius, 1.5);
  EXPECT_DOUBLE_EQ(without_field.color.metric_radius, 1.7);
  EXPECT_DOUBLE_EQ(without_field.depth.p1, Real().depth.p1);
  EXPECT_DOUBLE_EQ(without_field.depth.p2, Real().depth.p2);
  // The count field is optional, but must agree when given.
  const FactoryCalibration no_count =
      ParseOrDie(EditedRealText([](Json& j) { Camera(j, 1)["Intrinsics"].erase("ModelParameterCount"); }));
  ExpectSameCalibration(no_count, Real(), 0.0);
}

// --- Bad input -------------------------------------------------------------------------------------

struct BadInputCase {
  std::string name;
  std::string text;
  std::string expected_message;
};

std::vector<BadInputCase> BadInputCases() {
  const auto edit = [](const std::function<void(Json&)>& f) { return EditedRealText(f); };
  return {
      {"Empty", "", "empty input"},
      {"Whitespace", " \n\t ", "empty input"},
      {"OnlyNuls", std::string(4, '\0'), "empty input"},
      {"NotJson", "hello", "not valid JSON at byte 1"},
      {"BomNotJson", "\xEF\xBB\xBFhello", "not valid JSON at byte 4"},
      {"Truncated", RealText().substr(0, 200), "not valid JSON at byte"},
      {"TopLevelArray", "[1, 2]", "(root): expected an object, got array"},
      {"MissingCalibrationInformation", R"({"Foo": {}})", "CalibrationInformation: missing"},
      {"MissingCameras",
       edit([](Json& j) { j["CalibrationInformation"].erase("Cameras"); }),
       "CalibrationInformation.Cameras: missing"},
      {"CamerasNotArray",
       edit([](Json& j) { j["CalibrationInformation"]["Cameras"] = Json::object(); }),
       "CalibrationInformation.Cameras: expected an array, got object"},
      {"MissingColorCamera",
       edit([](Json& j) { Camera(j, 1)["Location"] = "CALIBRATION_CameraLocationPV1"; }),
       "CalibrationInformation.Cameras: no camera with Location CALIBRATION_CameraLocationPV0"},
      {"MissingDepthCamera",
       edit([](Json& j) { j["CalibrationInformation"]["Cameras"].erase(0); }),
       "no camera with Location CALIBRATION_CameraLocationD0"},
      {"MissingLocation",
       edit([](Json& j) { Camera(j, 0).erase("Location"); }),
       "CalibrationInformation.Cameras[0].Location: missing"},
      {"WrongParameterCount",
       edit([](Json& j) {
         Camera(j, 1)["Intrinsics"]["ModelParameters"] = {0.5, 0.5, 0.5, 0.6, 0, 0, 0, 0, 0};
       }),
       "CalibrationInformation.Cameras[1].Intrinsics.ModelParameters: expected 14 or 15 numbers, got 9"},
      {"CountDisagrees",
       edit([](Json& j) { Camera(j, 0)["Intrinsics"]["ModelParameterCount"] = 15; }),
       "CalibrationInformation.Cameras[0].Intrinsics.ModelParameterCount: 15 does not match the 14 entries"},
      {"NonNumericParameter",
       edit([](Json& j) { Camera(j, 0)["Intrinsics"]["ModelParameters"][4] = "abc"; }),
       "CalibrationInformation.Cameras[0].Intrinsics.ModelParameters[4]: expected a number, got string"},
      {"NullParameter",
       edit([](Json& j) { Camera(j, 1)["Intrinsics"]["ModelParameters"][13] = nullptr; }),
       "Cameras[1].Intrinsics.ModelParameters[13]: expected a number, got null"},
      {"ZeroFocalLength",
       edit([](Json& j) { Camera(j, 1)["Intrinsics"]["ModelParameters"][3] = 0; }),
       "Cameras[1].Intrinsics.ModelParameters[3]: focal length must be positive"},
      {"UnknownModelType",
       edit([](Json& j) { Camera(j, 1)["Intrinsics"]["ModelType"] = "Fisheye"; }),
       "Cameras[1].Intrinsics.ModelType: unknown lens distortion model \"Fisheye\""},
      {"ShortRotation",
       edit([](Json& j) {
         Camera(j, 1)["Rt"]["Rotation"] = {1, 0, 0};
       }),
       "CalibrationInformation.Cameras[1].Rt.Rotation: expected 9 numbers, got 3"},
      {"NotARotation",
       edit([](Json& j) {
         Camera(j, 1)["Rt"]["Rotation"] = {2, 0, 0, 0, 2, 0, 0, 0, 2};
       }),
       "CalibrationInformation.Cameras[1].Rt.Rotation: not a rotation matrix"},
      {"Reflection",
       edit([](Json& j) {
         Camera(j, 0)["Rt"]["Rotation"] = {-1, 0, 0, 0, 1, 0, 0, 0, 1};
       }),
       "Cameras[0].Rt.Rotation: not a rotation matrix"},
      {"NullTranslation",
       edit([](Json& j) { Camera(j, 1)["Rt"]["Translation"] = nullptr; }),
       "Cameras[1].Rt.Translation: expected an array of 3 numbers, got null"},
      {"MissingRt",
       edit([](Json& j) { Camera(j, 1).erase("Rt"); }),
       "CalibrationInformation.Cameras[1].Rt: missing"},
      {"StringSensorWidth",
       edit([](Json& j) { Camera(j, 0)["SensorWidth"] = "1024"; }),
       "Cameras[0].SensorWidth: expected a number, got string"},
      {"FractionalSensorHeight",
       edit([](Json& j) { Camera(j, 0)["SensorHeight"] = 1023.5; }),
       "Cameras[0].SensorHeight: expected a positive integer"},
      {"WrongDepthSensor",
       edit([](Json& j) { Camera(j, 0)["SensorWidth"] = 512; }),
       "Cameras[0].SensorWidth: depth sensor must be 1024x1024, got 512x1024"},
      {"WrongColorAspect",
       edit([](Json& j) { Camera(j, 1)["SensorHeight"] = 3000; }),
       "Cameras[1].SensorWidth: colour sensor must be 4:3 (or legacy 16:9), got 4096x3000"},
      {"StringMetricRadius",
       edit([](Json& j) { Camera(j, 0)["MetricRadius"] = "1.7"; }),
       "Cameras[0].MetricRadius: expected a number, got string"},
      {"NoRadiusAnywhere",
       edit([](Json& j) { Camera(j, 0).erase("MetricRadius"); }),
       "Cameras[0].MetricRadius: missing (and no 15th model parameter)"},
      {"NumericSerial",
       edit([](Json& j) { j["CalibrationInformation"]["Metadata"]["SerialId"] = 1514394512; }),
       "CalibrationInformation.Metadata.SerialId: expected a string, got number"},
  };
}

class BadCalibrationInput : public ::testing::TestWithParam<BadInputCase> {};

TEST_P(BadCalibrationInput, ReturnsInvalidArgumentNamingTheField) {
  const BadInputCase& c = GetParam();
  StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(c.text);
  ASSERT_FALSE(calibration.ok());
  EXPECT_EQ(calibration.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(calibration.status().message(), HasSubstr(c.expected_message));
}

INSTANTIATE_TEST_SUITE_P(ParseFactoryCalibrationJson,
                         BadCalibrationInput,
                         ::testing::ValuesIn(BadInputCases()),
                         [](const ::testing::TestParamInfo<BadInputCase>& param_info) {
                           return param_info.param.name;
                         });

TEST(ParseFactoryCalibrationJson, MetadataIsOptional) {
  const FactoryCalibration c =
      ParseOrDie(EditedRealText([](Json& j) { j["CalibrationInformation"].erase("Metadata"); }));
  EXPECT_EQ(c.serial, "");
  ExpectSameRawCamera(c.color, Real().color, 0.0);
}

TEST(ParseFactoryCalibrationJson, AcceptsEveryModelTypeName) {
  for (const DistortionModel model : {DistortionModel::kBrownConrady,
                                      DistortionModel::kRational6KT,
                                      DistortionModel::kTheta,
                                      DistortionModel::kPolynomial3K}) {
    const std::string name(DistortionModelName(model));
    EXPECT_EQ(DistortionModelFromName(name), model);
    const FactoryCalibration c =
        ParseOrDie(EditedRealText([&](Json& j) { Camera(j, 0)["Intrinsics"]["ModelType"] = name; }));
    EXPECT_EQ(c.depth.model, model) << name;
  }
  EXPECT_EQ(DistortionModelFromName("BrownConrady"), std::nullopt);
}

// --- Names and mode facts ------------------------------------------------------------------------

TEST(CameraModes, NamesRoundTrip) {
  for (const DepthMode mode : {DepthMode::kOff,
                               DepthMode::kNfov2x2Binned,
                               DepthMode::kNfovUnbinned,
                               DepthMode::kWfov2x2Binned,
                               DepthMode::kWfovUnbinned,
                               DepthMode::kPassiveIr}) {
    EXPECT_EQ(DepthModeFromName(DepthModeName(mode)), mode);
  }
  EXPECT_EQ(DepthModeName(DepthMode::kNfov2x2Binned), "NFOV_2X2BINNED");
  EXPECT_EQ(DepthModeName(DepthMode::kPassiveIr), "PASSIVE_IR");
  EXPECT_EQ(DepthModeFromName("NFOV_2x2BINNED"), DepthMode::kNfov2x2Binned);  // legacy spelling
  EXPECT_EQ(DepthModeFromName("WFOV_2x2BINNED"), DepthMode::kWfov2x2Binned);
  EXPECT_EQ(DepthModeFromName("NFOV"), std::nullopt);
  EXPECT_EQ(DepthModeFromName(""), std::nullopt);
  for (const ColorResolution resolution : {ColorResolution::kOff,
                                           ColorResolution::k720p,
                                           ColorResolution::k1080p,
                                           ColorResolution::k1440p,
                                           ColorResolution::k1536p,
                                           ColorResolution::k2160p,
                                           ColorResolution::k3072p}) {
    EXPECT_EQ(ColorResolutionFromName(ColorResolutionName(resolution)), resolution);
  }
  EXPECT_EQ(ColorResolutionName(ColorResolution::k720p), "720P");
  EXPECT_EQ(ColorResolutionName(ColorResolution::kOff), "OFF");
  EXPECT_EQ(ColorResolutionFromName("720p"), ColorResolution::k720p);
  EXPECT_EQ(ColorResolutionFromName("720"), std::nullopt);
}

TEST(CameraModes, SizesRangesAndFieldsOfView) {
  EXPECT_EQ(DepthModeSize(DepthMode::kOff).width, 0);
  EXPECT_EQ(ColorResolutionSize(ColorResolution::kOff).height, 0);
  EXPECT_EQ(ColorResolutionSize(ColorResolution::k2160p).width, 3840);
  EXPECT_DOUBLE_EQ(DepthModeRange(DepthMode::kNfovUnbinned).min_mm, 500.0);
  EXPECT_DOUBLE_EQ(DepthModeRange(DepthMode::kNfovUnbinned).max_mm, 3860.0);
  EXPECT_DOUBLE_EQ(DepthModeRange(DepthMode::kNfov2x2Binned).max_mm, 5460.0);
  EXPECT_DOUBLE_EQ(DepthModeRange(DepthMode::kWfov2x2Binned).min_mm, 250.0);
  EXPECT_DOUBLE_EQ(DepthModeRange(DepthMode::kWfov2x2Binned).max_mm, 2880.0);
  EXPECT_DOUBLE_EQ(DepthModeRange(DepthMode::kWfovUnbinned).max_mm, 2210.0);
  EXPECT_DOUBLE_EQ(DepthModeRange(DepthMode::kPassiveIr).max_mm, 0.0);
  EXPECT_DOUBLE_EQ(DepthModeFov(DepthMode::kNfovUnbinned).horizontal_deg, 75.0);
  EXPECT_DOUBLE_EQ(DepthModeFov(DepthMode::kNfov2x2Binned).vertical_deg, 65.0);
  EXPECT_DOUBLE_EQ(DepthModeFov(DepthMode::kWfovUnbinned).vertical_deg, 120.0);
  EXPECT_DOUBLE_EQ(DepthModeFov(DepthMode::kOff).horizontal_deg, 0.0);
}

TEST(CameraIntrinsics, OpenCvDistortionOrderAndWithoutDistortion) {
  CameraIntrinsics intrinsics;
  intrinsics.k = {1, 2, 3, 4, 5, 6};
  intrinsics.p1 = 7;
  intrinsics.p2 = 8;
  const std::array<double, 8> opencv = intrinsics.OpenCvDistortion();
  EXPECT_EQ(opencv, (std::array<double, 8>{1, 2, 7, 8, 3, 4, 5, 6}));
  intrinsics.fx = 500;
  intrinsics.codx = 0.1;
  const CameraIntrinsics pinhole = intrinsics.WithoutDistortion();
  EXPECT_EQ(pinhole.OpenCvDistortion(), (std::array<double, 8>{}));
  EXPECT_EQ(pinhole.codx, 0.0);
  EXPECT_EQ(pinhole.fx, 500.0);
}

}  // namespace
}  // namespace kinmocap
