// File: depth_offset_refinement.h
// -----------------------------------------------------------------------------
// Joint refinement of a rig's joint-based extrinsics together with one depth offset per device
// along that device's viewing rays.
//
// Why: a time-of-flight camera's depth has a per-device systematic error along the ray (Microsoft's
// Azure Kinect spec: < 11 mm + 0.1 % of the distance), and k4abt infers joints from the visible
// surface, so every device reports the body displaced along its own rays: q = P + b_d · P/|P| for a
// joint at P in the device's depth frame. A rigid fit between two devices absorbs b_0·ray_0 −
// b_d·ray_d into the translation — about 26 mm for two devices 120° apart and a common 15 mm bias.
// Where the rays to the person change direction over the take (the person walks through the
// capture volume) the offsets are observable and are estimated with all transforms, as a bundle
// adjustment (Triggs et al., "Bundle Adjustment — A Modern Synthesis", 2000) over the true joint
// positions X_k (one per synchronized set and master joint seen by the master and >= 1 subordinate):
//
//   min  Σ_k [ ρ(|q_0k − f(X_k, b_0)|²) + Σ_d ρ(|q_dk − f(T_d⁻¹ X_k, b_d)|²) ],  f(P, b) = P + b P/|P|,
//
// over X_k, T_d = master_depth_from_device_depth of every subordinate and b_d of every device (the
// master's b_0 included); ρ is the Huber loss; solved with Ceres (Schur elimination of the X_k).
// The residuals are in each device's measurement space: a fit of transformed points (R (q − b û) + t
// against the master's) would shrink the point clouds towards their cameras to shrink the noise,
// biasing every b by ≈ +3 mm. The offset model is the time-of-flight depth-offset model of Fuchs &
// Hirzinger ("Extrinsic and depth calibration of ToF cameras", CVPR 2008) with one constant per
// device. Where the person stays in one place the offsets are not separable from the translations and
// from a constant bias of every joint.
//
// Offsets by evidence (issue 13 item 2): a prior N(offset_prior_mean_mm, offset_prior_sigma_mm²) on
// every b_d, combined with the data's estimate b_ML and its covariance C as two Gaussian measurements
// (the Laplace approximation of the MAP; Bishop, "Pattern Recognition and Machine Learning" §2.3.3/4.4):
// posterior mean μ + S (C + S)⁻¹ (b_ML − μ), covariance S − S (C + S)⁻¹ S, S = σ² I. C is the offsets'
// block of the inverse reduced information (X_k eliminated by Schur complement, the poses and per-joint
// biases marginalized), scaled by the residual variance and the temporal correlation of the joint
// errors, plus the persistent errors (persistent_error_fraction). Three choices make C honest:
//   - the per-joint biases get a wide prior (map_bias_prior_mm, 100 mm: the tracker's per-joint errors
//     reach tens of mm down the limbs) so that a constant offset, which on a static take is a constant
//     displacement of every joint, is absorbed by them: a standing take's data 1-sigma is then hundreds
//     of mm (none of the information the body's shape seemed to give, which systematic per-joint errors
//     corrupt), while a walk keeps ≈ 2-3 mm (the rays to every joint change direction);
//   - observations are weighted by the inverse of their joint's expected error (trunk 1, hands and feet
//     1/3.7; weight_joints_by_expected_error);
//   - a part of every joint's error persists through the take (the tracker's pose-dependent errors,
//     repeated with the poses): the data's 1-sigma cannot fall below f σ / s (persistent_error_fraction).
//     Without it, squats or arm raises in place gave data 1-sigmas of 8-13 mm against true errors of
//     15-35 mm, and the posterior made their calibration worse than the rigid fit (bench-accuracy
//     paper_phases 15 -> 48 mm, fast_squats 24 -> 56 mm).
// Two stages: where every data 1-sigma is at most the prior's, the offsets are held at the posterior
// and the bundle adjustment refits the transforms; otherwise the take does not observe them, the
// posterior stays near the prior mean and each transform is the rigid fit of the pairs with the offsets
// removed (as repeatable take to take as the rigid fit). Prior: −20 ± 15 mm, the ray bias k4abt shows on real
// two-device takes (surface bias 20 ± 15 mm towards the camera, docs/simulator.md §4.5, plus the
// time-of-flight systematic error < 11 mm + 0.1 % of the distance, Microsoft's Azure Kinect DK hardware
// specification). offset_prior_sigma_mm = 0 restores the data's estimate behind the 2 mm gate.
//
// Example:
//   std::vector<DeviceJointPairs> pairs = ...;            // the pairs of the rigid calibration
//   DepthOffsetResult r = RefineWithDepthOffsets(pairs, DepthOffsetOptions{});
//   if (r.solved) use(r.master_depth_from_device_depth, r.offset_mm);  // r.offsets_observed: from the data
#pragma once

