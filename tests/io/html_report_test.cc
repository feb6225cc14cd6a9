// The visual report of io/html_report.h from hand-made data: the page holds every plot id as a
// <figure class="plot"> with one inline <svg> and a <figcaption>, the summary's numbers (devices, frames,
// take length, residuals), no external reference (no "http", no <script src>, no <link>), escaped text;
// the fused timeline counts devices, confidence levels and bone lengths per frame and follows the person in
// the most frames; the readers of angles.csv, sync_report.json and quality.json parse what the writers of
// io/tables.h write and name the file, line and key on bad input; missing inputs leave "no data" plots.
#include "kinmocap/io/html_report.h"

#include "kinmocap/io/tables.h"

#include "io/quoted_after.h"

#include <cmath>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdexcept>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

using std::chrono::microseconds;
using ::testing::HasSubstr;
using ::testing::Not;

const std::vector<std::string> kAllFigures = {"angles-hip-knee",
                                              "angles-hip-ankle",
                                              "angles-arms",
                                              "angles-paper-legs",
                                              "angles-paper-arms",
                                              "coverage",
                                              "confidence",
                                              "residuals",
                                              "residuals-groups",
                                              "sync-offsets",
                                              "sync-frames",
                                              "bones-legs",
                                              "bones-arms",
                                              "bones-trunk",
                                              "bones-hands-head"};

std::size_t Count(const std::string& text, const std::string& what) {
  std::size_t count = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++count;
  return count;
}

// A body standing still: the thigh (HIP_LEFT -> KNEE_LEFT) `thigh_mm` long, every joint MEDIUM from
// devices `mask`.
FusedBody StandingBody(std::uint32_t id, float thigh_mm, std::uint32_t mask) {
  FusedBody body;
  body.person_id = id;
  for (int j = 0; j < kNumJoints; ++j) {
    body.joints[j].position_mm = Eigen::Vector3f(10.0f * j, 0.0f, 2000.0f);
    body.joints[j].confidence = Confidence::kMedium;
    body.joints[j].contributing_devices = mask;
  }
  body.joint(JointId::kKneeLeft).position_mm =
      body.joint(JointId::kHipLeft).position_mm + Eigen::Vector3f(0.0f, thigh_mm, 0.0f);
  return body;
}

