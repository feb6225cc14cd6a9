#include "kinmocap/io/svg_plot.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

namespace kinmocap {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kMarginLeftPx = 64.0;
constexpr double kMarginRightPx = 16.0;
constexpr double kMarginBottomPx = 44.0;
constexpr double kLegendRowPx = 18.0;
constexpr double kCharWidthPx = 6.4;  // an estimate of the width of one 11 px sans-serif character

// `value` with one decimal: SVG coordinates.
std::string Px(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.1f", std::abs(value) < 0.05 ? 0.0 : value);
  return buffer;
}

std::string FixedText(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  std::string text = buffer;
  if (text == "-0" || text.rfind("-0.", 0) == 0) {
    // "-0.0" and the like: print the zero without its sign.
    if (std::strtod(text.c_str(), nullptr) == 0.0) text.erase(0, 1);
  }
  return text;
}

// Decimals that tell ticks `step` apart.
int TickDecimals(const std::vector<double>& ticks) {
  if (ticks.size() < 2) return 0;
  const double step = std::abs(ticks[1] - ticks[0]);
  if (!(step > 0.0)) return 0;
  return static_cast<int>(std::clamp(std::ceil(-std::log10(step) - 1e-9), 0.0, 6.0));
}

std::string TextElement(
    double x, double y, std::string_view anchor, std::string_view text, std::string_view extra = "") {
  std::string out = "<text x=\"" + Px(x) + "\" y=\"" + Px(y) + "\"";
  if (!anchor.empty()) out += " text-anchor=\"" + std::string(anchor) + "\"";
  if (!extra.empty()) out += " " + std::string(extra);
  return out + ">" + XmlEscape(text) + "</text>";
}

std::string SvgOpen(int width_px, int height_px, std::string_view kind) {
  const std::string w = std::to_string(width_px);
  const std::string h = std::to_string(height_px);
  return "<svg class=\"" + std::string(kind) + "\" viewBox=\"0 0 " + w + " " + h + "\" width=\"" + w +
         "\" height=\"" + h + "\" role=\"img\" font-family=\"sans-serif\" font-size=\"11\">";
}

struct LegendEntry {
  std::string name, colour;
  bool dashed = false;
  bool bar = false;  // a filled square instead of a line
};

// Legend rows laid out left to right across `width_px`; returns the number of rows.
int LegendRows(const std::vector<LegendEntry>& entries, double width_px) {
  if (entries.empty()) return 0;
  int rows = 1;
  double x = kMarginLeftPx;
  for (const LegendEntry& entry : entries) {
    const double w = 26.0 + kCharWidthPx * static_cast<double>(entry.name.size()) + 14.0;
    if (x + w > width_px - kMarginRightPx && x > kMarginLeftPx) {
      ++rows;
      x = kMarginLeftPx;
    }
    x += w;
  }
  return rows;
}

std::string LegendSvg(const std::vector<LegendEntry>& entries, double width_px) {
  std::string out = "<g class=\"legend\">";
  double x = kMarginLeftPx;
  double y = 14.0;
  for (const LegendEntry& entry : entries) {
    const double w = 26.0 + kCharWidthPx * static_cast<double>(entry.name.size()) + 14.0;
    if (x + w > width_px - kMarginRightPx && x > kMarginLeftPx) {
      y += kLegendRowPx;
      x = kMarginLeftPx;
    }
    if (entry.bar) {
      out += "<rect x=\"" + Px(x) + "\" y=\"" + Px(y - 8) + "\" width=\"18\" height=\"9\" fill=\"" +
             entry.colour + "\"/>";
    } else {
      out += "<line x1=\"" + Px(x) + "\" y1=\"" + Px(y - 4) + "\" x2=\"" + Px(x + 18) + "\" y2=\"" +
             Px(y - 4) + "\" stroke=\"" + entry.colour + "\" stroke-width=\"2\"" +
             (entry.dashed ? " stroke-dasharray=\"5 3\"" : "") + "/>";
    }
    out += TextElement(x + 24, y, "", entry.name);
    x += w;
  }
  return out + "</g>";
}

double TopMarginPx(int legend_rows) { return 10.0 + kLegendRowPx * legend_rows + 4.0; }

// The axes of a plot frame: the box, grid lines and tick labels, and the axis labels.
std::string AxesSvg(const PlotFrame& frame,
                    std::string_view x_label,
                    std::string_view y_label,
                    bool x_ticks) {
  std::string out = "<g class=\"axes\">";
  const double right = frame.left_px + frame.width_px;
  const double bottom = frame.top_px + frame.height_px;
  const int y_decimals = TickDecimals(frame.y_ticks);
  for (double tick : frame.y_ticks) {
    if (tick < frame.y_min - 1e-9 * std::abs(frame.y_max - frame.y_min) ||
        tick > frame.y_max + 1e-9 * std::abs(frame.y_max - frame.y_min)) {
      continue;
    }
    const double y = frame.Y(tick);
    out += "<line x1=\"" + Px(frame.left_px) + "\" y1=\"" + Px(y) + "\" x2=\"" + Px(right) + "\" y2=\"" +
           Px(y) + "\" stroke=\"#dddddd\"/>";
    out += TextElement(frame.left_px - 5, y + 4, "end", FixedText(tick, y_decimals));
  }
  if (x_ticks) {
    const int x_decimals = TickDecimals(frame.x_ticks);
    for (double tick : frame.x_ticks) {
      if (tick < frame.x_min - 1e-9 * std::abs(frame.x_max - frame.x_min) ||
          tick > frame.x_max + 1e-9 * std::abs(frame.x_max - frame.x_min)) {
        continue;
      }
      const double x = frame.X(tick);
      out += "<line x1=\"" + Px(x) + "\" y1=\"" + Px(bottom) + "\" x2=\"" + Px(x) + "\" y2=\"" +
             Px(bottom + 4) + "\" stroke=\"#333333\"/>";
      out += TextElement(x, bottom + 16, "middle", FixedText(tick, x_decimals));
    }
  }
  out += "<rect x=\"" + Px(frame.left_px) + "\" y=\"" + Px(frame.top_px) + "\" width=\"" +
         Px(frame.width_px) + "\" height=\"" + Px(frame.height_px) + "\" fill=\"none\" stroke=\"#333333\"/>";
  out += TextElement(frame.left_px + frame.width_px / 2, bottom + 36, "middle", x_label, "class=\"x-label\"");
  const double y_mid = frame.top_px + frame.height_px / 2;
  out += TextElement(
      14, y_mid, "middle", y_label, "class=\"y-label\" transform=\"rotate(-90 14 " + Px(y_mid) + ")\"");
  return out + "</g>";
}

std::vector<LegendEntry> LineLegend(const std::vector<PlotSeries>& series) {
  std::vector<LegendEntry> entries;
  for (std::size_t i = 0; i < series.size(); ++i) {
    entries.push_back({series[i].name,
                       series[i].colour.empty() ? std::string(PlotColour(i)) : series[i].colour,
                       series[i].dashed.value_or(i % 2 == 1),
                       false});
  }
  return entries;
}

}  // namespace

