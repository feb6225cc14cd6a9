// File: joint_calibration.h
// -----------------------------------------------------------------------------
// Extrinsic calibration of a rig from the body-tracking joints themselves: for
// every subordinate, one rigid transform master_depth_from_device_depth
// estimated ONCE over all synchronized sets (not per frame, docs/azure-kinect.md P2)
// from the joints that are at least MEDIUM on both devices, robust to outlier
// joints, to a wrong body and to left/right-swapped skeletons.
//
// Method (per subordinate d, master = device 0):
//   1. Pairs. In every set holding both devices, the master body with the most joints at
//      min_confidence (ties: lowest index) is paired with every body of device d, each under two
//      labelings: direct (joint j <-> joint j) and mirror-swapped (master joint j <-> device joint
//      JointMirror(j), i.e. MirrorSwapBody): the tracker swaps left and right when the person
//      faces away (P12), and a device that sees only the person's back does so in every frame
//      (issue 6 §2), so neither labeling can be assumed. A pair is kept when both joints have at
//      least min_confidence.
//   2. Frame-level RANSAC (Fischler & Bolles 1981). A hypothesis is the least-squares fit of one
//      sampled frame's pairs under one (body, labeling) candidate (Arun et al. 1987, see kabsch.h).
//      It is scored with the MSAC cost (Torr & Zisserman 2000) over up to max_scoring_frames frames,
//      each frame taking its best candidate (body and labeling); a new best hypothesis is refined
//      on its inliers (locally optimized RANSAC, Chum et al. 2003). The number of iterations adapts
//      to the fraction of good frames (ransac_confidence), between the min and max options.
//   3. Refit. On all frames: each frame takes its best candidate under the current estimate;
//      pairs with a residual above inlier_threshold_mm are rejected, and a frame whose best
//      candidate has fewer than min_frame_inlier_fraction of its pairs as inliers is rejected
//      whole (e.g. the wrong person, or a swapped frame when mirrored labelings are off); the
//      transform is refit on the remaining pairs, repeated until the inlier set is stable.
//   4. Depth offsets (depth_offset_refinement.h; depth_offsets = kAuto by default). Each device reports
//      joints displaced along its own viewing rays (time-of-flight systematic error + surface bias,
//      10-30 mm), which a rigid fit turns into translation error. With the pairs of the accepted
//      frames (within depth_offset.outlier_threshold_mm of the stage-3 fit), one offset per device is
//      estimated jointly with all transforms, as the posterior of a prior (−20 ± 15 mm) and the take's
//      evidence (depth_offset_refinement.h): a walk through the capture volume moves the offsets to
//      what the data say and the bundle adjustment gives the transforms; a take that does not observe
//      them (the person stays in place: data 1-sigma, persistent errors included, above the prior's)
//      keeps them near the prior mean, the transforms are rigid fits of the shifted pairs, and a
//      warning says so. The master's offset is estimated too: fusion removes every device's offset
//      before transforming (model/rig_calibration.h DeviceJointMap).
//
// master_color_from_master_depth comes from the master's factory calibration
// (streams[0].info.calibration) when present, else identity with a warning in the summary.
//
// Example:
//   SyncResult sync = Synchronize(streams, SyncOptions{});
//   JointCalibrationSummary summary;
//   StatusOr<RigCalibration> rig = CalibrateFromJoints(streams, sync.sets, JointCalibrationOptions{},
//   &summary); if (!rig.ok()) return rig.status();  // e.g. too few MEDIUM pairs for a device std::cout <<
//   rig->devices[1].residual_rms_mm << " mm over " << rig->devices[1].joint_pairs_used << " pairs\n";
#pragma once

#include "kinmocap/calib/depth_offset_refinement.h"
#include "kinmocap/camera/device.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/model/synced_set.h"
#include "kinmocap/skeleton/joints.h"
#include "kinmocap/util/status.h"

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

// Stage 4 (depth_offset_refinement.h): per-device depth offsets along the viewing rays.
enum class DepthOffsetMode {
  kAuto,  // the posterior with the prior (near the prior where the take does not observe them, warning)
  kOn,    // always estimated (even when poorly conditioned)
  kOff,   // never: the rigid fit of stage 3
};
// "auto", "on", "off" (the `calibrate --depth-offsets` values) and back; nullopt for another name.
std::string_view DepthOffsetModeName(DepthOffsetMode mode);
std::optional<DepthOffsetMode> DepthOffsetModeFromName(std::string_view name);

