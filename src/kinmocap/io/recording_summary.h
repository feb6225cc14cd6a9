// File: recording_summary.h
// -----------------------------------------------------------------------------
// The text and JSON of `kinmocap info FILE.mkv`: formats a RecordingSummary, which the recording
// reader makes (SummarizeRecording, io/mkv_reader.h: header + a scan of every block's header). The
// reader returns data; this unit only formats it (docs/formats.md, "kinmocap info FILE.mkv").
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(RecordingSummary summary, SummarizeRecording("master.mkv"));
//   std::cout << (json ? RecordingSummaryToJson(summary) + "\n" : FormatRecordingSummary(summary));
#pragma once

#include "kinmocap/io/mkv_reader.h"

#include <string>

namespace kinmocap {

// Readable multi-line text (device, role, delays, modes, duration, per-track counts and times,
// intrinsics, warnings).
std::string FormatRecordingSummary(const RecordingSummary& summary);
// The same as one JSON object (docs/formats.md, "kinmocap info FILE.mkv", lists its keys); times in µs,
// delays in µs.
std::string RecordingSummaryToJson(const RecordingSummary& summary);

}  // namespace kinmocap
