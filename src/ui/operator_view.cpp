// Operator view: image composition (pure OpenCV drawing) and the HighGUI window (libmonoalt_cvgui.so).
#include "monoalt/ui/operator_view.hpp"

#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "monoalt/ui/cv_gui.hpp"
#include "monoalt/ui/overlay.hpp"

namespace monoalt::ui {
namespace {

constexpr int kPanelW = 640;
constexpr int kPanelH = 480;
constexpr int kHudH = 200;

std::string num(double v, const char* fmt) {
  if (!std::isfinite(v)) return "--";
  char buf[32];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

void panel(cv::Mat& canvas, const cv::Mat& image, int x, const std::string& caption) {
  cv::Mat roi = canvas(cv::Rect(x, 0, kPanelW, kPanelH));
  if (image.empty()) {
    roi.setTo(cv::Scalar(40, 40, 40));
    drawLabel(roi, caption + ": NO VIDEO", {20, kPanelH / 2}, overlay_colour::kNoHorizon, 0.9);
    return;
  }
  cv::resize(image, roi, roi.size(), 0, 0, cv::INTER_AREA);
  drawLabel(roi, caption, {8, kPanelH - 12}, {255, 255, 255}, 0.55);  // the top carries the overlays' banners
}

}  // namespace

cv::Mat renderOperatorView(const cv::Mat& down_bgr, const cv::Mat& forward_bgr, const HudState& hud) {
  cv::Mat canvas(kPanelH + kHudH, 2 * kPanelW, CV_8UC3, cv::Scalar(20, 20, 20));
  panel(canvas, forward_bgr, 0, "FORWARD (skyline -> roll)");
  panel(canvas, down_bgr, kPanelW, "DOWNWARD (block vectors -> altitude)");
  const bool automatic = hud.mode == "AUTO";
  const cv::Scalar mode_colour = automatic ? cv::Scalar(40, 200, 40) : cv::Scalar(0, 200, 255);
  const int y0 = kPanelH + 36;
  cv::putText(canvas, hud.mode, {16, y0 + 8}, cv::FONT_HERSHEY_DUPLEX, 1.4, mode_colour, 2, cv::LINE_AA);
  const cv::Scalar white(235, 235, 235);
  auto text = [&](const std::string& s, int x, int y, const cv::Scalar& c) {
    cv::putText(canvas, s, {x, y}, cv::FONT_HERSHEY_SIMPLEX, 0.6, c, 1, cv::LINE_AA);
  };
  text("target " + num(hud.target_altitude_m, "%.1f") + " m   detected " + num(hud.altitude_m, "%.2f") + " m", 220,
       y0 - 10, white);
  text("pitch " + num(hud.pitch_v, "%.3f") + " V" + (hud.pitch_failsafe ? " FAILSAFE" : "") + "   roll " +
           num(hud.roll_v, "%.3f") + " V" + (hud.roll_failsafe ? " FAILSAFE" : "") + "   skyline roll " +
           num(hud.roll_deg, "%.1f") + " deg",
       220, y0 + 16, white);
  text("GPS " + hud.gps, 220, y0 + 42, white);
  text("down " + hud.down_stream, 16, y0 + 68, white);
  text("forward " + hud.forward_stream, 16, y0 + 92, white);
  text(hud.recording.empty() ? "not recording" : "REC " + hud.recording, 16, y0 + 116,
       hud.recording.empty() ? cv::Scalar(150, 150, 150) : cv::Scalar(60, 60, 230));
  int y = y0 - 10;
  const int ax = 2 * kPanelW - 560;
  if (hud.alarms.empty()) text("no alarms", ax + 300, y, {40, 200, 40});
  for (const auto& a : hud.alarms) {
    if (y > kPanelH + kHudH - 10) break;
    text("ALARM " + a.substr(0, 70), ax, y + 68, {60, 60, 235});
    y += 22;
  }
  text("keys: a = AUTO, m = MANUAL, q = quit", 2 * kPanelW - 440, kPanelH + kHudH - 12, {150, 150, 150});
  return canvas;
}

OperatorWindow::OperatorWindow(const std::string& title)
    : title_(title), gui_(&cvGui("the operator window (or run with --headless)")) {
  gui_->openWindow(title_);
}

OperatorWindow::~OperatorWindow() { gui_->closeWindow(title_); }

int OperatorWindow::show(const cv::Mat& image, int wait_ms) { return gui_->showInWindow(title_, image, wait_ms); }

}  // namespace monoalt::ui
