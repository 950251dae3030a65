// Benchmark of the visual gyro against OpenCV alternatives on the SAME pairs of 640x240 forward
// fields: real landscape photos viewed at two attitudes (known increments up to 1 degree per
// axis, blur 0.7 px, noise sigma 2). Speed per field, and accuracy (median and p95 error of the
// roll, pitch and yaw increments against the truth) as counters and as a table on stderr.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <functional>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "monoalt/vision/visual_gyro.hpp"
#include "support/gyro_scenes.hpp"

namespace {

using namespace monoalt;
namespace g = monoalt::test::gyro;

constexpr double kFocal_px = 500.0;
constexpr double kCx = 319.5, kCy = 239.5;
constexpr double kFieldInterval_s = 1.0 / 30.0;
/// Rows more than this below the centre are near ground for the OpenCV methods too (where the
/// gyro's near-ground weight reaches 0 by default).
const double kNearGround_px = vision::GyroParams{}.near_ground_end_px;

struct Pair {
  cv::Mat grey0, grey1, bgr0, bgr1;  ///< top fields, 640x240
  cv::Mat half0, half1;              ///< grey at half width (320x240, square 2x2-px cells)
  g::ViewAttitude truth;
  const char* label = "";
};

const std::vector<Pair>& pairs() {
  static const std::vector<Pair> all = [] {
    cv::setNumThreads(1);
    std::vector<Pair> out;
    g::Rand rnd{2024};
    for (const g::PhotoCase& pc : g::photoCases()) {
      const cv::Mat photo = cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/" + pc.file);
      if (photo.empty()) throw std::runtime_error(std::string("bench: cannot read ") + pc.file);
      const g::PhotoWorld world = g::makePhotoWorld(photo, pc.centre_y_frac);
      for (int k = 0; k < 6; ++k) {
        const g::ViewAttitude a0{rnd.uniform(-10, 10), rnd.uniform(-4, 4), rnd.uniform(-3, 3)};
        const g::ViewAttitude a1{a0.roll_deg + rnd.uniform(-1, 1), a0.pitch_deg + rnd.uniform(-1, 1),
                                 a0.yaw_deg + rnd.uniform(-1, 1)};
        Pair p;
        p.bgr0 = g::field(g::degrade(g::renderView(world, a0), 0.7, 2.0, 100 + 2 * out.size()), 0);
        p.bgr1 = g::field(g::degrade(g::renderView(world, a1), 0.7, 2.0, 101 + 2 * out.size()), 0);
        cv::cvtColor(p.bgr0, p.grey0, cv::COLOR_BGR2GRAY);
        cv::cvtColor(p.bgr1, p.grey1, cv::COLOR_BGR2GRAY);
        cv::resize(p.grey0, p.half0, {320, 240}, 0, 0, cv::INTER_AREA);
        cv::resize(p.grey1, p.half1, {320, 240}, 0, 0, cv::INTER_AREA);
        p.truth = g::trueIncrement(a0, a1);
        p.label = pc.label;
        out.push_back(std::move(p));
      }
    }
    return out;
  }();
  return all;
}

/// A rotation (R_prev^T R_cur, camera axes) as roll, pitch, yaw increments.
g::ViewAttitude increments(const cv::Matx33d& q) {
  const cv::Vec3d s(q(2, 1) - q(1, 2), q(0, 2) - q(2, 0), q(1, 0) - q(0, 1));
  const double sin_t = 0.5 * cv::norm(s), cos_t = 0.5 * (q(0, 0) + q(1, 1) + q(2, 2) - 1.0);
  const double t = std::atan2(sin_t, cos_t);
  const cv::Vec3d w = sin_t > 1e-15 ? s * (0.5 * t / sin_t) : 0.5 * s;
  return {w[2] / g::kDeg, w[0] / g::kDeg, w[1] / g::kDeg};
}

/// The rotation nearest to m (SVD).
cv::Matx33d nearestRotation(const cv::Matx33d& m) {
  cv::Matx33d u, vt;
  cv::Matx31d w;
  cv::SVD::compute(m, w, u, vt);
  const double d = cv::determinant(u * vt) < 0.0 ? -1.0 : 1.0;
  return u * cv::Matx33d(1, 0, 0, 0, 1, 0, 0, 0, d) * vt;
}

/// A homography from previous to current full-frame pixels, read as a rotation: K^-1 H K = R^T.
cv::Matx33d rotationOfHomography(const cv::Matx33d& h_full) {
  const cv::Matx33d k(kFocal_px, 0, kCx, 0, kFocal_px, kCy, 0, 0, 1);
  cv::Matx33d m = k.inv() * h_full * k;
  m *= 1.0 / std::cbrt(cv::determinant(m));
  return nearestRotation(m).t();
}

/// This thread's CPU time: the machine is shared, and wall time counts the other users' load.
double threadSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

using Method = std::function<std::optional<cv::Matx33d>(const Pair&)>;

/// Why the gyro refused pairs, for the table.
std::map<std::string, int>& gyroRefusals() {
  static std::map<std::string, int> refusals;
  return refusals;
}

std::optional<cv::Matx33d> gyroMethod(const Pair& p, bool bgr, vision::VisualGyro& gyro) {
  gyro.reset();
  gyro.update(bgr ? p.bgr0 : p.grey0, 100.0);
  const vision::GyroResult r = gyro.update(bgr ? p.bgr1 : p.grey1, 100.0 + kFieldInterval_s);
  if (!r.valid) {
    ++gyroRefusals()[std::string(vision::gyroStatusName(r.status)) + " (" + p.label + ")"];
    return std::nullopt;
  }
  return r.rotation;
}

vision::GyroParams gyroParams() {
  vision::GyroParams params;
  params.row_scale = 2;
  return params;
}

/// cv::findTransformECC on the half-width fields (square pixels), near ground masked out, coarse
/// to fine over `levels` halvings (ECC alone does not reach a motion of several pixels): the
/// coarse levels Euclidean (a homography there wanders off), the finest with `motion`.
std::optional<cv::Matx33d> eccMethod(const Pair& p, int motion, int levels) {
  cv::Mat mask(240, 320, CV_8UC1, cv::Scalar(0));
  mask.rowRange(0, static_cast<int>((kCy + kNearGround_px) / 2.0)).setTo(255);
  std::vector<cv::Mat> t{p.half0}, in{p.half1}, m{mask};
  for (int l = 1; l < levels; ++l) {
    cv::Mat a, b, c;
    cv::resize(t.back(), a, {}, 0.5, 0.5, cv::INTER_AREA);
    cv::resize(in.back(), b, {}, 0.5, 0.5, cv::INTER_AREA);
    cv::resize(m.back(), c, {}, 0.5, 0.5, cv::INTER_NEAREST);
    t.push_back(a);
    in.push_back(b);
    m.push_back(c);
  }
  // Level l pixel x is level l - 1 pixel 2x + 0.5.
  const cv::Matx33d up(2, 0, 0.5, 0, 2, 0.5, 0, 0, 1);
  cv::Matx33d h = cv::Matx33d::eye();
  for (int l = levels - 1; l >= 0; --l) {
    if (l < levels - 1) h = up * h * up.inv();
    const int level_motion = l == 0 ? motion : cv::MOTION_EUCLIDEAN;
    cv::Mat warp(level_motion == cv::MOTION_HOMOGRAPHY ? 3 : 2, 3, CV_32F);
    for (int r = 0; r < warp.rows; ++r)
      for (int c = 0; c < 3; ++c) warp.at<float>(r, c) = static_cast<float>(h(r, c));
    try {
      cv::findTransformECC(t[static_cast<std::size_t>(l)], in[static_cast<std::size_t>(l)], warp, level_motion,
                           cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-6),
                           m[static_cast<std::size_t>(l)], 5);
    } catch (const cv::Exception&) {
      return std::nullopt;  // did not converge
    }
    for (int r = 0; r < warp.rows; ++r)
      for (int c = 0; c < 3; ++c) h(r, c) = warp.at<float>(r, c);
  }
  // Half-width pixel (x, y) is full-frame (2x + 0.5, 2y).
  const cv::Matx33d full(2, 0, 0.5, 0, 2, 0, 0, 0, 1);
  return rotationOfHomography(full * h * full.inv());
}

