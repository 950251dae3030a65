// Gaussian smoothing of 8-bit grey images in integer arithmetic (the Lucas-Kanade pre-smoothing):
// separable, replicated border, run-time-dispatched SIMD, the same bytes on every target.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::vision {

class GaussianSmoother {
public:
  /// sigma in grid pixels, > 0; the kernel has radius ceil(3 sigma) (OpenCV's size for 8-bit).
  explicit GaussianSmoother(double sigma);
  /// dst = src (8-bit grey) smoothed; dst is reused, src must not be dst. Within one grey level of
  /// the exact convolution (every step rounds in 1/256 of a grey level).
  void apply(const cv::Mat& src, cv::Mat& dst);
  [[nodiscard]] double sigma() const { return sigma_; }
  [[nodiscard]] int radius() const { return radius_; }

private:
  double sigma_;
  int radius_;
  /// Taps 1..radius in 1/65536 (the centre tap is 1 minus twice their sum).
  std::vector<std::uint16_t> taps_;
  std::uint16_t centre_rest_ = 0;  ///< 65536 minus the centre tap
  std::vector<std::uint16_t> rows_;   ///< horizontal pass of every row, 1/256 grey levels
  std::vector<std::uint16_t> padded_; ///< one source row with the border replicated, 1/256 levels
};

}  // namespace monoalt::vision
