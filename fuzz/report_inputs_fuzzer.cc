// libFuzzer target for the visual report's readers (io/html_report.h: ParseAnglesCsv, ParseSyncReportJson,
// ParseQualityJson) and the page built from what they accept (BuildHtmlReport): never crash; an accepted
// angles table is rectangular; the page is built from any accepted input, has all its plots, and escapes what
// it shows (no '<script' from the data). The first byte picks the reader, the rest is the file.
#include "kinmocap/io/html_report.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data + 1), size - 1);
  kinmocap::ReportInput input;
  input.title = std::string(text.substr(0, 40));
  switch (data[0] % 3) {
    case 0: {
      kinmocap::StatusOr<kinmocap::AnglesTable> angles = kinmocap::ParseAnglesCsv(text, "angles.csv");
      if (!angles.ok()) return 0;
      if (angles->values.size() != angles->columns.size()) __builtin_trap();
      for (const std::vector<double>& column : angles->values) {
        if (column.size() != angles->timestamp_us.size()) __builtin_trap();
      }
      if (angles->person_id.size() != angles->timestamp_us.size()) __builtin_trap();
      input.angles = std::move(angles).value();
      break;
    }
    case 1: {
      kinmocap::StatusOr<kinmocap::SyncReportData> sync =
          kinmocap::ParseSyncReportJson(text, "sync_report.json");
      if (!sync.ok()) return 0;
      input.sync = std::move(sync).value();
      break;
    }
    default: {
      kinmocap::StatusOr<kinmocap::ReportQuality> quality = kinmocap::ParseQualityJson(text, "quality.json");
      if (!quality.ok()) return 0;
      input.quality = std::move(quality).value();
      break;
    }
  }
  kinmocap::HtmlReportOptions options;
  options.max_points = 200;
  options.max_cells = 50;
  const kinmocap::HtmlReport report = kinmocap::BuildHtmlReport(input, options);
  if (report.figure_ids.empty() || report.html.find("<script") != std::string::npos) __builtin_trap();
  return 0;
}
