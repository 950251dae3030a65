// The block matcher's band-by-band search over a whole candidate window (any block size, every
// target), compiled once per x86 target through Highway's foreach_target. Why its result is the
// plain reference's: the correctness argument at the top of sad_kernels.cpp.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "vision/sad_kernels.hpp"

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "vision/sad_band_search.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "vision/sad_primitives.hpp"

HWY_BEFORE_NAMESPACE();
namespace monoalt::vision::detail {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

/// The shape of one window's search: candidates, bands, and where the per-candidate planes (bounds,
/// partial sums) and the strips' masks lie in the workspace.
struct BandLayout {
  int bs = 0;              // block size
  int w = 0, h = 0;        // candidates per row, rows of candidates
  int nb = 0;              // bands of 8 rows
  int nbx = 0;             // 8x8 sub-blocks across the block
  int lbw = 0;             // bounds computed in whole vectors
  std::size_t lbs = 0;     // row stride of a plane: whole strips
  std::size_t plane = 0;   // h rows of lbs
  int nstrips = 0;         // strips of kStrip candidates per row
  std::size_t masks = 0;   // h rows of nstrips masks
};

/// The layout of a window's search for blocks bs wide.
HWY_INLINE BandLayout LayoutOf(const CandidateWindow& win, int bs) {
  const hn::ScalableTag<std::uint16_t> d16;
  const int n16 = static_cast<int>(hn::Lanes(d16));
  BandLayout lay;
  lay.bs = bs;
  lay.w = win.w;
  lay.h = win.h;
  lay.nb = bs / 8;
  lay.nbx = bs / 8;
  lay.lbw = ((lay.w + n16 - 1) / n16) * n16;
  lay.lbs = static_cast<std::size_t>(((lay.w + kStrip - 1) / kStrip) * kStrip);
  lay.plane = static_cast<std::size_t>(lay.h) * lay.lbs;
  lay.nstrips = (lay.w + kStrip - 1) / kStrip;
  lay.masks = static_cast<std::size_t>(lay.h) * static_cast<std::size_t>(lay.nstrips);
  return lay;
}

/// 8x8 box sums of the candidate window, rows `stride` apart.
struct BoxSumsView {
  const std::uint16_t* sums;
  std::size_t stride;
};

/// 1. The 8x8 box sums of the candidate window: shared ones of the whole image when given, else
/// computed here (stride padded so that vector loads past the window stay in the buffer).
HWY_INLINE BoxSumsView CandidateBoxSums(const CandidateWindow& win, const BandLayout& lay, MatchWorkspace& ws) {
  if (win.box != nullptr) return {win.box, win.box_stride};
  const hn::ScalableTag<std::uint16_t> d16;
  const int n16 = static_cast<int>(hn::Lanes(d16));
  const int box_rows = lay.h + lay.bs - 8;
  const int box_cols = lay.w + lay.bs - 8;
  const int stride = ((box_cols + 2 * n16 + 31) / 32) * 32;
  const std::size_t su = static_cast<std::size_t>(stride);
  const std::size_t hsum_size = static_cast<std::size_t>(box_rows + 7) * su;
  if (ws.row_sums8.size() < hsum_size) ws.row_sums8.resize(hsum_size, 0);
  if (ws.box_sums8.size() < hsum_size) ws.box_sums8.resize(hsum_size, 0);
  BoxSums8(win.prev, win.prev_stride, box_rows, box_cols, ws.row_sums8.data(), ws.box_sums8.data(), su);
  return {ws.box_sums8.data(), su};
}

/// Sums of the block's 8x8 sub-blocks, row by row (block_size <= 256, checked by the caller).
using SubBlockSums = std::array<std::uint16_t, 32 * 32>;

/// 2. The sub-block sums of the current block.
HWY_INLINE void BlockSubBlockSums(const CandidateWindow& win, const BandLayout& lay, SubBlockSums& csum) {
  constexpr int kSw = 8;  // sub-blocks are 8x8
  for (int sy = 0; sy < lay.nb; ++sy) {
    for (int sx = 0; sx < lay.nbx; ++sx) {
      csum[static_cast<std::size_t>(sy * lay.nbx + sx)] =
          SubBlockSum8(win.cur + static_cast<std::size_t>(sy * 8) * win.cur_stride + sx * kSw, win.cur_stride);
    }
  }
}

/// 3. The lower bound of every candidate, per band of 8 rows: plane j holds the bound of bands j..
/// (saturating, so still a lower bound; plane 0 is the whole bound). Returns the planes.
HWY_INLINE const std::uint16_t* BandLowerBounds(const BandLayout& lay, const BoxSumsView& box, const SubBlockSums& csum,
                                                MatchWorkspace& ws) {
  constexpr int kSw = 8;  // sub-blocks are 8x8
  const hn::ScalableTag<std::uint16_t> d16;
  const int n16 = static_cast<int>(hn::Lanes(d16));
  const int w = lay.w;
  const int nb = lay.nb;
  const int nbx = lay.nbx;
  const std::size_t plane = lay.plane;
  const std::size_t lbs = lay.lbs;
  const std::size_t planes_size = plane * static_cast<std::size_t>(nb);
  if (ws.lower_bound.size() < planes_size) ws.lower_bound.resize(planes_size);
  std::uint16_t* lb = ws.lower_bound.data();
  // One vector of candidates xi.. of row yi, in any vector width.
  auto bounds = [&](auto tag, int xi, int yi) {
    auto acc = hn::Zero(tag);
    for (int sy = nb - 1; sy >= 0; --sy) {
      const std::uint16_t* row = box.sums + static_cast<std::size_t>(yi + 8 * sy) * box.stride + xi;
      for (int sx = 0; sx < nbx; ++sx) {
        const auto p = hn::LoadU(tag, row + kSw * sx);
        const auto cs = hn::Set(tag, csum[static_cast<std::size_t>(sy * nbx + sx)]);
        acc = hn::SaturatedAdd(acc, hn::Sub(hn::Max(p, cs), hn::Min(p, cs)));
      }
      hn::StoreU(acc, tag, lb + static_cast<std::size_t>(sy) * plane + static_cast<std::size_t>(yi) * lbs + xi);
    }
  };
  const hn::CappedTag<std::uint16_t, 8> d16_tail;  // a short tail (the 65th column of +-32) in 8 lanes
  const int tail = w % n16;
  const int vec_end = n16 > 8 && tail != 0 && tail <= 8 ? w - tail : lay.lbw;
  for (int yi = 0; yi < lay.h; ++yi) {
    for (int xi = 0; xi < vec_end; xi += n16) bounds(d16, xi, yi);
    if (vec_end < w) bounds(d16_tail, vec_end, yi);
  }

  // Padding lanes (xi >= w) get the largest bound (never read as a candidate: the masks exclude them).
  for (int yi = 0; yi < lay.h; ++yi) {
    for (int j = 0; j < nb; ++j) {
      std::uint16_t* row = lb + static_cast<std::size_t>(j) * plane + static_cast<std::size_t>(yi) * lbs;
      std::fill(row + w, row + lbs, std::uint16_t{0xFFFF});
    }
  }
  return lb;
}

/// Steps 4 to 6 of one window's search over its set S of exactly computed SADs, kept in two parts
/// that never overlap (see sad_kernels.cpp): the seeds, as keys in `computed_` and bits in
/// `seeded_`, and the survivors of the bands, as the lanes of `alive_` with their sums in `partial_`.
template <int kN>
class BandSearch {
public:
  /// S empty, every candidate alive; `lb` are the bounds of BandLowerBounds.
  HWY_INLINE BandSearch(const CandidateWindow& win, const BandLayout& lay, const std::uint16_t* lb, MatchWorkspace& ws)
      : win_(win), lay_(lay), lb_(lb), computed_(ws.computed) {
    const int w = lay.w;
    // S as SadKey keys.
    computed_.clear();
    // Room for every candidate once: how many get computed varies from block to block, and a warm
    // workspace must not allocate.
    computed_.reserve(static_cast<std::size_t>(w) * static_cast<std::size_t>(lay.h));
    if (ws.alive.size() < lay.masks) ws.alive.resize(lay.masks);
    alive_ = ws.alive.data();
    for (int yi = 0; yi < lay.h; ++yi) {
      for (int s = 0; s < lay.nstrips; ++s) {
        const int lanes = std::min(kStrip, w - s * kStrip);
        alive_[yi * lay.nstrips + s] = lanes == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << lanes) - 1U;
      }
    }
    if (ws.partial.size() < lay.plane) ws.partial.resize(lay.plane);
    partial_ = ws.partial.data();
    // Per strip: the candidates whose exact SAD is a seed (in `computed_`; never searched by bands).
    if (ws.seeded.size() < lay.masks) ws.seeded.resize(lay.masks);
    seeded_ = ws.seeded.data();
    std::fill(seeded_, seeded_ + lay.masks, std::uint64_t{0});
  }

