// Benchmark of skyline detection on 640x480 frames and 640x240 fields cut from a real landscape photo.
#include <benchmark/benchmark.h>

#include <stdexcept>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/vision/skyline.hpp"

namespace {

using namespace monoalt;

/// A 640x480 BGR frame of the lake photo with the horizon rolled 15 degrees.
const cv::Mat& frame() {
  static const cv::Mat f = [] {
    const cv::Mat photo = cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/horizon_lake_pier_dusk_1.jpg");
    if (photo.empty()) throw std::runtime_error("bench: cannot read horizon photo");
    cv::Mat small;
    cv::resize(photo, small, {960, 640}, 0, 0, cv::INTER_AREA);
    const cv::Mat rot = cv::getRotationMatrix2D({480.0f, 288.0f}, 15.0, 1.0);
    cv::Mat turned;
    cv::warpAffine(small, turned, rot, small.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    return turned(cv::Rect(160, 48, 640, 480)).clone();
  }();
  return f;
}

void BM_SkylineFrameBgr(benchmark::State& state) {
  vision::SkylineParams params;
  vision::SkylineWorkspace ws;
  for (auto _ : state) benchmark::DoNotOptimize(vision::detectSkyline(frame(), params, ws));
  state.SetLabel("640x480 BGR");
}
BENCHMARK(BM_SkylineFrameBgr)->Unit(benchmark::kMicrosecond);

void BM_SkylineFieldGrey(benchmark::State& state) {
  cv::Mat grey, field(240, 640, CV_8UC1);
  cv::cvtColor(frame(), grey, cv::COLOR_BGR2GRAY);
  for (int r = 0; r < 240; ++r) grey.row(2 * r).copyTo(field.row(r));
  vision::SkylineParams params;
  params.row_scale = 2;
  vision::SkylineWorkspace ws;
  for (auto _ : state) benchmark::DoNotOptimize(vision::detectSkyline(field, params, ws));
  state.SetLabel("640x240 grey field");
}
BENCHMARK(BM_SkylineFieldGrey)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
