// The flight simulator: exact nadir-pinhole geometry over a textured ground, interlaced fields, noise, NMEA.
#include "monoalt/sim/flight.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <GeographicLib/LocalCartesian.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/core/time.hpp"
#include "monoalt/core/units.hpp"
#include "monoalt/vision/lens.hpp"
#include "splitmix.hpp"

namespace monoalt::sim {
namespace {

constexpr double kMpsPerKnot = 1852.0 / 3600.0;
// Hills are rendered from depths solved on this grid (image pixels) and interpolated
// bilinearly: the terrain's curvature over 4 px moves a pixel by ~1e-3 px, and solving every
// pixel would cost ~10x the whole rest of the frame.
constexpr int kDepthGridStep_px = 4;
// Smallest downward component of a camera ray (a ray this flat meets the ground ~1e6 depths away).
constexpr double kMinRayDrop = 1e-6;
// Salts that keep the random streams (terrain, GPS, frame noise) independent for one seed.
constexpr std::uint64_t kGpsSalt = 0x6770735f6e6f6973ULL;
constexpr std::uint64_t kFrameSalt = 0x6672616d655f6e7aULL;

// mt19937_64's output sequence is fixed by the standard but std's distributions are not, so the
// uniform and normal draws are done here to keep flights identical across standard libraries.
class Rng {
public:
  explicit Rng(std::uint64_t seed) : gen_(splitmix64(seed)) {}
  double uniform() { return static_cast<double>(gen_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]: log stays finite
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * core::kPi * u2);
  }

private:
  std::mt19937_64 gen_;
};

// Index into [0, n) of the texture mirrored without repeating the edge pixel (OpenCV's
// BORDER_REFLECT_101), for any integer: the ground is the photo tiled by reflections.
int reflect101(long long i, int n) {
  if (i >= 0 && i < n) return static_cast<int>(i);
  if (n == 1) return 0;
  const long long period = 2LL * (n - 1);
  long long m = i % period;
  if (m < 0) m += period;
  return static_cast<int>(m < n ? m : period - m);
}

// Inverse of core::daysFromCivil (Howard Hinnant's algorithm), for the RMC date.
struct CivilDate {
  int year, month, day;
};
CivilDate civilFromDays(std::int64_t z) {
  z += 719468;
  const std::int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const auto doe = static_cast<unsigned>(z - era * 146097);
  const unsigned yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const std::int64_t y = static_cast<std::int64_t>(yoe) + era * 400;
  const unsigned doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const unsigned mp = (5 * doy + 2) / 153;
  const unsigned d = doy - (153 * mp + 2) / 5 + 1;
  const unsigned m = mp < 10 ? mp + 3 : mp - 9;
  return {static_cast<int>(y + (m <= 2 ? 1 : 0)), static_cast<int>(m), static_cast<int>(d)};
}

// Private rather than gps::withChecksum so that the simulator, which writes the test data the
// NMEA reader is checked against, does not share its code with that reader.
std::string sentence(const std::string& body) {
  unsigned char sum = 0;
  for (std::size_t i = 1; i < body.size(); ++i) sum ^= static_cast<unsigned char>(body[i]);
  char tail[8];
  std::snprintf(tail, sizeof tail, "*%02X\r\n", static_cast<unsigned>(sum));
  return body + tail;
}

// "hhmmss.ss" and "ddmmyy" of a UTC time, from whole centiseconds so that rounding carries.
std::pair<std::string, std::string> nmeaTimeDate(double utc_s) {
  constexpr std::int64_t kCsPerDay = 8640000;
  const auto cs = static_cast<std::int64_t>(std::llround(utc_s * 100.0));
  std::int64_t day = cs / kCsPerDay;
  std::int64_t rem = cs % kCsPerDay;
  if (rem < 0) {
    rem += kCsPerDay;
    --day;
  }
  const CivilDate date = civilFromDays(day);
  char time_buf[16];
  char date_buf[16];
  std::snprintf(time_buf, sizeof time_buf, "%02d%02d%02d.%02d", static_cast<int>(rem / 360000),
                static_cast<int>(rem / 6000 % 60), static_cast<int>(rem / 100 % 60), static_cast<int>(rem % 100));
  std::snprintf(date_buf, sizeof date_buf, "%02d%02d%02d", date.day, date.month, date.year % 100);
  return {time_buf, date_buf};
}

// NMEA angle "dddmm.mmmmmm" (deg_digits degree digits), from whole micro-minutes so that a
// minute rounding up to 60 carries into the degrees.
std::string nmeaAngle(double deg, int deg_digits) {
  const auto micro_min = static_cast<long long>(std::llround(std::fabs(deg) * 60.0e6));
  char buf[32];
  std::snprintf(buf, sizeof buf, "%0*lld%02lld.%06lld", deg_digits, micro_min / 60000000LL,
                micro_min % 60000000LL / 1000000LL, micro_min % 1000000LL);
  return buf;
}

// Course with 2 decimals in [0, 360): 359.996 must read 0.00, not 360.00.
double courseCentiDeg(double course_deg) {
  return static_cast<double>(std::llround(core::wrap360(course_deg) * 100.0) % 36000) / 100.0;
}

// One axis of the slowly wandering GPS position error.
struct Drift {
  struct Component {
    double period_s, phase_rad, amp_m;
  };
  std::array<Component, 3> components{};
  [[nodiscard]] double at(double t_s) const {
    double sum = 0.0;
    for (const auto& c : components) sum += c.amp_m * std::sin(2.0 * core::kPi * t_s / c.period_s + c.phase_rad);
    return sum;
  }
};

Drift makeDrift(Rng& rng, double sigma_m, double min_period_s) {
  Drift d;
  // A sinusoid of amplitude a has variance a^2/2, so three of a*sqrt(2/3) add up to sigma.
  const double amp_m = sigma_m * std::sqrt(2.0 / 3.0);
  for (auto& c : d.components) {
    c.period_s = min_period_s * std::pow(5.0, rng.uniform());  // log-uniform in [min, 5 min]
    c.phase_rad = rng.uniform(0.0, 2.0 * core::kPi);
    c.amp_m = amp_m;
  }
  return d;
}

}  // namespace

