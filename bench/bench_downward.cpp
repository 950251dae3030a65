// Benchmarks of the downward pipeline on field pairs cut from the real aerial photographs:
// the plain reference matcher, the production matcher, and the whole frame pair.
#include <benchmark/benchmark.h>

#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/altitude/disparity.hpp"
#include "monoalt/vision/field.hpp"
#include "monoalt/vision/motion_field.hpp"

namespace {

using namespace monoalt;

struct Pair {
  cv::Mat previous_frame, current_frame;  // 640x480 BGR, interlaced-like (both fields same time)
  cv::Mat previous_field, current_field;  // 240x640 grey
};

/// A frame pair from a real photograph: the ground moves (u, v) = (3, -12) frame pixels.
const Pair& pair() {
  static const Pair p = [] {
    cv::Mat tex = cv::imread(std::string(MONOALT_DATA_DIR) + "/textures/aerial_construction_roads_1.jpg");
    if (tex.empty()) throw std::runtime_error("bench: cannot read texture");
    cv::resize(tex, tex, {}, 0.5, 0.5, cv::INTER_AREA);
    Pair r;
    const int x0 = 600, y0 = 400;
    r.current_frame = tex(cv::Rect(x0, y0, 640, 480)).clone();
    r.previous_frame = tex(cv::Rect(x0 + 3, y0 - 12, 640, 480)).clone();
    vision::FieldParams fp;
    vision::extractField(r.previous_frame, fp, r.previous_field);
    vision::extractField(r.current_frame, fp, r.current_field);
    return r;
  }();
  return p;
}

void BM_MatchReference(benchmark::State& state) {
  const Pair& p = pair();
  vision::SearchParams sp;
  for (auto _ : state) {
    benchmark::DoNotOptimize(vision::matchBlockReference(p.current_field, p.previous_field, 320, 96, sp));
  }
  state.SetLabel("one 32x32 block, 65x33 candidates");
}
BENCHMARK(BM_MatchReference)->Unit(benchmark::kMicrosecond);

void BM_MatchFast(benchmark::State& state) {
  const Pair& p = pair();
  vision::SearchParams sp;
  vision::MatchWorkspace ws;
  for (auto _ : state) {
    benchmark::DoNotOptimize(vision::matchBlock(p.current_field, p.previous_field, 320, 96, sp, ws));
  }
  state.SetLabel("one 32x32 block, 65x33 candidates");
}
BENCHMARK(BM_MatchFast)->Unit(benchmark::kMicrosecond);

/// Every feature block of the field pair, reference against production, on the same blocks;
/// the integer results are checked equal once before timing.
std::vector<vision::BlockTile> featureTiles() {
  std::vector<vision::BlockTile> tiles;
  vision::selectFeatureBlocks(pair().current_field, {}, tiles);
  std::erase_if(tiles, [](const vision::BlockTile& t) { return !t.feature; });
  return tiles;
}

void BM_MatchFrameReference(benchmark::State& state) {
  const Pair& p = pair();
  const auto tiles = featureTiles();
  vision::SearchParams sp;
  for (auto _ : state) {
    for (const auto& t : tiles) {
      benchmark::DoNotOptimize(vision::matchBlockReference(p.current_field, p.previous_field, t.x, t.y, sp));
    }
  }
  state.counters["blocks"] = static_cast<double>(tiles.size());
}
BENCHMARK(BM_MatchFrameReference)->Unit(benchmark::kMillisecond);

void BM_MatchFrameFast(benchmark::State& state) {
  const Pair& p = pair();
  const auto tiles = featureTiles();
  vision::SearchParams sp;
  vision::MatchWorkspace ws;
  for (const auto& t : tiles) {
    if (!(vision::matchBlock(p.current_field, p.previous_field, t.x, t.y, sp, ws) ==
          vision::matchBlockReference(p.current_field, p.previous_field, t.x, t.y, sp))) {
      state.SkipWithError("fast matcher differs from the reference");
      return;
    }
  }
  for (auto _ : state) {
    for (const auto& t : tiles) {
      benchmark::DoNotOptimize(vision::matchBlock(p.current_field, p.previous_field, t.x, t.y, sp, ws));
    }
  }
  state.counters["blocks"] = static_cast<double>(tiles.size());
}
BENCHMARK(BM_MatchFrameFast)->Unit(benchmark::kMillisecond);

void BM_DownwardFramePair(benchmark::State& state) {
  const Pair& p = pair();
  vision::MotionParams mp;
  mp.subpixel_fit = static_cast<vision::SubpixelFit>(state.range(0));
  vision::MotionAnalyser analyser(mp);
  cv::Mat prev, cur;
  int features = 0;
  for (auto _ : state) {
    vision::extractField(p.previous_frame, mp.field, prev);
    vision::extractField(p.current_frame, mp.field, cur);
    const auto& field = analyser.analyse(prev, cur);
    features = field.feature_blocks;
    if (field.direction.valid) {
      benchmark::DoNotOptimize(altitude::estimateDisparity(field, mp.principal_point_px, {}));
    }
  }
  state.counters["feature_blocks"] = features;
}
BENCHMARK(BM_DownwardFramePair)->Arg(0)->Arg(2)->Unit(benchmark::kMillisecond);

/// A stream of frames along a straight track (3, -12 px per frame), as replay and the daemon see
/// it: each frame is paired with the one before. Default settings (Lucas-Kanade refinement).
void BM_DownwardStream(benchmark::State& state) {
  static const std::vector<cv::Mat> frames = [] {
    cv::Mat tex = cv::imread(std::string(MONOALT_DATA_DIR) + "/textures/aerial_construction_roads_1.jpg");
    cv::resize(tex, tex, {}, 0.5, 0.5, cv::INTER_AREA);
    std::vector<cv::Mat> f;
    for (int k = 0; k < 16; ++k) f.push_back(tex(cv::Rect(600 - 3 * k, 400 + 12 * k, 640, 480)).clone());
    return f;
  }();
  vision::MotionParams mp;
  vision::MotionAnalyser analyser(mp);
  cv::Mat prev, cur;
  int valid = 0, pairs = 0;
  for (auto _ : state) {
    vision::extractField(frames[0], mp.field, prev);
    for (std::size_t k = 1; k < frames.size(); ++k) {
      vision::extractField(frames[k], mp.field, cur);
      const auto& field = analyser.analyse(prev, cur);
      if (field.direction.valid) {
        benchmark::DoNotOptimize(altitude::estimateDisparity(field, mp.principal_point_px, {}));
        ++valid;
      }
      ++pairs;
      std::swap(prev, cur);
    }
  }
  state.SetItemsProcessed(pairs);
  state.counters["valid_fraction"] = pairs ? double(valid) / pairs : 0.0;
  state.counters["ms_per_pair"] = benchmark::Counter(double(pairs), benchmark::Counter::kIsRate |
                                                                         benchmark::Counter::kInvert);
}
BENCHMARK(BM_DownwardStream)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);  // one thread, as SPEC section 9 measures
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
