// SIMD kernel of the production block matcher, compiled once per x86 target (SSSE3, SSE4, AVX2,
// AVX-512) through Highway's foreach_target and chosen at run time: no -march needed.
//
// Exact successive elimination in one pass. With C_k and P_k the sums of the k-th 8x8 sub-block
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

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <type_traits>
#include <vector>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "vision/sad_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace monoalt::vision::detail {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#undef MONOALT_SAD_PSADBW  // defined per target pass
#if HWY_ARCH_X86 && HWY_TARGET <= HWY_SSSE3
#define MONOALT_SAD_PSADBW 1
// PSADBW: sums of |a - b| over each group of 8 bytes (Highway 1.0 has no u8 AbsDiff).
template <size_t N>
HWY_INLINE hn::Vec128<uint64_t, N / 8> SadU8(hn::Vec128<uint8_t, N> a, hn::Vec128<uint8_t, N> b) {
  return hn::Vec128<uint64_t, N / 8>{_mm_sad_epu8(a.raw, b.raw)};
}
#if HWY_TARGET <= HWY_AVX2
HWY_INLINE hn::Vec256<uint64_t> SadU8(hn::Vec256<uint8_t> a, hn::Vec256<uint8_t> b) {
  return hn::Vec256<uint64_t>{_mm256_sad_epu8(a.raw, b.raw)};
}
#endif
#endif

/// Exact SAD of `rows` rows of n pixels (n a multiple of 8); kN = n when known at compile time, else 0.
template <int kN>
HWY_INLINE std::uint32_t BlockSadRows(const std::uint8_t* a, std::size_t as, const std::uint8_t* b, std::size_t bstr,
                                      int n_runtime, int rows) {
  const int n = kN > 0 ? kN : n_runtime;
#ifdef MONOALT_SAD_PSADBW
  const hn::CappedTag<std::uint8_t, 32> d;
  const hn::Repartition<std::uint64_t, decltype(d)> d64;
  const hn::CappedTag<std::uint8_t, 8> d8;
  const hn::Repartition<std::uint64_t, decltype(d8)> d8_64;
  const int lanes = static_cast<int>(hn::Lanes(d));
  const int nv = n - n % lanes;
  auto acc = hn::Zero(d64);
  auto acc8 = hn::Zero(d8_64);
  auto acc1 = hn::Zero(d64);  // a second chain for the whole-vector rows
  int y = 0;
  if (nv == n && nv == lanes) {  // one vector a row (n = 32 on AVX2 and up): two rows at a time
    for (; y + 2 <= rows; y += 2, a += 2 * as, b += 2 * bstr) {
      acc = hn::Add(acc, SadU8(hn::LoadU(d, a), hn::LoadU(d, b)));
      acc1 = hn::Add(acc1, SadU8(hn::LoadU(d, a + as), hn::LoadU(d, b + bstr)));
    }
  }
  for (; y < rows; ++y, a += as, b += bstr) {
    for (int x = 0; x < nv; x += lanes) acc = hn::Add(acc, SadU8(hn::LoadU(d, a + x), hn::LoadU(d, b + x)));
    for (int x = nv; x < n; x += 8) acc8 = hn::Add(acc8, SadU8(hn::LoadU(d8, a + x), hn::LoadU(d8, b + x)));
  }
  return static_cast<std::uint32_t>(hn::GetLane(hn::SumOfLanes(d64, hn::Add(acc, acc1))) + hn::GetLane(acc8));
#else
  std::uint32_t s = 0;
  for (int y = 0; y < rows; ++y, a += as, b += bstr) {
    for (int x = 0; x < n; ++x) s += static_cast<std::uint32_t>(std::abs(int{a[x]} - int{b[x]}));
  }
  return s;
#endif
}

/// Exact SAD of an n x n block.
template <int kN>
HWY_INLINE std::uint32_t BlockSad(const std::uint8_t* a, std::size_t as, const std::uint8_t* b, std::size_t bstr,
                                  int n_runtime) {
  return BlockSadRows<kN>(a, as, b, bstr, n_runtime, kN > 0 ? kN : n_runtime);
}

/// Candidates of a row are searched in strips of this many (one 64-bit mask each).
constexpr int kStrip = 64;

#undef MONOALT_SAD_DENSE  // defined per target pass
#if HWY_ARCH_X86 && HWY_TARGET <= HWY_AVX3
#define MONOALT_SAD_DENSE 1
/// A strip's band is computed for all its lanes at once (DenseBand: all 64 when both halves have
/// live lanes, else the live half's 32) when this many of them live; fewer go candidate by candidate.
constexpr int kDenseLanes = 6;