std::string XmlEscape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string_view PlotColour(std::size_t index) {
  // Okabe & Ito's colour-blind-safe palette, without its yellow (too pale on white paper).
  static constexpr std::array<std::string_view, 7> kPalette = {
      "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000"};
  return kPalette[index % kPalette.size()];
}

std::vector<double> NiceTicks(double min, double max, int target) {
  if (!std::isfinite(min) || !std::isfinite(max)) return {0.0, 1.0};
  if (min > max) std::swap(min, max);
  if (max - min < 1e-12 * std::max(1.0, std::abs(max))) {
    const double pad = std::abs(min) > 1e-12 ? std::abs(min) * 0.1 : 1.0;
    min -= pad;
    max += pad;
  }
  target = std::max(target, 2);
  const double raw = (max - min) / target;
  if (!std::isfinite(raw) || !(raw > 0.0)) return {min, max};  // a range beyond doubles: its ends alone
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (double factor : {1.0, 2.0, 5.0, 10.0}) {
    step = factor * magnitude;
    if (raw <= step * 1.000001) break;
  }
  const double first = std::floor(min / step + 1e-9) * step;
  std::vector<double> ticks;
  for (int i = 0; i < 1000; ++i) {
    const double tick = first + i * step;
    ticks.push_back(std::abs(tick) < step * 1e-9 ? 0.0 : tick);
    if (tick >= max - step * 1e-9) break;
  }
  return ticks;
}

