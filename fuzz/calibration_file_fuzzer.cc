// libFuzzer target for the rig calibration reader (io/calibration_file.h): never crash, a calibration
// it accepts is inside the physical limits (camera/physical_limits.h: translations within 100 m,
// subordinates at least 10 mm from the master, unit quaternions), and it must write out to JSON that
// it accepts again.
#include "kinmocap/camera/physical_limits.h"
#include "kinmocap/io/calibration_file.h"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace {

bool WithinLimits(const kinmocap::Rigid3d& t) {
  return t.translation_mm.allFinite() &&
         t.translation_mm.cwiseAbs().maxCoeff() <= kinmocap::kMaxPlausibleDistanceMm &&
         std::abs(t.rotation.norm() - 1.0) <= kinmocap::kUnitQuaternionTolerance;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const kinmocap::StatusOr<kinmocap::RigCalibration> rig =
      kinmocap::ParseRigCalibrationJson(text, "fuzz.json");
  if (!rig.ok()) return 0;
  if (!WithinLimits(rig->master_color_from_master_depth)) __builtin_trap();
  for (std::size_t i = 0; i < rig->devices.size(); ++i) {
    const kinmocap::Rigid3d& t = rig->devices[i].master_depth_from_device_depth;
    if (!WithinLimits(t)) __builtin_trap();
    if (i > 0 && t.translation_mm.norm() < kinmocap::kMinDeviceSeparationMm) __builtin_trap();
  }
  const std::string again = kinmocap::RigCalibrationToJson(*rig);
  if (!kinmocap::ParseRigCalibrationJson(again, "again.json").ok()) __builtin_trap();
  return 0;
}
