// Benchmark of skyline detection on 640x480 frames and 640x240 fields of the five real landscape photos.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/core/units.hpp"
#include "monoalt/vision/skyline.hpp"

namespace {

using namespace monoalt;

/// Each photo viewed 640x480 about a centre with sky and ground in view (as in the unit test),
/// rolled 15 degrees.
const std::vector<cv::Mat>& frames() {
  static const std::vector<cv::Mat> f = [] {
    cv::setNumThreads(1);
    struct Photo { const char* file; double centre_y_frac; };
    const Photo photos[] = {{"horizon_sea_island_1.jpg", 0.5}, {"horizon_lake_pier_dusk_1.jpg", 0.45},
                            {"horizon_mountains_meadow_1.jpg", 0.2}, {"horizon_plain_storm_1.jpg", 0.6},
                            {"horizon_desert_dunes_1.jpg", 0.58}};
    std::vector<cv::Mat> out;
    for (const Photo& p : photos) {
      const cv::Mat photo = cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/" + p.file);
      if (photo.empty()) throw std::runtime_error(std::string("bench: cannot read ") + p.file);
      const double cx = 0.5 * photo.cols, cy = p.centre_y_frac * photo.rows;
      const double k = (std::min({cx, photo.cols - cx, cy, photo.rows - cy}) - 2.0) / 400.0;
      cv::Mat scaled;
      cv::resize(photo, scaled, {}, 1.0 / k, 1.0 / k, cv::INTER_AREA);
      const double t = 15.0 * core::kPi / 180.0, c = std::cos(t), s = std::sin(t);
      const cv::Matx23d view_to_photo(c, -s, cx / k - (c * 319.5 - s * 239.5), s, c, cy / k - (s * 319.5 + c * 239.5));
      cv::Mat view;
      cv::warpAffine(scaled, view, view_to_photo, {640, 480}, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                     cv::BORDER_REFLECT);
      out.push_back(view);
    }
    return out;
  }();
  return f;
}

/// The top field (even rows) of each frame, grey as the live forward input.
const std::vector<cv::Mat>& greyFields() {
  static const std::vector<cv::Mat> f = [] {
    std::vector<cv::Mat> out;
    for (const cv::Mat& frame : frames()) {
      cv::Mat grey, field(240, 640, CV_8UC1);
      cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
      for (int r = 0; r < 240; ++r) grey.row(2 * r).copyTo(field.row(r));
      out.push_back(field);
    }
    return out;
  }();
  return f;
}

const std::vector<cv::Mat>& colourFields() {
  static const std::vector<cv::Mat> f = [] {
    std::vector<cv::Mat> out;
    for (const cv::Mat& frame : frames()) {
      cv::Mat field(240, 640, CV_8UC3);
      for (int r = 0; r < 240; ++r) frame.row(2 * r).copyTo(field.row(r));
      out.push_back(field);
    }
    return out;
  }();
  return f;
}

/// One iteration = one photo, cycling through all five.
void run(benchmark::State& state, const std::vector<cv::Mat>& images, int row_scale, const char* label) {
  vision::SkylineParams params;
  params.row_scale = row_scale;
  vision::SkylineWorkspace ws;
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(vision::detectSkyline(images[i], params, ws));
    i = (i + 1) % images.size();
  }
  state.SetLabel(label);
}

void BM_SkylineFrameBgr(benchmark::State& state) { run(state, frames(), 1, "640x480 BGR frame, 5 photos"); }
BENCHMARK(BM_SkylineFrameBgr)->Unit(benchmark::kMicrosecond);

void BM_SkylineFieldGrey(benchmark::State& state) { run(state, greyFields(), 2, "640x240 grey field, 5 photos"); }
BENCHMARK(BM_SkylineFieldGrey)->Unit(benchmark::kMicrosecond);

void BM_SkylineFieldBgr(benchmark::State& state) { run(state, colourFields(), 2, "640x240 BGR field, 5 photos"); }
BENCHMARK(BM_SkylineFieldBgr)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