Terrain::Terrain(TerrainParams params) : params_(params) {
  if (params_.kind == TerrainKind::flat) return;
  if (!(params_.wavelength_m > 0.0) || !(params_.amplitude_m >= 0.0))
    throw std::invalid_argument("hills terrain needs wavelength_m > 0 and amplitude_m >= 0");
  Rng rng(params_.seed);
  const int count = rng.uniform() < 0.5 ? 3 : 4;
  double weight_sum = 0.0;
  for (int i = 0; i < count; ++i) {
    // The first wave is the dominant one at exactly wavelength_m; the others within +-30% keep
    // the maximum slope (sum of amp * 2 pi / lambda) below ~0.45 for the default 4 m / 80 m.
    const double lambda_m = params_.wavelength_m * (i == 0 ? 1.0 : rng.uniform(0.7, 1.4));
    const double dir_rad = rng.uniform(0.0, 2.0 * core::kPi);
    const double k = 2.0 * core::kPi / lambda_m;
    const double w = i == 0 ? 1.0 : rng.uniform(0.4, 0.9);
    waves_.push_back({k * std::sin(dir_rad), k * std::cos(dir_rad), rng.uniform(0.0, 2.0 * core::kPi), w});
    weight_sum += w;
  }
  // Weights to amplitudes summing to amplitude_m: the peak, reached where the phases line up.
  for (auto& wave : waves_) wave.amp *= params_.amplitude_m / weight_sum;
}

double Terrain::heightAt(double east_m, double north_m) const {
  double h = 0.0;
  for (const auto& w : waves_) h += w.amp * std::sin(w.kx * east_m + w.ky * north_m + w.phase);
  return h;
}

double Terrain::heightAt(double east_m, double north_m, cv::Point2d& gradient) const {
  double h = 0.0;
  gradient = {0.0, 0.0};
  for (const auto& w : waves_) {
    const double arg = w.kx * east_m + w.ky * north_m + w.phase;
    h += w.amp * std::sin(arg);
    const double c = w.amp * std::cos(arg);
    gradient.x += c * w.kx;
    gradient.y += c * w.ky;
  }
  return h;
}

struct FlightSimulator::Impl {
  Terrain terrain;
  CameraParams camera;
  FlightParams flight;
  GpsNoiseParams gps;
  GeographicLib::LocalCartesian local;
  cv::Mat texture;  ///< BGR 8-bit, pre-blurred by the optics and anti-aliasing kernel
  double tex_cx_px = 0, tex_cy_px = 0;
  cv::Point2d track_dir;  ///< unit vector, (east, north)
  bool level = true;      ///< no attitude motion: one orientation for the whole flight
  BodyAxes level_axes;
  double wobble_mps = 0, wobble_period_s = 0;
  double ramp_mps = 0;          ///< speed_end_mps - speed_mps, 0 without a ramp
  double turn_rad_s = 0;        ///< turn rate
  cv::Point2d turn_mid_m;       ///< turning flights: the path's point at mid-flight, from frame 0
  double along_mid_m = 0;  ///< along-track distance flown at mid-flight, from frame 0
  int frame_count = 0;
  std::array<Drift, 3> drift{};  ///< GPS wander: east, north, up
  std::vector<cv::Point2d> pinhole_px;  ///< with lens distortion: the undistorted position of every pixel

