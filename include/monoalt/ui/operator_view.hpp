// The operator view: both camera images with their overlays side by side and a HUD below
// (mode, target and detected altitude, voltages, GPS, per-stream fps and latency, alarms).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::ui {

struct HudState {
  std::string mode = "MANUAL";
  double target_altitude_m = 30.0;
  double altitude_m = 0.0;       ///< NaN: none
  double roll_deg = 0.0;         ///< NaN: none
  double pitch_v = 2.5, roll_v = 2.5;
  bool pitch_failsafe = false, roll_failsafe = false;
  std::string gps;               ///< e.g. "fix, 11.2 m/s"
  std::string down_stream, forward_stream;  ///< e.g. "29.9 fps, 1.2 ms p99"
  std::vector<std::string> alarms;
  std::string recording;
};

/// Composes the view: `down_bgr` and `forward_bgr` (already drawn on; either may be empty) and the HUD.
cv::Mat renderOperatorView(const cv::Mat& down_bgr, const cv::Mat& forward_bgr, const HudState& hud);

class CvGui;

/// A HighGUI window (through libmonoalt_cvgui.so: the constructor throws std::runtime_error
/// naming it when it cannot be loaded). Keys: 'a' AUTO, 'm' MANUAL, 'q' or Esc quit.
class OperatorWindow {
public:
  explicit OperatorWindow(const std::string& title);
  ~OperatorWindow();
  OperatorWindow(const OperatorWindow&) = delete;
  OperatorWindow& operator=(const OperatorWindow&) = delete;
  /// Shows the image and waits up to wait_ms for a key; returns the key or -1.
  int show(const cv::Mat& image, int wait_ms);

private:
  std::string title_;
  CvGui* gui_;
};

}  // namespace monoalt::ui