struct JointCalibrationOptions {
  // Lowest confidence a joint needs on both devices to form a pair; LOW..HIGH. MEDIUM = observed
  // (LOW joints are predicted, P14: HIGH is never emitted).
  Confidence min_confidence = Confidence::kMedium;
  // A pair whose residual under the estimate exceeds this is an outlier, mm; > 0. Cross-device
  // joint disagreement of k4abt is typically 10-40 mm.
  double inlier_threshold_mm = 50.0;
  // A frame is rejected whole when fewer than this fraction of its pairs are inliers; 0..1.
  double min_frame_inlier_fraction = 0.5;
  // RANSAC iterations (sampled frames; each tries every body and labeling of the frame): adaptive
  // between min and max; 1 <= min <= max.
  int ransac_min_iterations = 30;
  int ransac_max_iterations = 300;
  // Probability of having sampled at least one good frame before stopping; 0 < p < 1.
  double ransac_confidence = 0.999;
  // RANSAC scores hypotheses on at most this many frames, evenly spread over the take (the final
  // refit always uses all frames); >= 1.
  int max_scoring_frames = 500;
  // A frame can seed a hypothesis when a candidate has at least this many pairs; >= 3.
  int min_pairs_per_hypothesis = 6;
  // Maximum refit rounds after RANSAC (stops earlier when the inlier set is stable); >= 1.
  int refit_iterations = 20;
  // Needed per subordinate, else FailedPrecondition: inlier pairs and frames contributing; >= 3, >= 1.
  int min_joint_pairs = 100;
  int min_frames = 10;
  // ... and the frames contributing must be at least this fraction of the frames with pairs, else
  // FailedPrecondition (a transform that explains only a few frames is a coincidence, e.g. a
  // different person); 0..1.
  double min_used_frame_fraction = 0.25;
  // Try the mirror-swapped labeling of the subordinate's skeleton in every frame (see above).
  bool consider_mirrored_labelings = true;
  // Seed of the RANSAC sampling; -1 = nondeterministic.
  int random_seed = 0;
  // Stage 4: depth offsets and their options.
  DepthOffsetMode depth_offsets = DepthOffsetMode::kAuto;
  DepthOffsetOptions depth_offset;

  void Check() const;
};

struct JointCalibrationDeviceSummary {
  std::string serial;
  int sets_with_master = 0;      // synchronized sets holding this device and the master
  int frames_with_pairs = 0;     // of them, sets with at least 3 pairs in some candidate
  int candidate_pairs = 0;       // pairs found: per such set, the most of any candidate
  int ransac_iterations = 0;     // frames sampled
  int frames_used = 0;           // frames contributing inliers to the final fit
  int frames_mirrored = 0;       // of them, frames fit with the mirror-swapped labeling
  int frames_rejected = 0;       // frames with pairs that were rejected whole
  int joint_pairs_used = 0;      // inlier pairs of the final fit
  int joint_pairs_rejected = 0;  // candidate_pairs - joint_pairs_used
  double residual_rms_mm = 0.0;  // over the inlier pairs (after stage 4: over its pairs, offsets removed)
  double residual_median_mm = 0.0;
  double depth_offset_mm = 0.0;        // stage 4 estimate (also when not used, see depth_offsets_estimated)
  double depth_offset_sigma_mm = 0.0;  // its 1-sigma uncertainty (the posterior's, with the prior)
  double depth_offset_data_mm = 0.0;   // the take's data alone (maximum likelihood) and its 1-sigma
  double depth_offset_data_sigma_mm = 0.0;
  bool ok = false;  // this device was calibrated
};

struct JointCalibrationSummary {
  std::vector<JointCalibrationDeviceSummary> devices;  // session order; [0] is the master
  std::vector<std::string> warnings;                   // one line each
  bool depth_offsets_estimated = false;                // stage 4 ran and its result is in the rig
  std::string depth_offset_report;                     // stage 4: why not used, or the solver's report
};

// Stage 1's choice of the master body in one set: the body with the most joints at min_confidence (ties:
// the lowest index); -1 when no body has such a joint. Exposed so that checks of a calibration
// (calib/calibration_check.h) pair the same bodies.
int PickMasterBody(const BodyFrame& frame, Confidence min_confidence);

// Calibrates every device of `streams` against device 0 (the master) from the joint pairs of
// `sets` (as made by Synchronize for these streams). Returns the rig with, per subordinate,
// master_depth_from_device_depth, residual RMS / median over the inlier pairs, frames and pairs
// used and rejected, method "joints"; the master gets identity and method "identity".
// Errors: FailedPrecondition naming the device (index and serial) when it has too few pairs —
// how many MEDIUM pairs (in how many frames) were found and how many are needed — before or after
// outlier rejection. Throws std::invalid_argument when options fail Check(), streams is empty, a
// set's device count differs from streams.size() or a frame index is out of range.
// `summary` (optional) is filled as far as the calibration got, also on error.
StatusOr<RigCalibration> CalibrateFromJoints(const std::vector<DeviceStream>& streams,
                                             const std::vector<SyncedSet>& sets,
                                             const JointCalibrationOptions& options,
                                             JointCalibrationSummary* summary = nullptr);

}  // namespace kinmocap