void DownsampleMinMax(const std::vector<double>& x,
                      const std::vector<double>& y,
                      std::size_t max_points,
                      std::vector<double>* out_x,
                      std::vector<double>* out_y) {
  THROW_CHECK_EQ(x.size(), y.size(), "x and y must have the same size");
  THROW_CHECK_GE(max_points, std::size_t{3}, "max_points must be >= 3");
  out_x->clear();
  out_y->clear();
  const std::size_t n = y.size();
  if (n <= max_points) {
    *out_x = x;
    *out_y = y;
    return;
  }
  const std::size_t buckets = max_points / 3;
  for (std::size_t b = 0; b < buckets; ++b) {
    const std::size_t begin = b * n / buckets;
    const std::size_t end = (b + 1) * n / buckets;
    std::size_t lo = end, hi = end, gap = end;
    for (std::size_t i = begin; i < end; ++i) {
      if (!std::isfinite(y[i])) {
        if (gap == end) gap = i;
        continue;
      }
      if (lo == end || y[i] < y[lo]) lo = i;
      if (hi == end || y[i] > y[hi]) hi = i;
    }
    std::array<std::size_t, 3> keep = {lo, hi, gap};
    std::sort(keep.begin(), keep.end());
    for (std::size_t k = 0; k < keep.size(); ++k) {
      const std::size_t i = keep[k];
      if (i == end || (k > 0 && keep[k - 1] == i)) continue;
      // Two gap markers in a row say no more than one.
      if (i == gap && !out_y->empty() && !std::isfinite(out_y->back())) continue;
      out_x->push_back(x[i]);
      out_y->push_back(i == gap ? kNaN : y[i]);
    }
  }
}

void LinePlotOptions::Check() const {
  THROW_CHECK_GE(width_px, 200, "width_px must be >= 200");
  THROW_CHECK_GE(height_px, 120, "height_px must be >= 120");
  THROW_CHECK_GE(max_points, std::size_t{3}, "max_points must be >= 3");
  if (x_min && x_max) THROW_CHECK_LT(*x_min, *x_max, "x_min must be below x_max");
  if (y_min && y_max) THROW_CHECK_LT(*y_min, *y_max, "y_min must be below y_max");
}

PlotFrame LinePlotFrame(const std::vector<PlotSeries>& series, const LinePlotOptions& options) {
  options.Check();
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo;
  double y_lo = x_lo, y_hi = -x_lo;
  for (const PlotSeries& s : series) {
    for (std::size_t i = 0; i < s.y.size() && i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i])) continue;
      x_lo = std::min(x_lo, s.x[i]);
      x_hi = std::max(x_hi, s.x[i]);
      if (!std::isfinite(s.y[i])) continue;
      y_lo = std::min(y_lo, s.y[i]);
      y_hi = std::max(y_hi, s.y[i]);
    }
  }
  PlotFrame frame;
  const int legend_rows = LegendRows(LineLegend(series), options.width_px);
  frame.left_px = kMarginLeftPx;
  frame.top_px = TopMarginPx(legend_rows);
  frame.width_px = options.width_px - kMarginLeftPx - kMarginRightPx;
  frame.height_px = options.height_px - frame.top_px - kMarginBottomPx;
  if (!std::isfinite(x_lo)) x_lo = 0.0, x_hi = 1.0;
  frame.x_min = options.x_min.value_or(x_lo);
  frame.x_max = options.x_max.value_or(x_hi);
  if (!(frame.x_max > frame.x_min)) {
    const double centre = frame.x_min;
    frame.x_min = centre - 0.5;
    frame.x_max = centre + 0.5;
  }
  frame.x_ticks = NiceTicks(frame.x_min, frame.x_max, 8);
  if (!std::isfinite(y_lo)) y_lo = 0.0, y_hi = 1.0;
  if (options.y_min) y_lo = *options.y_min;
  if (options.y_max) y_hi = *options.y_max;
  frame.y_ticks = NiceTicks(y_lo, y_hi, 5);
  frame.y_min = options.y_min.value_or(frame.y_ticks.front());
  frame.y_max = options.y_max.value_or(frame.y_ticks.back());
  if (!(frame.y_max > frame.y_min)) frame.y_max = frame.y_min + 1.0;
  return frame;
}

