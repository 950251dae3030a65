// Separable Gaussian smoothing in 16-bit fixed point, compiled once per x86 target through
// Highway's foreach_target and chosen at run time. Values are kept in 1/256 of a grey level
// (P = 256 p); a tap of weight c / 65536 contributes floor(P c / 65536) (one MulHigh), the centre
// tap P - floor(P r / 65536) with r = 65536 - c_0 (so any sigma, even a centre weight of 1, fits
// 16 bits). Integer arithmetic only, in a fixed order: every target gives the same bytes.
#include "monoalt/vision/smoothing.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "vision/smoothing.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace monoalt::vision::detail {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

/// out[x] = the smoothed value of x over `n` positions of the taps' support, where tap k reads
/// at(x, k) (k = -radius .. radius); scalar and vector forms share this one formula.
template <class D, class Load>
HWY_INLINE hn::Vec<D> Convolve(D d, Load&& at, const std::uint16_t* taps, int radius, std::uint16_t centre_rest) {
  const auto p0 = at(0);
  // Each of the 2 radius + 1 products is floored (half a unit low on average): `radius` units
  // added back centre the error (the centre's floor is subtracted, so it errs the other way).
  auto acc = hn::Add(hn::Sub(p0, hn::MulHigh(p0, hn::Set(d, centre_rest))), hn::Set(d, static_cast<std::uint16_t>(radius)));
  for (int k = 1; k <= radius; ++k) {
    const auto c = hn::Set(d, taps[k - 1]);
    acc = hn::SaturatedAdd(acc, hn::Add(hn::MulHigh(at(-k), c), hn::MulHigh(at(k), c)));
  }
  return acc;
}

