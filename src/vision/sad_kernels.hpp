// Internal: the SIMD kernel of the production block matcher (sad_*.cpp), compiled for every
// x86 target Highway supports and chosen at run time. Not part of the public API.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "monoalt/vision/block_matcher.hpp"

namespace monoalt::vision::detail {

/// The candidate window of one block: the block at `cur` (stride `cur_stride`) against every
/// candidate of the w x h window whose top-left candidate starts at `prev` (stride `prev_stride`);
/// candidate (xi, yi) is the block_size x block_size area at prev + yi * prev_stride + xi.
/// (dx0, dy0) is the displacement of candidate (0, 0). block_size must be a multiple of 8.
struct CandidateWindow {
  const std::uint8_t* cur;
  std::size_t cur_stride;
  const std::uint8_t* prev;
  std::size_t prev_stride;
  int block_size;
  int w, h;
  int dx0, dy0;
  /// 8x8 box sums of the previous image at candidate (0, 0)'s top-left, stride `box_stride`, with
  /// a vector's room after the window's last column; nullptr: computed from `prev` here.
  const std::uint16_t* box = nullptr;
  std::size_t box_stride = 0;
  /// Candidate where the search starts (e.g. the block's motion in the last pair); -1: none.
  /// Only the order of work depends on it, never the result.
  int hint_xi = -1, hint_yi = -1;
  /// How much of SAD_2 the caller needs (exact by default).
  SecondSadNeed need{};
};

/// Exact result over the window (same as the plain reference), with successive elimination:
/// 8x8 sub-block sums give a lower bound of every candidate's SAD, and only candidates whose
/// bound does not exceed a proven upper bound of SAD_2 get their SAD computed. With `need` not
/// exact, sad_second is the reference's only where it lies below SAD_min + margin: the caller
/// makes the result secondAsNeeded's.
MatchResult matchWindow(const CandidateWindow& win, MatchWorkspace& ws);

/// The two searches matchWindow picks from, both with its result. Band by band over the whole
/// window (sad_band_search.cpp): any window.
MatchResult matchBandByBand(const CandidateWindow& win, MatchWorkspace& ws);
/// Depth-first from the hint (sad_depth_search.cpp): a 32x32 block with `box` given and the hint
/// in the window. Returns false (result unset) where the target has no such search (only AVX-512
/// has) or the window's SADs are too large for its 16-bit sums; the band-by-band search then does it.
bool matchDepthFirst(const CandidateWindow& win, MatchWorkspace& ws, MatchResult& result);

/// 8x8 box sums of a rows x cols grey image into `out` ((rows - 7) x (cols - 7) sums, stride
/// `out_stride` >= cols + 64); `scratch` is resized as needed. rows and cols must be >= 8.
void boxSums8(const std::uint8_t* image, std::size_t step, int rows, int cols, std::uint16_t* out,
              std::size_t out_stride, std::vector<std::uint16_t>& scratch);

/// Name of the SIMD target the dispatcher picks on this machine (e.g. "AVX3", "AVX2").
const char* dispatchedTargetName();

}  // namespace monoalt::vision::detail