  /// 4. Seeds: exact SADs of the 5x5 around the hint (or the least bound), and the upper bound T of
  /// SAD_2 they prove (see sad_kernels.cpp).
  HWY_INLINE void seedAroundStart() {
    const int w = lay_.w;
    const int seed = win_.hint_xi >= 0 && win_.hint_xi < w && win_.hint_yi >= 0 && win_.hint_yi < lay_.h
                         ? win_.hint_yi * w + win_.hint_xi
                         : argminBound();
    seedAround(seed % w, seed / w);
    limit_ = bound_of_second_.value();
  }

  /// 5. Bands of 8 rows for every other candidate, band by band over the strips of 64 candidates of
  /// a row: a candidate goes on to band j only while (its SAD over bands < j) + (bound of bands
  /// j..) <= T, tested for a whole strip at once; a strip's band is computed for all its lanes at
  /// once where the target can (vdbpsadbw) and enough of them live, else candidate by candidate.
  HWY_INLINE void searchBands() {
    const std::uint8_t* band_cur = win_.cur;
    for (int j = 0; j < lay_.nb; ++j, band_cur += 8 * win_.cur_stride) {
      for (int yi = 0; yi < lay_.h; ++yi) {
        const std::uint8_t* band_prev = win_.prev + static_cast<std::size_t>(yi + 8 * j) * win_.prev_stride;
        for (int s = 0; s < lay_.nstrips; ++s) {
          std::uint64_t m = alive_[yi * lay_.nstrips + s];
          if (m == 0) continue;
          const std::size_t at = stripAt(yi, s);
          m &= ~lanesOverLimit(j, at);
          alive_[yi * lay_.nstrips + s] = m;
          if (m != 0) addStripBand(j, band_cur, band_prev + s * kStrip, s * kStrip, at, m);
        }
      }
      if (j == 0 && lay_.nb > 1) reseedAfterFirstBand();
    }
  }