/// SADs of the 8 block rows at `cur` against the 64 candidates at prev + 0..63 (rows `ps` apart),
/// added to out[0..63] (stored when `first`). VDBPSADBW with the block's 4 bytes g*4.. broadcast
/// gives, in each 64-bit lane c of a vector loaded at p, the 4-byte SADs of candidates 8c+0..3
/// (at p + 4) of 8c+4..7): 16-bit sums of 8 rows x bs <= 32 bytes are exact (<= 65280).
/// `avail` bytes of each row from prev on may be read (masked loads where a vector would pass them).
template <int kGroups, bool kEdge, int kLanes>
HWY_INLINE void DenseBandT(const std::uint8_t* cur, std::size_t cs, const std::uint8_t* prev, std::size_t ps, int avail,
                           bool first, std::uint32_t* out) {
  using V = std::conditional_t<kLanes == 64, __m512i, __m256i>;
  auto zero = [] {
    if constexpr (kLanes == 64) return _mm512_setzero_si512();
    else return _mm256_setzero_si256();
  };
  auto add16 = [](V x, V y) {
    if constexpr (kLanes == 64) return _mm512_add_epi16(x, y);
    else return _mm256_add_epi16(x, y);
  };
  // Masks of the bytes of each vector (at offsets 0, 4, .., 4 * kGroups) that lie inside the
  // window's row, computed once for the 8 rows.
  std::uint64_t edge_bits[kGroups + 1] = {};
  if constexpr (kEdge) {
    for (int g = 0; g <= kGroups; ++g) {
      const int n = std::max(0, std::min(kLanes, avail - 4 * g));
      edge_bits[g] = n >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << n) - 1U;
    }
  }
  auto load = [&edge_bits](const std::uint8_t* row, int o) {
    if constexpr (kEdge) {  // only the bytes of the vector that lie inside the window's row
      const std::uint64_t bits = edge_bits[o / 4];
      if constexpr (kLanes == 64) return _mm512_maskz_loadu_epi8(static_cast<__mmask64>(bits), row + o);
      else return _mm256_maskz_loadu_epi8(static_cast<__mmask32>(bits), row + o);
    } else {
      if constexpr (kLanes == 64) return _mm512_loadu_si512(row + o);
      else return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(row + o));
    }
  };
  auto dbsad = [](V quad, V p) {
    if constexpr (kLanes == 64) return _mm512_dbsad_epu8(quad, p, 0xE4);
    else return _mm256_dbsad_epu8(quad, p, 0xE4);
  };
  V a0 = zero(), b0 = zero(), a1 = zero(), b1 = zero();  // two chains each for a, b
  for (int r = 0; r < 8; ++r, cur += cs, prev += ps) {
    // The kGroups + 1 vectors of the row at offsets 0, 4, ..: group g reads the g-th and the next
    // one, so each is loaded once.
    V pv[kGroups + 1];
    for (int g = 0; g <= kGroups; ++g) pv[g] = load(prev, 4 * g);
    for (int g = 0; g < kGroups; ++g) {
      std::int32_t quad;
      std::memcpy(&quad, cur + 4 * g, sizeof quad);
      V bc;
      if constexpr (kLanes == 64) bc = _mm512_set1_epi32(quad);
      else bc = _mm256_set1_epi32(quad);
      const V sa = dbsad(bc, pv[g]);
      const V sb = dbsad(bc, pv[g + 1]);
      if (g % 2 == 0) {
        a0 = add16(a0, sa);
        b0 = add16(b0, sb);
      } else {
        a1 = add16(a1, sa);
        b1 = add16(b1, sb);
      }
    }
  }
  const V a = add16(a0, a1);  // candidates 8c + 0..3
  const V b = add16(b0, b1);  // candidates 8c + 4..7
  // Interleave the 64-bit lanes of a and b into candidate order, widen to 32 bits.
  __m512i w[kLanes / 16];
  if constexpr (kLanes == 64) {
    const __m512i v0 = _mm512_permutex2var_epi64(a, _mm512_setr_epi64(0, 8, 1, 9, 2, 10, 3, 11), b);
    const __m512i v1 = _mm512_permutex2var_epi64(a, _mm512_setr_epi64(4, 12, 5, 13, 6, 14, 7, 15), b);
    w[0] = _mm512_cvtepu16_epi32(_mm512_castsi512_si256(v0));
    w[1] = _mm512_cvtepu16_epi32(_mm512_extracti64x4_epi64(v0, 1));
    w[2] = _mm512_cvtepu16_epi32(_mm512_castsi512_si256(v1));
    w[3] = _mm512_cvtepu16_epi32(_mm512_extracti64x4_epi64(v1, 1));
  } else {
    w[0] = _mm512_cvtepu16_epi32(_mm256_permutex2var_epi64(a, _mm256_setr_epi64x(0, 4, 1, 5), b));
    w[1] = _mm512_cvtepu16_epi32(_mm256_permutex2var_epi64(a, _mm256_setr_epi64x(2, 6, 3, 7), b));
  }
  for (int q = 0; q < kLanes / 16; ++q) {
    __m512i v = w[q];
    if (!first) v = _mm512_add_epi32(v, _mm512_loadu_si512(out + 16 * q));
    _mm512_storeu_si512(out + 16 * q, v);
  }
}

