// The frame times of an imported recording: its pictures' container timestamps laid on a UTC start,
// with the frames the capture dropped or repeated accounted for (for `monoalt import`).
#pragma once

#include <cstddef>
#include <vector>

namespace monoalt::capture {

struct FrameTimingStats {
  std::size_t pictures = 0;      ///< pictures offered
  std::size_t kept = 0;          ///< frames of the bundle
  std::size_t dropped = 0;       ///< frames missing: time gaps over 1.5 frame periods, in periods
  std::size_t gaps = 0;          ///< gaps the dropped frames make
  std::size_t repeated = 0;      ///< left out: the same pixels as the picture before
  std::size_t out_of_order = 0;  ///< left out: a time not after the frame before
  std::size_t untimed = 0;       ///< pictures without a timestamp, timed one period after the one before
  /// The kept frames lie on a regular grid of frame slots (a camera's own frame clock), to within a
  /// sixth of a period (5 ms at 29.97 Hz): their times are the grid's, the container's rounding (Matroska keeps
  /// milliseconds, a third of a percent of a frame period each) taken off.
  bool on_grid = false;
  double grid_period_s = 0.0;        ///< the grid's period, fitted to the timestamps
  double grid_residual_max_s = 0.0;  ///< the largest timestamp's distance from its slot
};

/// Times the pictures of one stream, one after the other. Pure.
class FrameTimer {
public:
  /// `period_s`: the nominal frame period (> 0), e.g. the container's frame rate's.
  explicit FrameTimer(double period_s);

  /// Takes a picture at container time `pts_s` (NaN: none); false when it is left out
  /// (`repeat`: its pixels are those of the picture before; or a time that does not advance).
  bool accept(double pts_s, bool repeat);

  /// The UTC of every frame kept: `start_utc_s` for the first, then its timestamp's distance
  /// from the first's, on the fitted grid when the frames lie on one.
  [[nodiscard]] std::vector<double> utcTimes(double start_utc_s);

  [[nodiscard]] const FrameTimingStats& stats() const { return stats_; }

private:
  double period_s_;
  std::vector<double> pts_s_;  // of the frames kept
  std::vector<long> slot_;     // their slot on the frame grid, counted from the first
  FrameTimingStats stats_;
};

}  // namespace monoalt::capture