  Impl(Terrain t, CameraParams c, FlightParams f, GpsNoiseParams g)
      : terrain(std::move(t)), camera(c), flight(f), gps(g),
        local(f.origin_lat_deg, f.origin_lon_deg, f.origin_alt_m) {}

  // Time in seconds since frame 0's top field: keeping frame times as k / rate instead of
  // round-tripping through UTC (ulp 2.4e-7 s at 1.8e9 s) keeps the baselines exact.
  [[nodiscard]] double tauOf(double utc_s) const { return utc_s - flight.start_utc_s; }
  [[nodiscard]] double frameTau(int k) const { return static_cast<double>(k) / flight.frame_rate_hz; }

  [[nodiscard]] double speed(double tau_s) const {
    double v = flight.speed_mps;
    if (ramp_mps != 0.0 && flight.duration_s > 0.0) {
      const double x = std::clamp(tau_s / flight.duration_s, 0.0, 1.0);
      v += ramp_mps * 0.5 * (1.0 - std::cos(core::kPi * x));
    }
    if (wobble_period_s <= 0.0) return v;
    return v + wobble_mps * std::sin(2.0 * core::kPi * tau_s / wobble_period_s);
  }
  /// Integral of speed() from 0 to tau, in closed form.
  [[nodiscard]] double alongTrack(double tau_s) const {
    double x = flight.speed_mps * tau_s;
    if (wobble_period_s > 0.0) {
      const double w = 2.0 * core::kPi / wobble_period_s;
      x += wobble_mps / w * (1.0 - std::cos(w * tau_s));
    }
    if (ramp_mps != 0.0 && flight.duration_s > 0.0 && tau_s > 0.0) {
      const double t_end = flight.duration_s;
      const double t = std::min(tau_s, t_end);
      x += 0.5 * ramp_mps * (t - t_end / core::kPi * std::sin(core::kPi * t / t_end));
      x += ramp_mps * std::max(tau_s - t_end, 0.0);
    }
    return x;
  }
  /// Track over ground at tau, degrees true.
  [[nodiscard]] double trackDeg(double tau_s) const {
    return flight.heading_deg + flight.crab_deg + flight.turn_rate_deg_s * tau_s;
  }
  /// Turning flights: the integral of speed x track direction from 0 to tau (Simpson's rule on a
  /// smooth integrand: steps of at most 4 ms leave errors far below a micrometre).
  [[nodiscard]] cv::Point2d turnedPath(double tau_s) const {
    const int n = 2 * std::max(8, static_cast<int>(std::ceil(std::abs(tau_s) * 125.0)));
    const double h = tau_s / n;
    const double track0 = (flight.heading_deg + flight.crab_deg) * core::kDegToRad;
    cv::Point2d sum(0.0, 0.0);
    for (int i = 0; i <= n; ++i) {
      const double t = i * h;
      const double w = i == 0 || i == n ? 1.0 : (i % 2 == 1 ? 4.0 : 2.0);
      const double a = track0 + turn_rad_s * t;
      sum += w * speed(t) * cv::Point2d(std::sin(a), std::cos(a));
    }
    return sum * (h / 3.0);
  }
  [[nodiscard]] cv::Point2d position(double tau_s) const {
    if (turn_rad_s != 0.0) return turnedPath(tau_s) - turn_mid_m;
    return (alongTrack(tau_s) - along_mid_m) * track_dir;
  }

  /// The camera's axes at time tau: the body's, with the nose at the image top and the optical
  /// axis along the belly (SPEC section 2), turned by the attitude profile.
  [[nodiscard]] BodyAxes orientation(double tau_s) const {
    if (level) return level_axes;
    const double t = flight.start_utc_s + tau_s;
    const AttitudeProfile& a = flight.attitude;
    return bodyAxes(flight.heading_deg + flight.turn_rate_deg_s * tau_s + a.yawAt(t), a.rollAt(t), a.pitchAt(t));
  }

  /// Direction (east, north, up) of the ray through image pixel (x, y): image right is the right
  /// wing, image up the nose, the optical axis the belly.
  [[nodiscard]] cv::Vec3d ray(const BodyAxes& o, double x_px, double y_px) const {
    const double right = (x_px - camera.cx_px) / camera.focal_length_px;
    const double forward = -(y_px - camera.cy_px) / camera.focal_length_px;
    return o.down + right * o.right + forward * o.forward;
  }