std::string LinePlotSvg(const std::vector<PlotSeries>& series, const LinePlotOptions& options) {
  const PlotFrame frame = LinePlotFrame(series, options);
  std::string out = SvgOpen(options.width_px, options.height_px, "line-plot");
  out += AxesSvg(frame, options.x_label, options.y_label, true);
  bool any = false;
  const std::vector<LegendEntry> legend = LineLegend(series);
  std::vector<double> xs, ys;
  for (std::size_t s = 0; s < series.size(); ++s) {
    const PlotSeries& one = series[s];
    THROW_CHECK_EQ(one.x.size(), one.y.size(), "series '" + one.name + "': x and y differ in size");
    DownsampleMinMax(one.x, one.y, options.max_points, &xs, &ys);
    std::string path;
    std::string dots;
    std::size_t run = 0;  // points in the current run
    double run_x = 0, run_y = 0;
    auto end_run = [&]() {
      if (run == 1) {
        dots += "<circle cx=\"" + Px(run_x) + "\" cy=\"" + Px(run_y) + "\" r=\"1.8\" fill=\"" +
                legend[s].colour + "\"/>";
      }
      run = 0;
    };
    for (std::size_t i = 0; i < xs.size(); ++i) {
      if (!std::isfinite(xs[i]) || !std::isfinite(ys[i])) {
        end_run();
        continue;
      }
      const double px = frame.X(std::clamp(xs[i], frame.x_min, frame.x_max));
      const double py = frame.Y(std::clamp(ys[i], frame.y_min, frame.y_max));
      path += (run == 0 ? (path.empty() ? "M" : " M") : " L") + Px(px) + "," + Px(py);
      run_x = px;
      run_y = py;
      ++run;
      any = true;
    }
    end_run();
    out += "<g class=\"series\" data-name=\"" + XmlEscape(one.name) + "\">";
    if (!path.empty()) {
      out += "<path d=\"" + path + "\" fill=\"none\" stroke=\"" + legend[s].colour +
             "\" stroke-width=\"1.5\" stroke-linejoin=\"round\"" +
             (legend[s].dashed ? " stroke-dasharray=\"5 3\"" : "") + "/>";
    }
    out += dots + "</g>";
  }
  if (!any) {
    out += TextElement(frame.left_px + frame.width_px / 2,
                       frame.top_px + frame.height_px / 2,
                       "middle",
                       options.empty_text,
                       "class=\"empty\" fill=\"#666666\"");
  }
  out += LegendSvg(legend, options.width_px);
  return out + "</svg>";
}

void BarPlotOptions::Check() const {
  THROW_CHECK_GE(width_px, 200, "width_px must be >= 200");
  THROW_CHECK_GE(height_px, 120, "height_px must be >= 120");
  if (y_max) THROW_CHECK_GT(*y_max, 0.0, "y_max must be > 0");
  THROW_CHECK_LE(value_decimals, 6, "value_decimals must be -1..6");
  THROW_CHECK_GE(value_decimals, -1, "value_decimals must be -1..6");
}