void SmoothImpl(const std::uint8_t* src, std::size_t src_step, int rows, int cols, const std::uint16_t* taps,
                int radius, std::uint16_t centre_rest, std::uint16_t* padded, std::uint16_t* hrows, std::uint8_t* dst,
                std::size_t dst_step) {
  const hn::ScalableTag<std::uint16_t> d;
  const hn::Rebind<std::uint8_t, decltype(d)> d8;
  const int n = static_cast<int>(hn::Lanes(d));
  const hn::CappedTag<std::uint16_t, 1> d1;  // the scalar tail, same arithmetic
  const std::size_t hs = static_cast<std::size_t>(cols);
  // Horizontal: each row in 1/256 levels with `radius` replicated pixels either side.
  for (int y = 0; y < rows; ++y) {
    const std::uint8_t* row = src + static_cast<std::size_t>(y) * src_step;
    for (int x = 0; x < radius; ++x) padded[x] = static_cast<std::uint16_t>(row[0] << 8);
    int x = 0;
    for (; x + n <= cols; x += n) {
      hn::StoreU(hn::ShiftLeft<8>(hn::PromoteTo(d, hn::LoadU(d8, row + x))), d, padded + radius + x);
    }
    for (; x < cols; ++x) padded[radius + x] = static_cast<std::uint16_t>(row[x] << 8);
    for (x = 0; x < radius; ++x) padded[radius + cols + x] = static_cast<std::uint16_t>(row[cols - 1] << 8);
    std::uint16_t* out = hrows + static_cast<std::size_t>(y) * hs;
    const std::uint16_t* centre = padded + radius;
    x = 0;
    for (; x + n <= cols; x += n) {
      hn::StoreU(Convolve(d, [&](int k) { return hn::LoadU(d, centre + x + k); }, taps, radius, centre_rest), d, out + x);
    }
    for (; x < cols; ++x) {
      hn::StoreU(Convolve(d1, [&](int k) { return hn::LoadU(d1, centre + x + k); }, taps, radius, centre_rest), d1, out + x);
    }
  }
  // Vertical, rows clamped at the border, then rounded to whole grey levels.
  // Rounded values are at most 255: demoted as signed 16-bit lanes (Highway 1.0 has no u16 -> u8).
  const hn::RebindToSigned<decltype(d)> di;
  const hn::RebindToSigned<decltype(d1)> di1;
  const hn::Rebind<std::uint8_t, decltype(d1)> d8_1;
  const std::uint16_t* window[2 * 64 + 1];  // radius <= 64 (checked by the caller)
  for (int y = 0; y < rows; ++y) {
    for (int k = -radius; k <= radius; ++k) {
      window[k + radius] = hrows + static_cast<std::size_t>(std::clamp(y + k, 0, rows - 1)) * hs;
    }
    auto rowAt = [&](int k) { return window[k + radius]; };
    std::uint8_t* out = dst + static_cast<std::size_t>(y) * dst_step;
    int x = 0;
    for (; x + n <= cols; x += n) {
      const auto v = Convolve(d, [&](int k) { return hn::LoadU(d, rowAt(k) + x); }, taps, radius, centre_rest);
      hn::StoreU(hn::DemoteTo(d8, hn::BitCast(di, hn::ShiftRight<8>(hn::SaturatedAdd(v, hn::Set(d, 128))))), d8, out + x);
    }
    for (; x < cols; ++x) {
      const auto v = Convolve(d1, [&](int k) { return hn::LoadU(d1, rowAt(k) + x); }, taps, radius, centre_rest);
      hn::StoreU(hn::DemoteTo(d8_1, hn::BitCast(di1, hn::ShiftRight<8>(hn::SaturatedAdd(v, hn::Set(d1, 128))))), d8_1, out + x);
    }
  }
}

}  // namespace HWY_NAMESPACE
}  // namespace monoalt::vision::detail
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace monoalt::vision {
namespace detail {
HWY_EXPORT(SmoothImpl);
}  // namespace detail

GaussianSmoother::GaussianSmoother(double sigma) : sigma_(sigma), radius_(static_cast<int>(std::ceil(3.0 * sigma))) {
  if (!(sigma > 0.0) || radius_ > 64) throw std::invalid_argument("GaussianSmoother: sigma must be in (0, 21]");
  std::vector<double> g(static_cast<std::size_t>(radius_) + 1);
  double total = 0.0;
  for (int k = 0; k <= radius_; ++k) {
    g[static_cast<std::size_t>(k)] = std::exp(-0.5 * k * k / (sigma * sigma));
    total += (k == 0 ? 1.0 : 2.0) * g[static_cast<std::size_t>(k)];
  }
  std::uint32_t side = 0;
  for (int k = 1; k <= radius_; ++k) {
    const auto c = static_cast<std::uint16_t>(std::lround(65536.0 * g[static_cast<std::size_t>(k)] / total));
    taps_.push_back(c);
    side += c;
  }
  centre_rest_ = static_cast<std::uint16_t>(std::min<std::uint32_t>(2 * side, 65535));  // 65536 - centre tap
}

void GaussianSmoother::apply(const cv::Mat& src, cv::Mat& dst) {
  if (src.type() != CV_8UC1) throw std::invalid_argument("GaussianSmoother: expected an 8-bit grey image");
  if (src.data == dst.data && !src.empty()) throw std::invalid_argument("GaussianSmoother: src and dst must differ");
  dst.create(src.size(), CV_8UC1);
  if (src.empty()) return;
  padded_.resize(static_cast<std::size_t>(src.cols + 2 * radius_) + 64);
  rows_.resize(static_cast<std::size_t>(src.rows) * static_cast<std::size_t>(src.cols) + 64);
  HWY_DYNAMIC_DISPATCH(detail::SmoothImpl)(src.ptr<std::uint8_t>(), src.step[0], src.rows, src.cols, taps_.data(),
                                           radius_, centre_rest_, padded_.data(), rows_.data(), dst.ptr<std::uint8_t>(),
                                           dst.step[0]);
}

}  // namespace monoalt::vision
#endif
