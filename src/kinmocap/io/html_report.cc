#include "kinmocap/io/html_report.h"

#include "kinmocap/io/svg_plot.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>

namespace kinmocap {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using Json = nlohmann::ordered_json;  // keeps the file's key order (joint groups)

std::string Fixed(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

std::string Percent(double fraction) { return Fixed(100.0 * fraction, 1) + " %"; }

// --- angles.csv

std::vector<std::string_view> SplitCells(std::string_view line) {
  std::vector<std::string_view> cells;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    cells.push_back(
        line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return cells;
}

template <typename T>
bool ParseNumber(std::string_view cell, T* value) {
  const char* end = cell.data() + cell.size();
  const auto [ptr, ec] = std::from_chars(cell.data(), end, *value);
  return ec == std::errc() && ptr == end;
}

// A cell for an error message: at most 20 characters.
std::string Shown(std::string_view cell) {
  return std::string(cell.substr(0, 20)) + (cell.size() > 20 ? "..." : "");
}

// --- JSON

// Reads typed values out of a parsed JSON document, keeping the first error (naming the file and key).
class JsonFields {
 public:
  explicit JsonFields(std::string_view name) : name_(name) {}

  const Json* Member(const Json& object, const std::string& key, const std::string& path, bool required) {
    if (!object.is_object()) return Fail(path, "expected an object"), nullptr;
    const auto it = object.find(key);
    if (it == object.end()) {
      if (required) Fail(path.empty() ? key : path + "." + key, "missing");
      return nullptr;
    }
    return &*it;
  }
  std::int64_t Int(const Json& object,
                   const std::string& key,
                   const std::string& path,
                   bool required = true) {
    const Json* value = Member(object, key, path, required);
    if (value == nullptr) return 0;
    if (!value->is_number_integer()) return Fail(Path(path, key), "expected an integer"), 0;
    return value->get<std::int64_t>();
  }
  double Number(const Json& object, const std::string& key, const std::string& path, bool required = true) {
    const Json* value = Member(object, key, path, required);
    if (value == nullptr) return 0.0;
    if (!value->is_number() || !std::isfinite(value->get<double>())) {
      return Fail(Path(path, key), "expected a finite number"), 0.0;
    }
    return value->get<double>();
  }
  std::string String(const Json& object,
                     const std::string& key,
                     const std::string& path,
                     bool required = true) {
    const Json* value = Member(object, key, path, required);
    if (value == nullptr) return {};
    if (!value->is_string()) return Fail(Path(path, key), "expected a string"), std::string();
    return value->get<std::string>();
  }
  std::vector<std::string> Strings(const Json& object, const std::string& key, const std::string& path) {
    std::vector<std::string> out;
    const Json* value = Member(object, key, path, false);
    if (value == nullptr) return out;
    if (!value->is_array()) return Fail(Path(path, key), "expected an array of strings"), out;
    for (const Json& item : *value) {
      if (!item.is_string()) return Fail(Path(path, key), "expected an array of strings"), out;
      out.push_back(item.get<std::string>());
    }
    return out;
  }
  const Json* Array(const Json& object,
                    const std::string& key,
                    const std::string& path,
                    bool required = true) {
    const Json* value = Member(object, key, path, required);
    if (value != nullptr && !value->is_array()) return Fail(Path(path, key), "expected an array"), nullptr;
    return value;
  }
  void Fail(const std::string& key, const std::string& what) {
    if (status_.ok()) status_ = InvalidArgumentError(std::string(name_) + ": " + key + ": " + what);
  }
  const Status& status() const { return status_; }

 private:
  static std::string Path(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }
  std::string_view name_;
  Status status_;
};

StatusOr<Json> ParseJson(std::string_view text, std::string_view name) {
  Json json = Json::parse(text.begin(), text.end(), nullptr, false);
  if (json.is_discarded()) return InvalidArgumentError(std::string(name) + ": not valid JSON");
  if (!json.is_object()) return InvalidArgumentError(std::string(name) + ": expected a JSON object");
  return json;
}

ReportStreamQuality StreamQualityOf(JsonFields& f, const Json& j, const std::string& path) {
  ReportStreamQuality q;
  q.name = f.String(j, "name", path);
  q.frames = f.Int(j, "frames", path);
  q.frames_with_body = f.Int(j, "frames_with_body", path);
  q.fraction_medium = f.Number(j, "fraction_medium", path);
  q.bones_used = static_cast<int>(f.Int(j, "bones_used", path));
  q.bone_cv_mean = f.Number(j, "bone_length_cv_mean", path);
  q.bone_cv_median = f.Number(j, "bone_length_cv_median", path);
  q.jitter_samples = f.Int(j, "jitter_samples", path);
  q.jitter_mean_mm_per_frame2 = f.Number(j, "jitter_mean_mm_per_frame2", path);
  q.jitter_median_mm_per_frame2 = f.Number(j, "jitter_median_mm_per_frame2", path);
  return q;
}

// --- the page

struct Figure {
  std::string id, title, svg, caption;
};

std::string FigureHtml(const Figure& figure) {
  return "<figure class=\"plot\" id=\"" + XmlEscape(figure.id) + "\">\n<h3>" + XmlEscape(figure.title) +
         "</h3>\n" + figure.svg + "\n<figcaption>" + XmlEscape(figure.caption) + "</figcaption>\n</figure>\n";
}

std::string Readable(std::string_view name) {
  std::string out(name);
  std::replace(out.begin(), out.end(), '_', ' ');
  return out;
}

std::string JointLabel(JointId joint) {
  std::string out = Readable(JointName(joint));
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return std::tolower(c); });
  return out;
}

// The median of the positive steps of x; 0 without any.
double MedianStep(const std::vector<double>& x) {
  std::vector<double> steps;
  for (std::size_t i = 1; i < x.size(); ++i) {
    if (x[i] > x[i - 1]) steps.push_back(x[i] - x[i - 1]);
  }
  if (steps.empty()) return 0.0;
  std::nth_element(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2), steps.end());
  return steps[steps.size() / 2];
}