/// Rotation by Kabsch on unit rays: the M minimising sum |d1 - M d0|^2 (M = R^T).
cv::Matx33d kabsch(const std::vector<cv::Vec3d>& d0, const std::vector<cv::Vec3d>& d1, const std::vector<int>& idx) {
  cv::Matx33d c = cv::Matx33d::zeros();
  for (int i : idx) c += d1[static_cast<std::size_t>(i)] * d0[static_cast<std::size_t>(i)].t();
  return nearestRotation(c);
}

/// goodFeaturesToTrack + calcOpticalFlowPyrLK on the 640x240 grey fields + a rotation-only
/// RANSAC (two-ray samples, Kabsch) and a refit on the inliers.
std::optional<cv::Matx33d> kltMethod(const Pair& p) {
  static const cv::Mat mask = [] {
    cv::Mat m(240, 640, CV_8UC1, cv::Scalar(0));
    m.rowRange(0, static_cast<int>((kCy + kNearGround_px) / 2.0)).setTo(255);
    return m;
  }();
  std::vector<cv::Point2f> p0, p1;
  cv::goodFeaturesToTrack(p.grey0, p0, 400, 0.01, 6, mask, 5);
  if (p0.size() < 8) return std::nullopt;
  std::vector<unsigned char> status;
  std::vector<float> err;
  cv::calcOpticalFlowPyrLK(p.grey0, p.grey1, p0, p1, status, err, {21, 21}, 3);
  std::vector<cv::Vec3d> d0, d1;
  for (std::size_t i = 0; i < p0.size(); ++i) {
    if (!status[i]) continue;
    auto ray = [](cv::Point2f q) {
      const cv::Vec3d d((q.x - kCx) / kFocal_px, (2.0 * q.y - kCy) / kFocal_px, 1.0);
      return d / cv::norm(d);
    };
    d0.push_back(ray(p0[i]));
    d1.push_back(ray(p1[i]));
  }
  const int n = static_cast<int>(d0.size());
  if (n < 8) return std::nullopt;
  const double thr = 0.7 / kFocal_px;  // 0.7 px
  cv::RNG rng(7);
  std::vector<int> best, inl, sample(2);
  for (int it = 0; it < 100; ++it) {
    sample[0] = rng.uniform(0, n);
    sample[1] = rng.uniform(0, n);
    if (sample[0] == sample[1]) continue;
    const cv::Matx33d m = kabsch(d0, d1, sample);
    inl.clear();
    for (int i = 0; i < n; ++i)
      if (cv::norm(d1[static_cast<std::size_t>(i)] - m * d0[static_cast<std::size_t>(i)]) < thr) inl.push_back(i);
    if (inl.size() > best.size()) best = inl;
  }
  if (best.size() < 8) return std::nullopt;
  cv::Matx33d m = kabsch(d0, d1, best);
  for (int refit = 0; refit < 2; ++refit) {
    inl.clear();
    for (int i = 0; i < n; ++i)
      if (cv::norm(d1[static_cast<std::size_t>(i)] - m * d0[static_cast<std::size_t>(i)]) < thr) inl.push_back(i);
    m = kabsch(d0, d1, inl);
  }
  return m.t();
}