  /// Ground offset (east, north) per unit of vertical drop along the ray through pixel (x, y).
  [[nodiscard]] cv::Point2d rayOffset(const BodyAxes& o, double x_px, double y_px) const {
    const cv::Vec3d r = ray(o, x_px, y_px);
    const double drop = std::max(-r[2], kMinRayDrop);  // the camera never sees the sky
    return {r[0] / drop, r[1] / drop};
  }

  /// Solves D = altitude - h(p + D * offset), the depth at which the ray meets the ground, from
  /// `guess`. Newton's method on the fixed-point residual converges in 2-4 steps where the plain
  /// iteration (contracting by |grad h . offset|, up to ~0.25 for the default hills) needs ~12
  /// for the same 1e-10 m; a ray grazing a slope falls back to the plain step.
  [[nodiscard]] double depth(cv::Point2d p, cv::Point2d offset, double guess) const {
    const double a = flight.altitude_m;
    if (terrain.params().kind == TerrainKind::flat) return a;
    double d = guess;
    for (int i = 0; i < 50; ++i) {
      cv::Point2d grad;
      const double h = terrain.heightAt(p.x + d * offset.x, p.y + d * offset.y, grad);
      const double residual = d - (a - h);
      const double slope = 1.0 + grad.dot(offset);
      const double step = slope > 0.2 ? residual / slope : residual;
      d -= step;
      if (std::fabs(step) < 1e-10) break;
    }
    return d;
  }
  [[nodiscard]] double depth(cv::Point2d p, cv::Point2d offset) const {
    return depth(p, offset, flight.altitude_m - terrain.heightAt(p.x, p.y));
  }

  /// Bilinear sample of the blurred texture at texture coordinates (tx, ty), BGR into dst[0..2].
  /// Own sampling, not cv::remap: remap quantises the sub-pixel position to 1/32 px, which at a
  /// fixed scale shifts whole frames by up to 0.02 px.
  void sample(double tx, double ty, float* dst) const {
    constexpr double kCoordLimit = 1e12;  // keeps a runaway coordinate inside long long
    tx = std::isnan(tx) ? 0.0 : std::clamp(tx, -kCoordLimit, kCoordLimit);
    ty = std::isnan(ty) ? 0.0 : std::clamp(ty, -kCoordLimit, kCoordLimit);
    const double fx0 = std::floor(tx);
    const double fy0 = std::floor(ty);
    const auto ax = static_cast<float>(tx - fx0);
    const auto ay = static_cast<float>(ty - fy0);
    const auto ix = static_cast<long long>(fx0);
    const auto iy = static_cast<long long>(fy0);
    const int w = texture.cols;
    const int h = texture.rows;
    int x0 = 0, x1 = 0, y0 = 0, y1 = 0;
    if (ix >= 0 && ix + 1 < w) {
      x0 = static_cast<int>(ix);
      x1 = x0 + 1;
    } else {
      x0 = reflect101(ix, w);
      x1 = reflect101(ix + 1, w);
    }
    if (iy >= 0 && iy + 1 < h) {
      y0 = static_cast<int>(iy);
      y1 = y0 + 1;
    } else {
      y0 = reflect101(iy, h);
      y1 = reflect101(iy + 1, h);
    }
    const auto* r0 = texture.ptr<std::uint8_t>(y0);
    const auto* r1 = texture.ptr<std::uint8_t>(y1);
    x0 *= 3;
    x1 *= 3;
    for (int c = 0; c < 3; ++c) {
      const float top = static_cast<float>(r0[x0 + c]) + ax * static_cast<float>(r0[x1 + c] - r0[x0 + c]);
      const float bottom = static_cast<float>(r1[x0 + c]) + ax * static_cast<float>(r1[x1 + c] - r1[x0 + c]);
      dst[c] = top + ay * (bottom - top);
    }
  }

  /// What one exposure instant needs: the aircraft position and, over hills, the depths on a
  /// coarse grid covering the image (each solve started from its neighbour's depth).
  struct View {
    cv::Point2d p;
    BodyAxes axes;
    std::vector<double> grid;
    int grid_w = 0;
  };

