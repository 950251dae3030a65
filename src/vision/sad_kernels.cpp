// SIMD kernel of the production block matcher, compiled once per x86 target (SSSE3, SSE4, AVX2,
// AVX-512) through Highway's foreach_target and chosen at run time: no -march needed. Two searches,
// both exact: band by band over the whole window (sad_band_search.cpp, any block size and target)
// and depth-first from a hint (sad_depth_search.cpp, 32x32 on AVX-512); their building blocks are
// in sad_primitives.hpp. This file picks the search and builds the image-wide box sums.
//
// Exact successive elimination in one pass (the band-by-band search; the depth-first one lowers
// the limit further, see sad_depth_search.cpp). With C_k and P_k the sums of the k-th 8x8 sub-block
// of the block and of a candidate, sum_k |C_k - P_k| <= SAD (triangle inequality); per band of 8
// rows, B_j = the bound of bands j.. (8x8 box sums of the candidate window, computed once).
//
// T, an upper bound of SAD_2: walk a set S of exactly computed SADs in ascending order; the first
// value at which the candidates so far can no longer be covered by one 3x3 window is T (whatever
// the final best is, one of them lies outside its 3x3, so SAD_2 <= T); T = infinity while they can.
// S starts as the 5x5 around the hint (or the least bound); after the first band it gains the
// candidate of least (band 0 + B_1), and its 5x5 if that SAD is below T. T only falls as S grows.
//
// Every other candidate goes through the bands in order and leaves the search at band j as soon as
// (its exact SAD over bands < j) + B_j > T. That sum is a lower bound of its SAD and T never rises,
// so a candidate that leaves has SAD > T_final. The candidates that pass every band have exact
// SADs (their sums over all bands) and join S. Hence every candidate with SAD <= T_final is in S
// with its exact SAD, and since SAD_min <= SAD_2 <= T_final, the best (least SAD, first in raster
// order among equals), SAD_2 (least SAD in S more than 1 from the best) and the candidate count
// are those of the full surface; the four neighbours are taken from S or computed.
//
// S is kept in two parts that never overlap: the seeds as (SAD, row, column) keys with a bit per
// candidate (a seed leaves the band search), and the survivors of the last band as the lanes of the
// strips' live masks, their sums in place. The best is the lesser of the least seed key and the
// first (raster order) survivor of least SAD; SAD_2 is the least over both parts with the best's
// 3x3 masked out; both are exact integer minima, so the order they are taken in does not matter.
//
// The test runs on a strip of 64 candidates of a row at once (vector compare into a 64-bit mask,
// no branch per candidate); a strip's band is summed for all 64 at once with VDBPSADBW where the
// target has it (AVX-512) and enough candidates live (16-bit sums of one band of <= 32 columns are
// exact), else candidate by candidate. Which way a band is summed never changes its value, nor
// does computing lanes that are no longer live (their sums are never read).
#include "vision/sad_kernels.hpp"

#include <cstddef>
#include <cstdint>
#include <vector>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "vision/sad_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "vision/sad_primitives.hpp"

HWY_BEFORE_NAMESPACE();
namespace monoalt::vision::detail {
namespace HWY_NAMESPACE {

void BoxSums8Impl(const std::uint8_t* image, std::size_t step, int rows, int cols, std::uint16_t* out,
                  std::size_t out_stride, std::vector<std::uint16_t>& scratch) {
  const std::size_t need = static_cast<std::size_t>(rows) * out_stride;
  if (scratch.size() < need) scratch.resize(need, 0);
  BoxSums8(image, step, rows - 7, cols - 7, scratch.data(), out, out_stride);
}

const char* TargetNameImpl() { return hwy::TargetName(HWY_TARGET); }

}  // namespace HWY_NAMESPACE
}  // namespace monoalt::vision::detail
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace monoalt::vision::detail {

HWY_EXPORT(TargetNameImpl);
HWY_EXPORT(BoxSums8Impl);

void boxSums8(const std::uint8_t* image, std::size_t step, int rows, int cols, std::uint16_t* out,
              std::size_t out_stride, std::vector<std::uint16_t>& scratch) {
  HWY_DYNAMIC_DISPATCH(BoxSums8Impl)(image, step, rows, cols, out, out_stride, scratch);
}

MatchResult matchWindow(const CandidateWindow& win, MatchWorkspace& ws) {
  // Depth-first needs a good first limit, which the hint's seeds give; without a hint, the
  // band-by-band search finds one from the first band of every candidate.
  const bool hinted = win.hint_xi >= 0 && win.hint_xi < win.w && win.hint_yi >= 0 && win.hint_yi < win.h;
  MatchResult m;
  if (hinted && win.block_size == 32 && win.box != nullptr && matchDepthFirst(win, ws, m)) return m;
  return matchBandByBand(win, ws);
}

const char* dispatchedTargetName() { return HWY_DYNAMIC_DISPATCH(TargetNameImpl)(); }

}  // namespace monoalt::vision::detail
#endif