std::string BarPlotSvg(const std::vector<std::string>& categories,
                       const std::vector<BarSeries>& series,
                       const BarPlotOptions& options) {
  options.Check();
  std::vector<LegendEntry> legend;
  double largest = 0.0, smallest = 0.0;
  for (std::size_t s = 0; s < series.size(); ++s) {
    THROW_CHECK_EQ(series[s].values.size(),
                   categories.size(),
                   "series '" + series[s].name + "': one value per category expected");
    legend.push_back({series[s].name,
                      series[s].colour.empty() ? std::string(PlotColour(s)) : series[s].colour,
                      false,
                      true});
    for (double v : series[s].values) {
      if (std::isfinite(v)) largest = std::max(largest, v), smallest = std::min(smallest, v);
    }
  }
  PlotFrame frame;
  frame.left_px = kMarginLeftPx;
  frame.top_px = TopMarginPx(LegendRows(legend, options.width_px)) + 8.0;  // room for the value labels
  frame.width_px = options.width_px - kMarginLeftPx - kMarginRightPx;
  frame.height_px = options.height_px - frame.top_px - kMarginBottomPx;
  const double top_value = options.y_max.value_or(largest > 0.0 || smallest < 0.0 ? largest : 1.0);
  frame.y_ticks = NiceTicks(smallest, std::max(top_value, smallest < 0.0 ? 0.0 : top_value), 5);
  frame.y_min = std::min(0.0, frame.y_ticks.front());
  frame.y_max = options.y_max.value_or(std::max(0.0, frame.y_ticks.back()));
  if (!(frame.y_max > frame.y_min)) frame.y_max = frame.y_min + 1.0;
  frame.x_min = 0.0;
  frame.x_max = std::max<double>(1.0, static_cast<double>(categories.size()));

  std::string out = SvgOpen(options.width_px, options.height_px, "bar-plot");
  out += AxesSvg(frame, options.x_label, options.y_label, false);
  const double group_px = frame.width_px / frame.x_max;
  const double bar_px = series.empty() ? 0.0 : group_px * 0.8 / static_cast<double>(series.size());
  const double bottom = frame.top_px + frame.height_px;
  for (std::size_t c = 0; c < categories.size(); ++c) {
    const double group_left = frame.left_px + group_px * static_cast<double>(c);
    out += TextElement(group_left + group_px / 2, bottom + 16, "middle", categories[c]);
    for (std::size_t s = 0; s < series.size(); ++s) {
      const double value = series[s].values[c];
      if (!std::isfinite(value)) continue;
      const double end = frame.Y(std::clamp(value, frame.y_min, frame.y_max));
      const double zero = frame.Y(0.0);
      const double top = std::min(end, zero);
      const double x = group_left + group_px * 0.1 + bar_px * static_cast<double>(s);
      out += "<rect class=\"bar\" x=\"" + Px(x) + "\" y=\"" + Px(top) + "\" width=\"" + Px(bar_px * 0.92) +
             "\" height=\"" + Px(std::abs(zero - end)) + "\" fill=\"" + legend[s].colour + "\"><title>" +
             XmlEscape(series[s].name + ", " + categories[c] + ": " + FixedText(value, 3)) +
             "</title></rect>";
      if (options.value_decimals >= 0) {
        out += TextElement(x + bar_px * 0.46,
                           value < 0.0 ? end + 11 : end - 3,
                           "middle",
                           FixedText(value, options.value_decimals),
                           "font-size=\"9\"");
      }
    }
  }
  if (categories.empty() || series.empty()) {
    out += TextElement(frame.left_px + frame.width_px / 2,
                       frame.top_px + frame.height_px / 2,
                       "middle",
                       "no data",
                       "class=\"empty\" fill=\"#666666\"");
  }
  out += LegendSvg(legend, options.width_px);
  return out + "</svg>";
}