// A series whose samples are farther apart than gap_factor median steps gets a NaN between them.
PlotSeries WithGaps(std::string name,
                    const std::vector<double>& x,
                    const std::vector<double>& y,
                    double gap_factor) {
  PlotSeries series;
  series.name = std::move(name);
  const double limit = gap_factor * MedianStep(x);
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (i > 0 && limit > 0.0 && x[i] - x[i - 1] > limit) {
      series.x.push_back(0.5 * (x[i] + x[i - 1]));
      series.y.push_back(kNaN);
    }
    series.x.push_back(x[i]);
    series.y.push_back(y[i]);
  }
  return series;
}

struct PageContext {
  const ReportInput& input;
  const HtmlReportOptions& options;
  std::int64_t t0_us = 0;
  double duration_s = 0.0;
  const FusedPersonTrack* person = nullptr;  // the followed person
  std::optional<std::uint32_t> angles_person;

  double Seconds(std::int64_t timestamp_us) const { return 1e-6 * static_cast<double>(timestamp_us - t0_us); }
  std::string PersonName() const {
    if (person != nullptr) return "person " + std::to_string(person->person_id);
    if (angles_person) return "person " + std::to_string(*angles_person);
    return "the person";
  }
};

LinePlotOptions LineOptions(const PageContext& c, std::string y_label, std::string empty_text) {
  LinePlotOptions options;
  options.width_px = c.options.plot_width_px;
  options.y_label = std::move(y_label);
  options.max_points = c.options.max_points;
  options.empty_text = std::move(empty_text);
  if (c.duration_s > 0.0) {
    options.x_min = 0.0;
    options.x_max = c.duration_s;
  }
  return options;
}

struct AngleGroup {
  const char* id;
  const char* title;
  std::vector<const char*> columns;
  const char* caption;
};

const std::vector<AngleGroup>& AngleGroups() {
  static const std::vector<AngleGroup> kGroups = {
      {"angles-hip-knee",
       "Hip and knee flexion (ISB)",
       {"hip_flexion_left", "hip_flexion_right", "knee_flexion_left", "knee_flexion_right"},
       "How far the hips and knees bend over the take, left and right (clinical ISB angles, degrees; "
       "positive is flexion)."},
      {"angles-hip-ankle",
       "Hip adduction and rotation, ankle dorsiflexion (ISB)",
       {"hip_adduction_left",
        "hip_adduction_right",
        "hip_internal_rotation_left",
        "hip_internal_rotation_right",
        "ankle_dorsiflexion_left",
        "ankle_dorsiflexion_right"},
       "The other leg angles over time (clinical ISB angles, degrees): the thigh toward the midline "
       "(adduction), turned inward (internal rotation), and the foot raised toward the shin (dorsiflexion)."},
      {"angles-arms",
       "Elbow flexion and shoulder elevation (ISB)",
       {"elbow_flexion_left",
        "elbow_flexion_right",
        "shoulder_elevation_left",
        "shoulder_elevation_right",
        "shoulder_plane_of_elevation_left",
        "shoulder_plane_of_elevation_right"},
       "How far the elbows bend and the arms are raised over the take (clinical ISB angles, degrees); the "
       "plane of elevation says in which direction an arm is raised."},
      {"angles-paper-legs",
       "Hip, knee and ankle angles (the paper's G to L)",
       {"G_right_hip", "H_left_hip", "I_right_knee", "J_left_knee", "K_right_ankle", "L_left_ankle"},
       "The unsigned angles between bones at the hips, knees and ankles (the paper's Table 2, degrees; 180 "
       "is a straight limb)."},
      {"angles-paper-arms",
       "Elbow, shoulder and pelvis angles (the paper's A to F)",
       {"A_right_elbow",
        "B_left_elbow",
        "C_right_shoulder",
        "D_left_shoulder",
        "E_pelvis_right_hip",
        "F_pelvis_left_hip"},
       "The unsigned angles between bones at the elbows, shoulders and pelvis (the paper's Table 2, "
       "degrees)."},
  };
  return kGroups;
}

