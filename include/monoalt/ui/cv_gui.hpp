// What only OpenCV's imgcodecs and highgui give, behind a small interface in a module of its own
// (libmonoalt_cvgui.so, beside the monoalt binary), loaded on first use: replay and the headless
// daemon never map those modules and the ~250 libraries they pull in (docs/performance_history.md,
// "OpenCV's imgcodecs, videoio and highgui out of the process").
#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace monoalt::ui {

/// Implemented by libmonoalt_cvgui.so; any OpenCV failure comes out as cv::Exception.
class CvGui {
public:
  /// cv::imread(path, cv::IMREAD_COLOR): OpenCV's own decoders, whose pixels the simulated flights
  /// are made of (FFmpeg's JPEG decoder would give other ones). Empty when unreadable.
  [[nodiscard]] virtual cv::Mat readColourImage(const std::string& path) const = 0;
  /// A HighGUI window at the image's own size, without toolbar.
  virtual void openWindow(const std::string& title) = 0;
  /// Shows the image, waits up to wait_ms for a key; the key or -1.
  virtual int showInWindow(const std::string& title, const cv::Mat& image, int wait_ms) = 0;
  virtual void closeWindow(const std::string& title) = 0;

protected:
  virtual ~CvGui() = default;  // owned by the module, never deleted through this
};

/// The module's file name, and the one C symbol it exports (returns its CvGui).
inline constexpr const char* kCvGuiModule = "libmonoalt_cvgui.so";
inline constexpr const char* kCvGuiEntry = "monoalt_cvgui_v1";

/// Loads the module on first call (from the directory of the running executable, else the
/// dynamic linker's search path) and keeps it loaded. Throws std::runtime_error, one line naming
/// the module, what it was needed for (`needed_for`, e.g. "the operator window") and dlerror().
CvGui& cvGui(const std::string& needed_for);

}  // namespace monoalt::ui
