// SIMD kernel of the production block matcher, compiled once per x86 target (SSSE3, SSE4, AVX2,
// AVX-512) through Highway's foreach_target and chosen at run time: no -march needed.
//
// Exact successive elimination: with C_k and P_k the sums of the k-th 8x8 sub-block of the block
// and of a candidate, LB = sum_k |C_k - P_k| <= SAD (triangle inequality). The 8x8 box sums of the
// candidate window are computed once per block, so LB costs (block/8)^2 operations per candidate
// instead of block^2. A candidate's SAD is computed only if its LB does not exceed T, where T =
// max(SAD_a, SAD_b) over some pair of computed candidates a, b at Chebyshev distance >= 3: one of
// them lies more than 1 from the final best, so SAD_2 <= T and SAD_min <= T. Every candidate with
// SAD <= T is therefore computed, which makes the best (with its raster tie-break), SAD_2 and the
// neighbours (computed on demand) exactly those of the full surface.
#include "vision/sad_kernels.hpp"

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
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
  for (int y = 0; y < rows; ++y, a += as, b += bstr) {
    for (int x = 0; x < nv; x += lanes) acc = hn::Add(acc, SadU8(hn::LoadU(d, a + x), hn::LoadU(d, b + x)));
    for (int x = nv; x < n; x += 8) acc8 = hn::Add(acc8, SadU8(hn::LoadU(d8, a + x), hn::LoadU(d8, b + x)));
  }
  return static_cast<std::uint32_t>(hn::GetLane(hn::SumOfLanes(d64, acc)) + hn::GetLane(acc8));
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

