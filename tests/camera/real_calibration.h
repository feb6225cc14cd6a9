// File: real_calibration.h
// -----------------------------------------------------------------------------
// The real Azure Kinect factory calibration of tests/data/pyk4a-recording (parsed once), shared by the
// camera tests.
#pragma once

#include "kinmocap/camera/calibration.h"

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace kinmocap::test_data {

inline constexpr char kPyk4aCalibration[] = KINMOCAP_TEST_DATA_DIR "/pyk4a-recording/calibration.json";

// The whole file as text; throws std::runtime_error naming the file when it cannot be read.
inline std::string ReadTestFile(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw std::runtime_error("cannot open " + path);
  std::ostringstream text;
  text << file.rdbuf();
  return text.str();
}

// The real unit's factory calibration.
inline const FactoryCalibration& RealFactoryCalibration() {
  static const FactoryCalibration calibration = [] {
    StatusOr<FactoryCalibration> parsed = ParseFactoryCalibrationJson(ReadTestFile(kPyk4aCalibration));
    if (!parsed.ok()) throw std::runtime_error(parsed.status().ToString());
    return *parsed;
  }();
  return calibration;
}

}  // namespace kinmocap::test_data