  /// 6. Result. The survivors of the last band have their exact SADs in `partial_` (lanes of
  /// `alive_`), the seeds theirs in `computed_`: together they are S. The best is the least key
  /// (SAD, then raster order) of S; SAD_2 the least SAD of S more than 1 from it; the neighbours
  /// are taken from S or computed where they were pruned.
  HWY_INLINE MatchResult result() {
    const int w = lay_.w;
    const int h = lay_.h;
    const int nstrips = lay_.nstrips;
    std::uint64_t best = *std::min_element(computed_.begin(), computed_.end());
    const std::uint32_t least_survivor = survivorMin([&](int yi, int s) { return alive_[yi * nstrips + s]; });
    if (least_survivor <= static_cast<std::uint32_t>(best >> 32)) {
      best = std::min(best, firstSurvivorWith(least_survivor));
    }
    const int bxi = static_cast<int>(best & 0xFFFFU);
    const int byi = static_cast<int>((best >> 16) & 0xFFFFU);
    std::uint32_t second = LeastSadBeyond3x3(computed_, bxi, byi);
    // The 3x3 around the best, as mask bits of strip s.
    auto ring = [&](int s) {
      std::uint64_t r = 0;
      for (int xi = std::max(bxi - 1, s * kStrip); xi <= std::min(bxi + 1, s * kStrip + kStrip - 1); ++xi) r |= bit(xi);
      return r;
    };
    second = std::min(second, survivorMin([&](int yi, int s) {
      const std::uint64_t m = alive_[yi * nstrips + s];
      return yi >= byi - 1 && yi <= byi + 1 ? m & ~ring(s) : m;
    }));
    MatchResult m;
    m.valid = true;
    m.candidates = w * h;
    m.dx = win_.dx0 + bxi;
    m.dy = win_.dy0 + byi;
    m.sad_min = static_cast<std::uint32_t>(best >> 32);
    m.sad_second = second;
    if (bxi > 0) m.neighbour_sad[0] = sadOf(bxi - 1, byi);
    if (bxi < w - 1) m.neighbour_sad[1] = sadOf(bxi + 1, byi);
    if (byi > 0) m.neighbour_sad[2] = sadOf(bxi, byi - 1);
    if (byi < h - 1) m.neighbour_sad[3] = sadOf(bxi, byi + 1);
    return m;
  }

private:
  /// The survivors of a strip are read one by one where at most this many live, else a vector at a
  /// time.
  static constexpr int kFew = 8;