HWY_INLINE int Chebyshev(int ax, int ay, int bx, int by) { return std::max(std::abs(ax - bx), std::abs(ay - by)); }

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
      unsigned s = 0;
      for (int y = 0; y < 8; ++y) {
        const std::uint8_t* p = win.cur + static_cast<std::size_t>(sy * 8 + y) * win.cur_stride + sx * kSw;
        for (int x = 0; x < kSw; ++x) s += p[x];
      }
      csum[sy * nbx + sx] = static_cast<std::uint16_t>(s);
    }
  }

  // 3. Lower bound of every candidate, per band of 8 rows: plane j holds the bound of bands j..
  // (saturating, so still a lower bound; plane 0 is the whole bound).
  const int lbw = ((w + n16 - 1) / n16) * n16;
  const std::size_t lbs = static_cast<std::size_t>(lbw);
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

  // 4. Exact SADs where the bound allows. Partial distortion elimination: after each band the
  // exact SAD so far plus the bound of the remaining bands is again a lower bound.
  const std::size_t count = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  if (ws.surface.size() < count) ws.surface.resize(count);
  std::uint32_t* surface = ws.surface.data();
  std::fill(surface, surface + count, kNoSad);
  std::vector<int>& computed = ws.computed;
  computed.clear();
  auto candidate = [&](int xi, int yi) { return win.prev + static_cast<std::size_t>(yi) * ps + xi; };
  auto full = [&](int xi, int yi) { return BlockSad<kN>(win.cur, win.cur_stride, candidate(xi, yi), ps, bs); };
  // Exact SAD, or kNoSad once it provably exceeds `limit` (>= limit when `strict` is false).
  auto pruned = [&](int xi, int yi, std::uint32_t limit, bool strict) {
    const std::uint8_t* a = win.cur;
    const std::uint8_t* b = candidate(xi, yi);
    const std::size_t at = static_cast<std::size_t>(yi) * lbs + static_cast<std::size_t>(xi);
    std::uint32_t acc = 0;
    for (int j = 0; j < nb; ++j) {
      acc += BlockSadRows<kN>(a, win.cur_stride, b, ps, bs, 8);
      a += 8 * win.cur_stride;
      b += 8 * ps;
      const std::uint32_t bound = acc + (j + 1 < nb ? std::uint32_t{lb[static_cast<std::size_t>(j + 1) * plane + at]} : 0U);
      if (strict ? bound > limit : bound >= limit) return kNoSad;
    }
    surface[yi * w + xi] = acc;
    computed.push_back(yi * w + xi);
    return acc;
  };

  // Padding lanes (xi >= w) get the largest bound so that vector scans need no tail handling.
  for (int yi = 0; yi < h; ++yi) {
    std::fill(lb + static_cast<std::size_t>(yi) * lbs + w, lb + static_cast<std::size_t>(yi + 1) * lbs, std::uint16_t{0xFFFF});
  }
  // Calls visit(xi, yi) for every candidate whose bound is <= limit() (re-read after each visit).
  auto scan = [&](auto&& limit, auto&& visit) {
    for (int yi = 0; yi < h; ++yi) {
      const std::uint16_t* lrow = lb + static_cast<std::size_t>(yi) * lbs;
      for (int xi = 0; xi < lbw; xi += n16) {
        const auto v = hn::LoadU(d16, lrow + xi);
        const auto lim = hn::Set(d16, static_cast<std::uint16_t>(std::min<std::uint32_t>(limit(), 0xFFFF)));
        const auto mask = hn::Eq(hn::Min(v, lim), v);
        if (hn::AllFalse(d16, mask)) continue;
        std::uint8_t bytes[8] = {};
        hn::StoreMaskBits(d16, mask, bytes);
        std::uint64_t bits = 0;
        std::memcpy(&bits, bytes, sizeof bits);
        while (bits != 0) {
          const int lane = __builtin_ctzll(bits);
          bits &= bits - 1;
          const int x = xi + lane;
          if (x < w && lrow[x] <= limit()) visit(x, yi);
        }
      }
    }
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
    return -1;
  };

  // 4a. The best: every candidate whose bound does not exceed the least SAD so far, seeded with the
  // hint (the block's motion in the last pair, usually within a pixel of the best) or else the
  // least bound. Ties are kept in raster order.
  int best = win.hint_xi >= 0 && win.hint_xi < w && win.hint_yi >= 0 && win.hint_yi < h
                 ? win.hint_yi * w + win.hint_xi
                 : argminBound();
  if (best < 0) best = 0;  // only if every bound saturated: no pruning below anyway
  std::uint32_t vbest = full(best % w, best / w);
  surface[best] = vbest;
  computed.push_back(best);
  scan([&] { return vbest; },
       [&](int xi, int yi) {
         const int i = yi * w + xi;
         if (surface[i] != kNoSad) return;
         const std::uint32_t s = pruned(xi, yi, vbest, true);
         if (s == kNoSad) return;
         if (s < vbest || i < best) {  // s <= vbest here
           vbest = s;
           best = i;
         }
       });
  const int bxi = best % w;
  const int byi = best / w;
  auto outside = [&](int xi, int yi) { return Chebyshev(xi, yi, bxi, byi) > 1; };

  // 4b. SAD_2 with the best fixed. On textured ground it lies on the ring of candidates two steps
  // from the best, so that ring seeds it; then every other candidate outside the 3x3 whose bound
  // is below it goes through the bands in batches (no data-dependent branch per candidate: the
  // survivors of a band are compacted and go on to the next one).
  std::uint32_t second = kNoSad;
  for (const int i : computed) {
    if (outside(i % w, i / w)) second = std::min(second, surface[i]);
  }
  for (int yi = std::max(0, byi - 2); yi <= std::min(h - 1, byi + 2); ++yi) {
    for (int xi = std::max(0, bxi - 2); xi <= std::min(w - 1, bxi + 2); ++xi) {
      if (Chebyshev(xi, yi, bxi, byi) == 2 && surface[yi * w + xi] == kNoSad) {
        second = std::min(second, pruned(xi, yi, second, false));
      }
    }
  }
  if (second > 0) {
    std::vector<MatchWorkspace::Pending>& pending = ws.pending;
    pending.resize(count);
    std::size_t n = 0;
    const std::uint32_t limit = second - 1;  // candidates that could still be strictly below
    const auto lim = hn::Set(d16, static_cast<std::uint16_t>(std::min<std::uint32_t>(limit, 0xFFFF)));
    for (int yi = 0; yi < h; ++yi) {
      const std::uint16_t* lrow = lb + static_cast<std::size_t>(yi) * lbs;
      for (int xi = 0; xi < lbw; xi += n16) {
        const auto mask = hn::Eq(hn::Min(hn::LoadU(d16, lrow + xi), lim), hn::LoadU(d16, lrow + xi));
        if (hn::AllFalse(d16, mask)) continue;
        std::uint8_t bytes[8] = {};
        hn::StoreMaskBits(d16, mask, bytes);
        std::uint64_t bits = 0;
        std::memcpy(&bits, bytes, sizeof bits);
        while (bits != 0) {
          const int x = xi + __builtin_ctzll(bits);
          bits &= bits - 1;
          const int i = yi * w + x;
          pending[n] = {static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(static_cast<std::size_t>(yi) * lbs + x),
                        static_cast<std::uint32_t>(static_cast<std::size_t>(yi) * ps + x), 0U};
          n += (x < w && surface[i] == kNoSad && outside(x, yi)) ? 1 : 0;
        }
      }
    }
    const std::uint8_t* cur = win.cur;
    const std::uint8_t* prev = win.prev;
    for (int j = 0; j < nb && n > 0; ++j) {
      const std::uint16_t* rest = j + 1 < nb ? lb + static_cast<std::size_t>(j + 1) * plane : nullptr;
      std::size_t kept = 0;
      for (std::size_t k = 0; k < n; ++k) {
        MatchWorkspace::Pending c = pending[k];
        c.partial += BlockSadRows<kN>(cur, win.cur_stride, prev + c.prev_offset, ps, bs, 8);
        pending[kept] = c;
        kept += c.partial + (rest != nullptr ? std::uint32_t{rest[c.bound_index]} : 0U) < second ? 1 : 0;
      }
      n = kept;
      cur += 8 * win.cur_stride;
      prev += 8 * ps;
    }
    for (std::size_t k = 0; k < n; ++k) {  // survivors: exact SADs below the seed
      const MatchWorkspace::Pending& c = pending[k];
      surface[c.surface_index] = c.partial;
      computed.push_back(static_cast<int>(c.surface_index));
      second = std::min(second, c.partial);
    }
  }

  // 5. Result; neighbours computed where they were pruned.
  MatchResult m;
  m.valid = true;
  m.candidates = w * h;
  m.dx = win.dx0 + bxi;
  m.dy = win.dy0 + byi;
  m.sad_min = vbest;
  m.sad_second = second;
  auto at = [&](int xi, int yi) {
    const std::uint32_t s = surface[yi * w + xi];
    return s != kNoSad ? s : full(xi, yi);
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