/// DenseBandT for a block width of kN (0: bs, up to 32) on kLanes = 64 or 32 candidates.
template <int kN, int kLanes>
HWY_INLINE void DenseBand(const std::uint8_t* cur, std::size_t cs, const std::uint8_t* prev, std::size_t ps, int bs,
                          int avail, bool first, std::uint32_t* out) {
  const bool edge = avail < bs + kLanes;  // the last vector would pass the window's row
  if constexpr (kN > 0) {
    if (edge) return DenseBandT<kN / 4, true, kLanes>(cur, cs, prev, ps, avail, first, out);
    return DenseBandT<kN / 4, false, kLanes>(cur, cs, prev, ps, avail, first, out);
  } else {
    switch (bs) {  // block sizes up to 32 (multiples of 8)
      case 8: return DenseBandT<2, true, kLanes>(cur, cs, prev, ps, avail, first, out);
      case 16: return DenseBandT<4, true, kLanes>(cur, cs, prev, ps, avail, first, out);
      case 24: return DenseBandT<6, true, kLanes>(cur, cs, prev, ps, avail, first, out);
      default: return DenseBandT<8, true, kLanes>(cur, cs, prev, ps, avail, first, out);
    }
  }
}
#endif

/// 8x8 box sums: out(r, c) = sum of the 8x8 area of src whose top-left is (c, r), for the `rows`
/// x `cols` top-left positions (src has rows + 7 rows and cols + 7 columns). `hsum` is scratch of
/// (rows + 7) x out_stride; out_stride must leave a vector's room after `cols`.
HWY_INLINE void BoxSums8(const std::uint8_t* src, std::size_t src_stride, int rows, int cols, std::uint16_t* hsum,
                         std::uint16_t* out, std::size_t out_stride) {
  const hn::ScalableTag<std::uint16_t> d16;
  const hn::Rebind<std::uint8_t, decltype(d16)> d8h;
  const int n16 = static_cast<int>(hn::Lanes(d16));
  const int src_rows = rows + 7;
  for (int r = 0; r < src_rows; ++r) {
    const std::uint8_t* row = src + static_cast<std::size_t>(r) * src_stride;
    std::uint16_t* dst = hsum + static_cast<std::size_t>(r) * out_stride;
    auto sum8 = [&](int c) {
      auto v = hn::PromoteTo(d16, hn::LoadU(d8h, row + c));
      for (int k = 1; k < 8; ++k) v = hn::Add(v, hn::PromoteTo(d16, hn::LoadU(d8h, row + c + k)));
      hn::StoreU(v, d16, dst + c);
    };
    int c = 0;
    for (; c + n16 <= cols; c += n16) sum8(c);
    if (c < cols) {
      if (cols >= n16) {
        sum8(cols - n16);  // overlapping last vector: never reads past the source
      } else {
        for (; c < cols; ++c) {
          unsigned v = 0;
          for (int k = 0; k < 8; ++k) v += row[c + k];
          dst[c] = static_cast<std::uint16_t>(v);
        }
      }
    }
  }
  for (int c = 0; c < cols; c += n16) {  // may run into the padding after `cols`: harmless
    auto v = hn::LoadU(d16, hsum + c);
    for (int k = 1; k < 8; ++k) v = hn::Add(v, hn::LoadU(d16, hsum + static_cast<std::size_t>(k) * out_stride + c));
    hn::StoreU(v, d16, out + c);
    for (int r = 1; r < rows; ++r) {
      v = hn::Sub(hn::Add(v, hn::LoadU(d16, hsum + static_cast<std::size_t>(r + 7) * out_stride + c)),
                  hn::LoadU(d16, hsum + static_cast<std::size_t>(r - 1) * out_stride + c));
      hn::StoreU(v, d16, out + static_cast<std::size_t>(r) * out_stride + c);
    }
  }
}