#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/skeleton/rigid.h"

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace kinmocap {

struct DepthOffsetOptions {
  // Pairs of the frames the rigid fit accepted are used when their rigid residual is below this, mm;
  // > 0 (wider than the rigid fit's inlier threshold: the offsets change residuals by 10-30 mm).
  double outlier_threshold_mm = 100.0;
  // Huber loss scale on the 3-D residual, mm; > 0.
  double huber_loss_mm = 40.0;
  // Offsets with a data 1-σ above this are "not observable": the result is not well conditioned (the
  // gate without a prior; with one, informative only), mm; > 0.
  double max_offset_sigma_mm = 2.0;
  // An estimated offset larger than this in magnitude is implausible (the spec's 11 mm plus a few
  // cm of surface bias): the result is flagged, mm; > 0.
  double max_offset_mm = 60.0;
  // Joint errors of one tracker are correlated over consecutive frames; the covariance of the fit
  // is inflated by this factor (frames per independent error sample; divided by the subsampling
  // stride of max_sets, at least 1) before the σ test; >= 1.
  double correlated_frames = 10.0;
  // Per device and joint, a constant bias vector (device frame) is estimated too, with a zero-mean
  // prior of this std (mm) against joint errors of assumed_joint_error_mm: k4abt's model error differs
  // between views, and a constant per-joint bias otherwise leaks into the offsets through the body's
  // shape (e.g. head joints biased up, feet down look like a depth offset). The bias belongs to the
  // physical joint: in a set where most devices are mirror-paired with the master, the master is
  // taken to be the swapped one (it sees the person's back), and its joint j is the physical
  // JointMirror(j). 0 = no per-joint biases.
  // >= 0, > 0.
  double per_joint_bias_prior_mm = 10.0;
  double assumed_joint_error_mm = 15.0;
  // At most this many synchronized sets, evenly spread over the take, enter the refinement (the
  // cost of the bundle adjustment grows with it; 450 keeps 3,000 sets under 1 s); >= 10.
  int max_sets = 450;
  // Ceres iterations; >= 1.
  int max_iterations = 100;
  // Weight each observation by the inverse of its joint's expected cross-device error (trunk 1, limbs
  // up to 1/3.7 at the hands and feet; see ExpectedErrorFactor in the .cc): the tracker's errors grow
  // down the limbs, and unweighted the hands and feet dominate the fit.
  bool weight_joints_by_expected_error = true;
  // Prior on every device's offset b_d (MAP, see above): mean and 1-sigma, mm. The data's estimate
  // (b_ML, with its covariance C) is combined with it as two Gaussian measurements, the posterior
  // b = (C⁻¹ + I/σ²)⁻¹ (C⁻¹ b_ML + μ/σ²), and every transform is refit with the offsets held there.
  // 0 = no prior: the data's estimate alone, used only when well conditioned (the old gate).
  // Any, >= 0.
  double offset_prior_mean_mm = -20.0;
  double offset_prior_sigma_mm = 15.0;
  // With the prior, the per-joint bias prior (mm, > 0) replacing per_joint_bias_prior_mm: wide, as the
  // tracker's real per-joint errors (tens of mm down the limbs), so that a constant bias per joint can
  // absorb what a constant offset does on a take where the rays do not change (the person stays in
  // place): there the data carry no information on the offsets and the prior holds them; on a walk
  // the rays to every joint change direction and the offsets stay observable.
  double map_bias_prior_mm = 100.0;
  // With the prior: the persistent part of the joint errors, as a fraction f of the residual 1-sigma σ,
  // in [0, 1]. The tracker's pose-dependent errors persist through a take that repeats its poses, so
  // the m residuals do not average them: they add S⁻¹ · (f σ)² · m to the data's covariance (S: the
  // reduced information), i.e. a 1-sigma of f σ / s per offset, where s is the RMS displacement one mm of
  // offset leaves in the residuals after the transforms and per-joint biases absorbed what they can
  // (s ≈ 0.05 on the 1 m walk circle, 0.004 on squats or arm raises in place, 0.0001 standing).
  double persistent_error_fraction = 0.025;
  // With the prior: the transforms are the rigid fit of the pairs with the posterior offsets removed
  // (inliers within rigid_refit_inlier_mm, > 0), not the bundle adjustment's (false).
  bool rigid_refit = true;
  double rigid_refit_inlier_mm = 50.0;

  void Check() const;
};

// The inlier joint pairs of one subordinate under its rigid calibration.
struct DeviceJointPairs {
  int device = 0;                              // index in the session, >= 1
  Rigid3d master_depth_from_device_depth;      // the rigid estimate (start of the refinement)
  std::vector<Eigen::Vector3d> device_points;  // in the device's depth frame, mm
  std::vector<Eigen::Vector3d> master_points;  // the same joints seen by the master, mm
  // Per pair: the master observation, key = set index · kNumJoints + master joint (>= 0; the same key
  // in two entries = the same master joint in the same set, with the same master point). The pairs of
  // one set are contiguous.
  std::vector<std::int64_t> keys;
  // Per pair: the device's skeleton was paired mirror-swapped (master joint j <-> device joint
  // JointMirror(j)). Used to tell, per set, which physical joint a key is (see per_joint_bias_prior_mm).
  std::vector<bool> mirrored;
};

struct DepthOffsetResult {
  bool solved = false;            // Ceres returned a usable solution
  bool well_conditioned = false;  // solved, every σ <= max_offset_sigma_mm and |b| <= max_offset_mm
  // Indexed by session device (size = 1 + the largest device index of the input); [0] = master.
  std::vector<Rigid3d> master_depth_from_device_depth;  // identity for the master
  std::vector<double> offset_mm;        // b_d: positive = the device reports joints farther than they are
  std::vector<double> offset_sigma_mm;  // its 1-sigma (the posterior's where a prior is used)
  // The data alone (maximum likelihood) and its 1-sigma; with a prior, offset_mm is the posterior.
  std::vector<double> offset_data_mm;
  std::vector<double> offset_data_sigma_mm;
  bool prior_used = false;  // offset_prior_sigma_mm > 0: the posterior is in offset_mm
  // With the prior: every offset's data 1-sigma <= the prior's (else the posterior stays near the prior
  // mean and the transforms are rigid fits of the shifted pairs).
  bool offsets_observed = false;
  std::vector<double> residual_rms_mm;  // per subordinate, over its pairs, after the refinement
  std::vector<double> residual_median_mm;
  std::string report;  // one line: why not well conditioned, or the solver's brief report
};

// Refines every subordinate's transform with per-device depth offsets (see above). `pairs` holds one
// entry per calibrated subordinate. Throws std::invalid_argument when options fail Check(), a device
// index is < 1 or repeats, an entry's lists differ in size, or one key has two master points.
DepthOffsetResult RefineWithDepthOffsets(const std::vector<DeviceJointPairs>& pairs,
                                         const DepthOffsetOptions& options);

// RemoveDepthOffset (the reported q = P (1 + b/|P|) for the true P, so P = q (1 − b/|q|)) is defined
// once, in model/rig_calibration.h, next to the DeviceJointMap that applies it for every consumer.

}  // namespace kinmocap
