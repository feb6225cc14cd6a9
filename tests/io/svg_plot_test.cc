// The SVG plots of io/svg_plot.h: known points land at the coordinates of their PlotFrame (to 0.1 px), a
// NaN breaks the line into two sub-paths and a lone value becomes a dot, min/max downsampling keeps the
// extremes and the gaps within its bound, ticks are 1-2-5 steps covering the range, text is escaped, the
// bar and heat-strip plots draw one bar / cells per value, and nothing refers to a URL.
#include "kinmocap/io/svg_plot.h"

#include "io/quoted_after.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string Point(double x, double y) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.1f,%.1f", x, y);
  return buffer;
}

// The d attributes of the series paths, in order.
std::vector<std::string> PathData(const std::string& svg) { return QuotedAfter(svg, "<path d=\""); }

std::size_t Count(const std::string& text, const std::string& what) {
  std::size_t count = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++count;
  return count;
}

PlotSeries Line(std::string name, std::vector<double> x, std::vector<double> y) {
  PlotSeries series;
  series.name = std::move(name);
  series.x = std::move(x);
  series.y = std::move(y);
  return series;
}

BarSeries Bars(std::string name, std::vector<double> values) {
  BarSeries series;
  series.name = std::move(name);
  series.values = std::move(values);
  return series;
}

LinePlotOptions FixedRange() {
  LinePlotOptions options;
  options.width_px = 400;
  options.height_px = 200;
  options.x_min = 0.0;
  options.x_max = 10.0;
  options.y_min = 0.0;
  options.y_max = 100.0;
  options.y_label = "angle (deg)";
  return options;
}

TEST(SvgPlot, PointsLandWhereTheFrameSays) {
  const std::vector<PlotSeries> series = {Line("knee", {0, 5, 10}, {0, 50, 100})};
  const LinePlotOptions options = FixedRange();
  const PlotFrame frame = LinePlotFrame(series, options);
  // The plot area lies inside the SVG with room for the axis labels, the legend above it.
  EXPECT_GT(frame.left_px, 30.0);
  EXPECT_LT(frame.left_px + frame.width_px, 400.0);
  EXPECT_GT(frame.top_px, 15.0);
  EXPECT_LT(frame.top_px + frame.height_px, 200.0 - 30.0);
  EXPECT_DOUBLE_EQ(frame.X(0.0), frame.left_px);
  EXPECT_DOUBLE_EQ(frame.X(10.0), frame.left_px + frame.width_px);
  EXPECT_DOUBLE_EQ(frame.Y(0.0), frame.top_px + frame.height_px);  // y grows upward
  EXPECT_DOUBLE_EQ(frame.Y(100.0), frame.top_px);

  const std::string svg = LinePlotSvg(series, options);
  const std::vector<std::string> paths = PathData(svg);
  ASSERT_EQ(paths.size(), 1u);
  EXPECT_EQ(paths[0],
            "M" + Point(frame.X(0), frame.Y(0)) + " L" + Point(frame.X(5), frame.Y(50)) + " L" +
                Point(frame.X(10), frame.Y(100)));
  EXPECT_EQ(svg.rfind("<svg ", 0), 0u);
  EXPECT_EQ(svg.substr(svg.size() - 6), "</svg>");
  EXPECT_THAT(svg, HasSubstr(">angle (deg)</text>"));
  EXPECT_THAT(svg, HasSubstr(">time (s)</text>"));
  EXPECT_THAT(svg, HasSubstr(">knee</text>"));  // the legend
  EXPECT_THAT(svg, Not(HasSubstr("http")));     // no namespace URL, no external reference
}

