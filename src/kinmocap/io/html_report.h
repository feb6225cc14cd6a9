// File: html_report.h
// -----------------------------------------------------------------------------
// The visual report of a fused take (`kinmocap report`, docs/formats.md "Visual
// report (report.html)"): one self-contained HTML page — inline CSS, inline SVG
// plots (io/svg_plot.h), no script library and no external URL — for a person
// who would rather look than read. It opens with a summary table (take length,
// devices, people, frames, fused coverage, sync residual, quality numbers),
// then one <figure class="plot" id="..."> per plot, each with one inline <svg>
// and a <figcaption> saying in plain words what it shows:
//   angles-*      joint angles over time (angles.csv: the ISB clinical angles and
//                 the paper's A-L, a few grouped plots, left and right together)
//   coverage      per device, whether it had a frame in each synchronized set
//                 (fused.jsonl devices_present), and whether a body was fused
//   confidence    per device, the share of the followed person's 32 joints it
//                 contributed; the fused joints' confidence levels
//   residuals, residuals-groups  the calibration residual per device and per joint
//                 group (quality.json)
//   sync-offsets, sync-frames    the clock offset per device and its frames
//                 matched / dropped / unmatched (sync_report.json)
//   bones-*       bone lengths over time per bone (the fused positions of the
//                 followed person, skeleton/joints.h Bones())
// The "followed person" is the person id in the most fused frames.
//
// Reading is split from building: the Parse* functions turn the files' text into
// the structs below (errors name the file, line or key), FusedTimelineBuilder
// takes the fused stream one frame at a time (memory: a few hundred bytes per
// frame), and BuildHtmlReport makes the page from the structs alone (no file
// access). A missing input leaves its plots with a "no data" note.
//
// Example:
//   FusedTimelineBuilder timeline(serials);
//   for (const FusedFrame& frame : frames) timeline.Add(frame);
//   ReportInput input;
//   input.title = "take 3";
//   input.fused = timeline.Finish();
//   KINMOCAP_ASSIGN_OR_RETURN(input.angles, ParseAnglesCsv(angles_text, "take3/angles.csv"));
//   const HtmlReport report = BuildHtmlReport(input, {});  // report.html: the page
#pragma once