  [[nodiscard]] View prepareView(double tau_s) const {
    View v;
    v.p = position(tau_s);
    v.axes = orientation(tau_s);
    if (terrain.params().kind == TerrainKind::flat) return v;
    constexpr int step = kDepthGridStep_px;
    v.grid_w = (camera.width - 1) / step + 2;
    const int grid_h = (camera.height - 1) / step + 2;
    v.grid.resize(static_cast<std::size_t>(v.grid_w) * static_cast<std::size_t>(grid_h));
    double guess = flight.altitude_m - terrain.heightAt(v.p.x, v.p.y);
    for (int gy = 0; gy < grid_h; ++gy) {
      if (gy > 0) guess = v.grid[static_cast<std::size_t>((gy - 1) * v.grid_w)];
      for (int gx = 0; gx < v.grid_w; ++gx) {
        guess = depth(v.p, rayOffset(v.axes, static_cast<double>(gx * step), static_cast<double>(gy * step)), guess);
        v.grid[static_cast<std::size_t>(gy * v.grid_w + gx)] = guess;
      }
    }
    return v;
  }

  /// Image row y as seen from view v, BGR floats.
  void renderRow(const View& v, int y, float* dst) const {
    constexpr int step = kDepthGridStep_px;
    constexpr double step_frac = 1.0 / step;
    const bool hills = !v.grid.empty();
    // Texture coordinates are affine in the ray offset; the ray is affine in x along a row and the
    // offset is the ray over its drop: t = t_p + D * (r0 + x * dr).xy / drop (texture y points south).
    const double inv_gsd = 1.0 / flight.ground_sample_m;
    const double tx_p = v.p.x * inv_gsd + tex_cx_px;
    const double ty_p = -v.p.y * inv_gsd + tex_cy_px;
    const cv::Vec3d r0 = ray(v.axes, 0.0, static_cast<double>(y));
    const cv::Vec3d dr = v.axes.right * (1.0 / camera.focal_length_px);
    if (!pinhole_px.empty()) {
      // A distorted lens (flat ground): each pixel looks along the ray of its undistorted position.
      const cv::Point2d* p = &pinhole_px[static_cast<std::size_t>(y) * static_cast<std::size_t>(camera.width)];
      for (int x = 0; x < camera.width; ++x) {
        const cv::Vec3d r = ray(v.axes, p[x].x, p[x].y);
        const double k = flight.altitude_m * inv_gsd / std::max(-r[2], kMinRayDrop);
        sample(tx_p + k * r[0], ty_p - k * r[1], dst + 3 * x);
      }
      return;
    }
    const double fy = static_cast<double>(y % step) * step_frac;
    const double* g0 = hills ? &v.grid[static_cast<std::size_t>((y / step) * v.grid_w)] : nullptr;
    const double* g1 = hills ? g0 + v.grid_w : nullptr;
    for (int x = 0; x < camera.width; ++x) {
      double d = flight.altitude_m;
      if (hills) {
        const int cx = x / step;
        const double fx = static_cast<double>(x % step) * step_frac;
        d = (1.0 - fy) * ((1.0 - fx) * g0[cx] + fx * g0[cx + 1]) + fy * ((1.0 - fx) * g1[cx] + fx * g1[cx + 1]);
      }
      const double xd = static_cast<double>(x);
      const double drop = std::max(-(r0[2] + xd * dr[2]), kMinRayDrop);
      const double k = d * inv_gsd / drop;
      sample(tx_p + k * (r0[0] + xd * dr[0]), ty_p - k * (r0[1] + xd * dr[1]), dst + 3 * x);
    }
  }

  /// 8-bit BGR image, even rows from the view at top_tau_s and odd rows from bottom_tau_s, plus
  /// Gaussian noise from a generator seeded with noise_seed. Row by row, so that no full-frame
  /// float buffers are allocated (their page faults cost more than the rendering).
  [[nodiscard]] cv::Mat render(double top_tau_s, double bottom_tau_s, double noise_sigma,
                               std::uint64_t noise_seed) const {
    const bool two_fields = bottom_tau_s != top_tau_s;
    const View top = prepareView(top_tau_s);
    const View bottom = two_fields ? prepareView(bottom_tau_s) : View{};
    cv::Mat out(camera.height, camera.width, CV_8UC3);
    cv::Mat row(1, camera.width, CV_32FC3);
    cv::Mat noise(1, camera.width, CV_32FC3);
    cv::RNG rng(noise_seed);
    for (int y = 0; y < camera.height; ++y) {
      renderRow(two_fields && y % 2 == 1 ? bottom : top, y, row.ptr<float>());
      if (noise_sigma > 0.0) {
        rng.fill(noise, cv::RNG::NORMAL, 0.0, noise_sigma);
        row += noise;
      }
      row.convertTo(out.row(y), CV_8U);
    }
    return out;
  }
};

