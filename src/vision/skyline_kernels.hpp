// Internal: the SIMD kernels of skyline detection (skyline_kernels.cpp), compiled for every x86
// target Highway supports and chosen at run time. Not part of the public API.
#pragma once

#include <cstddef>
#include <cstdint>

namespace monoalt::vision::skyline_detail {

/// Constants of the Hough vote kernel (thresholds, the angle polynomial's coefficients in degrees).
struct VoteConsts {
  float thr2, sat, phi0, eps, p1, p3, p5, p7;
};

/// Per 4-px cell of `rows` input rows from `row0` (`step` bytes apart), the sum of each channel
/// (1: grey; 3: B, G, R deinterleaved) over its 4 x rows pixels: out[c * cells + i].
void cellSums(const std::uint8_t* row0, std::size_t step, int rows, int channels, int cells, std::uint32_t* out);

/// One coarse row's Hough votes of one channel for cells [1, cnx - 1), from the rows above, at
/// and below and the row's radial weights: the saturated vote (0 under the gradient threshold or
/// outside the support) and the orientation bin it centres on.
void voteRow(const float* up, const float* mid, const float* down, const float* wrow, int cnx, const VoteConsts& k,
             float* votes, std::int32_t* bins);

/// The leading vote of each channel of cells [begin, end), channels sharing a bin added, 0 where
/// the channel does not lead: `votes`, `bins` and `lead` hold 3 planes of `stride` (the third
/// read only for colour).
void leadVotes(const float* votes, const std::int32_t* bins, int stride, int begin, int end, bool colour, float* lead);

/// Texture of fine cells [begin, end) of a row (the smaller neighbour difference on each axis,
/// added) into t, and texture + 1 (for its log) into t1.
void textureRow(const float* up, const float* mid, const float* down, int begin, int end, float* t, float* t1);

/// (grey, blueness, gain x log texture, 0) interleaved, for n cells.
void interleaveFeatures(const float* grey, const float* blue, const float* log_texture, int n, float gain, float* out);

}  // namespace monoalt::vision::skyline_detail
