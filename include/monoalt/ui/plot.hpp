// Line/point plots to PNG with OpenCV drawing, for replay's altitude figure (paper fig. 11).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::ui {

struct PlotSeries {
  std::string name;
  std::vector<double> x;
  std::vector<double> y;  ///< NaN breaks the line / skips the point
  cv::Scalar colour;
  bool points = false;    ///< dots instead of a line
};

struct PlotPanel {
  std::string title;
  std::string x_label;
  std::string y_label;
  std::vector<PlotSeries> series;
};

/// Renders panels stacked vertically; throws std::runtime_error naming the path if it cannot write.
cv::Mat renderPlot(const std::vector<PlotPanel>& panels, cv::Size panel_size = {1000, 360});
void writePlot(const std::string& path, const std::vector<PlotPanel>& panels, cv::Size panel_size = {1000, 360});

}  // namespace monoalt::ui
