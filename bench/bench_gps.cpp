// The live GPS speed model's cost per new fix at kGpsHistory_s (120 s) of 10 Hz fixes: what the
// session pays on the pipeline thread before the next pair after each fix (issue 14).
#include <benchmark/benchmark.h>

#include <cstddef>
#include <random>
#include <vector>

#include <GeographicLib/Geodesic.hpp>
#include <GeographicLib/LocalCartesian.hpp>

#include "monoalt/core/gps_fix.hpp"
#include "monoalt/gps/ground_speed.hpp"

namespace {

using namespace monoalt;

constexpr double kRate_hz = 10.0;
constexpr double kHistory_s = 120.0;  // session::kGpsHistory_s
constexpr double kStart_s = 1714557600.0;
constexpr double kSpeed_mps = 15.0;

/// A straight, level flight at 15 m/s with 1 m position noise per axis and the receiver's speed
/// and course (0.05 m/s, 0.5 deg), as a 10 Hz receiver reports it.
std::vector<core::GpsFix> flight(double duration_s) {
  const GeographicLib::Geodesic& geod = GeographicLib::Geodesic::WGS84();
  const GeographicLib::LocalCartesian plane(48.2175, 8.4145, 0.0);
  std::mt19937 rng(7);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::vector<core::GpsFix> out;
  const auto n = static_cast<std::size_t>(duration_s * kRate_hz);
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) / kRate_hz;
    double lat = 0.0;
    double lon = 0.0;
    double azi2 = 0.0;
    geod.Direct(48.2175, 8.4145, 60.0, kSpeed_mps * t, lat, lon, azi2);
    double x = 0.0;
    double y = 0.0;
    double z = 0.0;
    double h = 0.0;
    plane.Forward(lat, lon, 0.0, x, y, z);
    plane.Reverse(x + gauss(rng), y + gauss(rng), z, lat, lon, h);
    core::GpsFix f;
    f.utc_s = kStart_s + t;
    f.has_position = true;
    f.quality = 1;
    f.lat_deg = lat;
    f.lon_deg = lon;
    f.speed_mps = kSpeed_mps + 0.05 * gauss(rng);
    f.course_deg = azi2 + 0.5 * gauss(rng);
    out.push_back(f);
  }
  return out;
}

/// The rule before issue 14's incremental model: the estimator rebuilt from the last 120 s of
/// fixes for each new fix (FlightSession::measureDown).
void BM_LiveSpeedRebuild(benchmark::State& state) {
  const std::vector<core::GpsFix> fixes = flight(2.0 * kHistory_s);
  const auto window = static_cast<std::size_t>(kHistory_s * kRate_hz);
  const gps::GroundSpeedParams params;
  std::size_t next = window;
  for (auto _ : state) {
    std::vector<core::GpsFix> history(fixes.begin() + static_cast<std::ptrdiff_t>(next - window),
                                      fixes.begin() + static_cast<std::ptrdiff_t>(next + 1));
    const gps::GroundSpeedEstimator e(std::move(history), params);
    benchmark::DoNotOptimize(e.speedAt(fixes[next].utc_s));
    next = next + 1 < fixes.size() ? next + 1 : window;
  }
}
BENCHMARK(BM_LiveSpeedRebuild)->Unit(benchmark::kMicrosecond);

/// Issue 14's incremental model: the new fix added to the live estimator, the fixes older than
/// 120 s forgotten (FlightSession::onGpsFix); the estimator then holds 1201 fixes as above.
void BM_LiveSpeedAdd(benchmark::State& state) {
  const std::vector<core::GpsFix> fixes = flight(4.0 * kHistory_s);
  const auto window = static_cast<std::size_t>(kHistory_s * kRate_hz);
  gps::GroundSpeedEstimator live({}, gps::GroundSpeedParams{});
  std::size_t next = 0;
  for (; next < window; ++next) live.add(fixes[next]);
  for (auto _ : state) {
    if (next == fixes.size()) {
      // Out of fixes: start the flight again (off the clock), 120 s in.
      state.PauseTiming();
      live = gps::GroundSpeedEstimator({}, gps::GroundSpeedParams{});
      for (next = 0; next < window; ++next) live.add(fixes[next]);
      state.ResumeTiming();
    }
    live.add(fixes[next]);
    live.forgetBefore(fixes[next].utc_s - kHistory_s);
    benchmark::DoNotOptimize(live.speedAt(fixes[next].utc_s));
    ++next;
  }
}
BENCHMARK(BM_LiveSpeedAdd)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