  const std::uint8_t* candidate(int xi, int yi) const {
    return win_.prev + static_cast<std::size_t>(yi) * win_.prev_stride + xi;
  }
  std::uint32_t full(int xi, int yi) const {
    return BlockSad<kN>(win_.cur, win_.cur_stride, candidate(xi, yi), win_.prev_stride, lay_.bs);
  }
  /// Where strip s of row yi starts in a plane.
  HWY_INLINE std::size_t stripAt(int yi, int s) const {
    return static_cast<std::size_t>(yi) * lay_.lbs + static_cast<std::size_t>(s * kStrip);
  }
  static std::uint64_t bit(int xi) { return std::uint64_t{1} << (xi % kStrip); }
  bool known(int xi, int yi) const { return (seeded_[yi * lay_.nstrips + xi / kStrip] & bit(xi)) != 0; }
  void record(int xi, int yi, std::uint32_t sad) {
    seeded_[yi * lay_.nstrips + xi / kStrip] |= bit(xi);
    alive_[yi * lay_.nstrips + xi / kStrip] &= ~bit(xi);
    computed_.push_back(SadKey(sad, xi, yi));
    bound_of_second_.add(computed_.back());
  }
  /// Exact SADs of the 5x5 around (cx, cy); those leave the band search.
  void seedAround(int cx, int cy) {
    for (int yi = std::max(0, cy - 2); yi <= std::min(lay_.h - 1, cy + 2); ++yi) {
      for (int xi = std::max(0, cx - 2); xi <= std::min(lay_.w - 1, cx + 2); ++xi) {
        if (!known(xi, yi)) record(xi, yi, full(xi, yi));
      }
    }
  }

  /// Least bound over the candidates (any one will do as a seed), as yi * w + xi.
  int argminBound() const {
    const hn::ScalableTag<std::uint16_t> d16;
    const int n16 = static_cast<int>(hn::Lanes(d16));
    auto vmin = hn::Set(d16, std::uint16_t{0xFFFF});
    for (int yi = 0; yi < lay_.h; ++yi) {
      const std::uint16_t* lrow = lb_ + static_cast<std::size_t>(yi) * lay_.lbs;
      for (int xi = 0; xi < lay_.lbw; xi += n16) vmin = hn::Min(vmin, hn::LoadU(d16, lrow + xi));
    }
    const std::uint16_t least = hn::GetLane(hn::MinOfLanes(d16, vmin));
    const auto vleast = hn::Set(d16, least);
    for (int yi = 0; yi < lay_.h; ++yi) {
      const std::uint16_t* lrow = lb_ + static_cast<std::size_t>(yi) * lay_.lbs;
      for (int xi = 0; xi < lay_.lbw; xi += n16) {
        const intptr_t lane = hn::FindFirstTrue(d16, hn::Eq(hn::LoadU(d16, lrow + xi), vleast));
        if (lane >= 0 && xi + lane < lay_.w) return yi * lay_.w + xi + static_cast<int>(lane);
      }
    }
    return 0;  // every bound saturated
  }

