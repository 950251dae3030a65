// The block matcher's depth-first search for 32x32 blocks with image-wide box sums, searched from a
// hint (AVX-512 only), the production path; compiled once per x86 target through Highway's
// foreach_target (the others have no such search and leave the window to sad_band_search.cpp).
//
// The same exact elimination as the band-by-band search (sad_kernels.cpp), but a strip of 64
// candidates of a row goes through its four bands at once, its sums and bounds held in registers as
// 16-bit lanes in VDBPSADBW's order (DenseBandSums: vector a holds candidates 8c + 0..3 in its
// 64-bit lane c, b holds 8c + 4..7; as one 64-bit mask, a's lanes are bits 0..31 and b's 32..63).
// 16 bits are exact for every candidate that can matter: the limit L stays below 0xFFFF (else the
// band-by-band search does the window), sums saturate, and a candidate is kept only while its lower
// bound is <= L.
//
// The limit is L = min(T, SAD of the best so far + margin - 1) (margin from SearchParams::second,
// unbounded when SAD_2 must be exact), never rising. Every candidate with SAD <= L_final is in S
// with its exact SAD, so the best, SAD_min and the neighbours are exact, and so is SAD_2 when it is
// <= L_final; beyond, SAD_2 > L_final, which tells the trust rule all it needs when L_final >=
// SAD_min + margin(final best) - 1 (secondAsNeeded then reports SAD_min + margin). When an earlier
// best had a smaller margin and L fell below that, the window is searched again with SAD_2 exact.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "vision/sad_kernels.hpp"

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "vision/sad_depth_search.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "vision/sad_primitives.hpp"

HWY_BEFORE_NAMESPACE();
namespace monoalt::vision::detail {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#ifdef MONOALT_SAD_DENSE
/// Candidate (0..63) of a strip at lane `lane` (0..63, a then b).
constexpr int AbCandidate(int lane) { return 8 * ((lane % 32) / 4) + (lane >= 32 ? 4 : 0) + lane % 4; }
/// A strip's candidate bits (bit k = candidate k) as lane bits.
inline std::uint64_t AbBits(std::uint64_t k_bits) {
  return _pext_u64(k_bits, 0x0F0F0F0F0F0F0F0FULL) | (_pext_u64(k_bits, 0xF0F0F0F0F0F0F0F0ULL) << 32);
}

/// Bounds of bands j.. (j = 0..3) of the 64 candidates of the strip at box (the box sum of its
/// first candidate's top-left), in lane order: rest_a[j], rest_b[j].
HWY_INLINE void StripBounds(const std::uint16_t* box, std::size_t su, const std::uint16_t* csum, __m512i* rest_a,
                            __m512i* rest_b) {
  const __m512i to_a = _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14);
  const __m512i to_b = _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15);
  for (int j = 0; j < 4; ++j) {
    const std::uint16_t* row = box + static_cast<std::size_t>(8 * j) * su;
    __m512i lo = _mm512_setzero_si512(), hi = _mm512_setzero_si512();  // candidates 0..31, 32..63
    for (int sx = 0; sx < 4; ++sx) {
      // 8x8 sums are <= 16320: their difference fits in 16 signed bits, four of them in 16 unsigned.
      const __m512i c = _mm512_set1_epi16(static_cast<short>(csum[4 * j + sx]));
      lo = _mm512_add_epi16(lo, _mm512_abs_epi16(_mm512_sub_epi16(_mm512_loadu_si512(row + 8 * sx), c)));
      hi = _mm512_add_epi16(hi, _mm512_abs_epi16(_mm512_sub_epi16(_mm512_loadu_si512(row + 8 * sx + 32), c)));
    }
    rest_a[j] = _mm512_permutex2var_epi64(lo, to_a, hi);
    rest_b[j] = _mm512_permutex2var_epi64(lo, to_b, hi);
  }
  for (int j = 2; j >= 0; --j) {
    rest_a[j] = _mm512_adds_epu16(rest_a[j], rest_a[j + 1]);
    rest_b[j] = _mm512_adds_epu16(rest_b[j], rest_b[j + 1]);
  }
}

