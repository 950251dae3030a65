// SPEC section 9 / issue 5 item 2: once warm, the downward pipeline's hot path allocates nothing
// per frame pair. This test binary interposes the C allocator (every malloc, calloc, realloc and
// aligned allocation of the process, OpenCV's and the standard library's included, goes through
// it) and counts the calls made while frame pairs are analysed.
#include <gtest/gtest.h>

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <string>
#include <vector>

#include <malloc.h>

#include <opencv2/imgproc.hpp>

#include "monoalt/altitude/disparity.hpp"
#include "monoalt/vision/field.hpp"
#include "monoalt/vision/motion_field.hpp"
#include "vision_fixtures.hpp"

// glibc's own entry points, which the definitions below forward to.
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
inline void count() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

extern "C" {
void* malloc(std::size_t n) {
  count();
  return __libc_malloc(n);
}
void* calloc(std::size_t k, std::size_t n) {
  count();
  return __libc_calloc(k, n);
}
void* realloc(void* p, std::size_t n) {
  count();
  return __libc_realloc(p, n);
}
void* memalign(std::size_t a, std::size_t n) {
  count();
  return __libc_memalign(a, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  count();
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  count();
  void* p = __libc_memalign(a, n);
  if (p == nullptr) return 12;  // ENOMEM
  *out = p;
  return 0;
}
void free(void* p) { __libc_free(p); }
}

namespace monoalt::vision {
namespace {

using monoalt::test::vision::greyTexture;

/// Allocations made by `work`.
template <typename Work>
long allocationsIn(Work&& work) {
  g_allocations = 0;
  g_counting = true;
  work();
  g_counting = false;
  return g_allocations.load();
}

TEST(Allocations, TheCounterSeesOpenCvAndTheStandardLibrary) {
  // The test is only worth something if the interposed allocator sees both kinds.
  EXPECT_GE(allocationsIn([] { cv::Mat m(100, 100, CV_8UC1); }), 1);
  EXPECT_GE(allocationsIn([] { std::vector<int> v(1000); }), 1);
}

TEST(Allocations, NonePerFramePairOnceWarm) {
  // A straight track of BGR frames over each real photograph, analysed as replay and the daemon
  // do: the field extracted once per frame, paired with the last one, then the disparity.
  // Where each photograph (at half size) has texture over the whole track (the benchmark's tracks).
  const std::pair<const char*, cv::Point> tracks[] = {{"aerial_construction_roads_1.jpg", {700, 700}},
                                                      {"aerial_farm_road_nir_1.jpg", {200, 200}},
                                                      {"aerial_island_town_1.jpg", {1000, 200}}};
  for (const auto& [name, origin] : tracks) {
    const cv::Mat& grey = greyTexture(name, 0.5);
    cv::Mat bgr;
    cv::cvtColor(grey(cv::Rect(origin, cv::Size(700, 560))), bgr, cv::COLOR_GRAY2BGR);
    std::vector<cv::Mat> frames;
    for (int k = 0; k < 8; ++k) frames.push_back(bgr(cv::Rect(4 * k, 9 * k, 640, 480)).clone());
    MotionParams params;
    MotionAnalyser analyser(params);
    altitude::DisparityWorkspace disparity;
    cv::Mat previous, current;
    bool disparity_ran = false;
    auto pair = [&](std::size_t k) {
      extractField(frames[k], params.field, current);
      const MotionField& field = analyser.analyse(previous, current);
      if (field.direction.valid) {
        (void)altitude::estimateDisparity(field, params.principal_point_px, {}, disparity);
        disparity_ran = true;
      }
      std::swap(previous, current);
    };
    // Warm: two pairs (buffers sized for this image and block count) and one disparity fit.
    extractField(frames[0], params.field, previous);
    std::size_t k = 1;
    for (; k < frames.size() && (k < 3 || !disparity_ran); ++k) pair(k);
    ASSERT_LE(k + 3, frames.size()) << name << ": no valid direction while warming up";
    long during = 0;
    const std::size_t first_counted = k;
    for (; k < frames.size(); ++k) during += allocationsIn([&] { pair(k); });
    EXPECT_EQ(during, 0) << name << ": allocations in " << frames.size() - first_counted << " warm frame pairs";
  }
}

}  // namespace
}  // namespace monoalt::vision