  /// The lanes of the strip at `at` whose (SAD over bands < j) + (bound of bands j..) exceeds T.
  HWY_INLINE std::uint64_t lanesOverLimit(int j, std::size_t at) const {
    const std::uint16_t* lbj = lb_ + static_cast<std::size_t>(j) * lay_.plane;
    std::uint64_t over = 0;
#ifdef MONOALT_SAD_DENSE
    // AVX-512: the compare masks as they are. Band 0 compares the 16-bit bounds with T capped
    // at 0xFFFF (a bound is at most 0xFFFF, so the same lanes exceed T as in 32 bits).
    if (j == 0) {
      const __m512i lim16 = _mm512_set1_epi16(static_cast<short>(std::min<std::uint32_t>(limit_, 0xFFFFU)));
      over = _mm512_cmpgt_epu16_mask(_mm512_loadu_si512(lbj + at), lim16) |
             (std::uint64_t{_mm512_cmpgt_epu16_mask(_mm512_loadu_si512(lbj + at + 32), lim16)} << 32);
    } else {
      const __m512i lim32 = _mm512_set1_epi32(static_cast<int>(limit_));
      for (int k = 0; k < kStrip; k += 16) {
        const __m256i rest16 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lbj + at + k));
        const __m512i bound = _mm512_add_epi32(_mm512_cvtepu16_epi32(rest16), _mm512_loadu_si512(partial_ + at + k));
        over |= std::uint64_t{_mm512_cmpgt_epu32_mask(bound, lim32)} << k;
      }
    }
#else
    const hn::ScalableTag<std::uint32_t> d32;
    const hn::Rebind<std::uint16_t, decltype(d32)> d16h;
    const int n32 = static_cast<int>(hn::Lanes(d32));
    const auto vlimit = hn::Set(d32, limit_);
    for (int k = 0; k < kStrip; k += n32) {
      auto bound = hn::PromoteTo(d32, hn::LoadU(d16h, lbj + at + k));
      if (j > 0) bound = hn::Add(bound, hn::LoadU(d32, partial_ + at + k));
      std::uint8_t bytes[8] = {};
      hn::StoreMaskBits(d32, hn::Gt(bound, vlimit), bytes);
      std::uint64_t bits = 0;
      std::memcpy(&bits, bytes, sizeof bits);
      over |= bits << k;
    }
