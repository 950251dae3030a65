// The skyline detector's Hough vote: every coarse cell's gradient votes for the lines along its
// edge, and the strongest peaks, apart from each other, become the candidate lines.
#include "vision/skyline_hough.hpp"

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include <opencv2/core/hal/intrin.hpp>

#include "vision/skyline_geometry.hpp"
#include "vision/skyline_kernels.hpp"

namespace monoalt::vision::skyline_detail {

namespace {

constexpr int kHoughSpread = 2;  // a cell votes for its gradient angle +-2 degrees

/// Largest element (a maximum is exact in any order, so four lanes at a time give the same).
float maxOf(const std::vector<float>& v) {
  const std::size_t n = v.size();
  float m = -FLT_MAX;
  std::size_t k = 0;
#if CV_SIMD128
  if (n >= 4) {
    cv::v_float32x4 vm = cv::v_load(v.data());
    for (k = 4; k + 4 <= n; k += 4) vm = cv::v_max(vm, cv::v_load(v.data() + k));
    m = cv::v_reduce_max(vm);
  }
#endif
  for (; k < n; ++k) m = std::max(m, v[k]);
  return m;
}

}  // namespace

/// Within +-kHoughSpread degrees of the edge orientation. Per row, each channel's gradient,
/// orientation bin and vote are computed for every cell at once (vectorised); the votes are then
/// added cell by cell, the channels that share an orientation bin as one vote.
void houghVote(const SkylineParams& params, const Hough& h, bool colour, SkylineWorkspace& ws) {
  ws.hough_.assign(static_cast<std::size_t>(h.n_phi) * h.n_rho, 0.0f);
  const int cnx = ws.coarse_grey_.cols, cny = ws.coarse_grey_.rows;
  const float thr2 = static_cast<float>(params.min_gradient * params.min_gradient);
  const float sat = static_cast<float>(params.vote_saturation);
  const float inv_rho = static_cast<float>(1.0 / kHoughRhoPx),
              rho_off = static_cast<float>(h.rho_max / kHoughRhoPx + 0.5);
  const cv::Mat* all_chans[3] = {&ws.coarse_grey_, &ws.coarse_log_texture_, &ws.coarse_blue_};
  const int n_chans = colour ? 3 : 2;
  // Per row and channel: each cell's vote (0: none) and the orientation bin it centres on.
  ws.votes_.resize(static_cast<std::size_t>(3) * cnx);
  ws.bins_.resize(static_cast<std::size_t>(3) * cnx);
  ws.lead_votes_.resize(static_cast<std::size_t>(3) * cnx);
  ws.lead_row_.assign(static_cast<std::size_t>(3) * cnx, 0.0f);
  ws.lead_bins_.resize(static_cast<std::size_t>(3) * cnx);
  ws.lead_cells_.resize(static_cast<std::size_t>(3) * cnx);
  ws.hough_yc_.resize(h.n_phi);
  // The angle polynomial of cv::fastAtan2 (error under 0.01 degree), in degrees.
  constexpr float kDeg = static_cast<float>(kDegPerRad);
  const VoteConsts consts{thr2,
                          sat,
                          static_cast<float>(h.phi0_deg),
                          static_cast<float>(DBL_EPSILON),
                          0.9997878412794807f * kDeg,
                          -0.3258083974640975f * kDeg,
                          0.1555786518463281f * kDeg,
                          -0.04432655554792128f * kDeg};
  for (int j = 1; j + 1 < cny; ++j) {
    const float* wrow = ws.coarse_w_.data() + static_cast<std::size_t>(j) * cnx;
    for (int c = 0; c < n_chans; ++c) {
      voteRow(all_chans[c]->ptr<float>(j - 1), all_chans[c]->ptr<float>(j), all_chans[c]->ptr<float>(j + 1), wrow, cnx,
              consts, ws.votes_.data() + static_cast<std::size_t>(c) * cnx,
              ws.bins_.data() + static_cast<std::size_t>(c) * cnx);
    }
    // A cell's line offsets x sin(phi) + y cos(phi) from tables of the two products, four
    // orientations at a time: the same sums, so the same bins.
    const float y = ws.coarse_y_[j];
    float* yc = ws.hough_yc_.data();
    for (int k = 0; k < h.n_phi; ++k) yc[k] = y * ws.cos_[k];
    // Channels voting for the same orientation (an edge in grey and blueness alike) add their
    // votes first: one pass over the five bins instead of two or three. Channel c leads if it
    // votes and no earlier voting channel has its bin; its vote adds those of the later channels
    // that share the bin, in channel order (a missing one adds 0, which changes no sum), so each
    // sum is the one-by-one sum. Computed for the whole row at once, without branches (whether a
    // channel votes is a coin toss per cell); the leaders are then listed in cell then channel
    // order, the order the bins get them.
    leadVotes(ws.votes_.data(), ws.bins_.data(), cnx, 1, cnx - 1, colour, ws.lead_row_.data());
    float* lead_vote = ws.lead_votes_.data();
    int* lead_bin = ws.lead_bins_.data();
    int* lead_cell = ws.lead_cells_.data();
    int n_lead = 0;
    for (int i = 1; i + 1 < cnx; ++i) {
      for (int c = 0; c < 3; ++c) {
        const float v = ws.lead_row_[static_cast<std::size_t>(c) * cnx + i];
        lead_vote[n_lead] = v;
        lead_bin[n_lead] = ws.bins_[static_cast<std::size_t>(c) * cnx + i];
        lead_cell[n_lead] = i;
        n_lead += v > 0.0f ? 1 : 0;
      }
    }
    for (int c = 0; c < n_lead; ++c) {
      const float vote = lead_vote[c];
      const int centre_bin = lead_bin[c];
      const float* xs = ws.hough_xs_.data() + static_cast<std::size_t>(lead_cell[c]) * h.n_phi;
      const int k0 = std::max(0, centre_bin - kHoughSpread), k1 = std::min(h.n_phi - 1, centre_bin + kHoughSpread);
      int k = k0;
#if CV_SIMD128
      const cv::v_float32x4 vinv = cv::v_setall_f32(inv_rho), voff = cv::v_setall_f32(rho_off);
      for (; k + 3 <= k1; k += 4) {
        alignas(16) int rbs[4];
        cv::v_store(rbs, cv::v_trunc((cv::v_load(xs + k) + cv::v_load(yc + k)) * vinv + voff));
        for (int q = 0; q < 4; ++q) {
          if (rbs[q] >= 0 && rbs[q] < h.n_rho) ws.hough_[static_cast<std::size_t>(k + q) * h.n_rho + rbs[q]] += vote;
        }
      }
#endif
      for (; k <= k1; ++k) {
        const int rb = static_cast<int>((xs[k] + yc[k]) * inv_rho + rho_off);
        if (rb >= 0 && rb < h.n_rho) ws.hough_[static_cast<std::size_t>(k) * h.n_rho + rb] += vote;
      }
    }
  }
}

namespace {

/// Local maxima (3x3) of the accumulator, in one pass, into ws.peaks_.
void localPeaks(const SkylineParams& params, const Hough& h, SkylineWorkspace& ws) {
  ws.peaks_.clear();
  // Peaks weaker than min_candidate_votes of the strongest are never refined, and coming after
  // every stronger one they suppress none of those: not looked for.
  const float peak_floor = static_cast<float>(std::max(0.05, params.min_candidate_votes)) * maxOf(ws.hough_);
  for (int k = 1; k + 1 < h.n_phi; ++k) {
    const float* a = ws.hough_.data() + static_cast<std::size_t>(k - 1) * h.n_rho;
    const float* m = a + h.n_rho;
    const float* b = m + h.n_rho;
    const auto isPeak = [&](int r) {
      const float v = m[r];
      return !(v <= peak_floor || v < m[r - 1] || v <= m[r + 1] || v < a[r - 1] || v < a[r] || v < a[r + 1] ||
               v <= b[r - 1] || v <= b[r] || v <= b[r + 1]);
    };
    int r = 1;
#if CV_SIMD128
    // Four bins at a time; most hold no peak, so the scalar test runs only where one may be.
    const cv::v_float32x4 vfloor = cv::v_setall_f32(peak_floor);
    for (; r + 5 <= h.n_rho; r += 4) {
      const cv::v_float32x4 v = cv::v_load(m + r);
      const cv::v_float32x4 ok = (v > vfloor) & (v >= cv::v_load(m + r - 1)) & (v > cv::v_load(m + r + 1)) &
                                 (v >= cv::v_load(a + r - 1)) & (v >= cv::v_load(a + r)) &
                                 (v >= cv::v_load(a + r + 1)) & (v > cv::v_load(b + r - 1)) & (v > cv::v_load(b + r)) &
                                 (v > cv::v_load(b + r + 1));
      if (cv::v_check_any(ok)) {
        for (int q = r; q < r + 4; ++q) {
          if (isPeak(q)) ws.peaks_.push_back({m[q], k, q});
        }
      }
    }
#endif
    for (; r + 1 < h.n_rho; ++r) {
      if (isPeak(r)) ws.peaks_.push_back({m[r], k, r});
    }
  }
}

/// ws.peaks_ cut to the strongest few, strongest first: they are all that can be kept (NMS keeps
/// at most max_candidates of them, and each suppresses at most a few of its neighbours).
void keepStrongest(SkylineWorkspace& ws) {
  const auto stronger = [](const HoughPeak& x, const HoughPeak& y) {
    return x.votes > y.votes ||
           (x.votes == y.votes && (x.phi_bin < y.phi_bin || (x.phi_bin == y.phi_bin && x.rho_bin < y.rho_bin)));
  };
  const std::size_t n_sorted = std::min<std::size_t>(ws.peaks_.size(), 64);
  // `stronger` is a strict total order, so selecting then sorting gives partial_sort's result.
  const auto sorted_end = ws.peaks_.begin() + static_cast<std::ptrdiff_t>(n_sorted);
  if (n_sorted < ws.peaks_.size()) std::nth_element(ws.peaks_.begin(), sorted_end, ws.peaks_.end(), stronger);
  std::sort(ws.peaks_.begin(), sorted_end, stronger);
  ws.peaks_.resize(n_sorted);
}

}  // namespace

void houghCandidates(const SkylineParams& params, const Hough& h, SkylineWorkspace& ws) {
  localPeaks(params, h, ws);
  keepStrongest(ws);
  // The strongest with +-4 degrees / +-16 px apart.
  ws.candidates_.clear();
  const int max_candidates = std::min(params.max_candidates, kMaxCandidates);
  std::array<HoughPeak, kMaxCandidates> kept{};
  int n_kept = 0;
  for (const HoughPeak& pk : ws.peaks_) {
    if (n_kept >= max_candidates) break;
    bool near = false;
    for (int q = 0; q < n_kept; ++q)
      near = near || (std::abs(kept[q].phi_bin - pk.phi_bin) <= 4 && std::abs(kept[q].rho_bin - pk.rho_bin) <= 4);
    if (near) continue;
    kept[n_kept++] = pk;
    SkylineCandidate cand;
    cand.roll_deg = h.phi0_deg + pk.phi_bin;
    cand.offset_px = pk.rho_bin * kHoughRhoPx - h.rho_max;
    cand.votes = pk.votes;
    ws.candidates_.push_back(cand);
  }
}

}  // namespace monoalt::vision::skyline_detail