FlightSimulator::FlightSimulator(const cv::Mat& texture_bgr, TerrainParams terrain, CameraParams camera,
                                 FlightParams flight, GpsNoiseParams gps) {
  if (texture_bgr.empty()) throw std::invalid_argument("flight simulator: empty texture");
  if (texture_bgr.type() != CV_8UC3) throw std::invalid_argument("flight simulator: texture must be 8-bit BGR");
  if (camera.width <= 0 || camera.height <= 0 || !(camera.focal_length_px > 0.0))
    throw std::invalid_argument("flight simulator: camera needs width, height and focal_length_px > 0");
  if (!(flight.altitude_m > 0.0) || !(flight.frame_rate_hz > 0.0) || !(flight.ground_sample_m > 0.0) ||
      !(flight.duration_s >= 0.0))
    throw std::invalid_argument(
        "flight simulator: altitude_m, frame_rate_hz and ground_sample_m must be > 0, duration_s >= 0");
  if (!(gps.rate_hz > 0.0)) throw std::invalid_argument("flight simulator: gps rate_hz must be > 0");

  auto impl = std::make_shared<Impl>(Terrain(terrain), camera, flight, gps);
  const vision::LensModel lens{camera.focal_length_px, camera.focal_length_px, camera.cx_px, camera.cy_px, camera.dist};
  if (lens.distorted()) {
    if (terrain.kind != TerrainKind::flat) {
      throw std::invalid_argument("flight simulator: lens distortion needs flat terrain");
    }
    impl->pinhole_px.reserve(static_cast<std::size_t>(camera.width) * static_cast<std::size_t>(camera.height));
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) impl->pinhole_px.push_back(lens.undistort({static_cast<double>(x), static_cast<double>(y)}));
    }
  }
  const double track = (flight.heading_deg + flight.crab_deg) * core::kDegToRad;
  impl->track_dir = {std::sin(track), std::cos(track)};
  impl->level = flight.attitude.level() && flight.turn_rate_deg_s == 0.0;
  impl->level_axes = bodyAxes(flight.heading_deg, 0.0, 0.0);
  if (flight.speed_wobble_period_s > 0.0) {
    impl->wobble_mps = flight.speed_wobble_mps;
    impl->wobble_period_s = flight.speed_wobble_period_s;
  }
  if (std::isfinite(flight.speed_end_mps)) impl->ramp_mps = flight.speed_end_mps - flight.speed_mps;
  impl->turn_rad_s = flight.turn_rate_deg_s * core::kDegToRad;
  impl->along_mid_m = impl->alongTrack(0.5 * flight.duration_s);
  if (impl->turn_rad_s != 0.0) impl->turn_mid_m = impl->turnedPath(0.5 * flight.duration_s);
  // Frames exposed in [start, start + duration); the tolerance absorbs the rounding of a
  // product that is meant to be whole.
  const double frames = std::ceil(flight.duration_s * flight.frame_rate_hz - 1e-6);
  impl->frame_count = static_cast<int>(std::clamp(frames, 0.0, static_cast<double>(std::numeric_limits<int>::max())));

  // Blur once on the ground: the optics' sigma plus a half-pixel anti-aliasing term, both in
  // image pixels, scaled to texture pixels at the nominal depth. The blur uses BORDER_REFLECT_101
  // like the sampler, so the mirrored ground outside the photo is blurred consistently.
  impl->tex_cx_px = 0.5 * (texture_bgr.cols - 1);
  impl->tex_cy_px = 0.5 * (texture_bgr.rows - 1);
  const double sigma_tex_px = std::sqrt(camera.blur_sigma_px * camera.blur_sigma_px + 0.25) *
                              (flight.altitude_m / camera.focal_length_px) / flight.ground_sample_m;
  if (sigma_tex_px > 0.05)
    cv::GaussianBlur(texture_bgr, impl->texture, cv::Size(), sigma_tex_px, sigma_tex_px, cv::BORDER_REFLECT_101);
  else
    impl->texture = texture_bgr.clone();

  Rng rng(flight.seed ^ kGpsSalt);
  for (auto& d : impl->drift) d = makeDrift(rng, gps.drift_sigma_m, std::max(gps.drift_min_period_s, 1e-3));
  impl_ = std::move(impl);
}

int FlightSimulator::frameCount() const { return impl_->frame_count; }

double FlightSimulator::frameUtc(int k) const { return impl_->flight.start_utc_s + impl_->frameTau(k); }

cv::Mat FlightSimulator::renderFrame(int k) const {
  if (k < 0 || k >= impl_->frame_count) throw std::out_of_range("renderFrame: frame index out of range");
  const double top = impl_->frameTau(k);
  const double bottom = impl_->camera.interlaced ? top + core::kNtscFieldPeriod_s : top;
  // Noise seeded by (seed, k) alone, so any frame can be rendered first, or alone, identically.
  return impl_->render(top, bottom, impl_->camera.noise_sigma,
                       splitmix64(impl_->flight.seed ^ splitmix64(static_cast<std::uint64_t>(k) ^ kFrameSalt)));
}

