// The forward test corpus (issue 13 item 6) through the raw skyline detector and the gated
// ForwardPipeline: prints today's table, asserts issue 13's targets where they hold and today's
// figures as a ratchet elsewhere. MONOALT_CORPUS_DUMP=DIR writes failing frames as PNG.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "support/forward_corpus.hpp"

namespace monoalt::test {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// The line (roll, offset) drawn across a 640x480 frame.
void drawLine(cv::Mat& image, double roll_deg, double offset_px, const cv::Scalar& colour) {
  const double t = roll_deg * kPi / 180.0;
  const cv::Point2d foot(319.5 + offset_px * std::sin(t), 239.5 + offset_px * std::cos(t));
  const cv::Point2d along(std::cos(t), -std::sin(t));
  cv::line(image, foot - 800.0 * along, foot + 800.0 * along, colour, 1, cv::LINE_AA);
}

/// Writes frames whose line is false, and frames with a horizon the detector missed, as PNG: the
/// detected line red, the truth green (on photos the truth roll through the detected foot point,
/// their offset being unknown); at most two of each kind per sequence. MONOALT_CORPUS_DUMP_ALL set
/// as well: frames with a right line too.
class Dumper {
public:
  Dumper() {
    if (const char* dir = std::getenv("MONOALT_CORPUS_DUMP")) dir_ = dir;
    all_ = std::getenv("MONOALT_CORPUS_DUMP_ALL") != nullptr;
  }
  [[nodiscard]] bool on() const { return !dir_.empty(); }
  void operator()(const CorpusSequence& s, const CorpusFrame& f, const FrameOutcome& raw, const FrameOutcome& gated) {
    const bool wrong = isFalseLine(raw) || isFalseLine(gated);
    const bool missed = f.horizon_visible && !raw.valid;
    if (!wrong && !missed && !all_) return;
    const char* kind = wrong ? "false" : (missed ? "missed" : "right");
    int& n = written_[s.name + "/" + kind];
    if (n >= 2) return;
    ++n;
    cv::Mat out = f.image.clone();
    if (f.horizon_visible) {
      const double truth_offset = std::isfinite(f.offset_true_px) ? f.offset_true_px : raw.offset_px;
      drawLine(out, f.roll_true_deg, truth_offset, {0, 255, 0});
    }
    if (raw.valid) drawLine(out, raw.roll_deg, raw.offset_px, {0, 0, 255});
    char label[200];
    std::snprintf(label, sizeof label, "%s f%d truth %.1f | raw %s %.1f deg %.0f px c%.2f | gated %s", s.name.c_str(),
                  f.index, f.roll_true_deg, raw.valid ? "valid" : vision::skylineStatusName(raw.status), raw.roll_deg,
                  raw.offset_px, raw.confidence, gated.valid ? "valid" : (gated.unconfirmed ? "unconfirmed" : "-"));
    cv::putText(out, label, {4, 14}, cv::FONT_HERSHEY_PLAIN, 0.8, {0, 0, 0}, 3);
    cv::putText(out, label, {4, 14}, cv::FONT_HERSHEY_PLAIN, 0.8, {255, 255, 255}, 1);
    std::string file = s.name + "_" + kind + "_" + std::to_string(f.index) + ".png";
    for (char& c : file)
      if (c == '/') c = '_';
    cv::imwrite(dir_ + "/" + file, out);
  }

private:
  std::string dir_;
  bool all_ = false;  ///< MONOALT_CORPUS_DUMP_ALL: right lines too
  std::map<std::string, int> written_;
};

/// MONOALT_CORPUS_CSV=FILE: every frame's raw and gated outcome with the detector's diagnostics,
/// one row a frame (the figures rules are designed from).
void writeDiagnostics(const char* path, const std::vector<SequenceRun>& runs) {
  std::FILE* out = std::fopen(path, "w");
  if (!out) return;
  std::fprintf(out,
               "sequence,frame,visible,roll_true,offset_true,valid,false_line,status,roll,offset,confidence,"
               "coverage,separation,rms,edge_points,inliers,samples,sky_grey,ground_grey,sky_texture,"
               "ground_texture,sky_smooth,ground_smooth,candidates,gated_valid,gated_false,off_track,residual_correlation\n");
  for (const SequenceRun& run : runs) {
    for (std::size_t k = 0; k < run.raw.size(); ++k) {
      const FrameOutcome& o = run.raw[k];
      const vision::SkylineResult& r = o.result;
      std::fprintf(out, "%s,%zu,%d,%.3f,%.2f,%d,%d,%s,%.3f,%.2f,%.3f,%.3f,%.3f,%.3f,%d,%d,%d,%.1f,%.1f,%.3f,%.3f,%.3f,%.3f,%d,%d,%d,%d,%.3f\n",
                   run.sequence->name.c_str(), k, o.visible ? 1 : 0, o.roll_true_deg, o.offset_true_px, o.valid ? 1 : 0,
                   isFalseLine(o) ? 1 : 0, vision::skylineStatusName(r.status), r.roll_deg, r.horizon_offset_px,
                   r.confidence, r.coverage, r.separation, r.rms_px, r.edge_points, r.inliers, r.samples,
                   r.sky_mean_grey, r.ground_mean_grey, r.sky_texture, r.ground_texture, r.sky_smooth_fraction,
                   r.ground_smooth_fraction, r.candidates, run.gated[k].valid ? 1 : 0, isFalseLine(run.gated[k]) ? 1 : 0,
                   run.gated[k].off_track ? 1 : 0, r.residual_correlation);
    }
  }
  std::fclose(out);
}

class SkylineCorpus : public ::testing::Test {
protected:
  static void SetUpTestSuite() {
    cv::setNumThreads(1);  // one core, as the time budget is counted
    corpus_ = new std::vector<CorpusSequence>(forwardCorpus());
    Dumper dump;
    session::SessionSettings settings;
    settings.finalise();
    runs_ = new std::vector<SequenceRun>(
        dump.on() ? runCorpus(*corpus_, settings,
                              [&dump](const CorpusSequence& s, const CorpusFrame& f, const FrameOutcome& r,
                                      const FrameOutcome& g) { dump(s, f, r, g); })
                  : runCorpus(*corpus_, settings));
    for (const CorpusRow& r : corpusRows(*runs_)) (*rows_)[r.name] = r;
    if (const char* path = std::getenv("MONOALT_CORPUS_CSV")) writeDiagnostics(path, *runs_);
  }
  static void TearDownTestSuite() {
    delete runs_;
    delete corpus_;
    runs_ = nullptr;
    corpus_ = nullptr;
  }
  static const CorpusRow& row(const std::string& name) {
    const auto it = rows_->find(name);
    if (it == rows_->end()) throw std::runtime_error("no corpus row " + name);
    return it->second;
  }

