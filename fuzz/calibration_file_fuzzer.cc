// libFuzzer target for the rig calibration reader (io/calibration_file.h): never crash, and a
// calibration it accepts must write out to JSON that it accepts again.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "kinmocap/io/calibration_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const kinmocap::StatusOr<kinmocap::RigCalibration> rig = kinmocap::ParseRigCalibrationJson(text, "fuzz.json");
  if (!rig.ok()) return 0;
  const std::string again = kinmocap::RigCalibrationToJson(*rig);
  if (!kinmocap::ParseRigCalibrationJson(again, "again.json").ok()) __builtin_trap();
  return 0;
}