TEST(SvgPlot, TicksAreLabelledAtNiceSteps) {
  const std::string svg = LinePlotSvg({Line("a", {0, 10}, {0, 100})}, FixedRange());
  for (const char* label :
       {">0</text>", ">20</text>", ">40</text>", ">100</text>", ">2</text>", ">10</text>"}) {
    EXPECT_THAT(svg, HasSubstr(label));
  }
  EXPECT_EQ(NiceTicks(0.0, 100.0, 5), (std::vector<double>{0, 20, 40, 60, 80, 100}));
  EXPECT_EQ(NiceTicks(-3.2, 7.9, 5), (std::vector<double>{-5, 0, 5, 10}));
  EXPECT_EQ(NiceTicks(-3.2, 7.9, 8), (std::vector<double>{-4, -2, 0, 2, 4, 6, 8}));
  const std::vector<double> small = NiceTicks(0.012, 0.047, 4);
  EXPECT_LE(small.front(), 0.012);
  EXPECT_GE(small.back(), 0.047);
  EXPECT_NEAR(small[1] - small[0], 0.01, 1e-12);
  EXPECT_EQ(NiceTicks(kNaN, 1.0), (std::vector<double>{0, 1}));
  EXPECT_EQ(NiceTicks(-1e308, 1e308), (std::vector<double>{-1e308, 1e308}));  // the range overflows
  const std::string huge = LinePlotSvg({Line("a", {0, 1}, {-1e308, 1e308})}, LinePlotOptions());
  EXPECT_THAT(huge, HasSubstr("<path d=\"M"));
  const std::vector<double> flat = NiceTicks(5.0, 5.0);
  EXPECT_LT(flat.front(), 5.0);
  EXPECT_GT(flat.back(), 5.0);
}

TEST(SvgPlot, AutomaticRangeCoversTheData) {
  LinePlotOptions options;
  const PlotFrame frame = LinePlotFrame({Line("a", {2, 3, 4}, {-13, 7, 42})}, options);
  EXPECT_DOUBLE_EQ(frame.x_min, 2.0);  // time: the data's span exactly
  EXPECT_DOUBLE_EQ(frame.x_max, 4.0);
  EXPECT_LE(frame.y_min, -13.0);  // values: rounded out to ticks
  EXPECT_GE(frame.y_max, 42.0);
  EXPECT_DOUBLE_EQ(frame.y_min, frame.y_ticks.front());
}

TEST(SvgPlot, NanIsAGapAndALoneValueADot) {
  const LinePlotOptions options = FixedRange();
  const std::vector<PlotSeries> series = {
      Line("hip", {0, 1, 2, 3, 4, 5, 6}, {10, 20, kNaN, 30, 40, kNaN, 60})};
  const PlotFrame frame = LinePlotFrame(series, options);
  const std::string svg = LinePlotSvg(series, options);
  const std::vector<std::string> paths = PathData(svg);
  ASSERT_EQ(paths.size(), 1u);
  EXPECT_EQ(paths[0],
            "M" + Point(frame.X(0), frame.Y(10)) + " L" + Point(frame.X(1), frame.Y(20)) + " M" +
                Point(frame.X(3), frame.Y(30)) + " L" + Point(frame.X(4), frame.Y(40)) + " M" +
                Point(frame.X(6), frame.Y(60)));
  // The last value has no neighbour: a dot shows it.
  char dot[80];
  std::snprintf(dot, sizeof(dot), "<circle cx=\"%.1f\" cy=\"%.1f\"", frame.X(6), frame.Y(60));
  EXPECT_THAT(svg, HasSubstr(dot));
  EXPECT_EQ(Count(svg, "<circle"), 1u);
}

TEST(SvgPlot, ValuesOutsideTheRangeAreClippedToTheArea) {
  const LinePlotOptions options = FixedRange();
  const std::vector<PlotSeries> series = {Line("a", {0, 10}, {-50, 500})};
  const PlotFrame frame = LinePlotFrame(series, options);
  EXPECT_EQ(PathData(LinePlotSvg(series, options))[0],
            "M" + Point(frame.X(0), frame.Y(0)) + " L" + Point(frame.X(10), frame.Y(100)));
}