/// SAD of `rows` (even) rows of 32 bytes: the block's, packed 32 bytes apart at `cur` (64-byte
/// aligned), against the candidate's, `ps` apart at `prev`; two rows a vector.
HWY_INLINE std::uint32_t PackedRowsSad32(const std::uint8_t* cur, const std::uint8_t* prev, std::size_t ps, int rows) {
  __m512i acc = _mm512_setzero_si512();
  for (int r = 0; r < rows; r += 2, cur += 64, prev += 2 * ps) {
    const __m256i upper = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(prev + ps));
    const __m256i lower = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(prev));
    const __m512i p = _mm512_inserti64x4(_mm512_castsi256_si512(lower), upper, 1);
    acc = _mm512_add_epi64(acc, _mm512_sad_epu8(_mm512_load_si512(cur), p));
  }
  return static_cast<std::uint32_t>(_mm512_reduce_add_epi64(acc));
}

/// Lanes (a then b) whose value exceeds `limit`.
HWY_INLINE std::uint64_t LanesAbove(__m512i a, __m512i b, __m512i limit) {
  return std::uint64_t{_mm512_cmpgt_epu16_mask(a, limit)} | (std::uint64_t{_mm512_cmpgt_epu16_mask(b, limit)} << 32);
}

constexpr int kBs = 32;
constexpr std::uint32_t kLimit16 = 0xFFFE;  // L <= this: lanes of 0xFFFF (saturated, or padding) exceed it
constexpr int kSparse = 6;                  // a strip with this few live candidates goes candidate by candidate

/// One window's depth-first search: S (exact SADs as SadKey keys, with a bit per candidate of each
/// strip), the best so far, L and T.
class DepthSearch {
public:
  HWY_INLINE DepthSearch(const CandidateWindow& win, MatchWorkspace& ws) : win_(win), computed_(ws.computed) {
    const std::size_t cs = win.cur_stride;
    for (int j = 0; j < 4; ++j) {
      for (int sx = 0; sx < 4; ++sx) {
        csum_[4 * j + sx] = SubBlockSum8(win.cur + static_cast<std::size_t>(8 * j) * cs + 8 * sx, cs);
      }
    }
    for (int y = 0; y < kBs; ++y) std::memcpy(cur_rows_ + kBs * y, win.cur + static_cast<std::size_t>(y) * cs, kBs);
    computed_.clear();
    // Room for every candidate once: a warm workspace never allocates.
    computed_.reserve(static_cast<std::size_t>(win.w) * static_cast<std::size_t>(win.h));
    const std::size_t mask_count = static_cast<std::size_t>(win.h) * static_cast<std::size_t>(nstrips_);
    if (ws.seeded.size() < mask_count) ws.seeded.resize(mask_count);
    known_ = ws.seeded.data();
    std::fill(known_, known_ + mask_count, std::uint64_t{0});
  }

  /// L so far.
  [[nodiscard]] std::uint32_t limit() const { return limit_; }

  /// Seeds: the 5x5 around the hint when SAD_2 must be exact (T needs SADs beyond one 3x3), else its
  /// 3x3 (the margin of its best gives the first limit).
  HWY_INLINE void seedAroundHint() {
    const int reach = win_.need.exact ? 2 : 1;
    for (int yi = std::max(0, win_.hint_yi - reach); yi <= std::min(win_.h - 1, win_.hint_yi + reach); ++yi) {
      for (int xi = std::max(0, win_.hint_xi - reach); xi <= std::min(win_.w - 1, win_.hint_xi + reach); ++xi) {
        record(xi, yi, PackedRowsSad32(cur_rows_, candidate(xi, yi), win_.prev_stride, kBs));
      }
    }
    capToBest();
  }

