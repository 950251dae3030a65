// SVG plots: a panel's series mapped to the plot area, drawn as polylines and dots with text axes.
#include "monoalt/ui/svg_plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "plot_axes.hpp"

namespace monoalt::ui {
namespace {

// The legend has a column of its own right of the plot area, so that it never hides data.
constexpr int kLeft = 72, kRight = 176, kTop = 40, kBottom = 48;
constexpr double kLegendWidth = 156.0;

struct Range {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  [[nodiscard]] bool empty() const { return !(x0 <= x1); }
};

Range dataRange(const PlotPanel& p) {
  Range r;
  for (const PlotSeries& s : p.series) {
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      r.x0 = std::min(r.x0, s.x[i]);
      r.x1 = std::max(r.x1, s.x[i]);
      r.y0 = std::min(r.y0, s.y[i]);
      r.y1 = std::max(r.y1, s.y[i]);
    }
  }
  return r;
}

std::string hexColour(const cv::Scalar& bgr) {
  char buf[8];
  auto c = [](double v) { return static_cast<unsigned>(std::clamp(std::lround(v), 0L, 255L)); };
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", c(bgr[2]), c(bgr[1]), c(bgr[0]));
  return buf;
}

std::string fixed1(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

/// Data coordinates to SVG pixels inside the plot area.
struct Mapping {
  Axis x, y;
  double left, top, width, height;
  [[nodiscard]] double px(double v) const { return left + (v - x.lo) / (x.hi - x.lo) * width; }
  [[nodiscard]] double py(double v) const { return top + height - (v - y.lo) / (y.hi - y.lo) * height; }
  [[nodiscard]] std::string point(double vx, double vy) const { return fixed1(px(vx)) + "," + fixed1(py(vy)); }
};

std::string text(double x, double y, const std::string& body, const std::string& attrs) {
  return "<text x=\"" + fixed1(x) + "\" y=\"" + fixed1(y) + "\" " + attrs + ">" + escapeHtml(body) + "</text>";
}

std::string line(double x0, double y0, double x1, double y1, const std::string& attrs) {
  return "<line x1=\"" + fixed1(x0) + "\" y1=\"" + fixed1(y0) + "\" x2=\"" + fixed1(x1) + "\" y2=\"" + fixed1(y1) +
         "\" " + attrs + "/>";
}

std::string gridAndTicks(const Mapping& m) {
  std::string out;
  const double bottom = m.top + m.height, right = m.left + m.width;
  for (double y = m.y.first_tick; y <= m.y.hi + 1e-9 * m.y.step; y += m.y.step) {
    const double py = m.py(y);
    out += line(m.left, py, right, py, "class=\"grid\"");
    out += text(m.left - 6, py + 4, detail::tickLabel(std::abs(y) < 1e-9 * m.y.step ? 0.0 : y, m.y.step),
                "class=\"tick\" text-anchor=\"end\"");
  }
  for (double x = m.x.first_tick; x <= m.x.hi + 1e-9 * m.x.step; x += m.x.step) {
    const double px = m.px(x);
    out += line(px, m.top, px, bottom, "class=\"grid\"");
    out += text(px, bottom + 16, detail::tickLabel(std::abs(x) < 1e-9 * m.x.step ? 0.0 : x, m.x.step),
                "class=\"tick\" text-anchor=\"middle\"");
  }
  out += "<rect class=\"frame\" x=\"" + fixed1(m.left) + "\" y=\"" + fixed1(m.top) + "\" width=\"" + fixed1(m.width) +
         "\" height=\"" + fixed1(m.height) + "\"/>";
  return out;
}

/// A polyline per run of finite points; a NaN (or a point outside x/y) ends the run.
std::string lineSeries(const PlotSeries& s, const Mapping& m, const std::string& colour) {
  std::string out, points;
  int count = 0;
  auto flush = [&] {
    if (count >= 2) {
      out += "<polyline class=\"series\" stroke=\"" + colour + "\" points=\"" + points + "\"/>";
    } else if (count == 1) {  // a lone point between gaps is still shown
      out += "<path class=\"dots\" stroke=\"" + colour + "\" d=\"M" + points + "h0\"/>";
    }
    points.clear();
    count = 0;
  };
  for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
    if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) {
      flush();
      continue;
    }
    if (count > 0) points += ' ';
    points += m.point(s.x[i], s.y[i]);
    ++count;
  }
  flush();
  return out;
}