TEST(SvgPlot, DownsamplingKeepsTheExtremesAndTheGapsWithinItsBound) {
  const std::size_t n = 100000;  // about an hour at 30 Hz
  std::vector<double> x(n), y(n);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = static_cast<double>(i) / 30.0;
    y[i] = std::sin(static_cast<double>(i) * 0.01) * 10.0;
  }
  y[54321] = 250.0;                                         // a one-sample spike
  y[77777] = -300.0;                                        // and a dip
  for (std::size_t i = 20000; i < 20100; ++i) y[i] = kNaN;  // a gap of 100 samples
  std::vector<double> out_x, out_y;
  DownsampleMinMax(x, y, 900, &out_x, &out_y);
  ASSERT_EQ(out_x.size(), out_y.size());
  EXPECT_LE(out_y.size(), 900u);
  EXPECT_GT(out_y.size(), 400u);
  double lo = 0, hi = 0;
  int gaps = 0;
  for (std::size_t i = 0; i < out_y.size(); ++i) {
    if (std::isnan(out_y[i])) {
      ++gaps;
      EXPECT_NEAR(out_x[i], 20000.0 / 30.0, 200.0 / 30.0);  // the gap is where it was
      continue;
    }
    lo = std::min(lo, out_y[i]);
    hi = std::max(hi, out_y[i]);
    if (i > 0) {
      EXPECT_GT(out_x[i], out_x[i - 1]);  // time order kept
    }
  }
  EXPECT_EQ(hi, 250.0);
  EXPECT_EQ(lo, -300.0);
  EXPECT_GE(gaps, 1);
  EXPECT_LE(gaps, 2);  // the gap spans at most two buckets
  // Short series pass unchanged.
  DownsampleMinMax({1, 2, 3}, {4, kNaN, 6}, 3, &out_x, &out_y);
  EXPECT_EQ(out_x, (std::vector<double>{1, 2, 3}));
  EXPECT_TRUE(std::isnan(out_y[1]));
  EXPECT_THROW(DownsampleMinMax({1}, {1, 2}, 10, &out_x, &out_y), std::invalid_argument);
}

TEST(SvgPlot, ALongSeriesMakesABoundedPlot) {
  const std::size_t n = 100000;
  std::vector<double> x(n), y(n);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = static_cast<double>(i) / 30.0;
    y[i] = static_cast<double>(i % 97);
  }
  LinePlotOptions options;
  options.max_points = 600;
  const std::string svg = LinePlotSvg({Line("a", x, y), Line("b", x, y)}, options);
  const std::vector<std::string> paths = PathData(svg);
  ASSERT_EQ(paths.size(), 2u);
  EXPECT_LE(Count(paths[0], "L") + Count(paths[0], "M"), 600u);
  EXPECT_LT(svg.size(), 40000u);
  // Every other series is dashed (grey-scale prints), colours differ.
  EXPECT_EQ(Count(svg, "stroke-dasharray"), 2u);  // the second series' path and its legend line
  EXPECT_THAT(svg, HasSubstr(std::string(PlotColour(0))));
  EXPECT_THAT(svg, HasSubstr(std::string(PlotColour(1))));
}

TEST(SvgPlot, TextIsEscaped) {
  LinePlotOptions options;
  options.y_label = "a < b & \"c\"";
  const std::string svg = LinePlotSvg({Line("<script>alert(1)</script>", {0, 1}, {0, 1})}, options);
  EXPECT_THAT(svg, Not(HasSubstr("<script>")));
  EXPECT_THAT(svg, HasSubstr("&lt;script&gt;alert(1)&lt;/script&gt;"));
  EXPECT_THAT(svg, HasSubstr("a &lt; b &amp; &quot;c&quot;"));
  EXPECT_EQ(XmlEscape("it's <&>"), "it&#39;s &lt;&amp;&gt;");
}

TEST(SvgPlot, NoDataSaysSo) {
  LinePlotOptions options;
  options.empty_text = "no angles";
  const std::string svg = LinePlotSvg({Line("a", {0, 1}, {kNaN, kNaN})}, options);
  EXPECT_THAT(svg, HasSubstr(">no angles</text>"));
  EXPECT_TRUE(PathData(svg).empty());
  EXPECT_THAT(LinePlotSvg({}, options), HasSubstr(">no angles</text>"));
}

