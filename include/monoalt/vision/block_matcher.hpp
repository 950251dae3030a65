// Exact full-search SAD block matching (SPEC section 3 step 3) and its plain reference.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::vision {

inline constexpr std::uint32_t kNoSad = std::numeric_limits<std::uint32_t>::max();

struct SearchParams {
  int block_size = 32;
  int range_x = 32;  ///< u in [-range_x, range_x] grid pixels
  int range_y = 16;  ///< v in [-range_y, range_y] grid rows (field rows when interlaced)
};

/// Result of one block's search, in grid units. (dx, dy) = best position in the previous image
/// minus the block's position in the current one. Ties go to the first candidate in raster order
/// (dy, then dx, ascending).
struct MatchResult {
  bool valid = false;  ///< false if no candidate lies wholly inside the previous image
  int dx = 0;
  int dy = 0;
  std::uint32_t sad_min = kNoSad;
  /// Least SAD at a candidate more than 1 (Chebyshev) from the best; kNoSad if there is none.
  std::uint32_t sad_second = kNoSad;
  /// SAD at (dx-1, dy), (dx+1, dy), (dx, dy-1), (dx, dy+1); kNoSad where that is no candidate.
  std::array<std::uint32_t, 4> neighbour_sad{kNoSad, kNoSad, kNoSad, kNoSad};
  int candidates = 0;

  friend bool operator==(const MatchResult&, const MatchResult&) = default;
};

/// The plain nested-loop reference: every candidate, every pixel. For tests and benchmarks.
MatchResult matchBlockReference(const cv::Mat& current, const cv::Mat& previous, int block_x, int block_y,
                                const SearchParams& params);

/// Scratch space for the fast matcher, reused across blocks and frames (no allocation per call).
struct MatchWorkspace {
  std::vector<std::uint32_t> surface;
  std::vector<std::uint16_t> row_sums8;    ///< 8-pixel horizontal sums of the candidate window
  std::vector<std::uint16_t> box_sums8;    ///< 8x8 box sums of the candidate window
  std::vector<std::uint16_t> lower_bound;  ///< per-candidate lower bound of the SAD
  std::vector<int> computed;               ///< candidates whose exact SAD is in `surface`
};

/// The production matcher: same result as matchBlockReference for every input.
MatchResult matchBlock(const cv::Mat& current, const cv::Mat& previous, int block_x, int block_y,
                       const SearchParams& params, MatchWorkspace& workspace);

}  // namespace monoalt::vision
