// File: standin_rig_of_simulation.h
// -----------------------------------------------------------------------------
// A simulated take as a rig for kinmocap's stand-in SDK libraries (device/standin_rig.h): one stand-in
// device per simulated device, in the simulation's order, wired as a daisy chain (device 0 the master:
// sync-out only; the others sync-in, and sync-out except the last; one device alone has no cable), with the
// device's factory calibration (the reference one when the stream has none) and its body frames as the
// frames the stand-in delivers and its tracker returns. Faults and latencies keep StandinDevice's defaults.
//
// Example:
//   StandinRig rig = StandinRigOfSimulation(Simulate(*PresetByName("two_people")));
//   rig.devices[1].unplug_at_s = 1.0;
#pragma once

#include "kinmocap/device/standin_rig.h"
#include "kinmocap/sim/simulator.h"

namespace kinmocap {

StandinRig StandinRigOfSimulation(SimulationResult sim);

}  // namespace kinmocap
