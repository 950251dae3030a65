#include "monoalt/capture/field_order.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

namespace monoalt::capture {
namespace {

/// Pairs needed before the median ratio is trusted.
constexpr int kMinPairs = 5;

/// Rows `parity`, `parity` + 2, ... of a grey frame, as 32-bit float.
cv::Mat fieldRows(const cv::Mat& grey, int parity) {
  cv::Mat field(grey.rows / 2, grey.cols, CV_32F);
  for (int r = 0; r < field.rows; ++r) grey.row(2 * r + parity).convertTo(field.row(r), CV_32F);
  return field;
}

/// Length of the translation from `a` to `b` (phase correlation), after taking off the half field
/// row that separates a top field from a bottom field of the same instant (`half_row` +-0.5, 0).
double shiftLength(const cv::Mat& a, const cv::Mat& b, const cv::Mat& window, double half_row) {
  const cv::Point2d s = cv::phaseCorrelate(a, b, window);
  return std::hypot(s.x, s.y - half_row);
}

}  // namespace

const char* videoFieldOrderName(VideoFieldOrder order) {
  switch (order) {
    case VideoFieldOrder::progressive: return "progressive";
    case VideoFieldOrder::top_first: return "top first";
    case VideoFieldOrder::bottom_first: return "bottom first";
    case VideoFieldOrder::unknown: break;
  }
  return "unknown";
}

FieldOrderEstimate estimateFieldOrder(const std::vector<cv::Mat>& frames, double min_motion_px) {
  FieldOrderEstimate out;
  out.ratio = std::numeric_limits<double>::quiet_NaN();
  std::vector<cv::Mat> top, bottom;
  for (const cv::Mat& f : frames) {
    if (f.empty() || f.rows < 16 || f.cols < 16 || f.size() != frames.front().size()) return out;
    cv::Mat grey;
    if (f.channels() == 3) {
      cv::cvtColor(f, grey, cv::COLOR_BGR2GRAY);
    } else {
      grey = f;
    }
    top.push_back(fieldRows(grey, 0));
    bottom.push_back(fieldRows(grey, 1));
  }
  if (top.size() < 2) return out;
  cv::Mat window;
  cv::createHanningWindow(window, top.front().size(), CV_32F);
  // A bottom field row k is frame row 2k + 1: a still scene's bottom field is its top field moved
  // up by half a field row.
  constexpr double kHalfRow = -0.5;
  std::vector<double> ratios;
  for (std::size_t n = 0; n + 1 < top.size(); ++n) {
    const double within = shiftLength(top[n], bottom[n], window, kHalfRow);
    const double across = shiftLength(bottom[n], top[n + 1], window, -kHalfRow);
    if (across < min_motion_px && within < min_motion_px) continue;
    if (across <= 0.0) continue;
    ratios.push_back(within / across);
  }
  out.pairs_used = static_cast<int>(ratios.size());
  if (out.pairs_used < kMinPairs) return out;
  std::nth_element(ratios.begin(), ratios.begin() + static_cast<long>(ratios.size() / 2), ratios.end());
  out.ratio = ratios[ratios.size() / 2];
  // Halfway (geometrically) between the three ideal ratios 0, 1/3 and 1.
  if (out.ratio < 0.15) {
    out.order = VideoFieldOrder::progressive;
  } else if (out.ratio < 0.58) {
    out.order = VideoFieldOrder::bottom_first;
  } else if (out.ratio < 1.7) {
    out.order = VideoFieldOrder::top_first;
  }
  return out;
}

}  // namespace monoalt::capture