cv::Mat FlightSimulator::renderAt(double top_field_utc_s, double bottom_field_utc_s) const {
  return impl_->render(impl_->tauOf(top_field_utc_s), impl_->tauOf(bottom_field_utc_s), 0.0, 0);
}

double FlightSimulator::depthAt(double utc_s, cv::Point2d pixel_px) const {
  const double tau = impl_->tauOf(utc_s);
  const Impl& s = *impl_;
  const BodyAxes o = s.orientation(tau);
  // Vertical drop to the ground point, then along the ray to the optical axis' depth.
  const double drop = s.depth(s.position(tau), s.rayOffset(o, pixel_px.x, pixel_px.y));
  const cv::Vec3d r = s.ray(o, pixel_px.x, pixel_px.y);
  return drop / std::max(-r[2], kMinRayDrop) * r.dot(o.down);
}

TruthRow FlightSimulator::truth(int k) const {
  if (k < 0 || k >= impl_->frame_count) throw std::out_of_range("truth: frame index out of range");
  TruthRow row;
  row.frame = k;
  row.utc_s = frameUtc(k);
  if (k == 0) return row;
  const Impl& s = *impl_;
  const double t0 = s.frameTau(k - 1);
  const double t1 = s.frameTau(k);
  const double tm = 0.5 * (t0 + t1);
  const BodyAxes om = s.orientation(tm);
  const cv::Vec3d axis = s.ray(om, s.camera.cx_px, s.camera.cy_px);
  auto cameraAt = [&](double tau) {
    const cv::Point2d p = s.position(tau);
    return cv::Vec3d(p.x, p.y, s.flight.altitude_m);
  };
  // The ground point at the image centre at mid-time.
  const double drop = s.depth(s.position(tm), s.rayOffset(om, s.camera.cx_px, s.camera.cy_px));
  const cv::Vec3d ground = cameraAt(tm) + (drop / std::max(-axis[2], kMinRayDrop)) * axis;
  row.height_true_m = drop;
  row.altitude_true_m = (ground - cameraAt(tm)).dot(om.down);
  row.speed_true_mps = s.speed(tm);
  // Its image in two cameras of the mid-time orientation at the two positions: the shift that
  // translation alone makes (the image frame turns with the nose, so the heading drops out).
  auto project = [&](const BodyAxes& o, const cv::Vec3d& x) {
    const double z = x.dot(o.down);
    return cv::Point2d(s.camera.cx_px + s.camera.focal_length_px * x.dot(o.right) / z,
                       s.camera.cy_px - s.camera.focal_length_px * x.dot(o.forward) / z);
  };
  const cv::Point2d shift = project(om, ground - cameraAt(t0)) - project(om, ground - cameraAt(t1));
  row.direction_true_deg = core::wrap360(std::atan2(-shift.y, shift.x) / core::kDegToRad);
  row.disparity_true_px = std::hypot(shift.x, shift.y);
  const AttitudeProfile& a = s.flight.attitude;
  const double u0 = s.flight.start_utc_s + t0, u1 = s.flight.start_utc_s + t1, um = s.flight.start_utc_s + tm;
  row.roll_true_deg = a.rollAt(um);
  row.pitch_true_deg = a.pitchAt(um);
  row.yaw_true_deg = a.yawAt(um) + s.flight.turn_rate_deg_s * tm;
  row.roll_rate_true_deg_s = (a.rollAt(u1) - a.rollAt(u0)) / (t1 - t0);
  row.pitch_rate_true_deg_s = (a.pitchAt(u1) - a.pitchAt(u0)) / (t1 - t0);
  row.yaw_rate_true_deg_s = (a.yawAt(u1) - a.yawAt(u0)) / (t1 - t0) + s.flight.turn_rate_deg_s;
  // Where the direction seen at the centre now was seen in the previous frame.
  const BodyAxes o0 = s.orientation(t0), o1 = s.orientation(t1);
  const cv::Point2d rotated = project(o0, s.ray(o1, s.camera.cx_px, s.camera.cy_px));
  row.rotation_u_px = rotated.x - s.camera.cx_px;
  row.rotation_v_px = rotated.y - s.camera.cy_px;
  return row;
}