struct Accuracy {
  double valid = 0.0;
  double roll[2]{}, pitch[2]{}, yaw[2]{};  ///< median, p95 of |error|, degrees
};

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

Accuracy measure(const Method& m) {
  std::vector<double> er, ep, ey;
  for (const Pair& p : pairs()) {
    const auto q = m(p);
    if (!q) continue;
    const g::ViewAttitude e = increments(*q);
    er.push_back(std::abs(e.roll_deg - p.truth.roll_deg));
    ep.push_back(std::abs(e.pitch_deg - p.truth.pitch_deg));
    ey.push_back(std::abs(e.yaw_deg - p.truth.yaw_deg));
  }
  Accuracy a;
  a.valid = static_cast<double>(er.size()) / static_cast<double>(pairs().size());
  a.roll[0] = quantile(er, 0.5);
  a.roll[1] = quantile(er, 0.95);
  a.pitch[0] = quantile(ep, 0.5);
  a.pitch[1] = quantile(ep, 0.95);
  a.yaw[0] = quantile(ey, 0.5);
  a.yaw[1] = quantile(ey, 0.95);
  return a;
}

void setCounters(benchmark::State& state, const Accuracy& a) {
  state.counters["valid"] = a.valid;
  state.counters["roll_p50_deg"] = a.roll[0];
  state.counters["roll_p95_deg"] = a.roll[1];
  state.counters["pitch_p50_deg"] = a.pitch[0];
  state.counters["pitch_p95_deg"] = a.pitch[1];
  state.counters["yaw_p50_deg"] = a.yaw[0];
  state.counters["yaw_p95_deg"] = a.yaw[1];
}

void printRow(const char* name, const Accuracy& a) {
  std::fprintf(stderr, "| %-34s | %5.1f %% | %.4f | %.4f | %.4f | %.4f | %.4f | %.4f |\n", name, 100.0 * a.valid,
               a.roll[0], a.roll[1], a.pitch[0], a.pitch[1], a.yaw[0], a.yaw[1]);
}

