// File: svg_plot.h
// -----------------------------------------------------------------------------
// Small SVG plots for the visual report (io/html_report.h): line plots over
// time, grouped bar plots and heat strips, each returned as one self-contained
// "<svg ...>...</svg>" element (no script, no external reference, no font
// file) to be inlined in an HTML page.
//
// Conventions:
//  * Every plot has axes with ticks at 1-2-5 steps ("nice" numbers), an axis
//    label with its unit ("time (s)", "angle (deg)") and a legend of its series.
//  * Line plots: a NaN y value is a gap (the line stops and starts again); a
//    lone finite value between gaps is drawn as a dot. A series longer than
//    max_points is reduced to at most max_points points by min/max buckets
//    (DownsampleMinMax): every bucket keeps its smallest and largest value, in
//    time order, and a gap marker where it held a NaN, so spikes and gaps of a
//    1-hour take survive and the page stays small.
//  * Heat strips: one row per label, values in [0, 1] over a shared time axis,
//    averaged into at most max_cells cells per row; NaN (no data) is light grey.
//  * Coordinates are written with one decimal (0.1 px); the plot area's mapping
//    is PlotFrame, so a caller (or a test) can tell where a value lands.
//  * Colours: a colour-blind-safe palette (Okabe and Ito) by series index, and
//    every other series dashed, so a grey-scale print still tells them apart.
//  * Text is XML-escaped (XmlEscape).
//
// Example:
//   PlotSeries left;
//   left.name = "knee flexion left";
//   left.x = time_s;    // seconds
//   left.y = left_deg;  // NaN where undefined
//   LinePlotOptions options;
//   options.y_label = "angle (deg)";
//   const std::string svg = LinePlotSvg({left, right}, options);
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

// `text` with &, <, >, " and ' replaced by their XML entities (valid in SVG and HTML text and attributes).
std::string XmlEscape(std::string_view text);

// The i-th colour of the palette (cycles after 7), e.g. "#0072B2".
std::string_view PlotColour(std::size_t index);

// "Nice" tick positions covering [min, max] (1, 2 or 5 times a power of ten apart, about `target` of
// them); the first is <= min and the last >= max. min == max gives ticks around the value; non-finite
// bounds give {0, 1}.
std::vector<double> NiceTicks(double min, double max, int target = 5);

// Min/max bucket downsampling of (x, y) to at most `max_points` points (>= 3; fewer points are returned
// unchanged): the samples are cut into max_points / 3 buckets of consecutive indices; each keeps, in index
// order, its smallest and its largest finite y and (where it held a NaN) one NaN at the first NaN's x, so
// the extremes and the gaps stay. x and y have the same size.
void DownsampleMinMax(const std::vector<double>& x,
                      const std::vector<double>& y,
                      std::size_t max_points,
                      std::vector<double>* out_x,
                      std::vector<double>* out_y);

struct PlotSeries {
  std::string name;              // legend text
  std::vector<double> x;         // e.g. time (s); same size as y
  std::vector<double> y;         // NaN: no value (a gap)
  std::string colour;            // CSS colour; empty: PlotColour(series index)
  std::optional<bool> dashed{};  // unset: every other series (by index) dashed
};

struct LinePlotOptions {
  int width_px = 760;   // the whole SVG; >= 200
  int height_px = 260;  // >= 120
  std::string x_label = "time (s)";
  std::string y_label;  // with its unit, e.g. "angle (deg)"
  // Axis ranges; unset: the data's range rounded out to ticks (NiceTicks).
  std::optional<double> x_min, x_max, y_min, y_max;
  std::size_t max_points = 1200;       // per series, after DownsampleMinMax; >= 3
  std::string empty_text = "no data";  // shown when no series has a finite value

  void Check() const;  // throws std::invalid_argument
};

// Where values land in a plot: the plot area in SVG pixels and the axis ranges it shows.
struct PlotFrame {
  double left_px = 0, top_px = 0, width_px = 0, height_px = 0;
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  std::vector<double> x_ticks, y_ticks;

  double X(double x) const { return left_px + (x - x_min) / (x_max - x_min) * width_px; }
  double Y(double y) const { return top_px + height_px - (y - y_min) / (y_max - y_min) * height_px; }
};

// The frame LinePlotSvg uses for these series and options.
PlotFrame LinePlotFrame(const std::vector<PlotSeries>& series, const LinePlotOptions& options);
// The line plot: per series one <path class="series"> (and <circle>s for lone points), axes, ticks,
// labels and a legend. Values outside a given range are clipped to the plot area.
std::string LinePlotSvg(const std::vector<PlotSeries>& series, const LinePlotOptions& options);

struct BarSeries {
  std::string name;            // legend text
  std::vector<double> values;  // one per category; NaN: no bar
  std::string colour{};        // empty: PlotColour(series index)
};

struct BarPlotOptions {
  int width_px = 760;
  int height_px = 240;
  std::string x_label;  // what the categories are
  std::string y_label;  // with its unit
  // Unset: the largest value rounded up to a tick. The axis includes 0; negative values hang below it.
  std::optional<double> y_max;
  int value_decimals = 1;  // the value written above each bar (-1: none)

  void Check() const;
};

// Grouped bars: one group per category, one bar per series, from 0 up (or down) to the value, the value
// written at its end (value_decimals).
std::string BarPlotSvg(const std::vector<std::string>& categories,
                       const std::vector<BarSeries>& series,
                       const BarPlotOptions& options);

struct HeatStripRow {
  std::string label;           // at the left of the row
  std::vector<double> values;  // in [0, 1] (clamped), one per sample of the shared time axis; NaN: no data
};

struct HeatStripOptions {
  int width_px = 760;
  int row_height_px = 18;  // >= 6
  int label_width_px = 200;
  double x_min = 0.0, x_max = 1.0;  // the time axis the samples span (samples are evenly spread over it)
  std::string x_label = "time (s)";
  std::size_t max_cells = 400;                    // per row; >= 1
  std::string low_label = "0", high_label = "1";  // the colour scale's ends
  std::string scale_label;                        // what the colour means, e.g. "fraction of joints"

  void Check() const;
};

// The colour of a heat-strip value (0: pale, 1: dark blue; NaN: light grey).
std::string HeatColour(double value);
// Rows of coloured cells (<rect class="cell">, each with a <title> giving its time span and value), a time
// axis and a colour scale. Rows of different lengths each span the whole axis.
std::string HeatStripSvg(const std::vector<HeatStripRow>& rows, const HeatStripOptions& options);

}  // namespace kinmocap