namespace {

// GPS epochs: whole multiples of 1 / rate_hz (so 0.1 s at 10 Hz, as receivers report) in
// [start - 1 s, end + 1 s). The tolerance absorbs the rounding of utc * rate (~1e-6).
std::pair<std::int64_t, std::int64_t> epochRange(const FlightParams& f, double rate_hz) {
  const auto first = static_cast<std::int64_t>(std::ceil((f.start_utc_s - 1.0) * rate_hz - 1e-4));
  const auto end = static_cast<std::int64_t>(std::ceil((f.start_utc_s + f.duration_s + 1.0) * rate_hz - 1e-4));
  return {first, end};
}

}  // namespace

std::string FlightSimulator::nmeaLog() const {
  const Impl& s = *impl_;
  const auto [first, end] = epochRange(s.flight, s.gps.rate_hz);
  // Per-epoch noise comes from its own stream, drawn in a fixed order.
  Rng rng((s.flight.seed ^ kGpsSalt) + 1);
  std::string log;
  log.reserve(static_cast<std::size_t>(std::max<std::int64_t>(end - first, 0)) * 220);
  for (std::int64_t n = first; n < end; ++n) {
    const double utc_s = static_cast<double>(n) / s.gps.rate_hz;
    const double tau_s = s.tauOf(utc_s);
    const cv::Point2d p = s.position(tau_s);
    const double east_m = p.x + s.drift[0].at(tau_s) + s.gps.white_sigma_m * rng.normal();
    const double north_m = p.y + s.drift[1].at(tau_s) + s.gps.white_sigma_m * rng.normal();
    const double up_m = s.flight.altitude_m + s.drift[2].at(tau_s) + s.gps.white_sigma_m * rng.normal();
    // Speed and course as the receiver reports them, speed_latency_s late.
    const double tau_velocity_s = tau_s - s.gps.speed_latency_s;
    const double speed_mps = std::max(0.0, s.speed(tau_velocity_s) + s.gps.speed_sigma_mps * rng.normal());
    const double course_deg = courseCentiDeg(s.trackDeg(tau_velocity_s) + s.gps.course_sigma_deg * rng.normal());
    double lat_deg = 0, lon_deg = 0, h_m = 0;
    s.local.Reverse(east_m, north_m, up_m, lat_deg, lon_deg, h_m);

    const auto [hms, dmy] = nmeaTimeDate(utc_s);
    const std::string lat = nmeaAngle(lat_deg, 2) + (lat_deg < 0.0 ? ",S" : ",N");
    const std::string lon = nmeaAngle(lon_deg, 3) + (lon_deg < 0.0 ? ",W" : ",E");
    const double knots = speed_mps / kMpsPerKnot;
    char buf[256];
    std::snprintf(buf, sizeof buf, "$GPRMC,%s,A,%s,%s,%.3f,%.2f,%s,,,A", hms.c_str(), lat.c_str(), lon.c_str(), knots,
                  course_deg, dmy.c_str());
    log += sentence(buf);
    // MSL height approximated by the ellipsoid height: geoid separation written as 0.
    std::snprintf(buf, sizeof buf, "$GPGGA,%s,%s,%s,1,10,0.9,%.2f,M,0.0,M,,", hms.c_str(), lat.c_str(), lon.c_str(),
                  h_m);
    log += sentence(buf);
    if (s.gps.write_vtg) {
      std::snprintf(buf, sizeof buf, "$GPVTG,%.2f,T,,M,%.3f,N,%.3f,K,A", course_deg, knots, speed_mps * 3.6);
      log += sentence(buf);
    }
  }
  return log;
}

std::vector<core::GpsFix> FlightSimulator::trueFixes() const {
  const Impl& s = *impl_;
  const auto [first, end] = epochRange(s.flight, s.gps.rate_hz);
  std::vector<core::GpsFix> fixes;
  for (std::int64_t n = first; n < end; ++n) {
    core::GpsFix fix;
    fix.utc_s = static_cast<double>(n) / s.gps.rate_hz;
    const double tau_s = s.tauOf(fix.utc_s);
    const cv::Point2d p = s.position(tau_s);
    s.local.Reverse(p.x, p.y, s.flight.altitude_m, fix.lat_deg, fix.lon_deg, fix.alt_msl_m);
    fix.has_position = true;
    fix.speed_mps = s.speed(tau_s);
    fix.course_deg = core::wrap360(s.trackDeg(tau_s));
    fix.quality = 1;
    fix.satellites = 10;
    fix.hdop = 0.9;
    fixes.push_back(fix);
  }
  return fixes;
}

cv::Point2d FlightSimulator::positionAt(double utc_s) const { return impl_->position(impl_->tauOf(utc_s)); }

double FlightSimulator::speedAt(double utc_s) const { return impl_->speed(impl_->tauOf(utc_s)); }

}  // namespace monoalt::sim