  /// The candidates of row yi not in S yet, strip by strip: one by one where few are, else a strip
  /// through its bands at once.
  HWY_INLINE void searchRow(int yi) {
    for (int s = 0; s < nstrips_; ++s) {
      const int x0 = 64 * s;
      const int lanes = std::min(64, win_.w - x0);
      const std::uint64_t all = lanes == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << lanes) - 1U;
      const std::uint64_t todo = all & ~known_[yi * nstrips_ + s];
      if (todo == 0) continue;
      const std::uint16_t* box = win_.box + static_cast<std::size_t>(yi) * win_.box_stride + x0;
      if (__builtin_popcountll(todo) <= kSparse) {
        searchSparseStrip(x0, yi, todo, box);
      } else {
        searchDenseStrip(x0, yi, todo, box);
      }
    }
  }

  /// The result into `result`, or false (nothing written) when the window must be searched again
  /// with SAD_2 exact: the final best needs a limit above the one an earlier best left.
  HWY_INLINE bool finish(MatchResult& result) {
    const int bxi = static_cast<int>(best_ & 0xFFFFU);
    const int byi = static_cast<int>((best_ >> 16) & 0xFFFFU);
    const std::array<std::uint32_t, 4> n = neighbours(best_);  // exact: known, or computed now
    const std::uint32_t s0 = static_cast<std::uint32_t>(best_ >> 32);
    if (!win_.need.exact) {
      const std::uint32_t margin = secondSadMargin(win_.need, s0, n);
      const std::uint64_t needed = std::uint64_t{s0} + (margin > 0 ? margin - 1 : 0);
      if (limit_ < needed && limit_ < bound_of_second_.value()) return false;
    }
    const std::uint32_t second = LeastSadBeyond3x3(computed_, bxi, byi);
    result = MatchResult{};
    result.valid = true;
    result.candidates = win_.w * win_.h;
    result.dx = win_.dx0 + bxi;
    result.dy = win_.dy0 + byi;
    result.sad_min = s0;
    result.neighbour_sad = n;
    // The least SAD of S beyond the best's 3x3: SAD_2 when it is <= L (every such candidate is in S),
    // always so when SAD_2 must be exact; else SAD_2 is > L >= SAD_min + margin - 1, which is what
    // secondAsNeeded (the caller) reports.
    result.sad_second = second;
    return true;
  }

