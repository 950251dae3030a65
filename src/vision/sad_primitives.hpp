// The SIMD building blocks of the block matcher's two searches (sad_band_search.cpp,
// sad_depth_search.cpp): block and band SADs, 8x8 box and sub-block sums, and T, the proven upper
// bound of SAD_2. Compiled once per target: each file that includes this one re-includes itself
// per target (Highway foreach_target), so this header re-opens once per pass (the guard toggles
// with HWY_TARGET_TOGGLE, Highway's "-inl.h" idiom) instead of a #pragma once.
#if defined(MONOALT_VISION_SAD_PRIMITIVES_HPP_) == defined(HWY_TARGET_TOGGLE)
#ifdef MONOALT_VISION_SAD_PRIMITIVES_HPP_
#undef MONOALT_VISION_SAD_PRIMITIVES_HPP_
#else
#define MONOALT_VISION_SAD_PRIMITIVES_HPP_
#endif

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <type_traits>
#include <vector>

#include <hwy/highway.h>

#include "monoalt/vision/block_matcher.hpp"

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

/// The vectors of a band's sums: of 64 candidates in zmm, of 32 in ymm.
template <int kLanes>
using DenseVec = std::conditional_t<kLanes == 64, __m512i, __m256i>;

/// SADs of the 8 block rows at `cur` against the kLanes candidates at prev + 0.. (rows `ps` apart),
/// as 16-bit sums in VDBPSADBW's order: `a` holds candidates 8c + 0..3 in its 64-bit lane c, `b`
/// candidates 8c + 4..7. VDBPSADBW with the block's 4 bytes g*4.. broadcast gives, in each 64-bit
/// lane c of a vector loaded at p, the 4-byte SADs of candidates 8c+0..3 (at p + 4: of 8c+4..7):
/// 16-bit sums of 8 rows x bs <= 32 bytes are exact (<= 65280). `avail` bytes of each row from prev
/// on may be read (masked loads where a vector would pass them).
template <int kGroups, bool kEdge, int kLanes>
HWY_INLINE void DenseBandSums(const std::uint8_t* cur, std::size_t cs, const std::uint8_t* prev, std::size_t ps,
                              int avail, DenseVec<kLanes>& a, DenseVec<kLanes>& b) {
  using V = DenseVec<kLanes>;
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
  a = add16(a0, a1);  // candidates 8c + 0..3
  b = add16(b0, b1);  // candidates 8c + 4..7
}

/// DenseBandSums added to out[0..kLanes - 1] in candidate order, as 32-bit sums (stored when `first`).
template <int kGroups, bool kEdge, int kLanes>
HWY_INLINE void DenseBandT(const std::uint8_t* cur, std::size_t cs, const std::uint8_t* prev, std::size_t ps, int avail,
                           bool first, std::uint32_t* out) {
  DenseVec<kLanes> a, b;
  DenseBandSums<kGroups, kEdge, kLanes>(cur, cs, prev, ps, avail, a, b);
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

/// Sum of the 8x8 pixels at p.
HWY_INLINE std::uint16_t SubBlockSum8(const std::uint8_t* p, std::size_t stride) {
#ifdef MONOALT_SAD_PSADBW
  const hn::CappedTag<std::uint8_t, 8> d8;  // one sub-block row; PSADBW against 0 sums it
  auto acc = SadU8(hn::LoadU(d8, p), hn::Zero(d8));
  for (int y = 1; y < 8; ++y) {
    acc = hn::Add(acc, SadU8(hn::LoadU(d8, p + static_cast<std::size_t>(y) * stride), hn::Zero(d8)));
  }
  return static_cast<std::uint16_t>(hn::GetLane(acc));
#else
  unsigned sum = 0;
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 8; ++x) sum += p[static_cast<std::size_t>(y) * stride + static_cast<std::size_t>(x)];
  }
  return static_cast<std::uint16_t>(sum);
#endif
}

/// The key of candidate (xi, yi) with its exact SAD: ascending keys are ascending SADs, equal SADs
/// in raster order.
constexpr std::uint64_t SadKey(std::uint32_t sad, int xi, int yi) {
  return (std::uint64_t{sad} << 32) | (static_cast<std::uint64_t>(yi) << 16) | static_cast<std::uint64_t>(xi);
}

/// T of the exactly computed SADs (as SadKey keys), kept up to date as they arrive: walking them in
/// ascending order, the first SAD at which they can no longer be covered by one 3x3 window (kNoSad
/// while they can). Whatever the best turns out to be, one of them lies
/// outside its 3x3: SAD_2 <= T. The keys below T's all fit in one 3x3 window, so there are at most
/// nine of them, and a new key below T's is merged into them.
class SecondBound {
public:
  /// T so far (kNoSad while every key fits in one 3x3 window).
  [[nodiscard]] std::uint32_t value() const {
    return t_key_ == ~std::uint64_t{0} ? kNoSad : static_cast<std::uint32_t>(t_key_ >> 32);
  }
  void add(std::uint64_t key) {
    if (key >= t_key_) return;
    int i = n_++;
    for (; i > 0 && low_[i - 1] > key; --i) low_[i] = low_[i - 1];
    low_[i] = key;
    int x0 = 1 << 16, x1 = -1, y0 = 1 << 16, y1 = -1;
    for (int k = 0; k < n_; ++k) {
      const int xi = static_cast<int>(low_[k] & 0xFFFFU);
      const int yi = static_cast<int>((low_[k] >> 16) & 0xFFFFU);
      x0 = std::min(x0, xi);
      x1 = std::max(x1, xi);
      y0 = std::min(y0, yi);
      y1 = std::max(y1, yi);
      if (x1 - x0 > 2 || y1 - y0 > 2) {
        t_key_ = low_[k];
        n_ = k;
        return;
      }
    }
  }

private:
  std::array<std::uint64_t, 10> low_{};
  int n_ = 0;
  std::uint64_t t_key_ = ~std::uint64_t{0};
};

/// The SAD of candidate (xi, yi), whose key is among `keys`.
inline std::uint32_t SadOfKey(const std::vector<std::uint64_t>& keys, int xi, int yi) {
  const std::uint64_t where = SadKey(0, xi, yi);
  for (const std::uint64_t e : keys) {
    if ((e & 0xFFFFFFFFU) == where) return static_cast<std::uint32_t>(e >> 32);
  }
  return kNoSad;  // not reached: the caller knows the key is there
}

/// Least SAD of the keys more than 1 (Chebyshev) from candidate (bxi, byi); kNoSad if none is.
inline std::uint32_t LeastSadBeyond3x3(const std::vector<std::uint64_t>& keys, int bxi, int byi) {
  std::uint32_t second = kNoSad;
  for (const std::uint64_t e : keys) {
    const int dx = static_cast<int>(e & 0xFFFFU) - bxi;
    const int dy = static_cast<int>((e >> 16) & 0xFFFFU) - byi;
    if (dx < -1 || dx > 1 || dy < -1 || dy > 1) second = std::min(second, static_cast<std::uint32_t>(e >> 32));
  }
  return second;
}

}  // namespace HWY_NAMESPACE
}  // namespace monoalt::vision::detail
HWY_AFTER_NAMESPACE();

#endif  // MONOALT_VISION_SAD_PRIMITIVES_HPP_ toggle
