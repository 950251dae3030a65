// Internal: the SIMD kernels of the visual gyro (gyro_kernels.cpp), compiled for every x86 target
// Highway supports and chosen at run time. Every target gives the same values: the pyramid is
// exact (integer sums over powers of two), float operations run lane by lane in the scalar order
// with no multiply-add contraction, and sums over points use a fixed virtual width of 16 lanes.
#pragma once

#include <cstddef>
#include <cstdint>

namespace monoalt::vision::detail {

/// Point arrays are processed in blocks of this many (padded with zero-weight points).
constexpr int kGyroBlock = 16;
/// Floats of padding left and right of every pyramid row (x = -1 and the last vector are readable).
constexpr int kGyroPad = 16;

/// One row of the pyramid's level 0: the 8-bit rows `rows[0 .. taps)` (the output row in the
/// middle, clamped by the caller) summed down by [1 2 1] (taps 3) or [1 4 6 4 1] (taps 5), then
/// across by [1 2 1] (edges replicated), over the sum of the weights. `tmp` holds width + 2 + 64.
void gyroSmoothRow(const std::uint8_t* const* rows, int taps, int width, std::uint16_t* tmp, float* out);

/// out[x] = (in[2x] + in[2x + 1]) / 2 for x < out_width.
void gyroHalveWidth(const float* in, int out_width, float* out);
/// out[x] = (in0[2x] + in0[2x + 1] + in1[2x] + in1[2x + 1]) / 4 for x < out_width.
void gyroHalveBoth(const float* in0, const float* in1, int out_width, float* out);

/// The strongest central-difference gradient (squared) in each cell of `cell_width` (2 or 4)
/// columns by `cell_rows` rows: `rows[0]` is the row above the cell row, `rows[1 .. cell_rows]`
/// its rows, `rows[cell_rows + 1]` the row below (padded rows, kGyroPad floats readable either
/// side). Cells start at x = 0; columns 0 and width - 1 are never chosen. For each cell whose best
/// g^2 is at least thr2: its column and row (row0 + 0 .. cell_rows - 1) are written to out_x, out_y
/// (room for width / cell_width + kGyroBlock entries each). Returns the count. Ties go to the
/// first row, then the leftmost column (near-ties within the last bits of g^2 to the leftmost).
int gyroCellMaxima(const float* const* rows, int cell_rows, int cell_width, int width, float thr2, int row0,
                   std::int32_t* out_x, std::int32_t* out_y);

/// Where a level's pixels lie relative to the principal point (dx = sx x + ox, dy = sy y + oy, in
/// full-frame pixels), the focal length and the near-ground weight's line and fall.
struct GyroPointGeometry {
  float sx, ox, sy, oy, inv_sx, inv_sy, inv_f;
  float sin_r, cos_r, offset, start, end;
};
/// The point arrays written by gyroBuildPoints (each with room for count + kGyroBlock more).
struct GyroPointArrays {
  float *u, *v, *t, *jx, *jy, *jz, *w;
};
/// The points at pixels (xs[i], ys[i]), i < count (interior pixels; the arrays readable up to a
/// whole vector past count): normalised position, intensity, Jacobian of the intensity with
/// respect to a small rotation (f * rad) and the near-ground weight, min(1, (end - below) /
/// (end - start)) of the distance below the line dx sin_r + dy cos_r = offset. Points of zero
/// weight are dropped; returns the number written.
int gyroBuildPoints(const float* image, std::size_t stride, const std::int32_t* xs, const std::int32_t* ys, int count,
                    const GyroPointGeometry& geometry, GyroPointArrays out);

/// The warp of normalised template positions (u, v) into the current level's pixels
/// (x, y) = ((m0 u + m1 v + m2) / (m6 u + m7 v + m8), (m3 u + m4 v + m5) / (...)), the level's
/// valid extent and the brightness model current = gain * template + offset.
struct GyroWarp {
  float m[9];
  float xmax, ymax;  ///< width - 1, height - 1: a point samples inside if 0 <= x < xmax, 0 <= y < ymax
  float gain, offset;
};

/// Per point i < n (arrays padded to a multiple of kGyroBlock): the bilinear sample of `image`
/// (row stride `stride` floats, origin at x = 0) at the warped position, the residual
/// sample - (gain t + offset) and inside[i] = 1 or 0. Returns the number inside.
int gyroResiduals(const GyroWarp& warp, const float* image, std::size_t stride, const float* u, const float* v,
                  const float* t, int n, float* warped, float* residual, float* inside);

/// The weighted normal equations of the 5 parameters (rotation x, y, z in f * rad, gain, offset):
/// per point the robust weight of its residual (Tukey: (1 - r^2 / c^2)^2, 0 beyond c; Huber:
/// min(1, c / |r|)) times inside times weight, the Jacobian row (gain jx, gain jy, gain jz, t, 1).
/// `h` is the upper triangle row by row.
enum class GyroLoss { tukey, huber };
struct GyroNormal {
  double h[15];
  double g[5];
  double sum_w, sum_wr2;
};
void gyroAccumulate(const float* residual, const float* inside, const float* weight, const float* jx, const float* jy,
                    const float* jz, const float* t, int n, float gain, GyroLoss loss, float c, GyroNormal& out);

}  // namespace monoalt::vision::detail