// 3 devices, 90 frames at 30 Hz (3 s); person 7 in every frame, person 2 in the first 10; device 2 missing
// from frames 30..59 (and contributing nothing there); in frame 45 the left knee of person 7 is LOW.
FusedTimeline MakeTimeline() {
  FusedTimelineBuilder builder({"A1", "B2", "C<3>"});
  for (int f = 0; f < 90; ++f) {
    FusedFrame frame;
    frame.timestamp = microseconds(5'000'000 + f * 33'333);
    const bool device2 = f < 30 || f >= 60;
    frame.devices_present = device2 ? 0b111u : 0b011u;
    FusedBody body = StandingBody(7, 400.0f + (f % 2), device2 ? 0b111u : 0b011u);
    if (f == 45) body.joint(JointId::kKneeLeft).confidence = Confidence::kLow;
    frame.bodies.push_back(body);
    if (f < 10) frame.bodies.push_back(StandingBody(2, 380.0f, 0b001u));
    builder.Add(frame);
  }
  return builder.Finish();
}

std::vector<AngleRow> MakeAngleRows() {
  std::vector<AngleRow> rows;
  for (int f = 0; f < 90; ++f) {
    AngleRow row;
    row.timestamp = microseconds(5'000'000 + f * 33'333);
    row.person_id = 7;
    row.angles_deg.fill(90.0);
    row.clinical_deg.fill(10.0 + f);                   // every angle 10 + f degrees
    if (f == 20) row.clinical_deg.fill(std::nullopt);  // undefined: an empty cell
    rows.push_back(row);
  }
  return rows;
}

SyncReportData MakeSync() {
  SyncReportData sync;
  sync.sets_made = 90;
  sync.sets_with_all_devices = 60;
  sync.max_residual_us = 123;
  sync.clock_method = "constant_offset";
  for (const char* serial : {"A1", "B2", "C<3>"}) {
    SyncReportDevice& device = sync.devices.emplace_back();
    device.serial = serial;
    device.frames = device.frames_matched = 90;
  }
  sync.devices[1].clock_offset_us = -2500;
  sync.devices[2].frames_dropped = 30;
  return sync;
}

ReportQuality MakeQuality() {
  ReportQuality quality;
  for (int d = 1; d <= 2; ++d) {
    ReportResidual& r = quality.residuals.emplace_back();
    r.device = d;
    r.samples = 1000;
    r.rms_mm = 21.5 * d;
    r.median_mm = 15.25 * d;
    r.max_mm = 99.0;
    r.group_median_mm = {{"torso", 10.0 * d}, {"feet", 30.0 * d}};
  }
  quality.fused = ReportStreamQuality{"fused", 90, 90, 0.987, 31, 0.0123, 0.011, 500, 2.345, 1.5};
  return quality;
}

ReportInput FullInput() {
  ReportInput input;
  input.title = "take <1> & \"friends\"";
  input.fused = MakeTimeline();
  StatusOr<AnglesTable> angles = ParseAnglesCsv(AnglesToCsv(MakeAngleRows()), "angles.csv");
  EXPECT_TRUE(angles.ok()) << angles.status().ToString();
  if (angles.ok()) input.angles = *angles;
  input.sync = MakeSync();
  input.quality = MakeQuality();
  return input;
}

// The text of the summary cell with this id.
// (std::string::find, not std::regex: GCC 12 warns inside <regex> under the sanitizers' -O1 and -Werror.)
std::string SummaryCell(const std::string& html, const std::string& id) {
  const std::string open = "<td class=\"value\" id=\"" + id + "\">";
  const std::size_t begin = html.find(open);
  if (begin == std::string::npos) return "(no cell " + id + ")";
  const std::size_t start = begin + open.size();
  const std::size_t end = html.find('<', start);
  return end == std::string::npos || html.compare(end, 5, "</td>") != 0 ? "(no cell " + id + ")"
                                                                        : html.substr(start, end - start);
}

TEST(FusedTimeline, CountsDevicesConfidenceAndBoneLengthsPerFrame) {
  const FusedTimeline timeline = MakeTimeline();
  ASSERT_EQ(timeline.timestamp_us.size(), 90u);
  EXPECT_EQ(timeline.device_serials.size(), 3u);
  EXPECT_EQ(timeline.devices_present[29], 0b111u);
  EXPECT_EQ(timeline.devices_present[30], 0b011u);
  EXPECT_EQ(timeline.bodies[0], 2);
  EXPECT_EQ(timeline.bodies[10], 1);
  ASSERT_EQ(timeline.people.size(), 2u);
  const FusedPersonTrack* person = timeline.FollowedPerson();
  ASSERT_NE(person, nullptr);
  EXPECT_EQ(person->person_id, 7u);  // in 90 frames, person 2 in 10
  ASSERT_EQ(person->frame.size(), 90u);
  EXPECT_EQ(person->frame[89], 89u);
  // Device 2 contributed all 32 joints before frame 30, none in 30..59.
  EXPECT_EQ(person->joints_from_device[0 * 3 + 2], 32);
  EXPECT_EQ(person->joints_from_device[40 * 3 + 2], 0);
  EXPECT_EQ(person->joints_from_device[40 * 3 + 0], 32);
  EXPECT_EQ(person->joints_by_confidence[45][static_cast<int>(Confidence::kMedium)], 31);
  EXPECT_EQ(person->joints_by_confidence[45][static_cast<int>(Confidence::kLow)], 1);
  // The thigh: bone HIP_LEFT -> KNEE_LEFT.
  std::size_t thigh = 0;
  while (Bones()[thigh].child != JointId::kKneeLeft) ++thigh;
  EXPECT_FLOAT_EQ(person->bone_length_mm[0][thigh], 400.0f);
  EXPECT_FLOAT_EQ(person->bone_length_mm[1][thigh], 401.0f);
  EXPECT_TRUE(std::isnan(person->bone_length_mm[45][thigh]));  // the knee was LOW
  std::size_t shin = 0;
  while (Bones()[shin].child != JointId::kAnkleLeft) ++shin;
  EXPECT_TRUE(std::isnan(person->bone_length_mm[45][shin]));
  EXPECT_FALSE(std::isnan(person->bone_length_mm[44][shin]));
}

TEST(HtmlReport, HasEveryPlotAsAFigureWithOneSvgAndACaption) {
  const HtmlReport report = BuildHtmlReport(FullInput(), {});
  const std::string& html = report.html;
  EXPECT_EQ(report.figure_ids, kAllFigures);
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_THAT(html, HasSubstr("<meta charset=\"utf-8\">"));
  EXPECT_THAT(html, HasSubstr("<style>"));
  for (const std::string& id : kAllFigures) {
    const std::string open = "<figure class=\"plot\" id=\"" + id + "\">";
    const std::size_t begin = html.find(open);
    ASSERT_NE(begin, std::string::npos) << id;
    const std::size_t end = html.find("</figure>", begin);
    ASSERT_NE(end, std::string::npos) << id;
    const std::string figure = html.substr(begin, end - begin);
    EXPECT_EQ(Count(figure, "<svg "), 1u) << id;
    EXPECT_EQ(Count(figure, "</svg>"), 1u) << id;
    EXPECT_EQ(Count(figure, "<figcaption>"), 1u) << id;
    EXPECT_THAT(figure, Not(HasSubstr("class=\"empty\""))) << id;    // every input was given: no "no data"
    EXPECT_EQ(Count(html, "id=\"" + id + "\""), 1u) << id;           // ids are unique
    EXPECT_THAT(html, HasSubstr("<a href=\"#" + id + "\">")) << id;  // the list of plots links to it
  }
  EXPECT_EQ(Count(html, "<figure class=\"plot\""), kAllFigures.size());
}

TEST(HtmlReport, IsSelfContained) {
  const std::string html = BuildHtmlReport(FullInput(), {}).html;
  EXPECT_THAT(html, Not(HasSubstr("http")));
  EXPECT_THAT(html, Not(HasSubstr("<script")));
  EXPECT_THAT(html, Not(HasSubstr("<link")));
  EXPECT_THAT(html, Not(HasSubstr("<img")));
  EXPECT_THAT(html, Not(HasSubstr("url(")));
  EXPECT_THAT(html, Not(HasSubstr("@import")));
  EXPECT_THAT(html, HasSubstr("@media print"));
}

TEST(HtmlReport, SummaryHasTheTakesNumbers) {
  const std::string html = BuildHtmlReport(FullInput(), {}).html;
  EXPECT_EQ(SummaryCell(html, "summary-frames"), "90");
  EXPECT_EQ(SummaryCell(html, "summary-devices"), "3");
  EXPECT_EQ(SummaryCell(html, "summary-people"), "2");
  EXPECT_EQ(SummaryCell(html, "summary-length"), "3.0 s");  // 89 steps of 33.333 ms
  EXPECT_EQ(SummaryCell(html, "summary-coverage"), "100.0 %");
  EXPECT_THAT(html, HasSubstr("66.7 % have a frame of every device"));
  EXPECT_EQ(SummaryCell(html, "summary-sync-residual"), "123 µs");
  EXPECT_EQ(SummaryCell(html, "summary-residual-device1"), "21.5 mm RMS");
  EXPECT_EQ(SummaryCell(html, "summary-residual-device2"), "43.0 mm RMS");
  EXPECT_THAT(html, HasSubstr("median 30.5 mm"));
  EXPECT_EQ(SummaryCell(html, "summary-fused-medium"), "98.7 %");
  EXPECT_EQ(SummaryCell(html, "summary-bone-cv"), "0.0123");
  EXPECT_EQ(SummaryCell(html, "summary-jitter"), "2.35 mm/frame²");
  EXPECT_THAT(html, HasSubstr("plots follow person 7 (90 frames)"));
}

TEST(HtmlReport, EscapesText) {
  const std::string html = BuildHtmlReport(FullInput(), {}).html;
  EXPECT_THAT(html, HasSubstr("take &lt;1&gt; &amp; &quot;friends&quot;"));
  EXPECT_THAT(html, Not(HasSubstr("take <1>")));
  EXPECT_THAT(html, HasSubstr("C&lt;3&gt;"));  // a serial
  EXPECT_THAT(html, Not(HasSubstr("C<3>")));
}

TEST(HtmlReport, PlotsTheGivenData) {
  const std::string html = BuildHtmlReport(FullInput(), {}).html;
  // Legends name the series; the residual bars carry their values; the offset is in ms.
  EXPECT_THAT(html, HasSubstr(">knee flexion left</text>"));
  EXPECT_THAT(html, HasSubstr(">I right knee</text>"));
  EXPECT_THAT(html, HasSubstr(">hip left to knee left</text>"));
  EXPECT_THAT(html, HasSubstr(">21.5</text>"));
  EXPECT_THAT(html, HasSubstr(">-2.500</text>"));
  EXPECT_THAT(html, HasSubstr(">torso</text>"));
  // Device 2 is missing in the middle third of the take (2.97 s): its coverage row has a pale cell there.
  EXPECT_THAT(html, HasSubstr("device 2 (C&lt;3&gt;): frame, 0.99 to 1.98: 0.00"));
  // The angle undefined in row 20 breaks the ISB lines: each of their paths has a second sub-path.
  const std::size_t begin = html.find("id=\"angles-hip-knee\"");
  const std::string figure = html.substr(begin, html.find("</figure>", begin) - begin);
  int paths = 0;
  for (const std::string& d : QuotedAfter(figure, "<path d=\"")) {
    EXPECT_EQ(Count(d, "M"), 2u);
    ++paths;
  }
  EXPECT_EQ(paths, 4);
}

TEST(HtmlReport, MissingInputsLeaveNoDataPlots) {
  ReportInput input;
  input.title = "empty";
  input.notes.push_back("angles.csv is missing: its plots are empty");
  const HtmlReport report = BuildHtmlReport(input, {});
  EXPECT_EQ(report.figure_ids, kAllFigures);
  EXPECT_THAT(report.html, HasSubstr("no angles.csv"));
  EXPECT_EQ(Count(report.html, "class=\"empty\""),
            5u + 2u + 2u + 2u + 4u);  // angles, coverage, residuals, sync, bones
  EXPECT_THAT(report.html, HasSubstr("No quality.json was read"));
  EXPECT_THAT(report.html, HasSubstr("No sync_report.json was read"));
  EXPECT_THAT(report.html, HasSubstr("<li>angles.csv is missing: its plots are empty</li>"));
  // A fused stream with no body at all.
  input.fused = FusedTimelineBuilder({"A"}).Finish();
  EXPECT_EQ(BuildHtmlReport(input, {}).figure_ids, kAllFigures);
  HtmlReportOptions options;
  options.gap_factor = 0.5;
  EXPECT_THROW(BuildHtmlReport(input, options), std::invalid_argument);
}

TEST(HtmlReport, AnHourLongTakeMakesASmallPage) {
  FusedTimelineBuilder builder({"A", "B"});
  std::vector<AngleRow> rows;
  for (int f = 0; f < 108000; ++f) {  // 1 hour at 30 Hz
    FusedFrame frame;
    frame.timestamp = microseconds(f * 33'333LL);
    frame.devices_present = f % 1000 < 500 ? 0b11u : 0b01u;
    frame.bodies.push_back(StandingBody(0, 400.0f + static_cast<float>(f % 7), 0b01u));
    builder.Add(frame);
    AngleRow row;
    row.timestamp = frame.timestamp;
    row.angles_deg.fill(90.0 + f % 13);
    row.clinical_deg.fill(10.0 + f % 17);
    rows.push_back(row);
  }
  ReportInput input;
  input.fused = builder.Finish();
  StatusOr<AnglesTable> angles = ParseAnglesCsv(AnglesToCsv(rows), "angles.csv");
  ASSERT_TRUE(angles.ok()) << angles.status().ToString();
  input.angles = *angles;
  const HtmlReport report = BuildHtmlReport(input, {});
  EXPECT_LT(report.html.size(), 1'000'000u);                          // the 60 s demo: about 0.7 MB
  EXPECT_EQ(SummaryCell(report.html, "summary-length"), "3599.9 s");  // 107999 steps of 33.333 ms
}

// --- readers

TEST(ReportReaders, AnglesCsvRoundTripsAndNamesBadCells) {
  StatusOr<AnglesTable> table = ParseAnglesCsv(AnglesToCsv(MakeAngleRows()), "angles.csv");
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  ASSERT_EQ(table->columns.size(), 12u + 16u);
  EXPECT_EQ(table->columns[0], "A_right_elbow");
  EXPECT_EQ(table->timestamp_us.size(), 90u);
  EXPECT_EQ(table->timestamp_us[1], 5'033'333);
  EXPECT_EQ(table->person_id[0], 7u);
  EXPECT_DOUBLE_EQ(table->values[0][0], 90.0);
  EXPECT_DOUBLE_EQ(table->values[12][3], 13.0);
  EXPECT_TRUE(std::isnan(table->values[12][20]));  // an empty cell

  const std::string header = AnglesCsvHeader();
  const std::string good_row = "100,0" + std::string(28, ',') + "\n";
  EXPECT_TRUE(ParseAnglesCsv(header + good_row, "a.csv").ok());
  std::string bad_cell = "100,0,12.5,x" + std::string(26, ',') + "\n";
  StatusOr<AnglesTable> bad = ParseAnglesCsv(header + good_row + bad_cell, "dir/angles.csv");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().message(), "dir/angles.csv:3: column B_left_elbow: expected a number, got 'x'");
  bad = ParseAnglesCsv(header + "100,0,1\n", "angles.csv");
  EXPECT_THAT(bad.status().message(), HasSubstr("angles.csv:2: expected 30 values, got 3"));
  bad = ParseAnglesCsv(header + "1e3x,0" + std::string(28, ',') + "\n", "angles.csv");
  EXPECT_THAT(bad.status().message(), HasSubstr("angles.csv:2: column timestamp_us: expected an integer"));
  bad = ParseAnglesCsv(header + "100,-1" + std::string(28, ',') + "\n", "angles.csv");
  EXPECT_THAT(bad.status().message(), HasSubstr("column person_id"));
  EXPECT_THAT(ParseAnglesCsv("time,x\n", "angles.csv").status().message(),
              HasSubstr("angles.csv:1: expected a header starting with timestamp_us,person_id"));
  EXPECT_THAT(ParseAnglesCsv("", "angles.csv").status().message(), HasSubstr("empty"));
}

TEST(ReportReaders, SyncReportRoundTripsAndNamesBadKeys) {
  SyncReport report;
  report.sets_made = 90;
  report.sets_with_all_devices = 60;
  report.max_residual_us = 16;
  report.frames_per_device = {90, 88};
  report.frames_matched_per_device = {90, 88};
  report.frames_dropped_per_device = {0, 2};
  ClockAlignmentReport clock;
  clock.method = "motion";
  clock.clock_offset_us = {0, 1234};
  clock.lines = {"device 1: ..."};
  StatusOr<SyncReportData> sync =
      ParseSyncReportJson(SyncReportToJson(report, {"A", "B"}, clock), "sync.json");
  ASSERT_TRUE(sync.ok()) << sync.status().ToString();
  EXPECT_EQ(sync->sets_made, 90);
  EXPECT_EQ(sync->max_residual_us, 16);
  EXPECT_EQ(sync->clock_method, "motion");
  ASSERT_EQ(sync->devices.size(), 2u);
  EXPECT_EQ(sync->devices[1].serial, "B");
  EXPECT_EQ(sync->devices[1].frames_dropped, 2);
  EXPECT_EQ(sync->devices[1].clock_offset_us, 1234);

  EXPECT_EQ(ParseSyncReportJson("{not json", "s.json").status().message(), "s.json: not valid JSON");
  const std::string bad =
      R"({"format":"kinmocap-sync-report","sets_made":1,"sets_with_all_devices":1,"max_residual_us":0,)"
      R"("devices":[{"serial":"A","frames":1,"frames_matched":1,"frames_dropped":0},)"
      R"({"serial":"B","frames":1,"frames_matched":1,"frames_dropped":"two"}]})";
  EXPECT_EQ(ParseSyncReportJson(bad, "dir/sync_report.json").status().message(),
            "dir/sync_report.json: devices[1].frames_dropped: expected an integer");
  EXPECT_EQ(ParseSyncReportJson(R"({"format":"kinmocap-sync-report"})", "s.json").status().message(),
            "s.json: sets_made: missing");
  EXPECT_THAT(ParseSyncReportJson(R"({"format":"other"})", "s.json").status().message(), HasSubstr("format"));
  EXPECT_THAT(ParseSyncReportJson("[1]", "s.json").status().message(), HasSubstr("expected a JSON object"));
}

TEST(ReportReaders, QualityJsonHasTheNumbersOfTheQualityReport) {
  QualityReport report;
  report.residual.sets_evaluated = 90;
  report.residual.devices.resize(2);
  DeviceResidual& device = report.residual.devices[1];
  device.overall = {500, 42.06, 36.5, 32.04, 160.4};
  device.sets_used = 88;
  device.per_joint[Index(JointId::kPelvis)] = {10, 20.0, 18.0, 30.0, 40.0};      // torso
  device.per_joint[Index(JointId::kSpineNavel)] = {10, 20.0, 18.0, 34.0, 40.0};  // torso
  device.per_joint[Index(JointId::kFootLeft)] = {10, 20.0, 18.0, 50.0, 60.0};    // feet
  report.devices.resize(2);
  report.fused = StreamQuality{};
  report.fused->confidence.fraction_medium = 0.75;
  report.fused->bones.mean_cv = 0.02;
  report.fused->jitter.mean_mm_per_frame2 = 2.5;
  StatusOr<ReportQuality> quality = ParseQualityJson(QualityReportToJson(report), "quality.json");
  ASSERT_TRUE(quality.ok()) << quality.status().ToString();
  EXPECT_EQ(quality->sets_evaluated, 90);
  ASSERT_EQ(quality->residuals.size(), 1u);  // not the reference
  const ReportResidual& r = quality->residuals[0];
  EXPECT_EQ(r.device, 1);
  EXPECT_EQ(r.samples, 500);
  EXPECT_DOUBLE_EQ(r.rms_mm, 42.06);
  EXPECT_DOUBLE_EQ(r.median_mm, 32.04);
  EXPECT_EQ(r.sets_used, 88);
  ASSERT_EQ(r.group_median_mm.size(), 2u);  // groups with samples, in group order
  EXPECT_EQ(r.group_median_mm[0].first, "torso");
  EXPECT_DOUBLE_EQ(r.group_median_mm[0].second, 32.0);  // the median of 30 and 34
  EXPECT_EQ(r.group_median_mm[1].first, "feet");
  EXPECT_EQ(quality->devices.size(), 2u);
  EXPECT_EQ(quality->devices[1].name, "device 1");
  ASSERT_TRUE(quality->fused.has_value());
  EXPECT_DOUBLE_EQ(quality->fused->fraction_medium, 0.75);
  EXPECT_DOUBLE_EQ(quality->fused->jitter_mean_mm_per_frame2, 2.5);
  // The text report says the same.
  const std::vector<std::string> lines = FormatQualityReport(report);
  EXPECT_THAT(lines[1], HasSubstr("torso 32.0, feet 50.0"));

  EXPECT_THAT(ParseQualityJson(R"({"format":"kinmocap-quality"})", "q.json").status().message(),
              HasSubstr("q.json: calibration_residual: missing"));
  const std::string bad = R"({"format":"kinmocap-quality","calibration_residual":{"reference_device":0,)"
                          R"("sets_evaluated":1,"devices":[{"device":1,"samples":1,"rms_mm":null}]}})";
  EXPECT_EQ(ParseQualityJson(bad, "q.json").status().message(),
            "q.json: calibration_residual.devices[0].rms_mm: expected a finite number");
}

}  // namespace
}  // namespace kinmocap
