// File: fuse_outputs.h
// -----------------------------------------------------------------------------
// The files of a fused take (docs/formats.md): fused.jsonl, fused.csv,
// angles.csv, projections.csv (the data, streamed by a FileFuseSink or written
// from a whole FuseSessionResult), sync_report.json, options.json (the
// effective options), quality.txt and quality.json (the same figures for
// programs: `kinmocap report`); and the summary `fuse` and `demo` print.
// Internal to the CLI.
//
// Example:
//   FileFuseSink sink(FuseStagedPaths(&outputs), options.zero_distortion);
//   KINMOCAP_ASSIGN_OR_RETURN(FuseSessionResult result, FuseSources(sources, rig, options, &sink));
//   KINMOCAP_RETURN_IF_ERROR(sink.Close());
//   KINMOCAP_ASSIGN_OR_RETURN(FuseOutputs files, WriteFuseOutputs(&outputs, "", result, options, {}, true));
#pragma once

#include "kinmocap/io/output_set.h"
#include "kinmocap/pipeline/fuse_stages.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

namespace kinmocap::internal {

// The final paths of a fused take's files.
struct FuseOutputs {
  std::filesystem::path fused_jsonl, fused_csv, angles_csv, projections_csv, sync_report, options, quality,
      quality_json;
};

// The files `fuse` owns in its output folder.
inline constexpr const char* kFuseOutputNames[] = {"fused.jsonl",
                                                   "fused.csv",
                                                   "angles.csv",
                                                   "projections.csv",
                                                   "sync_report.json",
                                                   "options.json",
                                                   "quality.txt",
                                                   "quality.json"};

// Where a FileFuseSink writes fuse's four data files in the output set.
FileFuseSink::Paths FuseStagedPaths(OutputSet* outputs);

// Stages fuse's outputs in `sub` of the output set; returns their final paths. `streamed`: the four data
// files (fused.jsonl, fused.csv, angles.csv, projections.csv) were already written by a FileFuseSink on
// FuseStagedPaths, only the reports are written here. `extra_options` lead options.json.
StatusOr<FuseOutputs> WriteFuseOutputs(OutputSet* outputs,
                                       const std::filesystem::path& sub,
                                       const FuseSessionResult& result,
                                       const FuseSessionOptions& options,
                                       const nlohmann::ordered_json& extra_options,
                                       bool streamed = false);

// What `fuse` prints: sets, per device frames and joints, people, the filter, confidence levels,
// quality without ground truth, warnings.
std::string FormatFuseSummary(const FuseSessionResult& result);

}  // namespace kinmocap::internal
