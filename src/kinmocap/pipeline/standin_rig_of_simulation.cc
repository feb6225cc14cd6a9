#include "kinmocap/pipeline/standin_rig_of_simulation.h"

#include "kinmocap/sim/reference_calibration.h"

namespace kinmocap {

StandinRig StandinRigOfSimulation(SimulationResult sim) {
  StandinRig rig;
  const std::size_t count = sim.streams.size();
  for (std::size_t d = 0; d < count; ++d) {
    StandinDevice& device = rig.devices.emplace_back();
    device.serial = sim.streams[d].info.serial;
    device.sync_in = d > 0;
    device.sync_out = d + 1 < count;
    device.calibration = sim.streams[d].info.calibration.value_or(ReferenceFactoryCalibration());
    device.stream = std::move(sim.streams[d]);
  }
  return rig;
}

}  // namespace kinmocap
