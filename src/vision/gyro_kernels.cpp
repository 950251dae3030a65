// SIMD kernels of the visual gyro, compiled once per x86 target through Highway's foreach_target
// and chosen at run time. Same values on every target: the pyramid sums integers (exact in float),
// every float operation is the scalar code's, lane by lane, never fused into a multiply-add, and
// sums over points accumulate per virtual lane (point index mod 16) whatever the target's width.
#include "vision/gyro_kernels.hpp"

#include <algorithm>
#include <cstring>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "vision/gyro_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
// No contraction into FMA: GCC contracts across statements by default; the sums must round alike
// on targets with and without FMA.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#endif
namespace monoalt::vision::detail {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

void SmoothRowImpl(const std::uint8_t* const* rows, int taps, int width, std::uint16_t* tmp, float* out) {
  // Down: the binomial weights in 16-bit integers (at most 255 * 16 * 4 = 16320 after both passes).
  int x = 0;
  const float scale = taps == 5 ? 1.0f / 64.0f : 1.0f / 16.0f;
#if HWY_TARGET != HWY_SCALAR
  const hn::ScalableTag<std::uint16_t> d16;
  const hn::Rebind<std::uint8_t, decltype(d16)> d8;
  const int n = static_cast<int>(hn::Lanes(d16));
  auto load = [&](const std::uint8_t* p) { return hn::PromoteTo(d16, hn::LoadU(d8, p)); };
  if (taps == 5) {
    for (; x + n <= width; x += n) {
      const auto c = load(rows[2] + x);
      const auto s = hn::Add(hn::Add(load(rows[0] + x), load(rows[4] + x)),
                             hn::Add(hn::ShiftLeft<2>(hn::Add(load(rows[1] + x), load(rows[3] + x))),
                                     hn::Add(hn::ShiftLeft<2>(c), hn::ShiftLeft<1>(c))));
      hn::StoreU(s, d16, tmp + 1 + x);
    }
  } else {
    for (; x + n <= width; x += n) {
      const auto s = hn::Add(hn::Add(load(rows[0] + x), load(rows[2] + x)), hn::ShiftLeft<1>(load(rows[1] + x)));
      hn::StoreU(s, d16, tmp + 1 + x);
    }
  }
#endif
  for (; x < width; ++x) {
    const int s = taps == 5 ? rows[0][x] + 4 * rows[1][x] + 6 * rows[2][x] + 4 * rows[3][x] + rows[4][x]
                            : rows[0][x] + 2 * rows[1][x] + rows[2][x];
    tmp[1 + x] = static_cast<std::uint16_t>(s);
  }
  tmp[0] = tmp[1];
  tmp[width + 1] = tmp[width];
  // Across: [1 2 1], then over the weights' sum (a power of two: exact in float).
  x = 0;
#if HWY_TARGET != HWY_SCALAR
  const hn::Repartition<std::uint32_t, decltype(d16)> d32;
  const hn::Repartition<float, decltype(d16)> df;
  const hn::RebindToSigned<decltype(df)> di;
  const hn::Half<decltype(d16)> dh;
  const int half = n / 2;
  const auto vs = hn::Set(df, scale);
  for (; x + n <= width; x += n) {
    const auto s = hn::Add(hn::Add(hn::LoadU(d16, tmp + x), hn::LoadU(d16, tmp + 2 + x)),
                           hn::ShiftLeft<1>(hn::LoadU(d16, tmp + 1 + x)));
    const auto lo = hn::ConvertTo(df, hn::BitCast(di, hn::PromoteTo(d32, hn::LowerHalf(dh, s))));
    const auto hi = hn::ConvertTo(df, hn::BitCast(di, hn::PromoteTo(d32, hn::UpperHalf(dh, s))));
    hn::StoreU(hn::Mul(lo, vs), df, out + x);
    hn::StoreU(hn::Mul(hi, vs), df, out + x + half);
  }
#endif
  for (; x < width; ++x) out[x] = static_cast<float>(tmp[x] + 2 * tmp[1 + x] + tmp[2 + x]) * scale;
}

void HalveWidthImpl(const float* in, int out_width, float* out) {
  int x = 0;
#if HWY_TARGET != HWY_SCALAR
  const hn::ScalableTag<float> df;
  const int n = static_cast<int>(hn::Lanes(df));
  const auto half = hn::Set(df, 0.5f);
  for (; x + n <= out_width; x += n) {
    const auto lo = hn::LoadU(df, in + 2 * x), hi = hn::LoadU(df, in + 2 * x + n);
    hn::StoreU(hn::Mul(hn::Add(hn::ConcatEven(df, hi, lo), hn::ConcatOdd(df, hi, lo)), half), df, out + x);
  }
#endif
  for (; x < out_width; ++x) out[x] = (in[2 * x] + in[2 * x + 1]) * 0.5f;
}

void HalveBothImpl(const float* in0, const float* in1, int out_width, float* out) {
  int x = 0;
#if HWY_TARGET != HWY_SCALAR
  const hn::ScalableTag<float> df;
  const int n = static_cast<int>(hn::Lanes(df));
  const auto quarter = hn::Set(df, 0.25f);
  for (; x + n <= out_width; x += n) {
    const auto a_lo = hn::LoadU(df, in0 + 2 * x), a_hi = hn::LoadU(df, in0 + 2 * x + n);
    const auto b_lo = hn::LoadU(df, in1 + 2 * x), b_hi = hn::LoadU(df, in1 + 2 * x + n);
    const auto a = hn::Add(hn::ConcatEven(df, a_hi, a_lo), hn::ConcatOdd(df, a_hi, a_lo));
    const auto b = hn::Add(hn::ConcatEven(df, b_hi, b_lo), hn::ConcatOdd(df, b_hi, b_lo));
    hn::StoreU(hn::Mul(hn::Add(a, b), quarter), df, out + x);
  }
#endif
  for (; x < out_width; ++x) out[x] = ((in0[2 * x] + in0[2 * x + 1]) + (in1[2 * x] + in1[2 * x + 1])) * 0.25f;
}

/// (2 g)^2 at column x of cell row r (rows[r + 1]), as the vector code computes it.
HWY_INLINE float gradient2(const float* const* rows, int r, int x) {
  const float gx = rows[r + 1][x + 1] - rows[r + 1][x - 1];
  const float gy = rows[r + 2][x] - rows[r][x];
  return gx * gx + gy * gy;
}

int CellMaximaImpl(const float* const* rows, int cell_rows, int cell_width, int width, float thr2, int row0,
                   std::int32_t* out_x, std::int32_t* out_y) {
  int count = 0;
  thr2 *= 4.0f;  // the differences below are twice the central-difference gradient
#if HWY_TARGET == HWY_SCALAR
  // The vector code's steps lane by lane: best row per column, then the coded maximum per cell.
  for (int x0 = 0; x0 < width; x0 += cell_width) {
    std::uint32_t best_code = 0;
    int bx = 0, br = 0;
    for (int x = x0; x < x0 + cell_width; ++x) {
      float best = 0.0f;
      int row = 0;
      for (int r = 0; r < cell_rows; ++r) {
        const float g2 = gradient2(rows, r, x);
        if (g2 > best) {
          best = g2;
          row = r;
        }
      }
      if (x < 1 || x > width - 2) best = 0.0f;
      std::uint32_t bits;
      std::memcpy(&bits, &best, sizeof bits);
      const auto lane = static_cast<std::uint32_t>(x - x0);
      const std::uint32_t coded =
          (bits & ~static_cast<std::uint32_t>(cell_width - 1)) | (static_cast<std::uint32_t>(cell_width - 1) - lane);
      if (coded > best_code) {
        best_code = coded;
        bx = x;
        br = row;
      }
    }
    float value;
    std::memcpy(&value, &best_code, sizeof value);
    if (value >= thr2) {
      out_x[count] = bx;
      out_y[count] = row0 + br;
      ++count;
    }
  }
#else
  const hn::ScalableTag<float> df;
  const hn::RebindToSigned<decltype(df)> di;
  const int n = static_cast<int>(hn::Lanes(df));
  const auto lane = hn::Iota(di, 0);
  // The lane's place in its cell, coded into the low bits of g^2 (non-negative: its bits order as
  // the float does) so that one lane holds each cell's maximum, the leftmost on a tie.
  const auto low_mask = hn::Set(di, cell_width - 1);
  const auto code = hn::Sub(low_mask, hn::And(lane, low_mask));
  const auto keep = hn::Set(di, ~(cell_width - 1));
  const auto thr = hn::Set(df, thr2);
  for (int x0 = 0; x0 < width; x0 += n) {
    auto best = hn::Zero(df);
    auto best_row = hn::Set(di, row0);
    for (int r = 0; r < cell_rows; ++r) {
      const float* mid = rows[r + 1] + x0;
      const auto gx = hn::Sub(hn::LoadU(df, mid + 1), hn::LoadU(df, mid - 1));
      const auto gy = hn::Sub(hn::LoadU(df, rows[r + 2] + x0), hn::LoadU(df, rows[r] + x0));
      const auto g2 = hn::Add(hn::Mul(gx, gx), hn::Mul(gy, gy));
      const auto better = hn::Gt(g2, best);
      best = hn::IfThenElse(better, g2, best);
      best_row = hn::IfThenElse(hn::RebindMask(di, better), hn::Set(di, row0 + r), best_row);
    }
    const auto xs = hn::Add(lane, hn::Set(di, x0));
    const auto valid = hn::And(hn::Gt(xs, hn::Zero(di)), hn::Lt(xs, hn::Set(di, width - 1)));
    best = hn::IfThenElseZero(hn::RebindMask(df, valid), best);
    const auto coded = hn::Or(hn::And(hn::BitCast(di, best), keep), code);
    auto group = hn::Max(coded, hn::Shuffle2301(coded));
    if (cell_width == 4) group = hn::Max(group, hn::Shuffle1032(group));
    const auto chosen = hn::And(hn::Eq(coded, group), hn::RebindMask(di, hn::Ge(hn::BitCast(df, coded), thr)));
    // Compress in registers, then a whole-vector store: a compressing store to memory is slow on
    // some CPUs (microcoded on AMD Zen 4), and the outputs have a vector's room to spare.
    hn::StoreU(hn::Compress(best_row, chosen), di, out_y + count);
    hn::StoreU(hn::Compress(xs, chosen), di, out_x + count);
    count += static_cast<int>(hn::CountTrue(di, chosen));
  }
#endif
  return count;
}

int BuildPointsImpl(const float* image, std::size_t stride, const std::int32_t* xs, const std::int32_t* ys, int count,
                    const GyroPointGeometry& g, GyroPointArrays out) {
  const hn::ScalableTag<float> df;
  const hn::RebindToSigned<decltype(df)> di;
  const int lanes = static_cast<int>(hn::Lanes(df));
  const auto sx = hn::Set(df, g.sx), ox = hn::Set(df, g.ox), sy = hn::Set(df, g.sy), oy = hn::Set(df, g.oy);
  const auto inv_sx = hn::Set(df, g.inv_sx), inv_sy = hn::Set(df, g.inv_sy), inv_f = hn::Set(df, g.inv_f);
  const auto sin_r = hn::Set(df, g.sin_r), cos_r = hn::Set(df, g.cos_r), offset = hn::Set(df, g.offset);
  const auto end = hn::Set(df, g.end), inv_span = hn::Set(df, 1.0f / (g.end - g.start));
  const auto one = hn::Set(df, 1.0f), zero = hn::Zero(df), half = hn::Set(df, 0.5f);
  const auto vstride = hn::Set(di, static_cast<std::int32_t>(stride)), one_i = hn::Set(di, 1);
  int kept = 0;
  for (int i = 0; i < count; i += lanes) {
    const auto real = hn::Lt(hn::Add(hn::Iota(di, 0), hn::Set(di, i)), hn::Set(di, count));
    const auto xi = hn::IfThenElse(real, hn::LoadU(di, xs + i), one_i);
    const auto yi = hn::IfThenElse(real, hn::LoadU(di, ys + i), one_i);
    const auto idx = hn::Add(hn::Mul(yi, vstride), xi);
    const auto mid = hn::GatherIndex(df, image, idx);
    const auto gx = hn::Mul(
        hn::Sub(hn::GatherIndex(df, image, hn::Add(idx, one_i)), hn::GatherIndex(df, image, hn::Sub(idx, one_i))),
        half);
    const auto gy = hn::Mul(
        hn::Sub(hn::GatherIndex(df, image, hn::Add(idx, vstride)), hn::GatherIndex(df, image, hn::Sub(idx, vstride))),
        half);
    const auto dx = hn::Add(hn::Mul(sx, hn::ConvertTo(df, xi)), ox);  // ox, oy: level offset - principal point
    const auto dy = hn::Add(hn::Mul(sy, hn::ConvertTo(df, yi)), oy);
    const auto below = hn::Sub(hn::Add(hn::Mul(dx, sin_r), hn::Mul(dy, cos_r)), offset);
    const auto w = hn::Min(one, hn::Max(zero, hn::Mul(hn::Sub(end, below), inv_span)));
    const auto keep = hn::And(hn::RebindMask(df, real), hn::Gt(w, zero));
    const auto u = hn::Mul(dx, inv_f), v = hn::Mul(dy, inv_f);
    const auto gxf = hn::Mul(gx, inv_sx), gyf = hn::Mul(gy, inv_sy);  // grey levels per full-frame px
    const auto uv = hn::Mul(u, v);
    const auto jx = hn::Add(hn::Mul(gxf, uv), hn::Mul(gyf, hn::Add(one, hn::Mul(v, v))));
    const auto jy = hn::Neg(hn::Add(hn::Mul(gxf, hn::Add(one, hn::Mul(u, u))), hn::Mul(gyf, uv)));
    const auto jz = hn::Sub(hn::Mul(gxf, v), hn::Mul(gyf, u));
    hn::StoreU(hn::Compress(u, keep), df, out.u + kept);  // whole vectors: see CellMaximaImpl
    hn::StoreU(hn::Compress(v, keep), df, out.v + kept);
    hn::StoreU(hn::Compress(mid, keep), df, out.t + kept);
    hn::StoreU(hn::Compress(jx, keep), df, out.jx + kept);
    hn::StoreU(hn::Compress(jy, keep), df, out.jy + kept);
    hn::StoreU(hn::Compress(jz, keep), df, out.jz + kept);
    hn::StoreU(hn::Compress(w, keep), df, out.w + kept);
    kept += static_cast<int>(hn::CountTrue(df, keep));
  }
  return kept;
}

int ResidualsImpl(const GyroWarp& w, const float* image, std::size_t stride, const float* u, const float* v,
                  const float* t, int n, float* warped, float* residual, float* inside) {
  const hn::ScalableTag<float> df;
  const hn::RebindToSigned<decltype(df)> di;
  const int lanes = static_cast<int>(hn::Lanes(df));
  const auto m0 = hn::Set(df, w.m[0]), m1 = hn::Set(df, w.m[1]), m2 = hn::Set(df, w.m[2]);
  const auto m3 = hn::Set(df, w.m[3]), m4 = hn::Set(df, w.m[4]), m5 = hn::Set(df, w.m[5]);
  const auto m6 = hn::Set(df, w.m[6]), m7 = hn::Set(df, w.m[7]), m8 = hn::Set(df, w.m[8]);
  const auto xmax = hn::Set(df, w.xmax), ymax = hn::Set(df, w.ymax), zero = hn::Zero(df), one = hn::Set(df, 1.0f);
  const auto gain = hn::Set(df, w.gain), offset = hn::Set(df, w.offset);
  const auto vstride = hn::Set(di, static_cast<std::int32_t>(stride));
  const auto one_i = hn::Set(di, 1);
  const int padded = (n + kGyroBlock - 1) / kGyroBlock * kGyroBlock;
  int count = 0;
  for (int i = 0; i < padded; i += lanes) {
    const auto pu = hn::LoadU(df, u + i), pv = hn::LoadU(df, v + i);
    const auto z = hn::Add(hn::Add(hn::Mul(m6, pu), hn::Mul(m7, pv)), m8);
    const auto x = hn::Div(hn::Add(hn::Add(hn::Mul(m0, pu), hn::Mul(m1, pv)), m2), z);
    const auto y = hn::Div(hn::Add(hn::Add(hn::Mul(m3, pu), hn::Mul(m4, pv)), m5), z);
    const auto real = hn::Lt(hn::Add(hn::Iota(di, 0), hn::Set(di, i)), hn::Set(di, n));
    const auto in =
        hn::And(hn::And(hn::And(hn::Ge(x, zero), hn::Ge(y, zero)), hn::And(hn::Lt(x, xmax), hn::Lt(y, ymax))),
                hn::RebindMask(df, real));
    const auto xs = hn::IfThenElseZero(in, x), ys = hn::IfThenElseZero(in, y);
    const auto xi = hn::ConvertTo(di, xs), yi = hn::ConvertTo(di, ys);  // truncation = floor: both >= 0
    const auto fx = hn::Sub(xs, hn::ConvertTo(df, xi)), fy = hn::Sub(ys, hn::ConvertTo(df, yi));
    const auto idx = hn::Add(hn::Mul(yi, vstride), xi);
    const auto a = hn::GatherIndex(df, image, idx), b = hn::GatherIndex(df, image, hn::Add(idx, one_i));
    const auto idx2 = hn::Add(idx, vstride);
    const auto c = hn::GatherIndex(df, image, idx2), d = hn::GatherIndex(df, image, hn::Add(idx2, one_i));
    const auto top = hn::Add(a, hn::Mul(fx, hn::Sub(b, a)));
    const auto bottom = hn::Add(c, hn::Mul(fx, hn::Sub(d, c)));
    const auto sample = hn::Add(top, hn::Mul(fy, hn::Sub(bottom, top)));
    hn::StoreU(sample, df, warped + i);
    hn::StoreU(hn::Sub(sample, hn::Add(hn::Mul(gain, hn::LoadU(df, t + i)), offset)), df, residual + i);
    hn::StoreU(hn::IfThenElseZero(in, one), df, inside + i);
    count += static_cast<int>(hn::CountTrue(df, in));
  }
  return count;
}

void AccumulateImpl(const float* residual, const float* inside, const float* weight, const float* jx, const float* jy,
                    const float* jz, const float* t, int n, float gain_f, GyroLoss loss, float c, GyroNormal& out) {
  const hn::ScalableTag<float> df;
  const int lanes = static_cast<int>(hn::Lanes(df));
  constexpr int kSums = 22;  // 15 of h, 5 of g, sum w, sum w r^2
  alignas(64) float acc[kSums][kGyroBlock] = {};
  const auto one = hn::Set(df, 1.0f), zero = hn::Zero(df);
  const auto inv_c2 = hn::Set(df, 1.0f / (c * c)), vc = hn::Set(df, c), gain = hn::Set(df, gain_f);
  const bool tukey = loss == GyroLoss::tukey;
  const int padded = (n + kGyroBlock - 1) / kGyroBlock * kGyroBlock;
  for (int b = 0; b < padded; b += kGyroBlock) {
    for (int k = 0; k < kGyroBlock; k += lanes) {
      const int i = b + k;
      const auto r = hn::LoadU(df, residual + i);
      const auto prior = hn::Mul(hn::LoadU(df, weight + i), hn::LoadU(df, inside + i));
      hn::Vec<decltype(df)> tw;
      if (tukey) {
        const auto zz = hn::Mul(hn::Mul(r, r), inv_c2);
        const auto q = hn::Sub(one, zz);
        tw = hn::IfThenElse(hn::Lt(zz, one), hn::Mul(hn::Mul(q, q), prior), zero);
      } else {  // Huber: min(1, c / |r|)
        const auto a = hn::Abs(r);
        tw = hn::Mul(hn::IfThenElse(hn::Gt(a, vc), hn::Div(vc, hn::Max(a, vc)), one), prior);
      }
      const hn::Vec<decltype(df)> a[5] = {hn::Mul(gain, hn::LoadU(df, jx + i)), hn::Mul(gain, hn::LoadU(df, jy + i)),
                                          hn::Mul(gain, hn::LoadU(df, jz + i)), hn::LoadU(df, t + i), one};
      int s = 0;
      for (int j = 0; j < 5; ++j) {
        const auto wa = hn::Mul(tw, a[j]);
        for (int m = j; m < 5; ++m, ++s)
          hn::Store(hn::Add(hn::Load(df, acc[s] + k), hn::Mul(wa, a[m])), df, acc[s] + k);
      }
      for (int j = 0; j < 5; ++j)
        hn::Store(hn::Add(hn::Load(df, acc[15 + j] + k), hn::Mul(hn::Mul(tw, a[j]), r)), df, acc[15 + j] + k);
      hn::Store(hn::Add(hn::Load(df, acc[20] + k), tw), df, acc[20] + k);
      hn::Store(hn::Add(hn::Load(df, acc[21] + k), hn::Mul(hn::Mul(tw, r), r)), df, acc[21] + k);
    }
  }
  double sums[kSums];
  for (int s = 0; s < kSums; ++s) {
    double total = 0.0;
    for (int k = 0; k < kGyroBlock; ++k) total += static_cast<double>(acc[s][k]);
    sums[s] = total;
  }
  for (int s = 0; s < 15; ++s) out.h[s] = sums[s];
  for (int j = 0; j < 5; ++j) out.g[j] = sums[15 + j];
  out.sum_w = sums[20];
  out.sum_wr2 = sums[21];
}

}  // namespace HWY_NAMESPACE
}  // namespace monoalt::vision::detail
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace monoalt::vision::detail {

HWY_EXPORT(SmoothRowImpl);
HWY_EXPORT(HalveWidthImpl);
HWY_EXPORT(HalveBothImpl);
HWY_EXPORT(CellMaximaImpl);
HWY_EXPORT(BuildPointsImpl);
HWY_EXPORT(ResidualsImpl);
HWY_EXPORT(AccumulateImpl);

void gyroSmoothRow(const std::uint8_t* const* rows, int taps, int width, std::uint16_t* tmp, float* out) {
  HWY_DYNAMIC_DISPATCH(SmoothRowImpl)(rows, taps, width, tmp, out);
}

void gyroHalveWidth(const float* in, int out_width, float* out) {
  HWY_DYNAMIC_DISPATCH(HalveWidthImpl)(in, out_width, out);
}

void gyroHalveBoth(const float* in0, const float* in1, int out_width, float* out) {
  HWY_DYNAMIC_DISPATCH(HalveBothImpl)(in0, in1, out_width, out);
}

int gyroCellMaxima(const float* const* rows, int cell_rows, int cell_width, int width, float thr2, int row0,
                   std::int32_t* out_x, std::int32_t* out_y) {
  return HWY_DYNAMIC_DISPATCH(CellMaximaImpl)(rows, cell_rows, cell_width, width, thr2, row0, out_x, out_y);
}

int gyroBuildPoints(const float* image, std::size_t stride, const std::int32_t* xs, const std::int32_t* ys, int count,
                    const GyroPointGeometry& geometry, GyroPointArrays out) {
  return HWY_DYNAMIC_DISPATCH(BuildPointsImpl)(image, stride, xs, ys, count, geometry, out);
}

int gyroResiduals(const GyroWarp& warp, const float* image, std::size_t stride, const float* u, const float* v,
                  const float* t, int n, float* warped, float* residual, float* inside) {
  return HWY_DYNAMIC_DISPATCH(ResidualsImpl)(warp, image, stride, u, v, t, n, warped, residual, inside);
}

void gyroAccumulate(const float* residual, const float* inside, const float* weight, const float* jx, const float* jy,
                    const float* jz, const float* t, int n, float gain, GyroLoss loss, float c, GyroNormal& out) {
  HWY_DYNAMIC_DISPATCH(AccumulateImpl)(residual, inside, weight, jx, jy, jz, t, n, gain, loss, c, out);
}

}  // namespace monoalt::vision::detail
#endif