private:
  const std::uint8_t* candidate(int xi, int yi) const {
    return win_.prev + static_cast<std::size_t>(yi) * win_.prev_stride + xi;
  }
  bool isKnown(int xi, int yi) const { return (known_[yi * nstrips_ + xi / 64] >> (xi % 64) & 1U) != 0; }
  void record(int xi, int yi, std::uint32_t sad) {
    known_[yi * nstrips_ + xi / 64] |= std::uint64_t{1} << (xi % 64);
    const std::uint64_t key = SadKey(sad, xi, yi);
    computed_.push_back(key);
    best_ = std::min(best_, key);
    bound_of_second_.add(key);
    limit_ = std::min(limit_, bound_of_second_.value());
  }
  std::uint32_t sadAt(int xi, int yi) {
    if (isKnown(xi, yi)) return SadOfKey(computed_, xi, yi);
    const std::uint32_t sad = PackedRowsSad32(cur_rows_, candidate(xi, yi), win_.prev_stride, kBs);
    record(xi, yi, sad);
    return sad;
  }
  std::array<std::uint32_t, 4> neighbours(std::uint64_t key) {
    const int xi = static_cast<int>(key & 0xFFFFU);
    const int yi = static_cast<int>((key >> 16) & 0xFFFFU);
    return std::array<std::uint32_t, 4>{
        xi > 0 ? sadAt(xi - 1, yi) : kNoSad, xi < win_.w - 1 ? sadAt(xi + 1, yi) : kNoSad,
        yi > 0 ? sadAt(xi, yi - 1) : kNoSad, yi < win_.h - 1 ? sadAt(xi, yi + 1) : kNoSad};
  }
  /// Lowers L to what a new best allows (its neighbours computed where S lacks them, which may find
  /// a better best: repeated until the best stands).
  void capToBest() {
    if (win_.need.exact) return;
    while (best_capped_ != best_) {
      best_capped_ = best_;
      const std::array<std::uint32_t, 4> n = neighbours(best_capped_);
      if (best_ != best_capped_) continue;
      const std::uint32_t s0 = static_cast<std::uint32_t>(best_ >> 32);
      const std::uint32_t margin = secondSadMargin(win_.need, s0, n);
      const std::uint64_t cap = std::uint64_t{s0} + (margin > 0 ? margin - 1 : 0);
      limit_ = std::min<std::uint64_t>(limit_, cap);
    }
  }

  /// One candidate from band j on, with its SAD over bands < j and the bounds of bands j.. (rest[j]).
  void oneByOne(int xi, int yi, int j, std::uint32_t partial, const std::uint32_t* rest) {
    const std::uint8_t* p = candidate(xi, yi);
    const std::size_t ps = win_.prev_stride;
    for (; j < 4; ++j) {
      if (partial + rest[j] > limit_) return;
      partial += PackedRowsSad32(cur_rows_ + kBs * 8 * j, p + static_cast<std::size_t>(8 * j) * ps, ps, 8);
    }
    if (partial > limit_) return;
    record(xi, yi, partial);
    capToBest();
  }

  /// The candidates `todo` of the strip of candidates x0.. of row yi (box sums at `box`), one by
  /// one with their bounds computed here.
  HWY_INLINE void searchSparseStrip(int x0, int yi, std::uint64_t todo, const std::uint16_t* box) {
    const std::size_t su = win_.box_stride;
    for (std::uint64_t m = todo; m != 0; m &= m - 1) {
      const int k = __builtin_ctzll(m);
      std::uint32_t rest[5] = {0, 0, 0, 0, 0};
      for (int j = 3; j >= 0; --j) {
        rest[j] = rest[j + 1];
        for (int sx = 0; sx < 4; ++sx) {
          const int p = box[static_cast<std::size_t>(8 * j) * su + static_cast<std::size_t>(k + 8 * sx)];
          rest[j] += static_cast<std::uint32_t>(std::abs(p - int{csum_[4 * j + sx]}));
        }
      }
      oneByOne(x0 + k, yi, 0, 0, rest);
    }
  }

  /// The candidates `todo` of the strip of candidates x0.. of row yi (box sums at `box`) through the
  /// bands all at once while more than kSparse of them live, the rest one by one from where that
  /// stopped. Out of line: inlined into the row loop, its vectors were spilled to the stack (4 %
  /// slower on the hinted scenes).
  HWY_NOINLINE void searchDenseStrip(int x0, int yi, std::uint64_t todo, const std::uint16_t* box) {
    const std::size_t cs = win_.cur_stride;
    const std::size_t ps = win_.prev_stride;
    const std::uint8_t* row_prev = win_.prev + static_cast<std::size_t>(yi) * ps;
    __m512i rest_a[4], rest_b[4];
    StripBounds(box, win_.box_stride, csum_, rest_a, rest_b);
    __m512i lim = _mm512_set1_epi16(static_cast<short>(limit_));
    std::uint64_t m = AbBits(todo) & ~LanesAbove(rest_a[0], rest_b[0], lim);
    __m512i part_a = _mm512_setzero_si512(), part_b = _mm512_setzero_si512();
    const int avail = (win_.w - x0 - 1) + kBs;  // bytes of each row from candidate x0 on
    int j = 0;
    for (; j < 4 && __builtin_popcountll(m) > kSparse; ++j) {
      __m512i sa, sb;
      const std::uint8_t* band_cur = win_.cur + static_cast<std::size_t>(8 * j) * cs;
      const std::uint8_t* band_prev = row_prev + static_cast<std::size_t>(8 * j) * ps + x0;
      if (avail < kBs + 64) DenseBandSums<8, true, 64>(band_cur, cs, band_prev, ps, avail, sa, sb);
      else DenseBandSums<8, false, 64>(band_cur, cs, band_prev, ps, avail, sa, sb);
      part_a = _mm512_adds_epu16(part_a, sa);
      part_b = _mm512_adds_epu16(part_b, sb);
      m &= j < 3 ? ~LanesAbove(_mm512_adds_epu16(part_a, rest_a[j + 1]), _mm512_adds_epu16(part_b, rest_b[j + 1]), lim)
                 : ~LanesAbove(part_a, part_b, lim);
    }
    if (m == 0) return;
    alignas(64) std::uint16_t part[64];
    _mm512_store_si512(part, part_a);
    _mm512_store_si512(part + 32, part_b);
    if (j == 4) {  // survivors of every band: exact SADs
      for (; m != 0; m &= m - 1) {
        const int lane = __builtin_ctzll(m);
        record(x0 + AbCandidate(lane), yi, part[lane]);
      }
      capToBest();
      return;
    }
    alignas(64) std::uint16_t rest16[4][64];
    for (int r = j; r < 4; ++r) {
      _mm512_store_si512(rest16[r], rest_a[r]);
      _mm512_store_si512(rest16[r] + 32, rest_b[r]);
    }
    for (; m != 0; m &= m - 1) {
      const int lane = __builtin_ctzll(m);
      std::uint32_t rest[4] = {0, 0, 0, 0};
      for (int r = j; r < 4; ++r) rest[r] = rest16[r][lane];
      oneByOne(x0 + AbCandidate(lane), yi, j, part[lane], rest);
    }
  }

  const CandidateWindow& win_;
  const int nstrips_ = (win_.w + 63) / 64;
  std::uint16_t csum_[16];  // the block's 8x8 sub-block sums, row by row
  // The block's rows packed, for the SADs computed one candidate at a time.
  alignas(64) std::uint8_t cur_rows_[kBs * kBs];
  std::vector<std::uint64_t>& computed_;  // S as keys
  std::uint64_t* known_ = nullptr;        // S as a bit per candidate of each strip
  std::uint64_t best_ = ~std::uint64_t{0};
  std::uint64_t best_capped_ = ~std::uint64_t{0};  // the best whose margin is in `limit_`
  std::uint32_t limit_ = kNoSad;                   // L
  SecondBound bound_of_second_;                    // T
};

