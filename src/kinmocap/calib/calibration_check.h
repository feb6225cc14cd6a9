// File: calibration_check.h
// -----------------------------------------------------------------------------
// Has a camera moved since the rig was calibrated? For every subordinate, this take's own joint
// calibration of the device (calib/joint_calibration.h, with the rig's depth offsets removed first
// and held fixed, so both transforms mean the same thing) is compared with the rig's
// master_depth_from_device_depth:
//
//   translation difference  |T_take c - T_rig c|   mm, at c = the centre of the device's inlier joints
//                                                  (its depth frame): where the data pins the fit down, so
//                                                  rotation error does not reach it over a 2-3 m lever arm
//   rotation difference     angle(R_rig^T R_take)  degrees
//   camera difference       |t_take - t_rig|       mm, of the camera's own position (reported only: on an
//                                                  unmoved rig it carries rotation error x distance)
//
// A camera translated by x moves c's image by x; one turned by an angle a moves it by about a x distance
// and shows as rotation.
//
// Method:
//   1. The take's fit. CalibrateFromJoints over the take's synchronized sets (RANSAC, mirrored
//      labelings, outlier rejection), depth offsets off on joints already corrected by the rig's
//      DeviceJointMap.
//   2. Its inlier pairs, per frame: in each set, the master body with the most joints at
//      min_confidence and the (device body, labeling) with the most pairs within
//      joints.inlier_threshold_mm of the take's fit; frames below joints.min_frame_inlier_fraction are
//      left out (as the fit does).
//   3. Statistical uncertainty: a moving-block bootstrap over frames (H. R. Künsch, "The jackknife and
//      the bootstrap for general stationary observations", Annals of Statistics 17(3), 1989; R. Y. Liu
//      and K. Singh, 1992): tracker errors are correlated over ~10 frames (a person's pose changes
//      slowly), so whole blocks of block_frames consecutive frames are resampled with replacement and
//      the rigid transform refit on their pairs (calib/kabsch.h) bootstrap_resamples times. sigma =
//      sqrt(trace of the covariance) of the centre's image (mm) and of the rotation vector (degrees) over
//      the replicates: the 1-sigma LENGTH of the error vector, as DeviceExtrinsics::*_sigma_* are.
//   4. Systematic floor: calibrations of an unmoved rig differ take to take by more than their
//      statistical sigma, because the tracker's biases depend on where the person is and how they
//      move. systematic_translation_mm / systematic_rotation_deg are added in quadrature with the
//      statistical sigma (and the rig's own sigma when its file has one): total sigma. Values measured
//      on the simulator: docs/calibration.md ("Several takes, and checking a rig").
//   5. Decision: significance = difference / total sigma. A device MOVED when its translation (or
//      rotation) difference is both significant (>= significance_sigmas) and at least
//      min_translation_change_mm (min_rotation_change_deg): the smallest change worth recalibrating
//      for; or when the two together are (joint significance sqrt(s_t² + s_r²) >=
//      joint_significance_sigmas, either change at least its minimum): a turn moves the joints too, and
//      each test alone can miss it (a 1° turn measured 0.91° at 3.0 sigma and 8.4 mm at 2.7 sigma). A
//      moved master shows as every subordinate moved.
//
// Example:
//   CalibrationCheckResult check;
//   KINMOCAP_ASSIGN_OR_RETURN(check, CheckCalibration(rig, streams, sync.result.sets, {}));
//   std::cout << check.Report();
//   if (check.any_moved) ...  // recalibrate
#pragma once

#include "kinmocap/calib/joint_calibration.h"
#include "kinmocap/camera/device.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/model/synced_set.h"
#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <string>
#include <vector>

namespace kinmocap {

struct CalibrationCheckOptions {
  // The take's own joint calibration (depth_offsets is ignored: the rig's offsets are applied and held).
  JointCalibrationOptions joints;
  // Bootstrap replicates of the rigid refit; >= 20.
  int bootstrap_resamples = 200;
  // Moving-block length, frames (synchronized sets with pairs, in time order); >= 1.
  int block_frames = 10;
  // Seed of the bootstrap resampling; -1 = nondeterministic.
  int random_seed = 1;
  // Take-to-take spread of an unmoved rig's joint calibration, 1-sigma length, added in quadrature to
  // the statistical sigma: mm, >= 0, and degrees, >= 0.
  double systematic_translation_mm = 3.0;
  double systematic_rotation_deg = 0.3;
  // A difference is significant at this many total sigmas; > 0.
  double significance_sigmas = 3.0;
  // ... and counts as a move only when at least this large: mm, >= 0, and degrees, >= 0.
  double min_translation_change_mm = 10.0;
  double min_rotation_change_deg = 0.5;
  // The joint test's threshold; > 0. Each significance is the length of a 3-vector over its sigma
  // length, so s² is about χ²₃ / 3 without a move; significance_sigmas = 3 on each test alone is then
  // exceeded with probability 6e-6 (χ²₃ >= 27), and 3.4 on the joint s_t² + s_r² (about χ²₆ / 3) with
  // about the same (χ²₆ >= 34.7: 5e-6).
  double joint_significance_sigmas = 3.4;

  void Check() const;
};

struct DeviceCalibrationCheck {
  std::string serial;
  int frames_used = 0;       // frames with inlier pairs (the bootstrap's units)
  int joint_pairs_used = 0;  // inlier pairs
  Rigid3d rig_master_depth_from_device_depth;
  Rigid3d take_master_depth_from_device_depth;  // this take's own fit
  // Centre of the device's inlier joints, its depth frame (mm): where the translation difference is taken.
  Eigen::Vector3d centre_in_device_mm = Eigen::Vector3d::Zero();
  double translation_difference_mm = 0.0;         // at the centre (above)
  double rotation_difference_deg = 0.0;           // angle between the rotations
  double camera_translation_difference_mm = 0.0;  // of the camera origins (not used in the decision)
  // Statistical 1-sigma of this take's fit (bootstrap), mm and degrees.
  double translation_sigma_mm = 0.0;
  double rotation_sigma_deg = 0.0;
  // Statistical, the rig's own and the systematic floor in quadrature.
  double translation_total_sigma_mm = 0.0;
  double rotation_total_sigma_deg = 0.0;
  // difference / total sigma.
  double translation_significance = 0.0;
  double rotation_significance = 0.0;
  double joint_significance = 0.0;  // sqrt(translation_significance² + rotation_significance²)
  bool moved = false;
};

struct CalibrationCheckResult {
  std::vector<DeviceCalibrationCheck> devices;  // subordinates, session order
  bool any_moved = false;
  std::vector<std::string> warnings;  // one line each (from the take's joint calibration)

  // A table (one row per subordinate: differences, sigmas, significances) and one verdict line per
  // device, "device 'X': ok" or "device 'X': MOVED (translation 21.3 mm, 4.1 sigma)".
  std::string Report() const;
};

// Checks `streams` (one take, session order, the master first; `sets` synchronized for them) against
// `rig`, matched by serial. Errors: InvalidArgument when a device is not in the rig or the rig names a
// device that is not in the take (DeviceJointMaps); FailedPrecondition naming the device when the take
// has too few joint pairs for its own calibration. Throws std::invalid_argument when options fail
// Check().
StatusOr<CalibrationCheckResult> CheckCalibration(const RigCalibration& rig,
                                                  const std::vector<DeviceStream>& streams,
                                                  const std::vector<SyncedSet>& sets,
                                                  const CalibrationCheckOptions& options = {});

}  // namespace kinmocap
