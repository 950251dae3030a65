// Benchmark of the skyline stage over the forward test corpus (issue 13 item 6): time per frame of
// the raw detector and of the gated ForwardPipeline, beside their availability, false lines and
// roll error (median, p95) as counters. One pass over the corpus per repetition (rendering it, not
// timed, takes most of the pass: about half a minute).
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include <opencv2/core/utility.hpp>

#include "support/forward_corpus.hpp"

namespace {

using namespace monoalt;

/// The rows reported: the corpus totals.
const char* const kRows[] = {"TOTAL plain photos", "TOTAL hard photos", "TOTAL line composites", "TOTAL no horizon",
                             "TOTAL all with a horizon"};

void report(benchmark::State& state, const test::CorpusRow& row, const std::string& prefix, bool gated) {
  const test::CorpusScore& s = gated ? row.gated : row.raw;
  const std::string p = prefix + (gated ? "gated_" : "raw_");
  if (s.visible > 0) {
    state.counters[p + "avail_pct"] = 100.0 * s.availability();
    state.counters[p + "roll_med_deg"] = s.found > 0 ? s.roll_median_deg : -1.0;
    state.counters[p + "roll_p95_deg"] = s.found > 0 ? s.roll_p95_deg : -1.0;
  }
  state.counters[p + "false"] = s.false_lines;
}

/// Iteration time: the pipeline's processing of every frame of the corpus (field view, skyline,
/// gate); the counters give it and the raw detector's per frame.
void BM_SkylineCorpus(benchmark::State& state) {
  cv::setNumThreads(1);
  const std::vector<test::CorpusSequence> corpus = test::forwardCorpus();
  session::SessionSettings settings;
  settings.finalise();
  std::vector<test::CorpusRow> rows;
  double detect_s = 0.0, pipeline_s = 0.0;
  int frames = 0;
  for (auto _ : state) {
    const std::vector<test::SequenceRun> runs = test::runCorpus(corpus, settings);
    detect_s = pipeline_s = 0.0;
    frames = 0;
    for (const test::SequenceRun& r : runs) {
      detect_s += r.detect_s;
      pipeline_s += r.pipeline_s;
      frames += static_cast<int>(r.raw.size());
    }
    state.SetIterationTime(pipeline_s);
    rows = test::corpusRows(runs);
  }
  state.counters["frames"] = frames;
  state.counters["raw_us_per_frame"] = frames > 0 ? 1e6 * detect_s / frames : 0.0;
  state.counters["gated_us_per_frame"] = frames > 0 ? 1e6 * pipeline_s / frames : 0.0;
  for (const test::CorpusRow& row : rows) {
    for (const char* name : kRows) {
      if (row.name != name) continue;
      std::string prefix = row.name.substr(6);  // without "TOTAL "
      for (char& c : prefix)
        if (c == ' ') c = '_';
      report(state, row, prefix + "_", false);
      report(state, row, prefix + "_", true);
    }
  }
  state.SetLabel(std::to_string(corpus.size()) + " sequences, 640x240 BGR fields");
}
BENCHMARK(BM_SkylineCorpus)->Iterations(1)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