/// Searches the window depth-first from the hint (which must lie in the window) into `result`;
/// false (nothing done) when the limit would not fit in 16 bits (SADs this large: the band-by-band
/// search does the window).
bool MatchWindowDepth32(const CandidateWindow& win, MatchWorkspace& ws, MatchResult& result) {
  DepthSearch search(win, ws);
  search.seedAroundHint();
  if (search.limit() > kLimit16) return false;
  // Rows from the seed's outwards, so that a better best nearby lowers L early.
  for (int d = 0; d < 2 * win.h; ++d) {
    const int yi = d % 2 == 0 ? win.hint_yi + d / 2 : win.hint_yi - (d + 1) / 2;
    if (yi >= 0 && yi < win.h) search.searchRow(yi);
  }
  if (search.finish(result)) return true;
  // An earlier best's smaller margin left L below what the final best needs.
  CandidateWindow exact = win;
  exact.need = SecondSadNeed{};
  return MatchWindowDepth32(exact, ws, result);
}
#endif

/// The depth-first search where the target has it (see MatchWindowDepth32), else false.
bool MatchDepthFirstImpl([[maybe_unused]] const CandidateWindow& win, [[maybe_unused]] MatchWorkspace& ws,
                         [[maybe_unused]] MatchResult& result) {
#ifdef MONOALT_SAD_DENSE
  return MatchWindowDepth32(win, ws, result);
#else
  return false;
#endif
}

}  // namespace HWY_NAMESPACE
}  // namespace monoalt::vision::detail
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace monoalt::vision::detail {

HWY_EXPORT(MatchDepthFirstImpl);

bool matchDepthFirst(const CandidateWindow& win, MatchWorkspace& ws, MatchResult& result) {
  return HWY_DYNAMIC_DISPATCH(MatchDepthFirstImpl)(win, ws, result);
}

}  // namespace monoalt::vision::detail
#endif