template <int kN>
MatchResult MatchWindowT(const CandidateWindow& win, MatchWorkspace& ws) {
  const hn::ScalableTag<std::uint16_t> d16;
  const int n16 = static_cast<int>(hn::Lanes(d16));
  const int bs = kN > 0 ? kN : win.block_size;
  const int w = win.w;
  const int h = win.h;
  const int nb = bs / 8;           // bands of 8 rows
  constexpr int kSw = 8;           // sub-blocks are 8x8
  const int nbx = bs / kSw;
  const std::size_t ps = win.prev_stride;

  // 1. 8x8 box sums of the candidate window: shared ones of the whole image when given, else
  // computed here (stride padded so that vector loads past the window stay in the buffer).
  const std::uint16_t* box = win.box;
  std::size_t su = win.box_stride;
  if (box == nullptr) {
    const int box_rows = h + bs - 8;
    const int box_cols = w + bs - 8;
    const int stride = ((box_cols + 2 * n16 + 31) / 32) * 32;
    su = static_cast<std::size_t>(stride);
    const std::size_t hsum_size = static_cast<std::size_t>(box_rows + 7) * su;
    if (ws.row_sums8.size() < hsum_size) ws.row_sums8.resize(hsum_size, 0);
    if (ws.box_sums8.size() < hsum_size) ws.box_sums8.resize(hsum_size, 0);
    BoxSums8(win.prev, ps, box_rows, box_cols, ws.row_sums8.data(), ws.box_sums8.data(), su);
    box = ws.box_sums8.data();
  }

  // 2. Sub-block sums of the current block.
  std::uint16_t csum[32 * 32];  // block_size <= 256 (checked by the caller)
  for (int sy = 0; sy < nb; ++sy) {
    for (int sx = 0; sx < nbx; ++sx) {
      const std::uint8_t* p = win.cur + static_cast<std::size_t>(sy * 8) * win.cur_stride + sx * kSw;
#ifdef MONOALT_SAD_PSADBW
      const hn::CappedTag<std::uint8_t, 8> d8;  // one sub-block row; PSADBW against 0 sums it
      auto acc = SadU8(hn::LoadU(d8, p), hn::Zero(d8));
      for (int y = 1; y < 8; ++y) acc = hn::Add(acc, SadU8(hn::LoadU(d8, p + static_cast<std::size_t>(y) * win.cur_stride), hn::Zero(d8)));
      csum[sy * nbx + sx] = static_cast<std::uint16_t>(hn::GetLane(acc));
#else
      unsigned sum = 0;
      for (int y = 0; y < 8; ++y) {
        for (int x = 0; x < kSw; ++x) sum += p[static_cast<std::size_t>(y) * win.cur_stride + static_cast<std::size_t>(x)];
      }
      csum[sy * nbx + sx] = static_cast<std::uint16_t>(sum);
#endif
    }
  }

  // 3. Lower bound of every candidate, per band of 8 rows: plane j holds the bound of bands j..
  // (saturating, so still a lower bound; plane 0 is the whole bound).
  const int lbw = ((w + n16 - 1) / n16) * n16;  // bounds computed in whole vectors
  const std::size_t lbs = static_cast<std::size_t>(((w + kStrip - 1) / kStrip) * kStrip);  // whole strips
  const std::size_t plane = static_cast<std::size_t>(h) * lbs;
  if (ws.lower_bound.size() < plane * static_cast<std::size_t>(nb)) ws.lower_bound.resize(plane * static_cast<std::size_t>(nb));
  std::uint16_t* lb = ws.lower_bound.data();
  // One vector of candidates xi.. of row yi, in any vector width.
  auto bounds = [&](auto tag, int xi, int yi) {
    auto acc = hn::Zero(tag);
    for (int sy = nb - 1; sy >= 0; --sy) {
      const std::uint16_t* row = box + static_cast<std::size_t>(yi + 8 * sy) * su + xi;
      for (int sx = 0; sx < nbx; ++sx) {
        const auto p = hn::LoadU(tag, row + kSw * sx);
        const auto cs = hn::Set(tag, csum[sy * nbx + sx]);
        acc = hn::SaturatedAdd(acc, hn::Sub(hn::Max(p, cs), hn::Min(p, cs)));
      }
      hn::StoreU(acc, tag, lb + static_cast<std::size_t>(sy) * plane + static_cast<std::size_t>(yi) * lbs + xi);
    }
  };
  const hn::CappedTag<std::uint16_t, 8> d16_tail;  // a short tail (the 65th column of +-32) in 8 lanes
  const int tail = w % n16;
  const int vec_end = n16 > 8 && tail != 0 && tail <= 8 ? w - tail : lbw;
  for (int yi = 0; yi < h; ++yi) {
    for (int xi = 0; xi < vec_end; xi += n16) bounds(d16, xi, yi);
    if (vec_end < w) bounds(d16_tail, vec_end, yi);
  }

  // Padding lanes (xi >= w) get the largest bound (never read as a candidate: the masks exclude them).
  for (int yi = 0; yi < h; ++yi) {
    for (int j = 0; j < nb; ++j) {
      std::uint16_t* row = lb + static_cast<std::size_t>(j) * plane + static_cast<std::size_t>(yi) * lbs;
      std::fill(row + w, row + lbs, std::uint16_t{0xFFFF});
    }
  }

  // 4. Seeds: exact SADs of the 5x5 around the hint (or the least bound), and the upper bound T of
  // SAD_2 they prove (see the header comment).
  const std::size_t count = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  // S as keys (SAD << 32) | (yi << 16) | xi: ascending keys are ascending SADs, equal SADs in
  // raster order.
  std::vector<std::uint64_t>& computed = ws.computed;
  computed.clear();
  // Room for every candidate once: how many get computed varies from block to block, and a warm
  // workspace must not allocate.
  computed.reserve(count);
  ws.order.reserve(count);
  const int nstrips = (w + kStrip - 1) / kStrip;
  const std::size_t mask_count = static_cast<std::size_t>(h) * static_cast<std::size_t>(nstrips);
  if (ws.alive.size() < mask_count) ws.alive.resize(mask_count);
  std::uint64_t* alive = ws.alive.data();
  for (int yi = 0; yi < h; ++yi) {
    for (int s = 0; s < nstrips; ++s) {
      const int lanes = std::min(kStrip, w - s * kStrip);
      alive[yi * nstrips + s] = lanes == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << lanes) - 1U;
    }
  }
  if (ws.partial.size() < plane) ws.partial.resize(plane);
  std::uint32_t* partial = ws.partial.data();
  // Per strip: the candidates whose exact SAD is a seed (in `computed`; never searched by bands).
  if (ws.seeded.size() < mask_count) ws.seeded.resize(mask_count);
  std::uint64_t* seeded = ws.seeded.data();
  std::fill(seeded, seeded + mask_count, std::uint64_t{0});

  auto candidate = [&](int xi, int yi) { return win.prev + static_cast<std::size_t>(yi) * ps + xi; };
  auto full = [&](int xi, int yi) { return BlockSad<kN>(win.cur, win.cur_stride, candidate(xi, yi), ps, bs); };
  auto bit = [](int xi) { return std::uint64_t{1} << (xi % kStrip); };
  auto known = [&](int xi, int yi) { return (seeded[yi * nstrips + xi / kStrip] & bit(xi)) != 0; };
  auto record = [&](int xi, int yi, std::uint32_t sad) {
    seeded[yi * nstrips + xi / kStrip] |= bit(xi);
    alive[yi * nstrips + xi / kStrip] &= ~bit(xi);
    computed.push_back((std::uint64_t{sad} << 32) | (static_cast<std::uint64_t>(yi) << 16) | static_cast<std::uint64_t>(xi));
  };
  // Exact SADs of the 5x5 around (cx, cy); those leave the band search.
  auto seedAround = [&](int cx, int cy) {
    for (int yi = std::max(0, cy - 2); yi <= std::min(h - 1, cy + 2); ++yi) {
      for (int xi = std::max(0, cx - 2); xi <= std::min(w - 1, cx + 2); ++xi) {
        if (!known(xi, yi)) record(xi, yi, full(xi, yi));
      }
    }
  };
  // T: walking the computed SADs in ascending order, the first one at which they can no longer be
  // covered by one 3x3 window; kNoSad while they can.
  std::vector<std::uint64_t>& order = ws.order;
  auto upperBoundOfSecond = [&]() {
    order.assign(computed.begin(), computed.end());
    std::make_heap(order.begin(), order.end(), std::greater<>());  // least key first, taken one by one
    int x0 = w, x1 = -1, y0 = h, y1 = -1;
    while (!order.empty()) {
      std::pop_heap(order.begin(), order.end(), std::greater<>());
      const std::uint64_t e = order.back();
      order.pop_back();
      const int xi = static_cast<int>(e & 0xFFFFU);
      const int yi = static_cast<int>((e >> 16) & 0xFFFFU);
      x0 = std::min(x0, xi);
      x1 = std::max(x1, xi);
      y0 = std::min(y0, yi);
      y1 = std::max(y1, yi);
      if (x1 - x0 > 2 || y1 - y0 > 2) return static_cast<std::uint32_t>(e >> 32);
    }
    return kNoSad;
  };
  // Least bound over the candidates (any one will do as a seed).
  auto argminBound = [&]() {
    auto vmin = hn::Set(d16, std::uint16_t{0xFFFF});
    for (int yi = 0; yi < h; ++yi) {
      const std::uint16_t* lrow = lb + static_cast<std::size_t>(yi) * lbs;
      for (int xi = 0; xi < lbw; xi += n16) vmin = hn::Min(vmin, hn::LoadU(d16, lrow + xi));
    }
    const std::uint16_t least = hn::GetLane(hn::MinOfLanes(d16, vmin));
    const auto vleast = hn::Set(d16, least);
    for (int yi = 0; yi < h; ++yi) {
      const std::uint16_t* lrow = lb + static_cast<std::size_t>(yi) * lbs;
      for (int xi = 0; xi < lbw; xi += n16) {
        const intptr_t lane = hn::FindFirstTrue(d16, hn::Eq(hn::LoadU(d16, lrow + xi), vleast));
        if (lane >= 0 && xi + lane < w) return yi * w + xi + static_cast<int>(lane);
      }
    }
    return 0;  // every bound saturated
  };
  const int seed = win.hint_xi >= 0 && win.hint_xi < w && win.hint_yi >= 0 && win.hint_yi < h
                       ? win.hint_yi * w + win.hint_xi
                       : argminBound();
  seedAround(seed % w, seed / w);
  std::uint32_t limit = upperBoundOfSecond();

  // 5. Bands of 8 rows for every other candidate, band by band over the strips of 64 candidates of
  // a row: a candidate goes on to band j only while (its SAD over bands < j) + (bound of bands
  // j..) <= T, tested for a whole strip at once; a strip's band is computed for all its lanes at
  // once where the target can (vdbpsadbw) and enough of them live, else candidate by candidate.
  const hn::ScalableTag<std::uint32_t> d32;
  const hn::Rebind<std::uint16_t, decltype(d32)> d16h;
  const int n32 = static_cast<int>(hn::Lanes(d32));
  const std::uint8_t* band_cur = win.cur;
  for (int j = 0; j < nb; ++j, band_cur += 8 * win.cur_stride) {
    const std::uint16_t* lbj = lb + static_cast<std::size_t>(j) * plane;
    for (int yi = 0; yi < h; ++yi) {
      const std::uint8_t* band_prev = win.prev + static_cast<std::size_t>(yi + 8 * j) * ps;
      for (int s = 0; s < nstrips; ++s) {
        std::uint64_t m = alive[yi * nstrips + s];
        if (m == 0) continue;
        const std::size_t at = static_cast<std::size_t>(yi) * lbs + static_cast<std::size_t>(s * kStrip);
        std::uint64_t over = 0;  // lanes whose bound exceeds T
#ifdef MONOALT_SAD_DENSE
        // AVX-512: the compare masks as they are. Band 0 compares the 16-bit bounds with T capped
        // at 0xFFFF (a bound is at most 0xFFFF, so the same lanes exceed T as in 32 bits).
        if (j == 0) {
          const __m512i lim16 = _mm512_set1_epi16(static_cast<short>(std::min<std::uint32_t>(limit, 0xFFFFU)));
          over = _mm512_cmpgt_epu16_mask(_mm512_loadu_si512(lbj + at), lim16) |
                 (std::uint64_t{_mm512_cmpgt_epu16_mask(_mm512_loadu_si512(lbj + at + 32), lim16)} << 32);
        } else {
          const __m512i lim32 = _mm512_set1_epi32(static_cast<int>(limit));
          for (int k = 0; k < kStrip; k += 16) {
            const __m512i bound = _mm512_add_epi32(_mm512_cvtepu16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(lbj + at + k))),
                                                   _mm512_loadu_si512(partial + at + k));
            over |= std::uint64_t{_mm512_cmpgt_epu32_mask(bound, lim32)} << k;
          }
        }
#else
        const auto vlimit = hn::Set(d32, limit);
        for (int k = 0; k < kStrip; k += n32) {
          auto bound = hn::PromoteTo(d32, hn::LoadU(d16h, lbj + at + k));
          if (j > 0) bound = hn::Add(bound, hn::LoadU(d32, partial + at + k));
          std::uint8_t bytes[8] = {};
          hn::StoreMaskBits(d32, hn::Gt(bound, vlimit), bytes);
          std::uint64_t bits = 0;
          std::memcpy(&bits, bytes, sizeof bits);
          over |= bits << k;
        }
#endif
        m &= ~over;
        alive[yi * nstrips + s] = m;
        if (m == 0) continue;
        const int x0 = s * kStrip;
#ifdef MONOALT_SAD_DENSE
        if (bs <= 32) {
          const int avail = (w - x0 - 1) + bs;  // bytes of each row from candidate x0 on
          const int nlo = __builtin_popcountll(m & 0xFFFFFFFFU);
          const int nhi = __builtin_popcountll(m >> 32);
          // A 64-lane band costs about what a 32-lane one does (VDBPSADBW on zmm and ymm alike):
          // both halves at once whenever both have live lanes and enough live in all.
          if (nlo > 0 && nhi > 0 && nlo + nhi >= kDenseLanes) {
            DenseBand<kN, 64>(band_cur, win.cur_stride, band_prev + x0, ps, bs, avail, j == 0, partial + at);
            continue;
          }
          if (nlo >= kDenseLanes) {
            DenseBand<kN, 32>(band_cur, win.cur_stride, band_prev + x0, ps, bs, avail, j == 0, partial + at);
            m &= ~std::uint64_t{0xFFFFFFFFU};
          } else if (nhi >= kDenseLanes) {
            DenseBand<kN, 32>(band_cur, win.cur_stride, band_prev + x0 + 32, ps, bs, avail - 32, j == 0, partial + at + 32);
            m &= 0xFFFFFFFFU;
          }
        }
#endif
        while (m != 0) {
          const int lane = __builtin_ctzll(m);
          m &= m - 1;
          const std::uint32_t sad = BlockSadRows<kN>(band_cur, win.cur_stride, band_prev + x0 + lane, ps, bs, 8);
          partial[at + static_cast<std::size_t>(lane)] = (j > 0 ? partial[at + static_cast<std::size_t>(lane)] : 0U) + sad;
        }
      }
    }
    if (j == 0 && nb > 1) {
      // Re-seed where the first band and the bound of the others are least: on soft or repetitive
      // ground the 8x8 bounds alone hardly tell where the best is, the first band does.
      const std::uint16_t* lb1 = lb + plane;
      std::uint32_t least = kNoSad;
      int where = -1;
      for (int yi = 0; yi < h; ++yi) {
        for (int s = 0; s < nstrips; ++s) {
          const std::uint64_t m = alive[yi * nstrips + s];
          if (m == 0) continue;
          const std::size_t at = static_cast<std::size_t>(yi) * lbs + static_cast<std::size_t>(s * kStrip);
          for (int k = 0; k < kStrip; k += n32) {
            const std::uint64_t lanes = (m >> k) & ((std::uint64_t{1} << n32) - 1U);
            if (lanes == 0) continue;
            const auto v = hn::Add(hn::LoadU(d32, partial + at + k), hn::PromoteTo(d32, hn::LoadU(d16h, lb1 + at + k)));
            const auto live = hn::LoadMaskBits(d32, reinterpret_cast<const std::uint8_t*>(&lanes));
            const auto masked = hn::IfThenElse(live, v, hn::Set(d32, kNoSad));
            const std::uint32_t vmin = hn::GetLane(hn::MinOfLanes(d32, masked));
            if (vmin < least) {
              least = vmin;
              where = yi * w + s * kStrip + k + static_cast<int>(hn::FindFirstTrue(d32, hn::Eq(masked, hn::Set(d32, vmin))));
            }
          }
        }
      }
      // Its 5x5 only if its own SAD would lower T: else the seeds already hold the minimum's ring.
      if (where >= 0 && least < limit && !known(where % w, where / w)) {
        const int xi = where % w;
        const int yi = where / w;
        const std::uint32_t sad = full(xi, yi);
        record(xi, yi, sad);
        if (sad < limit) {
          seedAround(xi, yi);
          limit = upperBoundOfSecond();
        }
      }
    }
  }
  // 6. Result. The survivors of the last band have their exact SADs in `partial` (lanes of
  // `alive`), the seeds theirs in `computed`: together they are S. The best is the least key
  // (SAD, then raster order) of S; SAD_2 the least SAD of S more than 1 from it; the neighbours
  // are taken from S or computed where they were pruned.
  const auto vnone = hn::Set(d32, kNoSad);
  // Least SAD over the survivors whose mask bits are given by `mask(yi, s)`: one by one in a strip
  // where few live, else a vector at a time.
  constexpr int kFew = 8;
  auto survivorMin = [&](auto mask) {
    auto vmin = vnone;
    std::uint32_t least = kNoSad;
    for (int yi = 0; yi < h; ++yi) {
      for (int s = 0; s < nstrips; ++s) {
        std::uint64_t m = mask(yi, s);
        if (m == 0) continue;
        const std::uint32_t* row = partial + static_cast<std::size_t>(yi) * lbs + static_cast<std::size_t>(s * kStrip);
        if (__builtin_popcountll(m) <= kFew) {
          for (; m != 0; m &= m - 1) least = std::min(least, row[__builtin_ctzll(m)]);
          continue;
        }
        for (int k = 0; k < kStrip; k += n32) {
          const std::uint64_t lanes = (m >> k) & ((std::uint64_t{2} << (n32 - 1)) - 1U);
          if (lanes == 0) continue;
          const auto live = hn::LoadMaskBits(d32, reinterpret_cast<const std::uint8_t*>(&lanes));
          vmin = hn::Min(vmin, hn::IfThenElse(live, hn::LoadU(d32, row + k), vnone));
        }
      }
    }
    return std::min(least, static_cast<std::uint32_t>(hn::GetLane(hn::MinOfLanes(d32, vmin))));
  };
  auto survivors = [&](int yi, int s) { return alive[yi * nstrips + s]; };
  std::uint64_t best = *std::min_element(computed.begin(), computed.end());
  const std::uint32_t least_survivor = survivorMin(survivors);
  if (least_survivor <= static_cast<std::uint32_t>(best >> 32)) {  // the first survivor with it, in raster order
    const auto vleast = hn::Set(d32, least_survivor);
    bool found = false;
    for (int yi = 0; yi < h && !found; ++yi) {
      for (int s = 0; s < nstrips && !found; ++s) {
        const std::uint64_t m = alive[yi * nstrips + s];
        if (m == 0) continue;
        const std::uint32_t* row = partial + static_cast<std::size_t>(yi) * lbs + static_cast<std::size_t>(s * kStrip);
        if (__builtin_popcountll(m) <= kFew) {
          for (std::uint64_t rest = m; rest != 0 && !found; rest &= rest - 1) {
            const int lane = __builtin_ctzll(rest);
            if (row[lane] != least_survivor) continue;
            best = std::min(best, (std::uint64_t{least_survivor} << 32) | (static_cast<std::uint64_t>(yi) << 16) |
                                      static_cast<std::uint64_t>(s * kStrip + lane));
            found = true;
          }
          continue;
        }
        for (int k = 0; k < kStrip; k += n32) {
          std::uint8_t bytes[8] = {};
          hn::StoreMaskBits(d32, hn::Eq(hn::LoadU(d32, row + k), vleast), bytes);
          std::uint64_t eq = 0;
          std::memcpy(&eq, bytes, sizeof eq);
          eq = (eq << k) & m;
          if (eq == 0) continue;
          const int xi = s * kStrip + __builtin_ctzll(eq);
          best = std::min(best, (std::uint64_t{least_survivor} << 32) | (static_cast<std::uint64_t>(yi) << 16) |
                                    static_cast<std::uint64_t>(xi));
          found = true;
          break;
        }
      }
    }
  }
  const int bxi = static_cast<int>(best & 0xFFFFU);
  const int byi = static_cast<int>((best >> 16) & 0xFFFFU);
  std::uint32_t second = kNoSad;
  for (const std::uint64_t e : computed) {
    const int dx = static_cast<int>(e & 0xFFFFU) - bxi;
    const int dy = static_cast<int>((e >> 16) & 0xFFFFU) - byi;
    if (dx < -1 || dx > 1 || dy < -1 || dy > 1) second = std::min(second, static_cast<std::uint32_t>(e >> 32));
  }
  // The 3x3 around the best, as mask bits of strip s.
  auto ring = [&](int s) {
    std::uint64_t r = 0;
    for (int xi = std::max(bxi - 1, s * kStrip); xi <= std::min(bxi + 1, s * kStrip + kStrip - 1); ++xi) r |= bit(xi);
    return r;
  };
  second = std::min(second, survivorMin([&](int yi, int s) {
    const std::uint64_t m = alive[yi * nstrips + s];
    return yi >= byi - 1 && yi <= byi + 1 ? m & ~ring(s) : m;
  }));
  MatchResult m;
  m.valid = true;
  m.candidates = w * h;
  m.dx = win.dx0 + bxi;
  m.dy = win.dy0 + byi;
  m.sad_min = static_cast<std::uint32_t>(best >> 32);
  m.sad_second = second;
  auto at = [&](int xi, int yi) {
    if ((alive[yi * nstrips + xi / kStrip] & bit(xi)) != 0) {
      return partial[static_cast<std::size_t>(yi) * lbs + static_cast<std::size_t>(xi)];
    }
    if (known(xi, yi)) {
      const std::uint64_t where = (static_cast<std::uint64_t>(yi) << 16) | static_cast<std::uint64_t>(xi);
      for (const std::uint64_t e : computed) {
        if ((e & 0xFFFFFFFFU) == where) return static_cast<std::uint32_t>(e >> 32);
      }
    }
    return full(xi, yi);
  };
  if (bxi > 0) m.neighbour_sad[0] = at(bxi - 1, byi);
  if (bxi < w - 1) m.neighbour_sad[1] = at(bxi + 1, byi);
  if (byi > 0) m.neighbour_sad[2] = at(bxi, byi - 1);
  if (byi < h - 1) m.neighbour_sad[3] = at(bxi, byi + 1);
  return m;
}

MatchResult MatchWindowImpl(const CandidateWindow& win, MatchWorkspace& ws) {
  return win.block_size == 32 ? MatchWindowT<32>(win, ws) : MatchWindowT<0>(win, ws);
}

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

HWY_EXPORT(MatchWindowImpl);
HWY_EXPORT(TargetNameImpl);
HWY_EXPORT(BoxSums8Impl);

void boxSums8(const std::uint8_t* image, std::size_t step, int rows, int cols, std::uint16_t* out,
              std::size_t out_stride, std::vector<std::uint16_t>& scratch) {
  HWY_DYNAMIC_DISPATCH(BoxSums8Impl)(image, step, rows, cols, out, out_stride, scratch);
}

MatchResult matchWindow(const CandidateWindow& win, MatchWorkspace& ws) {
  return HWY_DYNAMIC_DISPATCH(MatchWindowImpl)(win, ws);
}

const char* dispatchedTargetName() { return HWY_DYNAMIC_DISPATCH(TargetNameImpl)(); }

}  // namespace monoalt::vision::detail
#endif