std::vector<Figure> AngleFigures(const PageContext& c) {
  std::vector<Figure> figures;
  const AnglesTable* table = c.input.angles ? &*c.input.angles : nullptr;
  std::vector<std::size_t> rows;
  if (table != nullptr && c.angles_person) {
    for (std::size_t r = 0; r < table->person_id.size(); ++r) {
      if (table->person_id[r] == *c.angles_person) rows.push_back(r);
    }
  }
  std::vector<double> x;
  for (std::size_t r : rows) x.push_back(c.Seconds(table->timestamp_us[r]));
  for (const AngleGroup& group : AngleGroups()) {
    std::vector<PlotSeries> series;
    if (table != nullptr) {
      for (const char* column : group.columns) {
        const auto it = std::find(table->columns.begin(), table->columns.end(), column);
        if (it == table->columns.end()) continue;
        const std::vector<double>& values =
            table->values[static_cast<std::size_t>(it - table->columns.begin())];
        std::vector<double> y;
        for (std::size_t r : rows) y.push_back(values[r]);
        series.push_back(WithGaps(Readable(column), x, y, c.options.gap_factor));
      }
    }
    const std::string svg =
        LinePlotSvg(series, LineOptions(c, "angle (deg)", table ? "no angles" : "no angles.csv"));
    figures.push_back({group.id,
                       group.title,
                       svg,
                       std::string(group.caption) + " Shown for " + c.PersonName() +
                           "; a break in a line is a time the angle was undefined (a joint not tracked)."});
  }
  return figures;
}

HeatStripOptions StripOptions(const PageContext& c, std::string scale_label) {
  HeatStripOptions options;
  options.width_px = c.options.plot_width_px;
  options.x_min = 0.0;
  options.x_max = c.duration_s > 0.0 ? c.duration_s : 1.0;
  options.label_width_px = 250;
  options.max_cells = c.options.max_cells;
  options.scale_label = std::move(scale_label);
  return options;
}

std::string DeviceLabel(const PageContext& c, std::size_t d) {
  const FusedTimeline* t = c.input.fused ? &*c.input.fused : nullptr;
  std::string label = "device " + std::to_string(d);
  if (t != nullptr && d < t->device_serials.size()) label += " (" + t->device_serials[d] + ")";
  return label;
}

std::vector<Figure> CoverageFigures(const PageContext& c) {
  std::vector<Figure> figures;
  std::vector<HeatStripRow> coverage, confidence;
  if (c.input.fused) {
    const FusedTimeline& t = *c.input.fused;
    const std::size_t n = t.timestamp_us.size();
    for (std::size_t d = 0; d < t.device_serials.size(); ++d) {
      HeatStripRow& row = coverage.emplace_back(HeatStripRow{DeviceLabel(c, d) + ": frame", {}});
      for (std::size_t f = 0; f < n; ++f) row.values.push_back((t.devices_present[f] >> d) & 1u ? 1.0 : 0.0);
    }
    HeatStripRow& body = coverage.emplace_back(HeatStripRow{"fused: a body", {}});
    for (std::size_t f = 0; f < n; ++f) body.values.push_back(t.bodies[f] > 0 ? 1.0 : 0.0);
    if (c.person != nullptr) {
      const std::size_t devices = t.device_serials.size();
      std::vector<std::vector<double>> rows(devices + 3, std::vector<double>(n, kNaN));
      for (std::size_t k = 0; k < c.person->frame.size(); ++k) {
        const std::size_t f = c.person->frame[k];
        for (std::size_t d = 0; d < devices; ++d) {
          rows[d][f] = c.person->joints_from_device[k * devices + d] / static_cast<double>(kNumJoints);
        }
        const auto& levels = c.person->joints_by_confidence[k];
        rows[devices][f] = (levels[2] + levels[3]) / static_cast<double>(kNumJoints);
        rows[devices + 1][f] = levels[1] / static_cast<double>(kNumJoints);
        rows[devices + 2][f] = levels[0] / static_cast<double>(kNumJoints);
      }
      for (std::size_t d = 0; d < devices; ++d) {
        confidence.push_back({DeviceLabel(c, d) + ": joints used", std::move(rows[d])});
      }
      confidence.push_back({"fused: MEDIUM or HIGH", std::move(rows[devices])});
      confidence.push_back({"fused: LOW (predicted)", std::move(rows[devices + 1])});
      confidence.push_back({"fused: NONE", std::move(rows[devices + 2])});
    }
  }
  figures.push_back(
      {"coverage",
       "Coverage per device",
       HeatStripSvg(coverage, StripOptions(c, "fraction of sets")),
       "For each camera, when it delivered a frame to the synchronized sets (dark: in every set, pale: "
       "missing), and when a body was fused at all. From fused.jsonl (devices_present)." +
           std::string(c.input.fused ? "" : " No fused.jsonl was read.")});
  figures.push_back(
      {"confidence",
       "Joints per device and fused confidence",
       HeatStripSvg(confidence, StripOptions(c, "fraction of the 32 joints")),
       "For " + c.PersonName() +
           ": the share of the 32 joints each camera contributed to the fusion, and the share of "
           "fused joints at each confidence level (MEDIUM: observed, LOW: predicted, NONE: "
           "missing). Grey: the person was not in those sets. From fused.jsonl."});
  return figures;
}