TEST(SvgPlot, BadOptionsAreRefused) {
  LinePlotOptions options;
  options.width_px = 10;
  EXPECT_THROW(LinePlotSvg({}, options), std::invalid_argument);
  options = LinePlotOptions();
  options.y_min = 5.0;
  options.y_max = 1.0;
  EXPECT_THROW(LinePlotSvg({}, options), std::invalid_argument);
  EXPECT_THROW(LinePlotSvg({Line("a", {0, 1}, {0})}, LinePlotOptions()), std::invalid_argument);
  EXPECT_THROW(BarPlotSvg({"x"}, {Bars("a", {1, 2})}, {}), std::invalid_argument);
  HeatStripOptions strip;
  strip.x_max = strip.x_min;
  EXPECT_THROW(HeatStripSvg({}, strip), std::invalid_argument);
}

TEST(SvgPlot, BarsAreAsHighAsTheirValues) {
  BarPlotOptions options;
  options.y_max = 100.0;
  options.y_label = "residual (mm)";
  const std::string svg = BarPlotSvg(
      {"device 1", "device 2"}, {Bars("RMS", {50.0, 25.0}), Bars("median", {kNaN, 10.0})}, options);
  EXPECT_EQ(Count(svg, "<rect class=\"bar\""), 3u);  // the NaN has no bar
  std::vector<double> heights;
  for (std::size_t at = svg.find("<rect class=\"bar\""); at != std::string::npos;
       at = svg.find("<rect class=\"bar\"", at + 1)) {
    const std::string rect = svg.substr(at, svg.find('>', at) - at);
    const std::vector<std::string> height = QuotedAfter(rect, " height=\"");
    ASSERT_EQ(height.size(), 1u) << rect;
    heights.push_back(std::stod(height[0]));
  }
  ASSERT_EQ(heights.size(), 3u);
  EXPECT_NEAR(heights[0], 2.0 * heights[1], 0.2);  // 50 vs 25
  EXPECT_NEAR(heights[1], 2.5 * heights[2], 0.2);  // 25 vs 10
  EXPECT_THAT(svg, HasSubstr(">50.0</text>"));
  EXPECT_THAT(svg, HasSubstr(">device 2</text>"));
  EXPECT_THAT(svg, HasSubstr(">residual (mm)</text>"));
}

TEST(SvgPlot, HeatStripAveragesIntoBoundedCells) {
  HeatStripOptions options;
  options.x_min = 0.0;
  options.x_max = 60.0;
  options.max_cells = 4;
  options.scale_label = "fraction of joints";
  // 8 samples into 4 cells: (1,1) (0,0) (1,0) (NaN,NaN).
  const std::string svg = HeatStripSvg({HeatStripRow{"device 0", {1, 1, 0, 0, 1, 0, kNaN, kNaN}}}, options);
  EXPECT_EQ(Count(svg, "<rect class=\"cell\""), 4u);
  EXPECT_THAT(svg,
              HasSubstr("fill=\"" + HeatColour(1.0) + "\"><title>device 0, 0.00 to 15.00: 1.00</title>"));
  EXPECT_THAT(svg,
              HasSubstr("fill=\"" + HeatColour(0.0) + "\"><title>device 0, 15.00 to 30.00: 0.00</title>"));
  EXPECT_THAT(svg,
              HasSubstr("fill=\"" + HeatColour(0.5) + "\"><title>device 0, 30.00 to 45.00: 0.50</title>"));
  EXPECT_THAT(svg, HasSubstr("<title>device 0, 45.00 to 60.00: no data</title>"));
  EXPECT_THAT(svg, HasSubstr("colour: fraction of joints"));
  EXPECT_NE(HeatColour(0.0), HeatColour(1.0));
  EXPECT_EQ(HeatColour(kNaN), "#e6e6e6");
  // Equal neighbours are one rectangle; a long row stays within max_cells.
  options.max_cells = 300;
  std::vector<double> constant(100000, 1.0);
  const std::string long_svg = HeatStripSvg({HeatStripRow{"all", constant}}, options);
  EXPECT_EQ(Count(long_svg, "<rect class=\"cell\""), 1u);
  std::vector<double> alternating(100000);
  for (std::size_t i = 0; i < alternating.size(); ++i) alternating[i] = (i / 1000) % 2 == 0 ? 0.0 : 1.0;
  EXPECT_LE(Count(HeatStripSvg({HeatStripRow{"alt", alternating}}, options), "<rect class=\"cell\""), 300u);
}

}  // namespace
}  // namespace kinmocap