void HeatStripOptions::Check() const {
  THROW_CHECK_GE(width_px, 200, "width_px must be >= 200");
  THROW_CHECK_GE(row_height_px, 6, "row_height_px must be >= 6");
  THROW_CHECK_GE(label_width_px, 0, "label_width_px must be >= 0");
  THROW_CHECK_LT(label_width_px, width_px - 100, "label_width_px leaves no room for the strip");
  THROW_CHECK_LT(x_min, x_max, "x_min must be below x_max");
  THROW_CHECK_GE(max_cells, std::size_t{1}, "max_cells must be >= 1");
}

std::string HeatColour(double value) {
  if (!std::isfinite(value)) return "#e6e6e6";
  // Steps of 0.05 from pale (#f7fbff) over mid blue (#6baed6) to dark blue (#08306b).
  const double v = std::round(std::clamp(value, 0.0, 1.0) * 20.0) / 20.0;
  static constexpr double kStops[3][3] = {{247, 251, 255}, {107, 174, 214}, {8, 48, 107}};
  const int segment = v < 0.5 ? 0 : 1;
  const double t = v < 0.5 ? v * 2.0 : (v - 0.5) * 2.0;
  char buffer[8];
  int rgb[3];
  for (int k = 0; k < 3; ++k) {
    rgb[k] =
        static_cast<int>(std::lround(kStops[segment][k] + t * (kStops[segment + 1][k] - kStops[segment][k])));
  }
  std::snprintf(buffer, sizeof(buffer), "#%02x%02x%02x", rgb[0], rgb[1], rgb[2]);
  return buffer;
}