std::vector<Figure> ResidualFigures(const PageContext& c) {
  std::vector<Figure> figures;
  std::vector<std::string> devices, groups;
  BarSeries rms, median;
  rms.name = "RMS";
  median.name = "median";
  std::vector<BarSeries> by_device;
  if (c.input.quality) {
    const ReportQuality& q = *c.input.quality;
    for (const ReportResidual& r : q.residuals) {
      for (const auto& [group, value] : r.group_median_mm) {
        if (std::find(groups.begin(), groups.end(), group) == groups.end()) groups.push_back(group);
      }
    }
    for (const ReportResidual& r : q.residuals) {
      devices.push_back(DeviceLabel(c, static_cast<std::size_t>(std::max(r.device, 0))));
      rms.values.push_back(r.samples > 0 ? r.rms_mm : kNaN);
      median.values.push_back(r.samples > 0 ? r.median_mm : kNaN);
      BarSeries& series = by_device.emplace_back();
      series.name = "device " + std::to_string(r.device);
      series.values.assign(groups.size(), kNaN);
      for (const auto& [group, value] : r.group_median_mm) {
        series.values[static_cast<std::size_t>(std::find(groups.begin(), groups.end(), group) -
                                               groups.begin())] = value;
      }
    }
  }
  BarPlotOptions options;
  options.width_px = c.options.plot_width_px;
  options.y_label = "residual (mm)";
  options.x_label = "device compared with device " +
                    std::to_string(c.input.quality ? c.input.quality->reference_device : 0) + " (the master)";
  std::vector<BarSeries> overall;
  if (!devices.empty()) overall = {rms, median};
  std::string missing =
      c.input.quality ? "" : " No quality.json was read (a take fused by an older kinmocap).";
  figures.push_back(
      {"residuals",
       "Cross-device residuals",
       BarPlotSvg(devices, overall, options),
       "How far each camera's joints lie from the master camera's after calibration: the distance "
       "between the same joint seen by both, over every synchronized set (mm; smaller is better). "
       "From quality.json, the numbers of quality.txt." +
           missing});
  options.x_label = "joint group";
  figures.push_back(
      {"residuals-groups",
       "Residuals by joint group",
       BarPlotSvg(groups, by_device, options),
       "The same residual per joint group: the median over the group's joints of each joint's median "
       "distance (mm). Trackers usually agree best on the torso and least on the hands and feet." +
           missing});
  return figures;
}

std::vector<Figure> SyncFigures(const PageContext& c) {
  std::vector<Figure> figures;
  std::vector<std::string> devices;
  BarSeries offset;
  offset.name = "clock offset";
  std::vector<BarSeries> frames(4);
  frames[0].name = "matched";
  frames[1].name = "dropped";
  frames[2].name = "unmatched";
  frames[3].name = "out of order";
  if (c.input.sync) {
    for (std::size_t d = 0; d < c.input.sync->devices.size(); ++d) {
      const SyncReportDevice& device = c.input.sync->devices[d];
      devices.push_back("device " + std::to_string(d) + " (" + device.serial + ")");
      offset.values.push_back(1e-3 * static_cast<double>(device.clock_offset_us));
      frames[0].values.push_back(static_cast<double>(device.frames_matched));
      frames[1].values.push_back(static_cast<double>(device.frames_dropped));
      frames[2].values.push_back(static_cast<double>(device.frames_unmatched));
      frames[3].values.push_back(static_cast<double>(device.frames_out_of_order));
    }
  }
  const std::string missing = c.input.sync ? "" : " No sync_report.json was read.";
  BarPlotOptions options;
  options.width_px = c.options.plot_width_px;
  options.y_label = "offset (ms)";
  options.value_decimals = 3;
  std::string method = c.input.sync
                           ? " Clock alignment: " + c.input.sync->clock_method + "; largest residual " +
                                 std::to_string(c.input.sync->max_residual_us) + " µs within a set."
                           : std::string();
  figures.push_back(
      {"sync-offsets",
       "Clock offsets",
       BarPlotSvg(
           devices, devices.empty() ? std::vector<BarSeries>{} : std::vector<BarSeries>{offset}, options),
       "The offset added to each camera's timestamps to put them on the master's clock (ms; 0 when the "
       "cameras were hardware-synchronized). From sync_report.json." +
           method + missing});
  options.y_label = "frames";
  options.value_decimals = 0;
  figures.push_back(
      {"sync-frames",
       "Frames per device in the synchronization",
       BarPlotSvg(devices, devices.empty() ? std::vector<BarSeries>{} : frames, options),
       "For each camera: frames matched into a synchronized set, dropped (a gap in its stream), "
       "unmatched (no partner within the tolerance) and out of order. From sync_report.json." +
           missing});
  return figures;
}

struct BoneGroup {
  const char* id;
  const char* title;
  std::vector<JointId> children;  // a bone by its child joint
  const char* what;
};

