// Minimal, dependable plotting: axes with round ticks, series, legend.
#include "monoalt/ui/plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "monoalt/capture/media_writer.hpp"
#include "plot_axes.hpp"

namespace monoalt::ui {
namespace {

using detail::niceStep;
using detail::tickLabel;

void drawPanel(cv::Mat& img, const PlotPanel& p) {
  const int left = 80, right = 20, top = 40, bottom = 50;
  const cv::Rect area(left, top, img.cols - left - right, img.rows - top - bottom);
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const auto& s : p.series) {
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i]);
      y1 = std::max(y1, s.y[i]);
    }
  }
  cv::putText(img, p.title, {left, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {0, 0, 0}, 1, cv::LINE_AA);
  cv::rectangle(img, area, {0, 0, 0}, 1);
  if (!std::isfinite(x0)) {
    cv::putText(img, "no data", {area.x + area.width / 2 - 40, area.y + area.height / 2}, cv::FONT_HERSHEY_SIMPLEX,
                0.7, {0, 0, 200}, 1, cv::LINE_AA);
    return;
  }
  if (x1 - x0 < 1e-9) x1 = x0 + 1.0;
  const double pad = std::max(0.05 * (y1 - y0), 0.5);
  y0 -= pad;
  y1 += pad;
  auto px = [&](double x, double y) {
    return cv::Point(area.x + static_cast<int>(std::lround((x - x0) / (x1 - x0) * area.width)),
                     area.y + area.height - static_cast<int>(std::lround((y - y0) / (y1 - y0) * area.height)));
  };
  const double ys = niceStep(y1 - y0, 6);
  for (double y = std::ceil(y0 / ys) * ys; y <= y1; y += ys) {
    const cv::Point a = px(x0, y);
    cv::line(img, a, {area.x + area.width, a.y}, {225, 225, 225}, 1);
    cv::putText(img, tickLabel(y, ys), {5, a.y + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  }
  const double xs = niceStep(x1 - x0, 10);
  for (double x = std::ceil(x0 / xs) * xs; x <= x1; x += xs) {
    const cv::Point a = px(x, y0);
    cv::line(img, a, {a.x, area.y}, {225, 225, 225}, 1);
    cv::putText(img, tickLabel(x, xs), {a.x - 12, a.y + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1,
                cv::LINE_AA);
  }
  cv::putText(img, p.x_label, {area.x + area.width / 2 - 30, img.rows - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
              {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(img, p.y_label, {left, top - 4}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {60, 60, 60}, 1, cv::LINE_AA);
  int legend_y = area.y + 18;
  for (const auto& s : p.series) {
    bool have_prev = false;
    cv::Point prev;
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.y[i]) || !std::isfinite(s.x[i])) {
        have_prev = false;
        continue;
      }
      const cv::Point q = px(s.x[i], s.y[i]);
      if (s.points) {
        cv::circle(img, q, 2, s.colour, cv::FILLED, cv::LINE_AA);
      } else if (have_prev) {
        cv::line(img, prev, q, s.colour, 2, cv::LINE_AA);
      }
      prev = q;
      have_prev = true;
    }
    const int lx = area.x + area.width - 190;
    cv::line(img, {lx, legend_y - 4}, {lx + 25, legend_y - 4}, s.colour, 3);
    cv::putText(img, s.name, {lx + 32, legend_y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
    legend_y += 18;
  }
}

}  // namespace

cv::Mat renderPlot(const std::vector<PlotPanel>& panels, cv::Size panel_size) {
  cv::Mat img(panel_size.height * static_cast<int>(std::max<std::size_t>(panels.size(), 1)), panel_size.width,
              CV_8UC3, cv::Scalar(255, 255, 255));
  for (std::size_t i = 0; i < panels.size(); ++i) {
    cv::Mat roi = img(cv::Rect(0, static_cast<int>(i) * panel_size.height, panel_size.width, panel_size.height));
    drawPanel(roi, panels[i]);
  }
  return img;
}

void writePlot(const std::string& path, const std::vector<PlotPanel>& panels, cv::Size panel_size) {
  try {
    capture::writePng(path, renderPlot(panels, panel_size));
  } catch (const capture::MediaWriteError& e) {
    throw std::runtime_error(std::string(e.what()) + " (plot)");
  }
}

}  // namespace monoalt::ui
