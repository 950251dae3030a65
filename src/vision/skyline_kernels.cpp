// SIMD kernels of skyline detection (the fine grid's pixel sums, texture and feature grid; the
// Hough's per-cell votes and leading votes), compiled once per x86 target through Highway's
// foreach_target and chosen at run time. Every target gives the same values: integer sums, and
// float operations lane by lane in the order of the scalar code, none fused into a multiply-add.
#include "vision/skyline_kernels.hpp"

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "vision/skyline_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
// Float kernels below must round as the single-target code does: no contraction into FMA (GCC
// contracts across statements by default; Clang only within one expression, never across the
// separate Highway calls used here).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#endif
namespace monoalt::vision::skyline_detail {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#if HWY_TARGET != HWY_SCALAR  // one lane holds no 4 bytes: that target sums in the scalar loop only
/// Sums of each 4 consecutive bytes of v, one per 32-bit lane (lane k: bytes 4k .. 4k + 3), by two
/// pairwise steps within 16- then 32-bit lanes: no shuffle across lanes.
template <class D8>
HWY_INLINE hn::Vec<hn::Repartition<std::uint32_t, D8>> QuadSums(D8, hn::Vec<D8> v) {
  const hn::Repartition<std::uint16_t, D8> d16;
  const hn::Repartition<std::uint32_t, D8> d32;
  const auto w = hn::BitCast(d16, v);
  const auto pairs = hn::BitCast(d32, hn::Add(hn::And(w, hn::Set(d16, 0xFF)), hn::ShiftRight<8>(w)));
  return hn::Add(hn::And(pairs, hn::Set(d32, 0xFFFF)), hn::ShiftRight<16>(pairs));
}
#endif

/// Per 4-px cell of `rows` input rows from `row0` (`step` bytes apart), the sum of each channel
/// (1: grey; 3: B, G, R deinterleaved) over its 4 x rows pixels: out[c * cells + i].
void CellSumsImpl(const std::uint8_t* row0, std::size_t step, int rows, int channels, int cells, std::uint32_t* out) {
  int i = 0;
#if HWY_TARGET != HWY_SCALAR
  const hn::ScalableTag<std::uint8_t> d8;
  const hn::Repartition<std::uint32_t, decltype(d8)> d32;
  const int per = static_cast<int>(hn::Lanes(d8)) / 4;  // cells per vector
  const int vec_cells = cells / per * per;
  // Row by row (each read in order, as the prefetcher likes it), the sums kept in `out`.
  for (int r = 0; r < rows; ++r) {
    const std::uint8_t* row = row0 + r * step;
    for (int q = 0; q < vec_cells; q += per) {
      if (channels == 3) {
        hn::Vec<decltype(d8)> b, g, red;
        hn::LoadInterleaved3(d8, row + 12 * static_cast<std::size_t>(q), b, g, red);
        auto sb = QuadSums(d8, b), sg = QuadSums(d8, g), sr = QuadSums(d8, red);
        if (r > 0) {
          sb = hn::Add(sb, hn::LoadU(d32, out + q));
          sg = hn::Add(sg, hn::LoadU(d32, out + cells + q));
          sr = hn::Add(sr, hn::LoadU(d32, out + 2 * cells + q));
        }
        hn::StoreU(sb, d32, out + q);
        hn::StoreU(sg, d32, out + cells + q);
        hn::StoreU(sr, d32, out + 2 * cells + q);
      } else {
        auto sum = QuadSums(d8, hn::LoadU(d8, row + 4 * static_cast<std::size_t>(q)));
        if (r > 0) sum = hn::Add(sum, hn::LoadU(d32, out + q));
        hn::StoreU(sum, d32, out + q);
      }
    }
  }
  i = vec_cells;
#endif
  for (; i < cells; ++i) {
    for (int c = 0; c < channels; ++c) {
      std::uint32_t s = 0;
      for (int r = 0; r < rows; ++r) {
        const std::uint8_t* p = row0 + r * step + static_cast<std::size_t>(channels) * 4 * i + c;
        s += p[0] + p[channels] + p[2 * channels] + p[3 * channels];
      }
      out[c * cells + i] = s;
    }
  }
}

/// One coarse row's Hough votes of one channel, cells [i, end) of a vector of D each (see
/// houghVote): Sobel / 8, the orientation bin of the edge (the polynomial of cv::fastAtan2) and the
/// saturated vote, 0 where the gradient is under the threshold or the cell outside the support.
/// Lane by lane the same operations on every target (no fused multiply-add), so the same values.
template <class D>
HWY_INLINE int VoteCells(D d, int i, int end, const float* up, const float* mid, const float* down, const float* wrow,
                         const VoteConsts& k, float* votes, std::int32_t* bins) {
  const hn::RebindToSigned<D> di;
  const int n = static_cast<int>(hn::Lanes(d));
  const auto eighth = hn::Set(d, 0.125f), two = hn::Set(d, 2.0f), zero = hn::Zero(d);
  const auto thr2 = hn::Set(d, k.thr2), sat = hn::Set(d, k.sat), phi0 = hn::Set(d, k.phi0), half = hn::Set(d, 0.5f);
  const auto v90 = hn::Set(d, 90.0f), v180 = hn::Set(d, 180.0f), v360 = hn::Set(d, 360.0f), eps = hn::Set(d, k.eps);
  const auto p1 = hn::Set(d, k.p1), p3 = hn::Set(d, k.p3), p5 = hn::Set(d, k.p5), p7 = hn::Set(d, k.p7);
  for (; i + n <= end; i += n) {
    const auto w = hn::LoadU(d, wrow + i);
    const auto inside = hn::Gt(w, zero);
    if (hn::AllFalse(d, inside)) {  // outside the support circle (a third of the cells)
      hn::StoreU(zero, d, votes + i);
      continue;
    }
    const auto ul = hn::LoadU(d, up + i - 1), uc = hn::LoadU(d, up + i), ur = hn::LoadU(d, up + i + 1);
    const auto ml = hn::LoadU(d, mid + i - 1), mr = hn::LoadU(d, mid + i + 1);
    const auto dl = hn::LoadU(d, down + i - 1), dc = hn::LoadU(d, down + i), dr = hn::LoadU(d, down + i + 1);
    const auto gx = hn::Mul(
        eighth, hn::Sub(hn::Add(hn::Add(ur, hn::Mul(two, mr)), dr), hn::Add(hn::Add(ul, hn::Mul(two, ml)), dl)));
    const auto gy = hn::Mul(
        eighth, hn::Sub(hn::Add(hn::Add(dl, hn::Mul(two, dc)), dr), hn::Add(hn::Add(ul, hn::Mul(two, uc)), ur)));
    const auto m2 = hn::Add(hn::Mul(gx, gx), hn::Mul(gy, gy));
    const auto ok = hn::And(hn::Ge(m2, thr2), inside);
    // Line normal along the gradient, oriented downward: angle of (y, x) = (+-gx, |gy|), x >= 0.
    const auto y = hn::IfThenElse(hn::Ge(gy, zero), gx, hn::Sub(zero, gx));
    const auto ax = hn::Abs(gy), ay = hn::Abs(y);
    const auto flat = hn::Ge(ax, ay);
    const auto c = hn::Div(hn::IfThenElse(flat, ay, ax), hn::Add(hn::IfThenElse(flat, ax, ay), eps));
    const auto c2 = hn::Mul(c, c);
    const auto poly = hn::Mul(hn::Add(hn::Mul(hn::Add(hn::Mul(hn::Add(hn::Mul(p7, c2), p5), c2), p3), c2), p1), c);
    auto phi = hn::IfThenElse(flat, poly, hn::Sub(v90, poly));
    phi = hn::IfThenElse(hn::Lt(y, zero), hn::Sub(v360, phi), phi);
    phi = hn::IfThenElse(hn::Gt(phi, v180), hn::Sub(phi, v360), phi);
    const auto bin = hn::ConvertTo(di, hn::Floor(hn::Add(hn::Sub(phi, phi0), half)));
    // Saturated: a line's votes count its length more than its contrast (a faint horizon
    // against a bright guard rail).
    const auto vote = hn::Mul(hn::Min(hn::Sqrt(m2), sat), w);
    hn::StoreU(hn::IfThenElseZero(ok, vote), d, votes + i);
    hn::StoreU(bin, di, bins + i);
  }
  return i;
}

void VoteRowImpl(const float* up, const float* mid, const float* down, const float* wrow, int cnx, const VoteConsts& k,
                 float* votes, std::int32_t* bins) {
  const hn::ScalableTag<float> d;
  const int i = VoteCells(d, 1, cnx - 1, up, mid, down, wrow, k, votes, bins);
  VoteCells(hn::CappedTag<float, 1>(), i, cnx - 1, up, mid, down, wrow, k, votes, bins);
}

/// The leading vote of each channel of cells [i, end) (see houghVote), 0 where the channel does
/// not lead: `votes`, `bins` and `lead` hold 3 planes of `stride` (the third read only for colour).
template <class D>
HWY_INLINE int LeadCells(D d, int i, int end, const float* votes, const std::int32_t* bins, int stride, bool colour,
                         float* lead) {
  const hn::RebindToSigned<D> di;
  const int n = static_cast<int>(hn::Lanes(d));
  const auto zero = hn::Zero(d);
  for (; i + n <= end; i += n) {
    const auto v0 = hn::LoadU(d, votes + i), v1 = hn::LoadU(d, votes + stride + i);
    const auto v2 = colour ? hn::LoadU(d, votes + 2 * stride + i) : zero;
    const auto b0 = hn::LoadU(di, bins + i), b1 = hn::LoadU(di, bins + stride + i);
    const auto b2 = hn::LoadU(di, bins + 2 * stride + i);
    const auto p0 = hn::Gt(v0, zero), p1 = hn::Gt(v1, zero), p2 = hn::Gt(v2, zero);
    const auto eq01 = hn::RebindMask(d, hn::Eq(b0, b1)), eq02 = hn::RebindMask(d, hn::Eq(b0, b2));
    const auto eq12 = hn::RebindMask(d, hn::Eq(b1, b2));
    const auto same01 = hn::And(p1, eq01), same02 = hn::And(p2, eq02), same12 = hn::And(p2, eq12);
    const auto l0 = hn::Add(hn::Add(v0, hn::IfThenElseZero(same01, v1)), hn::IfThenElseZero(same02, v2));
    const auto l1 = hn::Add(v1, hn::IfThenElseZero(same12, v2));
    // Channel 1 leads unless channel 0 votes for its bin; channel 2 unless 0 or 1 does.
    const auto lead1 = hn::AndNot(hn::And(p0, eq01), p1);
    const auto lead2 = hn::AndNot(hn::And(p1, eq12), hn::AndNot(hn::And(p0, eq02), p2));
    hn::StoreU(hn::IfThenElseZero(p0, l0), d, lead + i);
    hn::StoreU(hn::IfThenElseZero(lead1, l1), d, lead + stride + i);
    hn::StoreU(hn::IfThenElseZero(lead2, v2), d, lead + 2 * stride + i);
  }
  return i;
}

void LeadVotesImpl(const float* votes, const std::int32_t* bins, int stride, int begin, int end, bool colour,
                   float* lead) {
  const int i = LeadCells(hn::ScalableTag<float>(), begin, end, votes, bins, stride, colour, lead);
  LeadCells(hn::CappedTag<float, 1>(), i, end, votes, bins, stride, colour, lead);
}

/// Texture of fine cells [i, end) of a row (see fineTexture in skyline_grid.cpp), and texture + 1 for its log.
template <class D>
HWY_INLINE int TextureCells(D d, int i, int end, const float* up, const float* mid, const float* down, float* t,
                            float* t1) {
  const int n = static_cast<int>(hn::Lanes(d));
  const auto one = hn::Set(d, 1.0f);
  for (; i + n <= end; i += n) {
    const auto c = hn::LoadU(d, mid + i);
    const auto h =
        hn::Min(hn::Abs(hn::Sub(hn::LoadU(d, mid + i + 1), c)), hn::Abs(hn::Sub(c, hn::LoadU(d, mid + i - 1))));
    const auto v = hn::Min(hn::Abs(hn::Sub(hn::LoadU(d, down + i), c)), hn::Abs(hn::Sub(c, hn::LoadU(d, up + i))));
    const auto sum = hn::Add(h, v);
    hn::StoreU(sum, d, t + i);
    hn::StoreU(hn::Add(sum, one), d, t1 + i);
  }
  return i;
}

void TextureRowImpl(const float* up, const float* mid, const float* down, int begin, int end, float* t, float* t1) {
  const int i = TextureCells(hn::ScalableTag<float>(), begin, end, up, mid, down, t, t1);
  TextureCells(hn::CappedTag<float, 1>(), i, end, up, mid, down, t, t1);
}

/// (grey, blueness, gain x log texture, 0) interleaved, for cells [i, n).
template <class D>
HWY_INLINE int InterleaveCells(D d, int i, int n, const float* grey, const float* blue, const float* log_texture,
                               float gain, float* out) {
  const int lanes = static_cast<int>(hn::Lanes(d));
  const auto g = hn::Set(d, gain), zero = hn::Zero(d);
  for (; i + lanes <= n; i += lanes) {
    hn::StoreInterleaved4(hn::LoadU(d, grey + i), hn::LoadU(d, blue + i), hn::Mul(hn::LoadU(d, log_texture + i), g),
                          zero, d, out + 4 * static_cast<std::size_t>(i));
  }
  return i;
}

void InterleaveImpl(const float* grey, const float* blue, const float* log_texture, int n, float gain, float* out) {
  const int i = InterleaveCells(hn::ScalableTag<float>(), 0, n, grey, blue, log_texture, gain, out);
  InterleaveCells(hn::CappedTag<float, 1>(), i, n, grey, blue, log_texture, gain, out);
}

}  // namespace HWY_NAMESPACE
}  // namespace monoalt::vision::skyline_detail
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace monoalt::vision::skyline_detail {
HWY_EXPORT(CellSumsImpl);
HWY_EXPORT(VoteRowImpl);
HWY_EXPORT(LeadVotesImpl);
HWY_EXPORT(TextureRowImpl);
HWY_EXPORT(InterleaveImpl);

void cellSums(const std::uint8_t* row0, std::size_t step, int rows, int channels, int cells, std::uint32_t* out) {
  HWY_DYNAMIC_DISPATCH(CellSumsImpl)(row0, step, rows, channels, cells, out);
}

void voteRow(const float* up, const float* mid, const float* down, const float* wrow, int cnx, const VoteConsts& k,
             float* votes, std::int32_t* bins) {
  HWY_DYNAMIC_DISPATCH(VoteRowImpl)(up, mid, down, wrow, cnx, k, votes, bins);
}

void leadVotes(const float* votes, const std::int32_t* bins, int stride, int begin, int end, bool colour, float* lead) {
  HWY_DYNAMIC_DISPATCH(LeadVotesImpl)(votes, bins, stride, begin, end, colour, lead);
}

void textureRow(const float* up, const float* mid, const float* down, int begin, int end, float* t, float* t1) {
  HWY_DYNAMIC_DISPATCH(TextureRowImpl)(up, mid, down, begin, end, t, t1);
}

void interleaveFeatures(const float* grey, const float* blue, const float* log_texture, int n, float gain, float* out) {
  HWY_DYNAMIC_DISPATCH(InterleaveImpl)(grey, blue, log_texture, n, gain, out);
}

}  // namespace monoalt::vision::skyline_detail
#endif  // HWY_ONCE