#include "kinmocap/model/fused_body.h"
#include "kinmocap/skeleton/joints.h"
#include "kinmocap/util/status.h"

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace kinmocap {

// --- inputs

// angles.csv (io/tables.h): the angle columns after timestamp_us and person_id.
struct AnglesTable {
  std::vector<std::string> columns;         // e.g. "A_right_elbow", "knee_flexion_left"
  std::vector<std::int64_t> timestamp_us;   // per row
  std::vector<std::uint32_t> person_id;     // per row
  std::vector<std::vector<double>> values;  // [column][row], degrees; NaN: undefined (empty cell)
};
// kInvalidArgument naming `name`, the line and the column, e.g. "angles.csv:17: column knee_flexion_left:
// expected a number, got 'x'"; the header must start with timestamp_us,person_id.
StatusOr<AnglesTable> ParseAnglesCsv(std::string_view text, std::string_view name);

// sync_report.json (io/tables.h SyncReportToJson).
struct SyncReportDevice {
  std::string serial;
  std::int64_t frames = 0, frames_matched = 0, frames_dropped = 0, frames_unmatched = 0,
               frames_out_of_order = 0;
  std::int64_t clock_offset_us = 0;  // applied to the device's timestamps (0: none)
};
struct SyncReportData {
  std::int64_t sets_made = 0, sets_with_all_devices = 0, max_residual_us = 0;
  std::string clock_method;
  std::vector<std::string> clock_lines, warnings;
  std::vector<SyncReportDevice> devices;
};
// kInvalidArgument naming `name` and the key, e.g. "sync_report.json: devices[1].frames_dropped: expected
// an integer".
StatusOr<SyncReportData> ParseSyncReportJson(std::string_view text, std::string_view name);

// quality.json (io/tables.h QualityReportToJson): the figures of quality.txt.
struct ReportResidual {
  int device = 0;  // compared with the reference device
  std::int64_t samples = 0;
  double rms_mm = 0, mean_mm = 0, median_mm = 0, max_mm = 0;
  int sets_used = 0, sets_mirror_swapped = 0;
  std::vector<std::pair<std::string, double>> group_median_mm;  // joint group name, median (mm)
};
struct ReportStreamQuality {
  std::string name;  // "device 0", "fused"
  std::int64_t frames = 0, frames_with_body = 0;
  double fraction_medium = 0;
  int bones_used = 0;
  double bone_cv_mean = 0, bone_cv_median = 0;
  std::int64_t jitter_samples = 0;
  double jitter_mean_mm_per_frame2 = 0, jitter_median_mm_per_frame2 = 0;
};
struct ReportQuality {
  int reference_device = 0;
  int sets_evaluated = 0;
  std::vector<ReportResidual> residuals;     // one per device but the reference
  std::vector<ReportStreamQuality> devices;  // per device
  std::optional<ReportStreamQuality> fused;
};
StatusOr<ReportQuality> ParseQualityJson(std::string_view text, std::string_view name);

// One person of the fused stream, frame by frame (only the frames the person is in).
struct FusedPersonTrack {
  std::uint32_t person_id = 0;
  std::vector<std::size_t> frame;  // index into FusedTimeline::timestamp_us
  std::vector<std::array<std::uint8_t, kNumConfidenceLevels>> joints_by_confidence;
  std::vector<std::uint8_t> joints_from_device;  // [k * devices + d]: joints device d contributed
  std::vector<std::array<float, kNumJoints - 1>> bone_length_mm;  // Bones() order; NaN: an end too weak
};

// The fused stream reduced to what the report plots.
struct FusedTimeline {
  std::vector<std::string> device_serials;
  std::vector<std::int64_t> timestamp_us;      // per fused frame
  std::vector<std::uint32_t> devices_present;  // per fused frame, bit d: device d had a frame
  std::vector<std::uint8_t> bodies;            // per fused frame, fused bodies (at most 255 counted)
  std::vector<FusedPersonTrack> people;        // by person id

  // The person in the most frames (the lowest id among equals); nullptr without people.
  const FusedPersonTrack* FollowedPerson() const;
};

struct FusedTimelineOptions {
  // Bone lengths use joints of at least this confidence (both ends): LOW..HIGH.
  Confidence bone_min_confidence = Confidence::kMedium;

  void Check() const;
};

// Collects a fused stream's frames in time order.
class FusedTimelineBuilder {
 public:
  explicit FusedTimelineBuilder(std::vector<std::string> device_serials,
                                const FusedTimelineOptions& options = {});
  void Add(const FusedFrame& frame);
  FusedTimeline Finish();

 private:
  FusedTimelineOptions options_;
  FusedTimeline timeline_;
  std::map<std::uint32_t, FusedPersonTrack> people_;
};

struct ReportInput {
  std::string title;                     // e.g. the take folder's name
  std::optional<FusedTimeline> fused;    // fused.jsonl
  std::optional<AnglesTable> angles;     // angles.csv
  std::optional<SyncReportData> sync;    // sync_report.json
  std::optional<ReportQuality> quality;  // quality.json
  std::vector<std::string> notes;        // shown under the summary (e.g. a missing file)
};

// --- the page

struct HtmlReportOptions {
  int plot_width_px = 760;        // >= 300
  std::size_t max_points = 1200;  // per series of a line plot (io/svg_plot.h DownsampleMinMax); >= 3
  std::size_t max_cells = 400;    // per heat-strip row; >= 1
  // Consecutive samples of a series farther apart than this many median steps are a gap in its line.
  double gap_factor = 3.0;  // > 1

  void Check() const;  // throws std::invalid_argument
};

struct HtmlReport {
  std::string html;                     // the whole page
  std::vector<std::string> figure_ids;  // in page order
};

// The page (see the top of this file). Throws std::invalid_argument when the options fail Check().
HtmlReport BuildHtmlReport(const ReportInput& input, const HtmlReportOptions& options);

}  // namespace kinmocap
