// Overlay drawing with OpenCV: skyline line, block vectors, labels.
#include "monoalt/ui/overlay.hpp"

#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "monoalt/core/units.hpp"

namespace monoalt::ui {

cv::Mat toBgr(const cv::Mat& frame) {
  cv::Mat bgr;
  switch (frame.type()) {
    case CV_8UC3: bgr = frame.clone(); break;
    case CV_8UC1: cv::cvtColor(frame, bgr, cv::COLOR_GRAY2BGR); break;
    case CV_8UC2: cv::cvtColor(frame, bgr, cv::COLOR_YUV2BGR_YUYV); break;
    default: bgr = cv::Mat(frame.size(), CV_8UC3, cv::Scalar::all(0)); break;
  }
  return bgr;
}

void drawLabel(cv::Mat& bgr, const std::string& text, cv::Point origin, const cv::Scalar& colour, double scale) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline);
  cv::rectangle(bgr, origin + cv::Point(-2, baseline + 2), origin + cv::Point(size.width + 2, -size.height - 2),
                cv::Scalar::all(0), cv::FILLED);
  cv::putText(bgr, text, origin, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

void drawSkyline(cv::Mat& bgr, const vision::SkylineResult& r, cv::Point2d centre) {
  char text[160];
  if (!r.valid) {
    std::snprintf(text, sizeof text, "NO HORIZON (%s, confidence %.2f)", vision::skylineStatusName(r.status),
                  r.confidence);
    drawLabel(bgr, text, {8, 20}, overlay_colour::kNoHorizon);
    return;
  }
  // The line is {p : (p - c) . n = offset} with n = (sin roll, cos roll), SPEC sections 2 and 4.
  const double t = r.roll_deg * core::kDegToRad;
  const cv::Point2d n(std::sin(t), std::cos(t)), along(std::cos(t), -std::sin(t));
  const cv::Point2d foot = centre + r.horizon_offset_px * n;
  const double reach = 2.0 * (bgr.cols + bgr.rows);
  constexpr int kShift = 4;  // sub-pixel drawing, 1/16 px
  auto fixed = [](cv::Point2d p) { return cv::Point(cvRound(p.x * (1 << kShift)), cvRound(p.y * (1 << kShift))); };
  cv::line(bgr, fixed(foot - reach * along), fixed(foot + reach * along), overlay_colour::kHorizon, 2, cv::LINE_AA,
           kShift);
  cv::drawMarker(bgr, cv::Point(cvRound(centre.x), cvRound(centre.y)), cv::Scalar(255, 255, 255), cv::MARKER_CROSS,
                 14, 1);
  std::snprintf(text, sizeof text, "roll %+.2f deg  offset %+.1f px  confidence %.2f", r.roll_deg,
                r.horizon_offset_px, r.confidence);
  drawLabel(bgr, text, {8, 20}, overlay_colour::kHorizon);
}

void drawMotionField(cv::Mat& bgr, const vision::MotionField& motion, int row_scale, double vector_scale) {
  for (const vision::BlockMotion& b : motion.blocks) {
    const cv::Point2d c = b.centre_px;
    // A block is square on the grid; on a field it covers twice as many frame rows.
    const double half_w = 0.5 * (2.0 * (c.x - b.tile.x) + 1.0);
    const double half_h = half_w * row_scale;
    const cv::Rect box(cvRound(c.x - half_w + 0.5), cvRound(c.y - half_h + 0.5), cvRound(2 * half_w) - 1,
                       cvRound(2 * half_h) - 1);
    cv::Scalar colour = overlay_colour::kRejected;
    if (b.status == vision::BlockStatus::featureless) {
      colour = overlay_colour::kFeatureless;
    } else if (b.direction_vector) {
      colour = overlay_colour::kDirection;
    } else if (b.status == vision::BlockStatus::trusted) {
      colour = overlay_colour::kTrusted;
    }
    cv::rectangle(bgr, box, colour, 1);
    if (b.status == vision::BlockStatus::featureless || b.status == vision::BlockStatus::no_candidate) continue;
    const cv::Point2d tip = c + vector_scale * cv::Point2d(b.u_px, b.v_px);
    cv::arrowedLine(bgr, cv::Point(cvRound(c.x), cvRound(c.y)), cv::Point(cvRound(tip.x), cvRound(tip.y)), colour,
                    b.direction_vector ? 2 : 1, cv::LINE_AA, 0, 0.25);
  }
}

}  // namespace monoalt::ui
