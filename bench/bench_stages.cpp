// The downward pipeline stage by stage, on the first field pair of each track of bench_downward
// (the three real aerial photographs, 640x480 interlaced, all 140 blocks featured): where the time
// of a frame pair goes apart from block matching. scripts/bench.sh runs it with the rest.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/altitude/disparity.hpp"
#include "monoalt/vision/field.hpp"
#include "monoalt/vision/motion_field.hpp"
#include "monoalt/vision/smoothing.hpp"
#include "bench_scenes.hpp"

namespace {

using namespace monoalt;

using bench::kScenes;
using bench::Scene;

/// One pair of a scene: the BGR frames, their fields, and the analyser's result on them.
struct Pair {
  cv::Mat frame_previous, frame_current;
  cv::Mat previous, current;
  vision::MotionParams params;
  vision::MotionField field;
};

const Pair& pair(std::size_t scene) {
  static std::vector<Pair> cache;
  if (cache.empty()) {
    for (const Scene& s : kScenes) {
      cv::Mat tex = cv::imread(std::string(MONOALT_DATA_DIR) + "/textures/" + s.texture);
      if (tex.empty()) throw std::runtime_error(std::string("bench: cannot read texture ") + s.texture);
      cv::resize(tex, tex, {}, 0.5, 0.5, cv::INTER_AREA);
      Pair p;
      p.frame_previous = tex(cv::Rect(s.origin, cv::Size(640, 480))).clone();
      p.frame_current = tex(cv::Rect(s.origin + s.motion, cv::Size(640, 480))).clone();
      p.params.field.interlaced = true;
      vision::extractField(p.frame_previous, p.params.field, p.previous);
      vision::extractField(p.frame_current, p.params.field, p.current);
      vision::MotionAnalyser analyser(p.params);
      p.field = analyser.analyse(p.previous, p.current);
      cache.push_back(std::move(p));
    }
  }
  return cache[scene];
}

void BM_ExtractField(benchmark::State& state, std::size_t scene) {
  const Pair& p = pair(scene);
  cv::Mat out;
  for (auto _ : state) {
    vision::extractField(p.frame_current, p.params.field, out);
    benchmark::DoNotOptimize(out.data);
  }
}

void BM_FeatureBlocks(benchmark::State& state, std::size_t scene) {
  const Pair& p = pair(scene);
  std::vector<vision::BlockTile> tiles;
  for (auto _ : state) benchmark::DoNotOptimize(vision::selectFeatureBlocks(p.current, p.params.features, tiles));
}

void BM_BoxSums(benchmark::State& state, std::size_t scene) {
  const Pair& p = pair(scene);
  vision::BlockSums sums;
  for (auto _ : state) {
    sums.build(p.previous);
    benchmark::DoNotOptimize(sums.at(0, 0));
  }
}

/// The Lucas-Kanade pre-smoothing of one field (a stream smooths one new field per pair).
void BM_Presmooth(benchmark::State& state, std::size_t scene) {
  const Pair& p = pair(scene);
  vision::GaussianSmoother smoother(p.params.lk_presmooth_sigma);
  cv::Mat out;
  for (auto _ : state) {
    smoother.apply(p.current, out);
    benchmark::DoNotOptimize(out.data);
  }
}

/// The same smoothing by OpenCV (what the pipeline used before GaussianSmoother), for the ratio.
void BM_PresmoothOpenCv(benchmark::State& state, std::size_t scene) {
  const Pair& p = pair(scene);
  const double sigma = p.params.lk_presmooth_sigma;
  cv::Mat out;
  for (auto _ : state) {
    cv::GaussianBlur(p.current, out, {0, 0}, sigma, sigma, cv::BORDER_REPLICATE);
    benchmark::DoNotOptimize(out.data);
  }
}

/// Lucas-Kanade refinement of every trusted block from its equiangular start, on smoothed fields.
void BM_LucasKanade(benchmark::State& state, std::size_t scene) {
  const Pair& p = pair(scene);
  const double sigma = p.params.lk_presmooth_sigma;
  cv::Mat sp, sc;
  vision::GaussianSmoother smoother(sigma);
  smoother.apply(p.previous, sp);
  smoother.apply(p.current, sc);
  const int bs = p.params.features.block_size;
  int blocks = 0;
  for (auto _ : state) {
    blocks = 0;
    for (const vision::BlockMotion& b : p.field.blocks) {
      if (b.status != vision::BlockStatus::trusted) continue;
      const auto& n = b.match.neighbour_sad;
      double dx = b.match.dx + vision::equiangularOffset(n[0], b.match.sad_min, n[1]);
      double dy = b.match.dy + vision::equiangularOffset(n[2], b.match.sad_min, n[3]);
      benchmark::DoNotOptimize(vision::refineLucasKanade(sc, sp, b.tile.x, b.tile.y, bs, dx, dy));
      ++blocks;
    }
  }
  state.counters["blocks"] = blocks;
}

void BM_Direction(benchmark::State& state, std::size_t scene) {
  const Pair& p = pair(scene);
  std::vector<vision::MotionVector> vectors;
  for (const vision::BlockMotion& b : p.field.blocks) {
    if (b.status == vision::BlockStatus::trusted) vectors.push_back({b.u_px, b.v_px, b.centre_px});
  }
  for (auto _ : state) {
    benchmark::DoNotOptimize(vision::findDirection(vectors, p.params.principal_point_px, p.params.direction));
  }
}

void BM_Disparity(benchmark::State& state, std::size_t scene) {
  const Pair& p = pair(scene);
  altitude::DisparityWorkspace ws;
  for (auto _ : state) benchmark::DoNotOptimize(altitude::estimateDisparity(p.field, p.params.principal_point_px, {}, ws));
}

/// The whole analyser on the pair (matching included), for the share of each stage.
void BM_Analyse(benchmark::State& state, std::size_t scene) {
  const Pair& p = pair(scene);
  vision::MotionAnalyser analyser(p.params);
  for (auto _ : state) benchmark::DoNotOptimize(analyser.analyse(p.previous, p.current).trusted_blocks);
}

void registerAll() {
  using Fn = void (*)(benchmark::State&, std::size_t);
  const std::pair<const char*, Fn> stages[] = {
      {"ExtractField", BM_ExtractField}, {"FeatureBlocks", BM_FeatureBlocks}, {"BoxSums", BM_BoxSums},
      {"Presmooth", BM_Presmooth},       {"PresmoothOpenCv", BM_PresmoothOpenCv}, {"LucasKanade", BM_LucasKanade},     {"Direction", BM_Direction},
      {"Disparity", BM_Disparity},       {"Analyse", BM_Analyse}};
  for (const auto& [stage, fn] : stages) {
    for (std::size_t i = 0; i < std::size(kScenes); ++i) {
      benchmark::RegisterBenchmark((std::string("BM_Stage/") + stage + "/" + kScenes[i].name).c_str(), fn, i)
          ->Unit(benchmark::kMicrosecond);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  registerAll();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
