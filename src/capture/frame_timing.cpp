#include "monoalt/capture/frame_timing.hpp"

#include <algorithm>
#include <cmath>

namespace monoalt::capture {
namespace {

/// Frames needed before a grid is fitted (fewer: the timestamps as they are).
constexpr std::size_t kMinGridFrames = 3;
/// The largest distance of a timestamp from its slot on a regular grid, in periods.
constexpr double kGridTolerance = 0.15;

}  // namespace

FrameTimer::FrameTimer(double period_s) : period_s_(period_s) {}

bool FrameTimer::accept(double pts_s, bool repeat) {
  ++stats_.pictures;
  if (!std::isfinite(pts_s)) {
    ++stats_.untimed;
    pts_s = pts_s_.empty() ? 0.0 : pts_s_.back() + period_s_ * (repeat ? 2.0 : 1.0);
  }
  if (pts_s_.empty()) {
    pts_s_.push_back(pts_s);
    slot_.push_back(0);
    ++stats_.kept;
    return true;
  }
  if (repeat) {
    ++stats_.repeated;
    return false;
  }
  // Less than a tenth of a period after the frame before: the same instant twice, or time going back.
  if (!(pts_s > pts_s_.back() + 0.1 * period_s_)) {
    ++stats_.out_of_order;
    return false;
  }
  const long step = std::max(1L, std::lround((pts_s - pts_s_.back()) / period_s_));
  if (step > 1 && (pts_s - pts_s_.back()) / period_s_ > 1.5) {
    ++stats_.gaps;
    stats_.dropped += static_cast<std::size_t>(step - 1);
  }
  pts_s_.push_back(pts_s);
  slot_.push_back(slot_.back() + step);
  ++stats_.kept;
  return true;
}

std::vector<double> FrameTimer::utcTimes(double start_utc_s) {
  std::vector<double> utc;
  utc.reserve(pts_s_.size());
  const std::size_t n = pts_s_.size();
  stats_.on_grid = false;
  if (n >= kMinGridFrames) {
    // Least squares pts = a + b * slot, centred for precision.
    double ks = 0.0, ps = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      ks += static_cast<double>(slot_[i]);
      ps += pts_s_[i] - pts_s_[0];
    }
    const double km = ks / static_cast<double>(n), pm = ps / static_cast<double>(n);
    double skk = 0.0, skp = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double dk = static_cast<double>(slot_[i]) - km;
      skk += dk * dk;
      skp += dk * (pts_s_[i] - pts_s_[0] - pm);
    }
    const double b = skp / skk;
    const double a = pm - b * km;
    double worst = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      worst = std::max(worst, std::abs(pts_s_[i] - pts_s_[0] - (a + b * static_cast<double>(slot_[i]))));
    }
    if (b > 0.0 && worst <= kGridTolerance * b) {
      stats_.on_grid = true;
      stats_.grid_period_s = b;
      stats_.grid_residual_max_s = worst;
      // The first frame is the start: the grid's times counted from its slot 0.
      for (std::size_t i = 0; i < n; ++i) utc.push_back(start_utc_s + b * static_cast<double>(slot_[i]));
      return utc;
    }
  }
  for (const double p : pts_s_) utc.push_back(start_utc_s + (p - pts_s_[0]));
  return utc;
}

}  // namespace monoalt::capture
