// A program outside the kinmocap tree, built against an installed kinmocap (tests/install): simulates a
// short take on the default rig, writes every device's body stream (.kmbs) and reads it back with
// ReadBodyStream, calibrates the rig from the joints, fuses the take and checks the result. Exits 0 and
// prints one summary line when the library works; prints the error and exits 1 otherwise.
//   consumer WORK_DIR
#include "kinmocap/io/body_stream.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/sim/simulator.h"

#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace {

int Fail(const std::string& what) {
  std::fprintf(stderr, "consumer: %s\n", what.c_str());
  return 1;
}

int Run(int argc, char** argv) {
  using namespace kinmocap;
  if (argc != 2) return Fail("usage: consumer WORK_DIR");
  const std::filesystem::path dir = argv[1];
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error) return Fail(dir.string() + ": " + error.message());

  // The calibration walk of the default rig (the joint calibration needs the person to move), 6 s.
  SimulatorOptions options = CalibrationWalkPreset();
  options.duration_s = 6.0;
  options.phases = {{"consumer", 0.0, 6.0}};
  const SimulationResult sim = Simulate(options);
  if (sim.streams.size() < 2) return Fail("the simulated rig has fewer than 2 devices");

  std::vector<DeviceStream> streams;
  for (const DeviceStream& simulated : sim.streams) {
    const std::filesystem::path path = dir / (simulated.info.serial + std::string(kBodyStreamExtension));
    if (Status written = WriteBodyStream(path, simulated); !written.ok()) return Fail(written.ToString());
    StatusOr<DeviceStream> read = ReadBodyStream(path);
    if (!read.ok()) return Fail(read.status().ToString());
    if (read->info.serial != simulated.info.serial || read->frames.size() != simulated.frames.size()) {
      return Fail(path.string() + ": read back differs from what was written");
    }
    streams.push_back(std::move(read).value());
  }
  OrderSessionStreams(&streams);

  StatusOr<CalibrateSessionResult> calibration = CalibrateSession(streams, CalibrateSessionOptions());
  if (!calibration.ok()) return Fail("calibrate: " + calibration.status().ToString());
  StatusOr<FuseSessionResult> fused = FuseSession(streams, calibration->rig, FuseSessionOptions());
  if (!fused.ok()) return Fail("fuse: " + fused.status().ToString());

  const std::size_t sets = fused->sync.result.sets.size();
  const std::size_t frames = fused->fused.frames.size();
  if (sets == 0) return Fail("no synchronized set");
  if (frames != sets) {
    return Fail(std::to_string(frames) + " fused frames for " + std::to_string(sets) + " synchronized sets");
  }
  std::size_t bodies = 0;
  const FusedJoint* pelvis = nullptr;
  for (const FusedFrame& frame : fused->fused.frames) {
    for (const FusedBody& body : frame.bodies) {
      ++bodies;
      const FusedJoint& joint = body.joint(JointId::kPelvis);
      if (pelvis == nullptr && joint.confidence != Confidence::kNone) pelvis = &joint;
    }
  }
  if (pelvis == nullptr) return Fail("no fused pelvis");
  const Eigen::Vector3f p = pelvis->position_mm;
  if (!p.allFinite() || p.norm() < 100.0f || p.norm() > 10000.0f) return Fail("fused pelvis out of range");
  if (bodies < frames / 2) return Fail("fewer fused bodies than half the frames");

  std::printf(
      "consumer: %zu devices, %zu synchronized sets, %zu fused frames, %zu fused bodies, "
      "first pelvis (%.1f, %.1f, %.1f) mm\n",
      streams.size(),
      sets,
      frames,
      bodies,
      p.x(),
      p.y(),
      p.z());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    return Fail(std::string("exception: ") + e.what());
  }
}
