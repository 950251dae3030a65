// The forward test corpus of issue 13 (item 6): every shared landscape photograph rolled, shifted,
// blurred and noised along attitude profiles, known-line composites of their skies over every
// aerial texture, and views with no horizon at all, each frame with its truth; and the scorer
// (availability, false lines, roll error) for the raw skyline detector and the gated pipeline.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "monoalt/session/settings.hpp"
#include "monoalt/sim/forward_camera.hpp"
#include "monoalt/vision/skyline.hpp"

namespace monoalt::test {

/// One shared landscape photograph of data/horizon/ and how the corpus views it. Fractions are of
/// the photo's width or height, from its top-left corner.
struct CorpusPhoto {
  const char* name;  ///< short name used in the tables ("sea_island")
  const char* file;  ///< file in data/horizon/
  bool hard;         ///< one of the four hard cases of data/SOURCES.md
  /// false: the views of this photo hold no horizon (the oblique aerial view, centred below its
  /// hazy top): any valid line on them is a false line.
  bool has_horizon;
  double centre_row;  ///< the photo row at the view centre when level (ForwardCameraParams)
  /// The photo's own tilt (degrees, the roll convention: right end higher is positive), added to
  /// the applied roll for the roll truth. Estimated once by eye, without the detector: the
  /// horizon's row at two columns far apart in the full-resolution photo (corpusPhotos() gives
  /// them); 0 where there is no straight horizon to measure (level assumed).
  double tilt_deg;
  /// Clean sky (chosen by eye): the sky of the known-line composites and the sky-only views.
  double sky_left, sky_top, sky_right, sky_bottom;
  /// The skyline in view is terrain, not the horizon (a jagged ridge, a dune crest hiding it but
  /// at one edge): SPEC section 4 wants no valid line on it ("a jagged or partial skyline that is
  /// not the horizon"), so the photo's views count as views without a horizon.
  bool terrain_skyline = false;
};
const std::vector<CorpusPhoto>& corpusPhotos();

enum class CorpusScene {
  photo,        ///< the landscape photo rolled and shifted: roll truth (applied + the photo's tilt)
  line,         ///< the photo's sky over an aerial texture along an exact line: roll and offset truth
  ground_only,  ///< an aerial texture (or the oblique aerial photo): no horizon
  sky_only      ///< the sky part of a photo: no horizon
};
const char* corpusSceneName(CorpusScene s);

/// One sequence: a scene, a camera and an attitude profile.
struct CorpusSequence {
  std::string name;     ///< "photo/sea_island/rolled"
  std::string group;    ///< the table row it is summed into ("photo sea_island")
  CorpusScene scene = CorpusScene::photo;
  std::string profile;  ///< rolled | shifted | blurred | noised | line
  bool hard = false;    ///< from a hard-case photo
  bool horizon_visible = true;
  double tilt_deg = 0.0;  ///< added to the applied roll for the roll truth (photo scenes)
  std::string photo_file, ground_file;  ///< data/horizon/..., data/textures/... ("" if unused)
  cv::Rect2d sky;       ///< photo fractions used as the sky (line and sky-only scenes)
  sim::ForwardCameraParams camera;
  sim::AttitudeProfile attitude;
  /// Over 0: each frame through JPEG at this quality, as a lossy capture or video codec leaves it
  /// (blocks, fine texture smoothed away).
  int jpeg_quality = 0;
  /// Line scenes: a dark road painted on the ground, this many degrees off the horizon's roll,
  /// about 100 px below it (NaN: none). A strong straight edge below a fainter horizon.
  double road_tilt_deg = std::numeric_limits<double>::quiet_NaN();
};

struct CorpusOptions {
  /// Per sequence with a horizon (60 frames at 29.97 Hz: the rolled profile sweeps +25 to -22
  /// degrees), and per sequence without one. Rendering costs most of the run (about 5 ms a frame).
  double duration_s = 2.0;
  double blind_duration_s = 1.0;
  std::uint64_t seed = 13;
};

/// The whole corpus: photo sequences (rolled, shifted, blurred, noised) of every photo, line
/// composites of every photo's sky over every texture, ground-only and sky-only sequences.
std::vector<CorpusSequence> forwardCorpus(const CorpusOptions& options = {});

/// One rendered frame and its truth.
struct CorpusFrame {
  int index = 0;
  double utc_s = 0.0;
  cv::Mat image;  ///< 640x480 BGR, progressive: its top field is what an interlaced camera gives
  bool horizon_visible = true;
  double roll_true_deg = 0.0;   ///< NaN when no horizon is visible
  double offset_true_px = 0.0;  ///< NaN when not known exactly (photos) or not visible
};

/// Renders a sequence's frames with the project's forward camera simulator. Decoded photos are
/// cached across sequences (one process: not thread-safe).
class CorpusRenderer {
public:
  explicit CorpusRenderer(const CorpusSequence& sequence);
  [[nodiscard]] int frameCount() const { return simulator_.frameCount(); }
  [[nodiscard]] CorpusFrame frame(int k) const;

private:
  CorpusSequence sequence_;
  sim::ForwardCameraSimulator simulator_;
};

/// One frame's outcome against the truth.
struct FrameOutcome {
  bool visible = true;
  double roll_true_deg = 0.0, offset_true_px = 0.0;  ///< NaN: not known
  bool valid = false;
  double roll_deg = 0.0, offset_px = 0.0, confidence = 0.0;
  vision::SkylineStatus status = vision::SkylineStatus::bad_input;
  bool unconfirmed = false;  ///< gated: the detector's line not (yet) confirmed by the gate
  bool off_track = false;    ///< gated: the detector's line refused, far from the tracked horizon
  vision::SkylineResult result;  ///< the detector's whole result (diagnostics)
};

/// A valid line that is wrong: roll off by more than 2 degrees, or offset (where known) by more
/// than 10 px, or any line at all where no horizon is visible.
bool isFalseLine(const FrameOutcome& o);

struct CorpusScore {
  int frames = 0;
  int visible = 0;        ///< frames with a visible horizon
  int found = 0;          ///< valid frames among those
  int valid_blind = 0;    ///< valid frames where no horizon is visible (all false lines)
  int false_lines = 0;    ///< isFalseLine
  double roll_median_deg = 0.0, roll_p95_deg = 0.0;  ///< |roll error| over found frames (NaN if none)
  double offset_median_px = 0.0;  ///< |offset error| over found frames with a known offset (NaN if none)
  [[nodiscard]] double availability() const;  ///< found / visible (NaN if nothing visible)
};
CorpusScore scoreOutcomes(const std::vector<FrameOutcome>& outcomes);

/// A sequence's outcomes through the raw detector and through the ForwardPipeline.
struct SequenceRun {
  const CorpusSequence* sequence = nullptr;
  std::vector<FrameOutcome> raw, gated;
  double detect_s = 0.0, pipeline_s = 0.0;  ///< summed processing time (not rendering)
};

/// Runs every sequence, frames in order: the raw detector (vision::detectSkyline on the field the
/// pipeline takes, with its parameters) and a fresh session::ForwardPipeline per sequence (so its
/// persistence gate acts). `on_frame` (optional) sees each frame and both outcomes.
using FrameHook = std::function<void(const CorpusSequence&, const CorpusFrame&, const FrameOutcome& raw,
                                     const FrameOutcome& gated)>;
std::vector<SequenceRun> runCorpus(const std::vector<CorpusSequence>& corpus, const session::SessionSettings& settings,
                                   const FrameHook& on_frame = {});

/// A table row: a name and the sequences summed into it.
struct CorpusRow {
  std::string name;
  CorpusScore raw, gated;
};
/// Per group (in corpus order), then the totals: "plain photos", "hard photos", "line composites",
/// "no horizon", "all with a horizon".
std::vector<CorpusRow> corpusRows(const std::vector<SequenceRun>& runs);
/// The rows as a fixed-width text table (raw detector | gated pipeline).
std::string formatCorpusTable(const std::vector<CorpusRow>& rows);

}  // namespace monoalt::test