std::string HeatStripSvg(const std::vector<HeatStripRow>& rows, const HeatStripOptions& options) {
  options.Check();
  const double row_gap_px = 3.0;
  PlotFrame frame;
  frame.left_px = options.label_width_px + 8.0;
  frame.top_px = 8.0;
  frame.width_px = options.width_px - frame.left_px - kMarginRightPx;
  frame.height_px =
      std::max<double>(1.0, static_cast<double>(rows.size())) * (options.row_height_px + row_gap_px);
  frame.x_min = options.x_min;
  frame.x_max = options.x_max;
  frame.x_ticks = NiceTicks(frame.x_min, frame.x_max, 8);
  const double axis_y = frame.top_px + frame.height_px;
  const int height_px = static_cast<int>(std::ceil(axis_y + 40.0 + 30.0));

  std::string out = SvgOpen(options.width_px, height_px, "heat-strip");
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const HeatStripRow& row = rows[r];
    const double y = frame.top_px + static_cast<double>(r) * (options.row_height_px + row_gap_px);
    out += "<g class=\"row\" data-label=\"" + XmlEscape(row.label) + "\">";
    out += TextElement(frame.left_px - 6, y + options.row_height_px / 2.0 + 4, "end", row.label);
    const std::size_t n = row.values.size();
    const std::size_t cells = std::min(n, options.max_cells);
    // Cells of equal colour next to each other are drawn as one rectangle.
    std::size_t run_begin = 0;
    std::string run_colour;
    double run_lo = 0, run_hi = 0;
    auto flush = [&](std::size_t run_end) {
      if (run_colour.empty()) return;
      const double t0 = frame.x_min + (frame.x_max - frame.x_min) * static_cast<double>(run_begin) / cells;
      const double t1 = frame.x_min + (frame.x_max - frame.x_min) * static_cast<double>(run_end) / cells;
      const std::string value =
          std::isfinite(run_lo) ? (run_lo == run_hi ? FixedText(run_lo, 2)
                                                    : FixedText(run_lo, 2) + " to " + FixedText(run_hi, 2))
                                : std::string("no data");
      out += "<rect class=\"cell\" x=\"" + Px(frame.X(t0)) + "\" y=\"" + Px(y) + "\" width=\"" +
             Px(frame.X(t1) - frame.X(t0)) + "\" height=\"" + std::to_string(options.row_height_px) +
             "\" fill=\"" + run_colour + "\"><title>" +
             XmlEscape(row.label + ", " + FixedText(t0, 2) + " to " + FixedText(t1, 2) + ": " + value) +
             "</title></rect>";
    };
    for (std::size_t c = 0; c < cells; ++c) {
      const std::size_t begin = c * n / cells;
      const std::size_t end = (c + 1) * n / cells;
      double sum = 0.0;
      int count = 0;
      for (std::size_t i = begin; i < end; ++i) {
        if (std::isfinite(row.values[i])) {
          sum += std::clamp(row.values[i], 0.0, 1.0);
          ++count;
        }
      }
      const double value = count > 0 ? sum / count : kNaN;
      const std::string colour = HeatColour(value);
      if (colour != run_colour) {
        flush(c);
        run_begin = c;
        run_colour = colour;
        run_lo = run_hi = value;
      } else if (std::isfinite(value)) {
        run_lo = std::min(run_lo, value);
        run_hi = std::max(run_hi, value);
      }
    }
    flush(cells);
    if (n == 0) {
      out += TextElement(frame.left_px + 4,
                         y + options.row_height_px / 2.0 + 4,
                         "",
                         "no data",
                         "class=\"empty\" fill=\"#666666\"");
    }
    out += "</g>";
  }
  if (rows.empty()) {
    out += TextElement(frame.left_px + frame.width_px / 2,
                       frame.top_px + frame.height_px / 2 + 4,
                       "middle",
                       "no data",
                       "class=\"empty\" fill=\"#666666\"");
  }
  // The time axis.
  out += "<g class=\"axes\"><line x1=\"" + Px(frame.left_px) + "\" y1=\"" + Px(axis_y) + "\" x2=\"" +
         Px(frame.left_px + frame.width_px) + "\" y2=\"" + Px(axis_y) + "\" stroke=\"#333333\"/>";
  const int decimals = TickDecimals(frame.x_ticks);
  for (double tick : frame.x_ticks) {
    if (tick < frame.x_min - 1e-9 || tick > frame.x_max + 1e-9) continue;
    const double x = frame.X(tick);
    out += "<line x1=\"" + Px(x) + "\" y1=\"" + Px(axis_y) + "\" x2=\"" + Px(x) + "\" y2=\"" +
           Px(axis_y + 4) + "\" stroke=\"#333333\"/>";
    out += TextElement(x, axis_y + 16, "middle", FixedText(tick, decimals));
  }
  out += TextElement(
      frame.left_px + frame.width_px / 2, axis_y + 32, "middle", options.x_label, "class=\"x-label\"");
  out += "</g>";
  // The colour scale.
  const double scale_y = axis_y + 44.0;
  double x = frame.left_px;
  out += "<g class=\"legend\">" + TextElement(x, scale_y + 10, "", options.low_label);
  x += kCharWidthPx * static_cast<double>(options.low_label.size()) + 6.0;
  for (int k = 0; k <= 10; ++k) {
    out += "<rect x=\"" + Px(x) + "\" y=\"" + Px(scale_y) + "\" width=\"14\" height=\"12\" fill=\"" +
           HeatColour(k / 10.0) + "\"/>";
    x += 14.0;
  }
  out += TextElement(x + 6, scale_y + 10, "", options.high_label);
  x += 12.0 + kCharWidthPx * static_cast<double>(options.high_label.size()) + 12.0;
  out += "<rect x=\"" + Px(x) + "\" y=\"" + Px(scale_y) + "\" width=\"14\" height=\"12\" fill=\"" +
         HeatColour(kNaN) + "\"/>";
  out += TextElement(x + 20, scale_y + 10, "", "no data");
  x += 20.0 + kCharWidthPx * 7 + 16.0;
  if (!options.scale_label.empty()) out += TextElement(x, scale_y + 10, "", "colour: " + options.scale_label);
  out += "</g>";
  return out + "</svg>";
}

}  // namespace kinmocap
