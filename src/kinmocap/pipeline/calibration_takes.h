// File: calibration_takes.h
// -----------------------------------------------------------------------------
// A rig from several takes, and a take checked against a rig (`kinmocap calibrate TAKE_A/ TAKE_B/`,
// `kinmocap check-calibration`), with the bounded memory of CalibrateSources (pipeline/fuse_stages.h).
//
// CalibrateTakes fits ONE rig to the joint pairs of all takes together:
//   1. every take is synchronized on its own (its own clock offsets, pipeline/session.h);
//   2. the takes must hold the same devices (matched by serial) with the same master;
//   3. at most kMaxCalibrationSets sets over all takes together are used (every k-th set of every take
//      when there are more); only their frames are read;
//   4. the takes' frames are concatenated per device (later takes shifted in time after earlier ones)
//      and their sets renumbered, so a set never mixes takes, and one CalibrateSynchronized runs over
//      all of them (one robust fit per device, depth offsets from all takes, hold-out over all sets).
// One take is exactly CalibrateSources.
//
// CheckCalibrationSources reads one take the same way and runs calib/calibration_check.h against a rig.
//
// Example:
//   std::vector<CalibrationTake> takes;
//   for (const auto& [name, paths] : folders) {
//     KINMOCAP_ASSIGN_OR_RETURN(SessionSources sources, OpenSessionSources(paths));
//     takes.push_back({name, std::move(sources)});
//   }
//   KINMOCAP_ASSIGN_OR_RETURN(CalibrateTakesResult result, CalibrateTakes(takes, CalibrateSessionOptions()));
//   WriteRigCalibration("calib.json", result.calibration.rig);
#pragma once

#include "kinmocap/calib/calibration_check.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/pipeline/fuse_stages.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/util/status.h"

#include <cstddef>
#include <string>
#include <vector>

namespace kinmocap {

struct CalibrationTake {
  std::string name;  // for messages and the summary, e.g. the take's folder
  SessionSources sources;
};

struct TakeSetsUsed {
  std::string name;
  std::size_t sets = 0;       // synchronized sets of the take
  std::size_t sets_used = 0;  // of them, used by the calibration (fit and hold-out)
};

struct CalibrateTakesResult {
  // The rig, the joint calibration's summary and the hold-out residual over all takes; sync holds the
  // sets used (renumbered into the concatenated streams) with every take's clock lines.
  CalibrateSessionResult calibration;
  std::vector<TakeSetsUsed> takes;  // as given
  // "used N of M synchronized sets (every k-th)" when the takes were subsampled, else empty.
  std::string note;
};

// One rig from all `takes` (at least one; see above). Errors name the take: InvalidArgument when a take
// misses a device of the first take, has one it lacks, or another master; a take's own errors
// (synchronization, reading) are prefixed with "take '<name>': ". The calibration's errors as
// CalibrateSources'. Throws std::invalid_argument when options fail Check().
StatusOr<CalibrateTakesResult> CalibrateTakes(const std::vector<CalibrationTake>& takes,
                                              const CalibrateSessionOptions& options);

// Timelines, synchronization, at most kMaxCalibrationSets sets (every k-th of a longer take: *note, when
// not null, gets the line, else is cleared), then CheckCalibration (calib/calibration_check.h) of the take
// against `rig`.
StatusOr<CalibrationCheckResult> CheckCalibrationSources(const SessionSources& sources,
                                                         const RigCalibration& rig,
                                                         const SessionSyncOptions& sync,
                                                         const CalibrationCheckOptions& options,
                                                         std::string* note = nullptr);

}  // namespace kinmocap
