// File: reference_calibration.h
// -----------------------------------------------------------------------------
// The real factory calibration of Azure Kinect DK unit 001514394512 (factory
// date 2019-11-09), embedded as data: the raw calibration.json blob that
// etiennedub/pyk4a ships as tests/assets/calibration.json (a copy is in
// tests/data/pyk4a-recording/calibration.json, MIT licence). The simulator
// perturbs it per device (rig.h) so every simulated device has its own,
// realistic factory calibration.
//
// Example:
//   const FactoryCalibration& real = ReferenceFactoryCalibration();
//   CameraIntrinsics depth = real.DepthIntrinsics(DepthMode::kNfovUnbinned);  // fx ~ 504.61 px
#pragma once

#include "kinmocap/camera/calibration.h"

#include <string_view>

namespace kinmocap {

// The raw JSON text, byte for byte as the device stores it.
std::string_view ReferenceFactoryCalibrationJson();

// Parsed once (ParseFactoryCalibrationJson); throws std::logic_error if the embedded text does not
// parse (a build defect, covered by a unit test).
const FactoryCalibration& ReferenceFactoryCalibration();

}  // namespace kinmocap