std::vector<Figure> BoneFigures(const PageContext& c) {
  static const std::vector<BoneGroup> kGroups = {
      {"bones-legs",
       "Bone lengths: legs",
       {JointId::kKneeLeft,
        JointId::kKneeRight,
        JointId::kAnkleLeft,
        JointId::kAnkleRight,
        JointId::kFootLeft,
        JointId::kFootRight},
       "thighs, shins and feet"},
      {"bones-arms",
       "Bone lengths: arms",
       {JointId::kShoulderLeft,
        JointId::kShoulderRight,
        JointId::kElbowLeft,
        JointId::kElbowRight,
        JointId::kWristLeft,
        JointId::kWristRight},
       "shoulders, upper arms and forearms"},
      {"bones-trunk",
       "Bone lengths: trunk",
       {JointId::kSpineNavel,
        JointId::kSpineChest,
        JointId::kNeck,
        JointId::kHead,
        JointId::kClavicleLeft,
        JointId::kClavicleRight,
        JointId::kHipLeft,
        JointId::kHipRight},
       "spine, neck, clavicles and pelvis"},
      {"bones-hands-head",
       "Bone lengths: hands and face",
       {JointId::kHandLeft,
        JointId::kHandRight,
        JointId::kHandtipLeft,
        JointId::kHandtipRight,
        JointId::kThumbLeft,
        JointId::kThumbRight,
        JointId::kNose,
        JointId::kEyeLeft,
        JointId::kEyeRight,
        JointId::kEarLeft,
        JointId::kEarRight},
       "hands, fingers and face"},
  };
  std::vector<Figure> figures;
  std::vector<double> x;
  if (c.person != nullptr) {
    for (std::size_t f : c.person->frame) x.push_back(c.Seconds(c.input.fused->timestamp_us[f]));
  }
  for (const BoneGroup& group : kGroups) {
    std::vector<PlotSeries> series;
    if (c.person != nullptr) {
      for (JointId child : group.children) {
        std::size_t b = 0;
        while (b + 1 < Bones().size() && Bones()[b].child != child) ++b;
        const Bone& bone = Bones()[b];
        std::vector<double> y;
        for (const auto& lengths : c.person->bone_length_mm) y.push_back(lengths[b]);
        series.push_back(
            WithGaps(JointLabel(bone.parent) + " to " + JointLabel(bone.child), x, y, c.options.gap_factor));
      }
    }
    figures.push_back(
        {group.id,
         group.title,
         LinePlotSvg(series, LineOptions(c, "length (mm)", c.input.fused ? "no bodies" : "no fused.jsonl")),
         "The length of each bone of the " + std::string(group.what) + " of " + c.PersonName() +
             " over time, from the fused joint positions (mm). A real bone keeps its length: a line "
             "that wanders or jumps shows fusion or tracking error. Breaks: a joint was below "
             "MEDIUM confidence."});
  }
  return figures;
}

struct SummaryRow {
  std::string id, label, value, note;
};

std::vector<SummaryRow> SummaryRows(const PageContext& c) {
  std::vector<SummaryRow> rows;
  const ReportInput& in = c.input;
  rows.push_back({"summary-take", "take", in.title, ""});
  if (in.fused) {
    const FusedTimeline& t = *in.fused;
    const std::size_t n = t.timestamp_us.size();
    rows.push_back({"summary-length",
                    "take length",
                    Fixed(c.duration_s, 1) + " s",
                    "from the first to the last fused frame"});
    rows.push_back({"summary-frames", "fused frames", std::to_string(n), "one per synchronized set"});
    std::string serials;
    for (const std::string& serial : t.device_serials) serials += (serials.empty() ? "" : ", ") + serial;
    rows.push_back({"summary-devices", "devices", std::to_string(t.device_serials.size()), serials});
    rows.push_back({"summary-people",
                    "people",
                    std::to_string(t.people.size()),
                    c.person != nullptr ? "plots follow person " + std::to_string(c.person->person_id) +
                                              " (" + std::to_string(c.person->frame.size()) + " frames)"
                                        : "no fused body"});
    const std::uint32_t all =
        t.device_serials.size() >= 32 ? 0xFFFFFFFFu : (1u << t.device_serials.size()) - 1u;
    std::size_t with_all = 0, with_body = 0;
    for (std::size_t f = 0; f < n; ++f) {
      with_all += (t.devices_present[f] & all) == all ? 1 : 0;
      with_body += t.bodies[f] > 0 ? 1 : 0;
    }
    rows.push_back({"summary-coverage",
                    "fused coverage",
                    n > 0 ? Percent(static_cast<double>(with_body) / n) : "-",
                    "of the frames have a fused body; " +
                        (n > 0 ? Percent(static_cast<double>(with_all) / n) : std::string("-")) +
                        " have a frame of every device"});
  }
  if (in.sync) {
    rows.push_back({"summary-sync-residual",
                    "sync residual",
                    std::to_string(in.sync->max_residual_us) + " µs",
                    "largest spread of a set's timestamps; clock alignment " + in.sync->clock_method + ", " +
                        std::to_string(in.sync->sets_with_all_devices) + " of " +
                        std::to_string(in.sync->sets_made) + " sets with every device"});
  }
  if (in.quality) {
    for (const ReportResidual& r : in.quality->residuals) {
      rows.push_back({"summary-residual-device" + std::to_string(r.device),
                      "calibration residual, device " + std::to_string(r.device),
                      Fixed(r.rms_mm, 1) + " mm RMS",
                      "median " + Fixed(r.median_mm, 1) + " mm, max " + Fixed(r.max_mm, 1) + " mm over " +
                          std::to_string(r.samples) + " joint pairs"});
    }
    if (in.quality->fused) {
      const ReportStreamQuality& f = *in.quality->fused;
      rows.push_back({"summary-fused-medium",
                      "fused joints MEDIUM",
                      Percent(f.fraction_medium),
                      "of the joints of " + std::to_string(f.frames_with_body) + " frames with a body"});
      rows.push_back(
          {"summary-bone-cv",
           "bone-length variation",
           Fixed(f.bone_cv_mean, 4),
           "mean coefficient of variation over " + std::to_string(f.bones_used) + " bones (0 = rigid)"});
      rows.push_back({"summary-jitter",
                      "jitter at rest",
                      Fixed(f.jitter_mean_mm_per_frame2, 2) + " mm/frame²",
                      "median " + Fixed(f.jitter_median_mm_per_frame2, 2) + " over " +
                          std::to_string(f.jitter_samples) + " still joint samples"});
    }
  }
  return rows;
}