  static std::vector<CorpusSequence>* corpus_;
  static std::vector<SequenceRun>* runs_;
  static std::map<std::string, CorpusRow>* rows_;
};
std::vector<CorpusSequence>* SkylineCorpus::corpus_ = nullptr;
std::vector<SequenceRun>* SkylineCorpus::runs_ = nullptr;
std::map<std::string, CorpusRow>* SkylineCorpus::rows_ = new std::map<std::string, CorpusRow>;

TEST_F(SkylineCorpus, PrintsTheTable) {
  std::printf("forward corpus: %zu sequences\n", runs_->size());
  for (const CorpusPhoto& p : corpusPhotos())
    if (p.has_horizon) std::printf("  %-24s own tilt %+.2f deg\n", p.name, p.tilt_deg);
  std::printf("%s", formatCorpusTable(corpusRows(*runs_)).c_str());
  double detect_s = 0.0, pipeline_s = 0.0;
  int frames = 0;
  for (const SequenceRun& r : *runs_) {
    detect_s += r.detect_s;
    pipeline_s += r.pipeline_s;
    frames += static_cast<int>(r.raw.size());
  }
  std::printf("%d frames: detector %.3f ms a field, pipeline %.3f ms a frame (mean)\n", frames,
              1e3 * detect_s / frames, 1e3 * pipeline_s / frames);
  EXPECT_GT(frames, 0);
}


/// What a table row must show on one side (raw detector or gated pipeline). The targets:
/// found on >= 90 % of the frames with a visible horizon, roll error median <= 0.3 degree and
/// p95 <= 1 degree, no valid line where no horizon is visible. Where a row meets one today it is
/// asserted; where not, today's figure is a ratchet (TODO(issue 13) beside it gives both).
/// "Found" counts right lines only (valid, not false): refusing a false line never fails it.
/// Roll error bounds are not asserted where false lines make the figure (kFree): the false-line
/// count bounds those rows, and fewer false lines must not be able to fail them.
struct SideBound {
  int right;           ///< kTarget: >= 90 % of the visible frames; else at least this many right lines
  int false_lines;     ///< at most (0 = the target)
  double median_deg;   ///< |roll error| median at most (0.3 = the target), or kFree
  double p95_deg;      ///< ... p95 (1.0 = the target), or kFree
};
constexpr int kTarget = -1;
constexpr double kFree = std::numeric_limits<double>::infinity();
constexpr SideBound kMet{kTarget, 0, 0.3, 1.0};        ///< every target holds
constexpr SideBound kBlind{kTarget, 0, kFree, kFree};  ///< no horizon: no valid line (the rest is moot)
struct RowBound {
  const char* row;
  SideBound raw, gated;
};

// Today's figures (2 s a sequence at 29.97 Hz, seed 13; print them with
// build/tests/unit/skyline/test_skyline_corpus). A change of the detector that improves a row
// tightens its bound here; one that makes a row worse fails.
const RowBound kBounds[] = {
    // TODO(issue 13): target >= 90 % found (gated), median <= 0.3 degree; today 216 / 207 right,
    // median 0.32: a constant -0.33 degree (sd 0.02-0.07 per profile), the island's shoreline
    // being the line within the support circle, not the sea line beside it (the photo's own tilt
    // is known to 0.1 degree). 221 / 211 before the wandering-boundary rule, which refuses three
    // noised frames of the shore (rms 2.1-2.2 px, residual correlation 0.31-0.50) with every
    // smoothed treeline of "ground meadow_woods"; 218 / 208 before a fallback line needed the sky
    // above it (the road below the horizon, below).
    {"photo sea_island", {216, 0, 0.33, 1.0}, {207, 0, 0.33, 1.0}},
    {"line sea_island", kMet, kMet},
    {"sky only", kBlind, kBlind},
    // The ridge is the only skyline in view, no horizon (SPEC section 4: no valid line on a jagged
    // skyline); refused as not straight (8 / 1 false lines before that rule).
    {"photo mountains_meadow", kBlind, kBlind},
    {"line mountains_meadow", kMet, kMet},
    // TODO(issue 13): target median <= 0.3 degree; today 1.30 / 1.30 degree. The detector takes
    // the guard rail for the horizon (1.2 degrees off its roll; the faint land-sky line above is
    // not among its candidates) and alternates with a parallel field edge 55 px below it (both
    // "right" here, within 2 degrees, the photo's offset being unknown). The track keeps the line
    // it holds: 160 right (gated) before the detector was told where the track expects it, 240 /
    // 228 before a fallback line needed the sky above it (the rail has a dark field above it).
    {"photo plain_storm", {222, 0, 1.35, 1.5}, {211, 0, 1.35, 1.5}},
    {"line plain_storm", kMet, kMet},
    {"photo lake_pier_dusk", kMet, kMet},
    {"line lake_pier_dusk", kMet, kMet},
    // The dune crest hides the horizon but at the left edge (SPEC section 4: no valid line on a
    // partial skyline); refused as not straight.
    {"photo desert_dunes", kBlind, kBlind},
    {"line desert_dunes", kMet, kMet},
    // TODO(issue 13): target >= 90 % found, no false line; today 0 right, 4 / 0 false (grass stalks;
    // 5 before min_confidence 0.33).
    {"photo sea_dune_grass", {0, 4, kFree, kFree}, {0, 0, kFree, kFree}},
    {"line sea_dune_grass", kMet, kMet},
    // TODO(issue 13): target >= 90 % found, no false line; today 0 right, 4 / 0 false (a cable).
    {"photo beach_bridge_cables", {0, 4, kFree, kFree}, {0, 0, kFree, kFree}},
    // TODO(issue 13): target no false line (raw); today 175 / 165 right of 180, 1 / 0 false (176
    // raw before min_confidence went from 0.3 to 0.33, which refuses a trial's straight ridge
    // taken across the sea, 15.7 degrees off on 31 of 120 frames, at 0.300-0.314).
    {"line beach_bridge_cables", {175, 1, 0.3, 1.0}, kMet},
    // TODO(issue 13): target >= 90 % found; today none: the limb's curve is refused as not straight
    // (31 / 8 right before that rule).
    {"photo earth_limb_orbit", {0, 0, kFree, kFree}, {0, 0, kFree, kFree}},
    {"line earth_limb_orbit", kMet, kMet},
    {"ground aerial_city_tilted_haze", kBlind, kBlind},
    {"line aerial_city_tilted_haze", kMet, kMet},
    // TODO(issue 13): target >= 90 % found; today 1 / 0 right of 120. A trial's scene: a dark road
    // about 100 px below the horizon (parallel to it, or 6 degrees off) on washed-out ground. The
    // horizon is refused as not_horizon (the smooth road and ground below it are counted as sky
    // under a cable); the road's lower edge, next by score, was then taken for the horizon (118 /
    // 112 false lines of 120) until a fallback line needed the sky above it.
    {"line road below the horizon", {1, 0, 0.3, 1.0}, {0, 0, 0.3, 1.0}},
    {"ground meadow_woods (jpeg)", kBlind, kBlind},
    {"ground textures", kBlind, kBlind},
    // TODO(issue 13): target median <= 0.3, p95 <= 1 degree; today 678 / 650 right of the 720
    // frames with a horizon (94.2 / 90.3 %), no false line, median 0.31 / 0.31, p95 1.38 / 1.37
    // degree (the storm's guard rail, 1.2 degrees off the horizon's roll). Before the track's
    // prior: 600 right (83.3 %), median 0.30, the storm's rail being refused on a third of its
    // frames; 698 / 668 before a fallback line needed the sky above it.
    {"TOTAL plain photos", {678, 0, 0.33, 1.4}, {kTarget, 0, 0.32, 1.4}},
    // TODO(issue 13): no false line (raw); today 1 (on the bridge cables' sky).
    {"TOTAL line composites", {kTarget, 1, 0.3, 1.0}, kMet},
    {"TOTAL no horizon", kBlind, kBlind},
    // TODO(issue 13): target >= 90 % found, no false line; today 0 right of 720, 8 / 0 false (9
    // before min_confidence 0.33).
    {"TOTAL hard photos", {0, 8, kFree, kFree}, {0, 0, kFree, kFree}},
    // TODO(issue 13): target >= 90 % found, no false line, p95 <= 1 degree; today 2294 / 2216 right
    // of 3180, 9 / 0 false, p95 1.30 / 1.30 degrees (the storm's rail lines, 1.2-1.4 degrees off,
    // are the upper tail: 1.28 / 1.17 when 18 more of them were taken as fallbacks). 2295 raw
    // right and 10 false before min_confidence 0.33 (the bridge cables' line above).
    {"TOTAL all with a horizon", {2294, 9, 0.3, 1.31}, {2216, 0, 0.3, 1.31}},
};

void expectSide(const std::string& what, const CorpusScore& s, const SideBound& b) {
  const int right = s.found - (s.false_lines - s.valid_blind);
  if (b.right == kTarget) {
    if (s.visible > 0) {
      EXPECT_GE(right, 0.9 * s.visible) << what << ": right lines on >= 90 % of visible frames";
    }
  } else {
    EXPECT_GE(right, b.right) << what << ": right lines (ratchet)";
  }
  EXPECT_LE(s.false_lines, b.false_lines) << what << ": false lines";
  if (s.found > 0) {
    EXPECT_LE(s.roll_median_deg, b.median_deg) << what << ": roll error median";
    EXPECT_LE(s.roll_p95_deg, b.p95_deg) << what << ": roll error p95";
  }
}

TEST_F(SkylineCorpus, MeetsTheTargetsWhereItDoesAndNeverGetsWorse) {
  std::size_t checked = 0;
  for (const RowBound& b : kBounds) {
    const CorpusRow& r = row(b.row);
    expectSide(std::string(b.row) + " (raw)", r.raw, b.raw);
    expectSide(std::string(b.row) + " (gated)", r.gated, b.gated);
    ++checked;
  }
  // Every row of the table is bounded: a new group must be given its bounds.
  EXPECT_EQ(checked, rows_->size());
}

TEST_F(SkylineCorpus, NoValidLineWhereNoHorizonIsVisible) {
  for (const SequenceRun& run : *runs_) {
    if (run.sequence->horizon_visible) continue;
    int raw = 0, gated = 0;
    for (std::size_t k = 0; k < run.raw.size(); ++k) {
      raw += run.raw[k].valid;
      gated += run.gated[k].valid;
    }
    EXPECT_EQ(raw, 0) << run.sequence->name;
    EXPECT_EQ(gated, 0) << run.sequence->name;
  }
}

// The two runs see the same field: the pipeline's line is the detector's, or, where the track
// expects the horizon elsewhere, another of its candidates that is valid there (from_prior); the
// gate only ever withholds a line (for the first frames, after a jump, or off the tracked
// horizon), never makes one.
TEST_F(SkylineCorpus, TheGateOnlyWithholdsTheDetectorsLinesOrKeepsTheTrackedOne) {
  int kept = 0, kept_false = 0;
  for (const SequenceRun& run : *runs_) {
    ASSERT_EQ(run.raw.size(), run.gated.size());
    int withheld = 0;
    for (std::size_t k = 0; k < run.raw.size(); ++k) {
      const FrameOutcome& r = run.raw[k];
      const FrameOutcome& g = run.gated[k];
      if (g.result.from_prior) {
        // The detector's own line was refused or away from the track: another candidate.
        EXPECT_TRUE(g.valid) << run.sequence->name << " frame " << k;
        EXPECT_TRUE(!r.valid || r.roll_deg != g.roll_deg || r.offset_px != g.offset_px)
            << run.sequence->name << " frame " << k;
        ++kept;
        kept_false += isFalseLine(g) ? 1 : 0;
        continue;
      }
      EXPECT_EQ(r.valid, g.valid || g.unconfirmed || g.off_track) << run.sequence->name << " frame " << k;
      EXPECT_EQ(r.roll_deg, g.roll_deg) << run.sequence->name << " frame " << k;
      EXPECT_EQ(r.offset_px, g.offset_px) << run.sequence->name << " frame " << k;
      withheld += g.unconfirmed;
    }
    // confirm_frames = 3: the first two lines of a sequence are withheld.
    const bool found_first = run.raw.size() > 2 && run.raw[0].valid && run.raw[1].valid;
    if (found_first) {
      EXPECT_GE(withheld, 2) << run.sequence->name;
    }
  }
  std::printf("lines kept on the track where the detector's best was elsewhere: %d (%d false)\n", kept, kept_false);
  EXPECT_EQ(kept_false, 0);
}

}  // namespace
}  // namespace monoalt::test
