// The replay plots as inline SVG for the HTML report: the same panels as the PNG plot, as text.
#pragma once

#include <string>
#include <string_view>

#include "monoalt/ui/plot.hpp"

namespace monoalt::ui {

/// `text` safe inside HTML/SVG text and double-quoted attributes (& < > " ' escaped).
std::string escapeHtml(std::string_view text);

/// An axis from `lo` to `hi` (the data's range padded by 5 %, or by 0.5 when it is a single
/// value), ticked every `step` (1, 2 or 5 times a power of ten) from `first_tick`.
struct Axis {
  double lo = 0.0;
  double hi = 1.0;
  double step = 0.1;
  double first_tick = 0.0;
};
/// The y axis of a panel over the finite points of its series (x and y both finite); {0, 1} when
/// there are none. `pad` false: the x axis, the data's range exactly.
Axis niceAxis(double data_lo, double data_hi, int target_ticks, bool pad);

struct SvgSize {
  int width_px = 960;
  int height_px = 300;
};

/// One panel as an `<svg>` element: title, axes with tick labels and axis labels, grid, a legend,
/// a polyline per run of finite points of each line series (a NaN breaks the line), dots for a
/// point series; "no data" when no series has a finite point. Deterministic: coordinates are
/// printed with one decimal.
std::string renderSvgPlot(const PlotPanel& panel, SvgSize size = {});

}  // namespace monoalt::ui
