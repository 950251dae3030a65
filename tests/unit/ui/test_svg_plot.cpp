// The report's SVG plots: axes that hold the data on round ticks, a NaN that breaks a line, every
// string escaped.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <regex>

#include "monoalt/ui/svg_plot.hpp"

namespace monoalt::ui {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::size_t countOf(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

/// The `points` attributes of the polylines, in order.
std::vector<std::string> polylines(const std::string& svg) {
  std::vector<std::string> out;
  const std::regex re("<polyline [^>]*points=\"([^\"]*)\"");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), re); it != std::sregex_iterator(); ++it) {
    out.push_back((*it)[1]);
  }
  return out;
}

PlotPanel panelOf(std::vector<double> x, std::vector<double> y, bool points = false) {
  return {"title", "time (s)", "altitude (m)", {{"series", std::move(x), std::move(y), {30, 30, 200}, points}}};
}

TEST(SvgAxis, HoldsTheDataOnRoundTicks) {
  struct Row {
    double lo, hi;
    bool pad;
    double step;  // the expected tick step: at most about `target_ticks` ticks
  };
  for (const Row& r : {Row{29.683, 31.585, true, 0.5}, Row{0.0, 2.97, false, 0.5}, Row{-0.67, 2.444, true, 1.0},
                       Row{2.1, 2.5, true, 0.1}, Row{-1.0, 5.3, true, 2.0}, Row{1000.0, 1003.0, false, 0.5}}) {
    const Axis a = niceAxis(r.lo, r.hi, r.pad ? 6 : 10, r.pad);
    SCOPED_TRACE(std::to_string(r.lo) + ".." + std::to_string(r.hi));
    EXPECT_LE(a.lo, r.lo);
    EXPECT_GE(a.hi, r.hi);
    if (r.pad) {
      EXPECT_NEAR(a.hi - a.lo, 1.1 * (r.hi - r.lo), 1e-9);  // 5 % each side: the data off the frame
    } else {
      EXPECT_DOUBLE_EQ(a.lo, r.lo);  // time from its first sample to its last
      EXPECT_DOUBLE_EQ(a.hi, r.hi);
    }
    EXPECT_DOUBLE_EQ(a.step, r.step);
    EXPECT_GE(a.first_tick, a.lo - 1e-9);
    EXPECT_LT(a.first_tick - a.step, a.lo);
    EXPECT_NEAR(std::remainder(a.first_tick, a.step), 0.0, 1e-9);
  }
  const Axis flat = niceAxis(30.0, 30.0, 6, true);  // a constant still gets a visible range
  EXPECT_DOUBLE_EQ(flat.lo, 29.5);
  EXPECT_DOUBLE_EQ(flat.hi, 30.5);
}

TEST(SvgPlot, MapsTheDataRangeToThePlotArea) {
  // 960 x 300: the area spans x 72..784 and y 40..252; time exactly, altitude padded by 5 %.
  const std::string svg = renderSvgPlot(panelOf({0.0, 1.0, 2.0}, {10.0, 20.0, 30.0}));
  const auto lines = polylines(svg);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "72.0,242.4 428.0,146.0 784.0,49.6");
  EXPECT_NE(svg.find("viewBox=\"0 0 960 300\""), std::string::npos);
  EXPECT_NE(svg.find(">time (s)</text>"), std::string::npos);
  EXPECT_NE(svg.find(">altitude (m)</text>"), std::string::npos);
  EXPECT_NE(svg.find("stroke=\"#c81e1e\""), std::string::npos) << "BGR (30, 30, 200) is red";
}

TEST(SvgPlot, NanBreaksTheLineAndALonePointIsADot) {
  const std::string svg = renderSvgPlot(panelOf({0, 1, 2, 3, 4, 5, 6, 7}, {1.0, 2.0, kNaN, 3.0, 4.0, 5.0, kNaN, 6.0}));
  const auto lines = polylines(svg);
  ASSERT_EQ(lines.size(), 2u) << svg;
  EXPECT_EQ(countOf(lines[0], ","), 2u);
  EXPECT_EQ(countOf(lines[1], ","), 3u);
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  // The last point stands alone between a NaN and the end: one zero-length round-capped dot
  // (the legend has one more path only for point series).
  EXPECT_EQ(countOf(svg, "<path class=\"dots\""), 1u) << svg;
}

TEST(SvgPlot, PointSeriesDrawOneDotPerFinitePoint) {
  const std::string svg = renderSvgPlot(panelOf({0, 1, 2, 3}, {1.0, kNaN, 2.0, 3.0}, true));
  EXPECT_TRUE(polylines(svg).empty());
  EXPECT_EQ(countOf(svg, "h0"), 3u + 1u) << "three dots and the legend's";
}

TEST(SvgPlot, EscapesEveryString) {
  PlotPanel p = panelOf({0, 1}, {0, 1});
  p.title = "<script>alert('x')</script> & \"quoted\"";
  p.x_label = "a<b";
  p.y_label = "c>d";
  p.series[0].name = "raw & <filtered>";
  const std::string svg = renderSvgPlot(p);
  EXPECT_EQ(svg.find("<script>"), std::string::npos);
  EXPECT_NE(svg.find("&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt; &amp; &quot;quoted&quot;"), std::string::npos);
  EXPECT_NE(svg.find(">a&lt;b<"), std::string::npos);
  EXPECT_NE(svg.find(">c&gt;d<"), std::string::npos);
  EXPECT_NE(svg.find(">raw &amp; &lt;filtered&gt;<"), std::string::npos);
  EXPECT_EQ(escapeHtml("plain 1.5 m"), "plain 1.5 m");
}

TEST(SvgPlot, NoFinitePointSaysNoData) {
  const std::string svg = renderSvgPlot(panelOf({0, 1}, {kNaN, kNaN}));
  EXPECT_NE(svg.find(">no data</text>"), std::string::npos);
  EXPECT_TRUE(polylines(svg).empty());
}

}  // namespace
}  // namespace monoalt::ui