/// Dots as one path of zero-length segments with round caps: small for thousands of points.
std::string pointSeries(const PlotSeries& s, const Mapping& m, const std::string& colour) {
  std::string d;
  for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
    if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
    d += 'M';
    d += m.point(s.x[i], s.y[i]);
    d += "h0";
  }
  return d.empty() ? std::string() : "<path class=\"dots\" stroke=\"" + colour + "\" d=\"" + d + "\"/>";
}

std::string legend(const PlotPanel& p, const Mapping& m) {
  constexpr double kRow = 18.0, kWidth = kLegendWidth;
  const double x = m.left + m.width + 12, y = m.top;
  std::string out = "<g class=\"legend\"><rect x=\"" + fixed1(x) + "\" y=\"" + fixed1(y) + "\" width=\"" +
                    fixed1(kWidth) + "\" height=\"" + fixed1(kRow * static_cast<double>(p.series.size()) + 6) + "\"/>";
  double row = y + 14;
  for (const PlotSeries& s : p.series) {
    const std::string colour = hexColour(s.colour);
    if (s.points) {
      out += "<path class=\"dots\" stroke=\"" + colour + "\" d=\"M" + fixed1(x + 18) + "," + fixed1(row - 4) + "h0\"/>";
    } else {
      out += line(x + 8, row - 4, x + 30, row - 4, "class=\"key\" stroke=\"" + colour + "\"");
    }
    out += text(x + 38, row, s.name, "class=\"tick\"");
    row += kRow;
  }
  return out + "</g>";
}

}  // namespace

std::string escapeHtml(std::string_view in) {
  std::string out;
  out.reserve(in.size());
  for (const char c : in) {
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
        break;
    }
  }
  return out;
}

Axis niceAxis(double lo, double hi, int target_ticks, bool pad) {
  if (!(lo <= hi) || !std::isfinite(lo) || !std::isfinite(hi)) return {0.0, 1.0, 0.2, 0.0};
  if (hi - lo < 1e-9) {
    lo -= 0.5;
    hi += 0.5;
  } else if (pad) {
    const double margin = 0.05 * (hi - lo);
    lo -= margin;
    hi += margin;
  }
  Axis a{lo, hi, detail::niceStep(hi - lo, target_ticks), 0.0};
  a.first_tick = std::ceil(lo / a.step - 1e-9) * a.step;
  return a;
}

std::string renderSvgPlot(const PlotPanel& p, SvgSize size) {
  const double w = size.width_px, h = size.height_px;
  Mapping m{{}, {}, kLeft, kTop, w - kLeft - kRight, h - kTop - kBottom};
  std::string out = "<svg class=\"plot\" viewBox=\"0 0 " + std::to_string(size.width_px) + " " +
                    std::to_string(size.height_px) + "\" width=\"" + std::to_string(size.width_px) + "\" height=\"" +
                    std::to_string(size.height_px) + "\" role=\"img\" aria-label=\"" + escapeHtml(p.title) + "\">";
  out += text(m.left, 22, p.title, "class=\"title\"");
  out += text(m.left + m.width / 2, h - 8, p.x_label, "class=\"label\" text-anchor=\"middle\"");
  out += "<text class=\"label\" text-anchor=\"middle\" transform=\"translate(16," + fixed1(m.top + m.height / 2) +
         ") rotate(-90)\">" + escapeHtml(p.y_label) + "</text>";
  const Range r = dataRange(p);
  if (r.empty()) {
    m.x = niceAxis(0.0, 1.0, 10, false);
    m.y = niceAxis(0.0, 1.0, 6, false);
    out += gridAndTicks(m);
    return out +
           text(m.left + m.width / 2, m.top + m.height / 2, "no data", "class=\"nodata\" text-anchor=\"middle\"") +
           "</svg>";
  }
  m.x = niceAxis(r.x0, r.x1, 10, false);
  m.y = niceAxis(r.y0, r.y1, 6, true);
  out += gridAndTicks(m);
  for (const PlotSeries& s : p.series) {
    const std::string colour = hexColour(s.colour);
    out += s.points ? pointSeries(s, m, colour) : lineSeries(s, m, colour);
  }
  return out + legend(p, m) + "</svg>";
}

}  // namespace monoalt::ui