#endif
    return over;
  }

  /// Adds band j of the live lanes `m` of the strip of candidates x0.. at `at` to their partial
  /// sums (stores them for band 0); `band_prev` is the band's first row at candidate x0.
  HWY_INLINE void addStripBand(int j, const std::uint8_t* band_cur, const std::uint8_t* band_prev,
                               [[maybe_unused]] int x0, std::size_t at, std::uint64_t m) {
    const std::size_t cs = win_.cur_stride;
    const std::size_t ps = win_.prev_stride;
    const int bs = lay_.bs;
#ifdef MONOALT_SAD_DENSE
    if (bs <= 32) {
      const int avail = (lay_.w - x0 - 1) + bs;  // bytes of each row from candidate x0 on
      const int nlo = __builtin_popcountll(m & 0xFFFFFFFFU);
      const int nhi = __builtin_popcountll(m >> 32);
      // A 64-lane band costs about what a 32-lane one does (VDBPSADBW on zmm and ymm alike):
      // both halves at once whenever both have live lanes and enough live in all.
      if (nlo > 0 && nhi > 0 && nlo + nhi >= kDenseLanes) {
        DenseBand<kN, 64>(band_cur, cs, band_prev, ps, bs, avail, j == 0, partial_ + at);
        return;
      }
      if (nlo >= kDenseLanes) {
        DenseBand<kN, 32>(band_cur, cs, band_prev, ps, bs, avail, j == 0, partial_ + at);
        m &= ~std::uint64_t{0xFFFFFFFFU};
      } else if (nhi >= kDenseLanes) {
        DenseBand<kN, 32>(band_cur, cs, band_prev + 32, ps, bs, avail - 32, j == 0, partial_ + at + 32);
        m &= 0xFFFFFFFFU;
      }
    }
#endif
    while (m != 0) {
      const int lane = __builtin_ctzll(m);
      m &= m - 1;
      const std::uint32_t sad = BlockSadRows<kN>(band_cur, cs, band_prev + lane, ps, bs, 8);
      std::uint32_t& sum = partial_[at + static_cast<std::size_t>(lane)];
      sum = (j > 0 ? sum : 0U) + sad;
    }
  }

  /// Re-seeds where the first band and the bound of the others are least: on soft or repetitive
  /// ground the 8x8 bounds alone hardly tell where the best is, the first band does.
  HWY_INLINE void reseedAfterFirstBand() {
    const hn::ScalableTag<std::uint32_t> d32;
    const hn::Rebind<std::uint16_t, decltype(d32)> d16h;
    const int n32 = static_cast<int>(hn::Lanes(d32));
    const int w = lay_.w;
    const std::uint16_t* lb1 = lb_ + lay_.plane;
    std::uint32_t least = kNoSad;
    int where = -1;
    for (int yi = 0; yi < lay_.h; ++yi) {
      for (int s = 0; s < lay_.nstrips; ++s) {
        const std::uint64_t m = alive_[yi * lay_.nstrips + s];
        if (m == 0) continue;
        const std::size_t at = stripAt(yi, s);
        for (int k = 0; k < kStrip; k += n32) {
          const std::uint64_t lanes = (m >> k) & ((std::uint64_t{1} << n32) - 1U);
          if (lanes == 0) continue;
          const auto v = hn::Add(hn::LoadU(d32, partial_ + at + k), hn::PromoteTo(d32, hn::LoadU(d16h, lb1 + at + k)));
          const auto live = hn::LoadMaskBits(d32, reinterpret_cast<const std::uint8_t*>(&lanes));
          const auto masked = hn::IfThenElse(live, v, hn::Set(d32, kNoSad));
          const std::uint32_t vmin = hn::GetLane(hn::MinOfLanes(d32, masked));
          if (vmin < least) {
            least = vmin;
            const int lane = static_cast<int>(hn::FindFirstTrue(d32, hn::Eq(masked, hn::Set(d32, vmin))));
            where = yi * w + s * kStrip + k + lane;
          }
        }
      }
    }
    // Its 5x5 only if its own SAD would lower T: else the seeds already hold the minimum's ring.
    if (where >= 0 && least < limit_ && !known(where % w, where / w)) {
      const int xi = where % w;
      const int yi = where / w;
      const std::uint32_t sad = full(xi, yi);
      record(xi, yi, sad);
      if (sad < limit_) {
        seedAround(xi, yi);
        limit_ = bound_of_second_.value();
      }
    }
  }

  /// Least SAD over the survivors whose mask bits are given by `mask(yi, s)`: one by one in a strip
  /// where few live, else a vector at a time.
  template <class Mask>
  std::uint32_t survivorMin(Mask mask) const {
    const hn::ScalableTag<std::uint32_t> d32;
    const int n32 = static_cast<int>(hn::Lanes(d32));
    const auto vnone = hn::Set(d32, kNoSad);
    auto vmin = vnone;
    std::uint32_t least = kNoSad;
    for (int yi = 0; yi < lay_.h; ++yi) {
      for (int s = 0; s < lay_.nstrips; ++s) {
        std::uint64_t m = mask(yi, s);
        if (m == 0) continue;
        const std::uint32_t* row = partial_ + stripAt(yi, s);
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
  }

  /// Key of the first survivor (raster order) whose SAD is `sad`; all ones if none is.
  HWY_INLINE std::uint64_t firstSurvivorWith(std::uint32_t sad) const {
    const hn::ScalableTag<std::uint32_t> d32;
    const int n32 = static_cast<int>(hn::Lanes(d32));
    const auto vsad = hn::Set(d32, sad);
    for (int yi = 0; yi < lay_.h; ++yi) {
      for (int s = 0; s < lay_.nstrips; ++s) {
        const std::uint64_t m = alive_[yi * lay_.nstrips + s];
        if (m == 0) continue;
        const std::uint32_t* row = partial_ + stripAt(yi, s);
        if (__builtin_popcountll(m) <= kFew) {
          for (std::uint64_t rest = m; rest != 0; rest &= rest - 1) {
            const int lane = __builtin_ctzll(rest);
            if (row[lane] == sad) return SadKey(sad, s * kStrip + lane, yi);
          }
          continue;
        }
        for (int k = 0; k < kStrip; k += n32) {
          std::uint8_t bytes[8] = {};
          hn::StoreMaskBits(d32, hn::Eq(hn::LoadU(d32, row + k), vsad), bytes);
          std::uint64_t eq = 0;
          std::memcpy(&eq, bytes, sizeof eq);
          eq = (eq << k) & m;
          if (eq != 0) return SadKey(sad, s * kStrip + __builtin_ctzll(eq), yi);
        }
      }
    }
    return ~std::uint64_t{0};
  }

  /// Exact SAD of a candidate: a survivor's or a seed's, else computed (it was pruned).
  std::uint32_t sadOf(int xi, int yi) const {
    if ((alive_[yi * lay_.nstrips + xi / kStrip] & bit(xi)) != 0) {
      return partial_[static_cast<std::size_t>(yi) * lay_.lbs + static_cast<std::size_t>(xi)];
    }
    return known(xi, yi) ? SadOfKey(computed_, xi, yi) : full(xi, yi);
  }

  const CandidateWindow& win_;
  const BandLayout lay_;
  const std::uint16_t* lb_;             // the planes of BandLowerBounds
  std::vector<std::uint64_t>& computed_;
  std::uint64_t* alive_ = nullptr;      // per strip: the candidates still searched by bands
  std::uint32_t* partial_ = nullptr;    // per candidate: its SAD over the bands so far
  std::uint64_t* seeded_ = nullptr;     // per strip: the candidates whose exact SAD is a seed
  SecondBound bound_of_second_;         // T of the computed SADs
  std::uint32_t limit_ = kNoSad;        // T as the band search uses it
};

/// The band-by-band search of one window, for blocks kN wide (0: win.block_size, known at run time).
template <int kN>
MatchResult MatchWindowT(const CandidateWindow& win, MatchWorkspace& ws) {
  const BandLayout lay = LayoutOf(win, kN > 0 ? kN : win.block_size);
  const BoxSumsView box = CandidateBoxSums(win, lay, ws);
  SubBlockSums csum;
  BlockSubBlockSums(win, lay, csum);
  const std::uint16_t* lb = BandLowerBounds(lay, box, csum, ws);
  BandSearch<kN> search(win, lay, lb, ws);
  search.seedAroundStart();
  search.searchBands();
  return search.result();
}

MatchResult MatchBandByBandImpl(const CandidateWindow& win, MatchWorkspace& ws) {
  return win.block_size == 32 ? MatchWindowT<32>(win, ws) : MatchWindowT<0>(win, ws);
}

}  // namespace HWY_NAMESPACE
}  // namespace monoalt::vision::detail
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace monoalt::vision::detail {

HWY_EXPORT(MatchBandByBandImpl);

MatchResult matchBandByBand(const CandidateWindow& win, MatchWorkspace& ws) {
  return HWY_DYNAMIC_DISPATCH(MatchBandByBandImpl)(win, ws);
}

}  // namespace monoalt::vision::detail
#endif
