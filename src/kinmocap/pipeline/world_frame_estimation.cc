#include "kinmocap/pipeline/world_frame_estimation.h"

#include "kinmocap/camera/imu_calibration.h"

#include <memory>
#include <optional>

namespace kinmocap {

WorldFrameInput WorldFrameInputFromStreams(const std::vector<DeviceStream>& streams,
                                           const std::vector<SyncedSet>& sets,
                                           const RigCalibration& rig) {
  WorldFrameInput input;
  std::vector<DeviceJointMap> maps;
  for (std::size_t d = 0; d < rig.devices.size(); ++d) {
    maps.emplace_back(rig.MasterColorFromDeviceDepth(d), rig.devices[d].depth_offset_mm);
    input.device_positions_mm.push_back(rig.MasterColorFromDeviceDepth(d).translation_mm);
  }
  constexpr JointId kFeet[] = {
      JointId::kAnkleLeft, JointId::kAnkleRight, JointId::kFootLeft, JointId::kFootRight};
  std::optional<Eigen::Vector3d> any_pelvis;
  for (const SyncedSet& set : sets) {
    const double time_s = static_cast<double>(set.timestamp.count()) * 1e-6;
    for (std::size_t d = 0; d < streams.size() && d < maps.size() && d < set.frame_index.size(); ++d) {
      if (!set.frame_index[d] || *set.frame_index[d] >= streams[d].frames.size()) continue;
      for (const Body& body : streams[d].frames[*set.frame_index[d]].bodies) {
        const Joint& pelvis = body.joint(JointId::kPelvis);
        if (pelvis.confidence >= Confidence::kMedium) {
          const Eigen::Vector3d p = maps[d].MasterColorFromDeviceJoint(pelvis.position_mm);
          if (d == 0 && !input.pelvis_start_mm) input.pelvis_start_mm = p;
          if (!any_pelvis) any_pelvis = p;
        }
        for (const JointId j : kFeet) {
          const Joint& joint = body.joint(j);
          input.feet.push_back({time_s,
                                j,
                                maps[d].MasterColorFromDeviceJoint(joint.position_mm),
                                joint.confidence,
                                static_cast<int>(d)});
        }
      }
    }
  }
  if (!input.pelvis_start_mm) input.pelvis_start_mm = any_pelvis;
  return input;
}

StatusOr<RecordingGravity> GravityInMasterColor(const std::vector<ImuSample>& samples,
                                                const Rigid3d& accelerometer_from_depth,
                                                const Rigid3d& master_color_from_master_depth,
                                                const GravityOptions& options) {
  std::vector<ImuReading> readings;
  readings.reserve(samples.size());
  for (const ImuSample& s : samples) {
    readings.push_back({static_cast<double>(s.acc_device_timestamp.count()) * 1e-6,
                        s.acc_mps2.cast<double>(),
                        s.gyro_radps.cast<double>()});
  }
  RecordingGravity gravity;
  KINMOCAP_ASSIGN_OR_RETURN(gravity.imu, EstimateGravityFromImu(readings, options));
  // Directions only: the rotations (depth_from_accelerometer = accelerometer_from_depth^-1).
  gravity.up_in_master_depth =
      (accelerometer_from_depth.rotation.inverse() * gravity.imu.up_in_accelerometer).normalized();
  gravity.up_in_master_color =
      (master_color_from_master_depth.rotation * gravity.up_in_master_depth).normalized();
  return gravity;
}

StatusOr<RecordingGravity> ReadRecordingGravity(const std::filesystem::path& recording,
                                                const Rigid3d& master_color_from_master_depth,
                                                const GravityOptions& options) {
  MkvReaderOptions reader_options;
  reader_options.read_color = false;
  reader_options.read_depth = false;
  reader_options.read_ir = false;
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader, MkvReader::Open(recording, reader_options));
  if (reader->info().imu_track.codec.empty()) {
    return NotFoundError(recording.string() + ": no IMU track (recorded without --imu ON)");
  }
  KINMOCAP_ASSIGN_OR_RETURN(const InertialExtrinsics imu,
                            ParseInertialExtrinsicsJson(reader->info().calibration_json));
  if (!imu.accelerometer_from_depth) {
    return FailedPreconditionError(recording.string() +
                                   ": the calibration attachment has no accelerometer extrinsics");
  }
  std::vector<ImuSample> samples;
  while (true) {
    KINMOCAP_ASSIGN_OR_RETURN(std::optional<ImuSample> sample, reader->NextImuSample());
    if (!sample) break;
    samples.push_back(*sample);
  }
  if (samples.empty()) return NotFoundError(recording.string() + ": the IMU track holds no samples");
  StatusOr<RecordingGravity> gravity =
      GravityInMasterColor(samples, *imu.accelerometer_from_depth, master_color_from_master_depth, options);
  if (!gravity.ok()) return gravity.status().WithPrefix(recording.string());
  return gravity;
}

}  // namespace kinmocap
