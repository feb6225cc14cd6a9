// File: live_fusion.h
// -----------------------------------------------------------------------------
// The fusion of a live stream, one synchronized set at a time, causally: what
// `capture` runs on each set the OnlineSynchronizer (sync/online_synchronizer.h)
// lets go, and what `replay` runs on the same sets read back from the session.
// The same stages as the offline fuse (pipeline/fuse_stages.h): each device's
// frame corrected by its DeviceJointMap, robust fusion (or the paper's rule),
// the causal temporal filter (LiveFusedStreamFilterOptions, lag compensated),
// then joint and clinical angles and 2-D projections.
//
// Deterministic: the same sets in the same order give bit-identical fused
// frames, which is how replay equals the live output.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<LiveFusion> fusion, LiveFusion::Create(devices, rig,
//   LiveFuseOptions())); const LiveFusion::Output& out = fusion->Fuse(set.timestamp_us, set.BodyFrames());
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/filter/temporal_filter.h"
#include "kinmocap/fusion/robust_fusion.h"
#include "kinmocap/io/tables.h"
#include "kinmocap/model/fused_body.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/util/status.h"

#include <cstdint>
#include <memory>
#include <vector>

namespace kinmocap {

// FuseSessionOptions for a live stream: kinmocap's robust fusion, then the causal filter with
// LiveFusedStreamFilterOptions().
FuseSessionOptions LiveFuseOptions();

class LiveFusion {
 public:
  struct Output {
    FusedFrame fused;
    std::vector<AngleRow> angles;            // one per body
    std::vector<ProjectionRow> projections;  // one per body; none without the master's colour intrinsics
  };

  // `devices`: session order. Errors: a device missing from the calibration, options.causal_filter false
  // (a live stream cannot look ahead), more than kMaxDevices devices.
  static StatusOr<std::unique_ptr<LiveFusion>> Create(const std::vector<DeviceInfo>& devices,
                                                      const RigCalibration& rig,
                                                      const FuseSessionOptions& options);
  ~LiveFusion();

  // Fuses one set (`frames`: per device, nullptr where missing; as the devices delivered them). The
  // output is valid until the next call.
  const Output& Fuse(std::int64_t timestamp_us, const std::vector<const BodyFrame*>& frames);

  // Each device's DeviceJointMap and master_color_from_device_depth (session order), and the frames of the
  // last Fuse call as fusion used them (corrected by their maps; nullptr where missing; valid until the next
  // call): what a consumer scoring the same sets (the cross-device residual) needs, without correcting them
  // again.
  const std::vector<DeviceJointMap>& maps() const;
  const std::vector<Rigid3d>& transforms() const;
  const std::vector<const BodyFrame*>& corrected_frames() const;

  const RobustFusionStats& robust_stats() const;
  const TemporalFilterSummary& filter_summary() const;
  std::int64_t sets() const { return sets_; }

 private:
  struct Impl;
  explicit LiveFusion(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  std::int64_t sets_ = 0;
};

}  // namespace kinmocap
