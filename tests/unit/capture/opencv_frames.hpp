// What OpenCV's own reader makes of a video file: the reference the capture tests compare with.
#pragma once

#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/videoio.hpp>

namespace monoalt::test {

/// Every frame cv::VideoCapture (FFmpeg backend) reads from the file.
inline std::vector<cv::Mat> openCvFrames(const std::string& video) {
  cv::VideoCapture cap(video, cv::CAP_FFMPEG);
  EXPECT_TRUE(cap.isOpened()) << video;
  std::vector<cv::Mat> frames;
  for (cv::Mat f; cap.read(f) && !f.empty();) frames.push_back(f.clone());
  return frames;
}

}  // namespace monoalt::test
