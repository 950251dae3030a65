// libmonoalt_cvgui.so: OpenCV's imgcodecs and highgui behind monoalt::ui::CvGui, loaded by
// ui::cvGui() only when simulate reads a photograph or the daemon opens its window.
#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>

#include "monoalt/ui/cv_gui.hpp"

namespace {

class OpenCvGui final : public monoalt::ui::CvGui {
public:
  [[nodiscard]] cv::Mat readColourImage(const std::string& path) const override {
    return cv::imread(path, cv::IMREAD_COLOR);
  }
  void openWindow(const std::string& title) override {
    cv::namedWindow(title, cv::WINDOW_AUTOSIZE | cv::WINDOW_GUI_NORMAL);  // full size, no toolbar
  }
  int showInWindow(const std::string& title, const cv::Mat& image, int wait_ms) override {
    cv::imshow(title, image);
    return cv::waitKey(wait_ms);
  }
  void closeWindow(const std::string& title) override { cv::destroyWindow(title); }
};

}  // namespace

extern "C" __attribute__((visibility("default"))) monoalt::ui::CvGui* monoalt_cvgui_v1() {
  static OpenCvGui gui;
  return &gui;
}