constexpr char kStyle[] = R"(
body { font-family: system-ui, "Segoe UI", Helvetica, Arial, sans-serif; color: #1a1a1a; background: #fff;
       max-width: 820px; margin: 1.5em auto; padding: 0 1em; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; margin-top: 1.6em; }
h3 { font-size: 1em; margin: 0 0 0.3em 0; }
table.summary { border-collapse: collapse; width: 100%; font-size: 0.92em; }
table.summary th, table.summary td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left;
                                     vertical-align: top; }
table.summary th { background: #f2f2f2; font-weight: 600; white-space: nowrap; }
table.summary td.value { white-space: nowrap; font-variant-numeric: tabular-nums; }
figure.plot { margin: 1.2em 0; break-inside: avoid; page-break-inside: avoid; }
figure.plot svg { max-width: 100%; height: auto; display: block; }
figcaption { font-size: 0.9em; color: #333; margin-top: 0.3em; }
nav ol { columns: 2; font-size: 0.92em; }
ul.notes { color: #8a4b00; }
footer { font-size: 0.8em; color: #666; margin-top: 2em; }
@media print {
  body { max-width: none; margin: 0; }
  nav { display: none; }
  h2 { break-after: avoid; page-break-after: avoid; }
}
)";

}  // namespace

// --- readers

StatusOr<AnglesTable> ParseAnglesCsv(std::string_view text, std::string_view name) {
  AnglesTable table;
  const std::string file(name);
  std::size_t line_number = 0;
  std::size_t position = 0;
  bool header = false;
  while (position < text.size()) {
    std::size_t end = text.find('\n', position);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(position, end - position);
    position = end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty() || line.front() == '#') continue;
    const std::vector<std::string_view> cells = SplitCells(line);
    const std::string where = file + ":" + std::to_string(line_number) + ": ";
    if (!header) {
      if (cells.size() < 2 || cells[0] != "timestamp_us" || cells[1] != "person_id") {
        return InvalidArgumentError(where + "expected a header starting with timestamp_us,person_id");
      }
      for (std::size_t k = 2; k < cells.size(); ++k) table.columns.emplace_back(cells[k]);
      table.values.resize(table.columns.size());
      header = true;
      continue;
    }
    if (cells.size() != table.columns.size() + 2) {
      return InvalidArgumentError(where + "expected " + std::to_string(table.columns.size() + 2) +
                                  " values, got " + std::to_string(cells.size()));
    }
    std::int64_t timestamp = 0;
    if (!ParseNumber(cells[0], &timestamp)) {
      return InvalidArgumentError(where + "column timestamp_us: expected an integer, got '" +
                                  Shown(cells[0]) + "'");
    }
    std::uint32_t person = 0;
    if (!ParseNumber(cells[1], &person)) {
      return InvalidArgumentError(where + "column person_id: expected an integer >= 0, got '" +
                                  Shown(cells[1]) + "'");
    }
    table.timestamp_us.push_back(timestamp);
    table.person_id.push_back(person);
    for (std::size_t k = 0; k < table.columns.size(); ++k) {
      const std::string_view cell = cells[k + 2];
      double value = kNaN;
      if (!cell.empty() && (!ParseNumber(cell, &value) || !std::isfinite(value))) {
        return InvalidArgumentError(where + "column " + table.columns[k] + ": expected a number, got '" +
                                    Shown(cell) + "'");
      }
      table.values[k].push_back(value);
    }
  }
  if (!header) return InvalidArgumentError(file + ": empty (no header line)");
  return table;
}

StatusOr<SyncReportData> ParseSyncReportJson(std::string_view text, std::string_view name) {
  KINMOCAP_ASSIGN_OR_RETURN(const Json json, ParseJson(text, name));
  JsonFields f(name);
  if (f.String(json, "format", "") != "kinmocap-sync-report" && f.status().ok()) {
    f.Fail("format", "expected \"kinmocap-sync-report\"");
  }
  SyncReportData out;
  out.sets_made = f.Int(json, "sets_made", "");
  out.sets_with_all_devices = f.Int(json, "sets_with_all_devices", "");
  out.max_residual_us = f.Int(json, "max_residual_us", "");
  out.warnings = f.Strings(json, "warnings", "");
  if (const Json* clock = f.Member(json, "clock_alignment", "", false)) {
    out.clock_method = f.String(*clock, "method", "clock_alignment", false);
    out.clock_lines = f.Strings(*clock, "lines", "clock_alignment");
  }
  if (const Json* devices = f.Array(json, "devices", "")) {
    for (std::size_t d = 0; d < devices->size() && f.status().ok(); ++d) {
      const Json& j = (*devices)[d];
      const std::string path = "devices[" + std::to_string(d) + "]";
      SyncReportDevice& device = out.devices.emplace_back();
      device.serial = f.String(j, "serial", path);
      device.frames = f.Int(j, "frames", path);
      device.frames_matched = f.Int(j, "frames_matched", path);
      device.frames_dropped = f.Int(j, "frames_dropped", path);
      device.frames_unmatched = f.Int(j, "frames_unmatched", path, false);
      device.frames_out_of_order = f.Int(j, "frames_out_of_order", path, false);
      device.clock_offset_us = f.Int(j, "clock_offset_us", path, false);
    }
  }
  KINMOCAP_RETURN_IF_ERROR(f.status());
  return out;
}

StatusOr<ReportQuality> ParseQualityJson(std::string_view text, std::string_view name) {
  KINMOCAP_ASSIGN_OR_RETURN(const Json json, ParseJson(text, name));
  JsonFields f(name);
  if (f.String(json, "format", "") != "kinmocap-quality" && f.status().ok()) {
    f.Fail("format", "expected \"kinmocap-quality\"");
  }
  ReportQuality out;
  if (const Json* residual = f.Member(json, "calibration_residual", "", true)) {
    out.reference_device = static_cast<int>(f.Int(*residual, "reference_device", "calibration_residual"));
    out.sets_evaluated = static_cast<int>(f.Int(*residual, "sets_evaluated", "calibration_residual"));
    if (const Json* devices = f.Array(*residual, "devices", "calibration_residual")) {
      for (std::size_t d = 0; d < devices->size() && f.status().ok(); ++d) {
        const Json& j = (*devices)[d];
        const std::string path = "calibration_residual.devices[" + std::to_string(d) + "]";
        ReportResidual& r = out.residuals.emplace_back();
        r.device = static_cast<int>(f.Int(j, "device", path));
        r.samples = f.Int(j, "samples", path);
        r.rms_mm = f.Number(j, "rms_mm", path);
        r.mean_mm = f.Number(j, "mean_mm", path);
        r.median_mm = f.Number(j, "median_mm", path);
        r.max_mm = f.Number(j, "max_mm", path);
        r.sets_used = static_cast<int>(f.Int(j, "sets_used", path));
        r.sets_mirror_swapped = static_cast<int>(f.Int(j, "sets_mirror_swapped", path));
        if (const Json* groups = f.Member(j, "joint_group_median_mm", path, false)) {
          if (!groups->is_object()) {
            f.Fail(path + ".joint_group_median_mm", "expected an object");
          } else {
            for (const auto& [group, value] : groups->items()) {
              r.group_median_mm.emplace_back(group,
                                             f.Number(*groups, group, path + ".joint_group_median_mm"));
            }
          }
        }
      }
    }
  }
  if (const Json* streams = f.Array(json, "devices", "")) {
    for (std::size_t d = 0; d < streams->size() && f.status().ok(); ++d) {
      out.devices.push_back(StreamQualityOf(f, (*streams)[d], "devices[" + std::to_string(d) + "]"));
    }
  }
  if (const Json* fused = f.Member(json, "fused", "", false)) {
    if (!fused->is_null()) out.fused = StreamQualityOf(f, *fused, "fused");
  }
  KINMOCAP_RETURN_IF_ERROR(f.status());
  return out;
}

// --- the fused timeline

const FusedPersonTrack* FusedTimeline::FollowedPerson() const {
  const FusedPersonTrack* best = nullptr;
  for (const FusedPersonTrack& person : people) {
    if (best == nullptr || person.frame.size() > best->frame.size()) best = &person;
  }
  return best;
}

void FusedTimelineOptions::Check() const {
  THROW_CHECK_GE(static_cast<int>(bone_min_confidence),
                 static_cast<int>(Confidence::kLow),
                 "bone_min_confidence must be LOW..HIGH");
}

FusedTimelineBuilder::FusedTimelineBuilder(std::vector<std::string> device_serials,
                                           const FusedTimelineOptions& options)
    : options_(options) {
  options_.Check();
  timeline_.device_serials = std::move(device_serials);
}

void FusedTimelineBuilder::Add(const FusedFrame& frame) {
  const std::size_t index = timeline_.timestamp_us.size();
  timeline_.timestamp_us.push_back(frame.timestamp.count());
  timeline_.devices_present.push_back(frame.devices_present);
  timeline_.bodies.push_back(static_cast<std::uint8_t>(std::min<std::size_t>(frame.bodies.size(), 255)));
  const std::size_t devices = std::min<std::size_t>(timeline_.device_serials.size(), kMaxDevices);
  for (const FusedBody& body : frame.bodies) {
    FusedPersonTrack& track = people_[body.person_id];
    track.person_id = body.person_id;
    // A person appears once per frame; a second body with the same id (a damaged file) is left out.
    if (!track.frame.empty() && track.frame.back() == index) continue;
    track.frame.push_back(index);
    std::array<std::uint8_t, kNumConfidenceLevels> levels{};
    std::array<std::uint8_t, kMaxDevices> from_device{};
    for (const FusedJoint& joint : body.joints) {
      const int level = std::clamp(static_cast<int>(joint.confidence), 0, kNumConfidenceLevels - 1);
      ++levels[static_cast<std::size_t>(level)];
      for (std::size_t d = 0; d < devices; ++d) from_device[d] += (joint.contributing_devices >> d) & 1u;
    }
    track.joints_by_confidence.push_back(levels);
    track.joints_from_device.insert(track.joints_from_device.end(),
                                    from_device.begin(),
                                    from_device.begin() + static_cast<std::ptrdiff_t>(devices));
    std::array<float, kNumJoints - 1> lengths;
    for (std::size_t b = 0; b < Bones().size(); ++b) {
      const FusedJoint& a = body.joint(Bones()[b].parent);
      const FusedJoint& c = body.joint(Bones()[b].child);
      const bool ok = a.confidence >= options_.bone_min_confidence &&
                      c.confidence >= options_.bone_min_confidence && a.position_mm.allFinite() &&
                      c.position_mm.allFinite();
      lengths[b] = ok ? (a.position_mm - c.position_mm).norm() : std::numeric_limits<float>::quiet_NaN();
    }
    track.bone_length_mm.push_back(lengths);
  }
}

FusedTimeline FusedTimelineBuilder::Finish() {
  for (auto& [id, track] : people_) timeline_.people.push_back(std::move(track));
  people_.clear();
  return std::move(timeline_);
}

// --- the page

void HtmlReportOptions::Check() const {
  THROW_CHECK_GE(plot_width_px, 300, "plot_width_px must be >= 300");
  THROW_CHECK_GE(max_points, std::size_t{3}, "max_points must be >= 3");
  THROW_CHECK_GE(max_cells, std::size_t{1}, "max_cells must be >= 1");
  THROW_CHECK_GT(gap_factor, 1.0, "gap_factor must be > 1");
}

HtmlReport BuildHtmlReport(const ReportInput& input, const HtmlReportOptions& options) {
  options.Check();
  PageContext c{input, options, 0, 0.0, nullptr, std::nullopt};
  if (input.fused && !input.fused->timestamp_us.empty()) {
    const FusedTimeline& t = *input.fused;
    THROW_CHECK_EQ(t.devices_present.size(), t.timestamp_us.size(), "devices_present: one per frame");
    THROW_CHECK_EQ(t.bodies.size(), t.timestamp_us.size(), "bodies: one per frame");
    c.t0_us = t.timestamp_us.front();
    c.duration_s = c.Seconds(t.timestamp_us.back());
    c.person = t.FollowedPerson();
  } else if (input.angles && !input.angles->timestamp_us.empty()) {
    const auto [lo, hi] =
        std::minmax_element(input.angles->timestamp_us.begin(), input.angles->timestamp_us.end());
    c.t0_us = *lo;
    c.duration_s = c.Seconds(*hi);
  }
  if (input.angles) {
    // The followed person when it has angles, else the person with the most rows.
    std::map<std::uint32_t, std::size_t> rows;
    for (std::uint32_t id : input.angles->person_id) ++rows[id];
    if (c.person != nullptr && rows.contains(c.person->person_id)) {
      c.angles_person = c.person->person_id;
    } else {
      std::size_t most = 0;
      for (const auto& [id, count] : rows) {
        if (count > most) most = count, c.angles_person = id;
      }
    }
  }

  struct Section {
    std::string id, title;
    std::vector<Figure> figures;
  };
  std::vector<Section> sections = {{"section-angles", "Joint angles", AngleFigures(c)},
                                   {"section-coverage", "Coverage and confidence", CoverageFigures(c)},
                                   {"section-residuals", "Cross-device residuals", ResidualFigures(c)},
                                   {"section-sync", "Synchronization", SyncFigures(c)},
                                   {"section-bones", "Bone lengths", BoneFigures(c)}};

  HtmlReport report;
  std::string& html = report.html;
  const std::string title = "kinmocap report" + (input.title.empty() ? std::string() : ": " + input.title);
  html += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  html += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  html += "<meta name=\"generator\" content=\"kinmocap report\">\n";
  html += "<title>" + XmlEscape(title) + "</title>\n<style>" + std::string(kStyle) +
          "</style>\n</head>\n<body>\n";
  html += "<header>\n<h1>" + XmlEscape(title) + "</h1>\n";
  html +=
      "<p>A fused motion-capture take at a glance: the summary, then plots of the joint angles, of what "
      "each camera contributed, of how well the cameras agree, of their synchronization and of the bone "
      "lengths. Times are seconds from the first fused frame.</p>\n</header>\n";
  html += "<section id=\"summary\">\n<h2>Summary</h2>\n<table class=\"summary\">\n";
  for (const SummaryRow& row : SummaryRows(c)) {
    html += "<tr><th>" + XmlEscape(row.label) + "</th><td class=\"value\" id=\"" + XmlEscape(row.id) + "\">" +
            XmlEscape(row.value) + "</td><td>" + XmlEscape(row.note) + "</td></tr>\n";
  }
  html += "</table>\n";
  std::vector<std::string> notes = input.notes;
  if (input.sync) {
    for (const std::string& warning : input.sync->warnings) notes.push_back("sync: " + warning);
  }
  if (!notes.empty()) {
    html += "<ul class=\"notes\">\n";
    for (const std::string& note : notes) html += "<li>" + XmlEscape(note) + "</li>\n";
    html += "</ul>\n";
  }
  html += "</section>\n<nav>\n<h2>Plots</h2>\n<ol>\n";
  for (const Section& section : sections) {
    for (const Figure& figure : section.figures) {
      html += "<li><a href=\"#" + XmlEscape(figure.id) + "\">" + XmlEscape(figure.title) + "</a></li>\n";
    }
  }
  html += "</ol>\n</nav>\n";
  for (const Section& section : sections) {
    html += "<section id=\"" + section.id + "\">\n<h2>" + XmlEscape(section.title) + "</h2>\n";
    for (const Figure& figure : section.figures) {
      html += FigureHtml(figure);
      report.figure_ids.push_back(figure.id);
    }
    html += "</section>\n";
  }
  html +=
      "<footer>Made by kinmocap report. Formats and data sources: docs/formats.md, \"Visual report "
      "(report.html)\".</footer>\n</body>\n</html>\n";
  return report;
}

}  // namespace kinmocap