/// One steady-state field of the gyro: the previous field is in, the current one is timed.
/// Accuracy of a method over all pairs, measured once (Google Benchmark calls a function several times).
const Accuracy& accuracyOnce(const std::string& name, const Method& m) {
  static std::map<std::string, Accuracy> done;
  auto it = done.find(name);
  if (it == done.end()) {
    gyroRefusals().clear();
    it = done.emplace(name, measure(m)).first;
    printRow(name.c_str(), it->second);
    for (const auto& [why, count] : gyroRefusals())
      std::fprintf(stderr, "|   not valid: %d x %s\n", count, why.c_str());
  }
  return it->second;
}

void runGyro(benchmark::State& state, bool bgr, const char* name) {
  vision::VisualGyro gyro(gyroParams());
  const Accuracy& a = accuracyOnce(name, [&](const Pair& p) { return gyroMethod(p, bgr, gyro); });
  std::size_t i = 0;
  for (auto _ : state) {
    const Pair& p = pairs()[i];
    gyro.reset();
    gyro.update(bgr ? p.bgr0 : p.grey0, 100.0);
    const double t0 = threadSeconds();
    benchmark::DoNotOptimize(gyro.update(bgr ? p.bgr1 : p.grey1, 100.0 + kFieldInterval_s));
    state.SetIterationTime(threadSeconds() - t0);
    i = (i + 1) % pairs().size();
  }
  setCounters(state, a);
  state.SetLabel(name);
}

void runOpenCv(benchmark::State& state, const Method& m, const char* name) {
  const Accuracy& a = accuracyOnce(name, m);
  std::size_t i = 0;
  for (auto _ : state) {
    const double t0 = threadSeconds();
    benchmark::DoNotOptimize(m(pairs()[i]));
    state.SetIterationTime(threadSeconds() - t0);
    i = (i + 1) % pairs().size();
  }
  setCounters(state, a);
  state.SetLabel(name);
}

void BM_GyroFieldGrey(benchmark::State& state) { runGyro(state, false, "visual gyro, 640x240 grey"); }
BENCHMARK(BM_GyroFieldGrey)->UseManualTime()->Unit(benchmark::kMicrosecond);

void BM_GyroFieldBgr(benchmark::State& state) { runGyro(state, true, "visual gyro, 640x240 BGR"); }
BENCHMARK(BM_GyroFieldBgr)->UseManualTime()->Unit(benchmark::kMicrosecond);

/// The gyro's cost per field without a previous one: pyramid and points only (the rest of a
/// field's time is the alignment).
void BM_GyroFieldGreyNoPrevious(benchmark::State& state) {
  vision::VisualGyro gyro(gyroParams());
  std::size_t i = 0;
  for (auto _ : state) {
    gyro.reset();
    const double t0 = threadSeconds();
    benchmark::DoNotOptimize(gyro.update(pairs()[i].grey1, 100.0));
    state.SetIterationTime(threadSeconds() - t0);
    i = (i + 1) % pairs().size();
  }
  state.SetLabel("pyramid and points only");
}
BENCHMARK(BM_GyroFieldGreyNoPrevious)->UseManualTime()->Unit(benchmark::kMicrosecond);

void BM_EccHomography(benchmark::State& state) {
  runOpenCv(
      state, [](const Pair& p) { return eccMethod(p, cv::MOTION_HOMOGRAPHY, 3); },
      "findTransformECC homography, 3 levels");
}
BENCHMARK(BM_EccHomography)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(48);

void BM_EccEuclidean(benchmark::State& state) {
  runOpenCv(
      state, [](const Pair& p) { return eccMethod(p, cv::MOTION_EUCLIDEAN, 3); },
      "findTransformECC euclidean, 3 levels");
}
BENCHMARK(BM_EccEuclidean)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(48);

void BM_KltRansac(benchmark::State& state) { runOpenCv(state, kltMethod, "GFTT + PyrLK + rotation RANSAC"); }
BENCHMARK(BM_KltRansac)->UseManualTime()->Unit(benchmark::kMicrosecond);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  std::fprintf(stderr, "bench_gyro: %zu pairs of 640x240 fields (8 photos, increments up to 1 deg per axis)\n",
               pairs().size());
  std::fprintf(stderr, "| %-34s | valid   | roll p50 | p95 | pitch p50 | p95 | yaw p50 | p95 (deg) |\n", "method");
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
