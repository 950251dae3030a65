// Forward test corpus: the scenes, their truth, the two runs (raw detector, gated pipeline), the scores.
#include "forward_corpus.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <list>
#include <map>
#include <stdexcept>
#include <utility>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/core/frame.hpp"
#include "monoalt/session/forward_pipeline.hpp"

namespace monoalt::test {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Limits of a correct line (issue 13): beyond them a valid line is a false line.
constexpr double kFalseRoll_deg = 2.0;
constexpr double kFalseOffset_px = 10.0;

std::string dataFile(const std::string& relative) { return std::string(MONOALT_DATA_DIR) + "/" + relative; }

/// Decoded images, the last few kept: the corpus visits one photo's sequences together, and the
/// three textures throughout, so each file is decoded about once without holding every photo.
const cv::Mat& image(const std::string& relative) {
  static std::list<std::pair<std::string, cv::Mat>> cache;
  constexpr std::size_t kKept = 4;
  for (auto it = cache.begin(); it != cache.end(); ++it) {
    if (it->first == relative) {
      cache.splice(cache.begin(), cache, it);
      return cache.front().second;
    }
  }
  cv::Mat img = cv::imread(dataFile(relative), cv::IMREAD_COLOR);
  if (img.empty()) throw std::runtime_error("forward corpus: cannot read " + dataFile(relative));
  cache.emplace_front(relative, std::move(img));
  if (cache.size() > kKept) cache.pop_back();
  return cache.front().second;
}

cv::Rect pixels(const cv::Rect2d& fraction, const cv::Mat& img) {
  const int x0 = static_cast<int>(std::lround(fraction.x * img.cols));
  const int y0 = static_cast<int>(std::lround(fraction.y * img.rows));
  const int x1 = static_cast<int>(std::lround((fraction.x + fraction.width) * img.cols));
  const int y1 = static_cast<int>(std::lround((fraction.y + fraction.height) * img.rows));
  return cv::Rect(x0, y0, std::max(1, x1 - x0), std::max(1, y1 - y0)) & cv::Rect(0, 0, img.cols, img.rows);
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  // Nearest rank: the smallest value with at least p of the values at or below it.
  const auto rank = static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size())));
  return v[std::clamp<std::size_t>(rank, 1, v.size()) - 1];
}

sim::ForwardCameraParams baseCamera(const CorpusOptions& o, std::uint64_t seed) {
  sim::ForwardCameraParams c;  // 640x480, f = 500 px, 29.97 Hz, blur 0.7 px, noise 2
  // Progressive: the pipeline measures the top field, whose rows an interlaced render exposes at
  // the frame time too, so the field it sees is the same and each frame is rendered once.
  c.interlaced = false;
  c.duration_s = o.duration_s;
  c.seed = seed;
  return c;
}

/// Roll swept through +-25 degrees (+-30 with the gust) once per 3 s, pitch +-1 degree: about
/// 90 degree/s at most, under the gate's 150.
sim::AttitudeProfile rolledProfile(double start_utc_s, std::uint64_t seed) {
  return sim::makeAttitudeProfile(start_utc_s, 25.0, 3.0, 1.0, 5.0, seed);
}

/// Pitch +-5 degrees (+-6 with the gust: the horizon moves +-52 px) once per 3 s, roll +-5.
sim::AttitudeProfile shiftedProfile(double start_utc_s, std::uint64_t seed) {
  return sim::makeAttitudeProfile(start_utc_s, 5.0, 4.0, 5.0, 3.0, seed);
}

/// Both at once on the known-line composites: roll +-20 (+-24), pitch +-4 (+-4.8).
sim::AttitudeProfile lineProfile(double start_utc_s, std::uint64_t seed) {
  return sim::makeAttitudeProfile(start_utc_s, 20.0, 3.0, 4.0, 2.5, seed);
}

/// The photo's sky rectangle, padded below to three times its height: the line scene takes the
/// top third of the image it is given as its sky.
cv::Mat skySource(const cv::Mat& photo, const cv::Rect2d& sky) {
  const cv::Mat crop = photo(pixels(sky, photo));
  cv::Mat out;
  cv::copyMakeBorder(crop, out, 0, 2 * crop.rows, 0, 0, cv::BORDER_REPLICATE);
  return out;
}

/// `ground` washed out by haze (halfway to a pale grey), with a dark road (asphalt grey, a white
/// centre line) across its centred square, 12 % of
/// the square's side below its centre (where the line scene puts the horizon: about 100 px below
/// it in the view) and `tilt_deg` off the horizontal.
cv::Mat withRoad(const cv::Mat& ground, double tilt_deg) {
  cv::Mat out;
  cv::addWeighted(ground, 0.5, cv::Mat(ground.size(), ground.type(), cv::Scalar(190, 195, 195)), 0.5, 0.0, out);
  const double side = std::min(out.cols, out.rows);
  const cv::Point2d centre(0.5 * out.cols, 0.5 * out.rows + 0.12 * side);
  const double t = tilt_deg * kPi / 180.0;
  const cv::Point2d along(std::cos(t), -std::sin(t));
  const int width = std::max(2, static_cast<int>(0.05 * side));
  cv::line(out, centre - side * along, centre + side * along, {40, 40, 42}, width, cv::LINE_AA);
  cv::line(out, centre - side * along, centre + side * along, {230, 230, 230}, std::max(1, width / 12), cv::LINE_AA);
  return out;
}

sim::ForwardCameraSimulator makeSimulator(const CorpusSequence& s) {
  const cv::Mat none;
  switch (s.scene) {
    case CorpusScene::photo:
      return sim::ForwardCameraSimulator(sim::HorizonScene::photo, image(s.photo_file), none, s.camera, s.attitude);
    case CorpusScene::line:
      return sim::ForwardCameraSimulator(sim::HorizonScene::line, skySource(image(s.photo_file), s.sky),
                                         std::isfinite(s.road_tilt_deg) ? withRoad(image(s.ground_file), s.road_tilt_deg)
                                                                        : image(s.ground_file),
                                         s.camera, s.attitude);
    case CorpusScene::ground_only:
      return sim::ForwardCameraSimulator(sim::HorizonScene::photo,
                                         s.photo_file.empty() ? image(s.ground_file) : image(s.photo_file), none,
                                         s.camera, s.attitude);
    case CorpusScene::sky_only: {
      const cv::Mat& photo = image(s.photo_file);
      return sim::ForwardCameraSimulator(sim::HorizonScene::photo, photo(pixels(s.sky, photo)).clone(), none,
                                         s.camera, s.attitude);
    }
  }
  throw std::logic_error("forward corpus: unknown scene");
}

FrameOutcome outcome(const CorpusFrame& f, const vision::SkylineResult& r, bool unconfirmed = false,
                     bool off_track = false) {
  FrameOutcome o;
  o.visible = f.horizon_visible;
  o.roll_true_deg = f.roll_true_deg;
  o.offset_true_px = f.offset_true_px;
  o.valid = r.valid;
  o.roll_deg = r.roll_deg;
  o.offset_px = r.horizon_offset_px;
  o.confidence = r.confidence;
  o.status = r.status;
  o.unconfirmed = unconfirmed;
  o.off_track = off_track;
  o.result = r;
  return o;
}

}  // namespace

namespace {
/// Tilt from the horizon's full-resolution rows y0 at column x0 and y1 at x1 (rows grow downwards:
/// a right end higher is a positive roll).
double tiltDeg(double x0, double y0, double x1, double y1) { return -std::atan((y1 - y0) / (x1 - x0)) * 180.0 / kPi; }
}  // namespace

const std::vector<CorpusPhoto>& corpusPhotos() {
  // View centres: the horizon near the centre with sky above it (the mountain photo's sky is its
  // top tenth; the island fills the views of the sea photo up to 0.55, so it is viewed at 0.5). Tilts: the horizon's rows read off zoomed crops of both ends of the photo, where
  // it is a straight line (the sea line beside the island, the treeline top over the lake, the
  // land edge under the storm, the sea line through the grass; the Earth's limb where the views
  // see it, its tangent there). The ridge, the dune crest and the estuary's far shore (flat at
  // its foot, hills on it) are not straight: level assumed. Sky rectangles: looked at, free of
  // ground, grass stalks and the limb; the bridge cables are kept (they are that photo's sky).
  static const std::vector<CorpusPhoto> photos = {
      {"sea_island", "horizon_sea_island_1.jpg", false, true, 0.50, tiltDeg(106, 1643, 5099, 1650),
       0.0, 0.0, 1.0, 0.30},
      {"mountains_meadow", "horizon_mountains_meadow_1.jpg", false, true, 0.20, 0.0, 0.0, 0.0, 1.0, 0.10, true},
      {"plain_storm", "horizon_plain_storm_1.jpg", false, true, 0.60, tiltDeg(100, 773, 1840, 784),
       0.0, 0.0, 1.0, 0.55},
      {"lake_pier_dusk", "horizon_lake_pier_dusk_1.jpg", false, true, 0.45, tiltDeg(175, 1597, 5300, 1612),
       0.0, 0.0, 1.0, 0.38},
      {"desert_dunes", "horizon_desert_dunes_1.jpg", false, true, 0.58, 0.0, 0.0, 0.0, 1.0, 0.50, true},
      {"sea_dune_grass", "horizon_sea_dune_grass_1.jpg", true, true, 0.32, tiltDeg(70, 345, 1610, 325),
       0.72, 0.0, 1.0, 0.12},
      {"beach_bridge_cables", "horizon_beach_bridge_cables_1.jpg", true, true, 0.82, 0.0, 0.0, 0.0, 1.0, 0.70},
      {"earth_limb_orbit", "horizon_earth_limb_orbit_1.jpg", true, true, 0.35, tiltDeg(1700, 1028, 2550, 916),
       0.0, 0.0, 1.0, 0.22},
      // Its top 5-18 % is haze in which sea and sky cannot be told apart; views centred at 55 %
      // see the town, the forest and the roads only.
      {"aerial_city_tilted_haze", "horizon_aerial_city_tilted_haze_1.jpg", true, false, 0.55, 0.0, 0.0, 0.0,
       0.35, 0.08},
  };
  return photos;
}

const char* corpusSceneName(CorpusScene s) {
  switch (s) {
    case CorpusScene::photo: return "photo";
    case CorpusScene::line: return "line";
    case CorpusScene::ground_only: return "ground";
    case CorpusScene::sky_only: return "sky";
  }
  return "?";
}

std::vector<CorpusSequence> forwardCorpus(const CorpusOptions& o) {
  std::vector<CorpusSequence> out;
  std::uint64_t seed = o.seed;
  const auto add = [&](CorpusSequence s) {
    s.camera.start_utc_s = 1780000000.0 + 10.0 * static_cast<double>(out.size());
    s.attitude.start_utc_s = s.camera.start_utc_s;
    if (!s.horizon_visible) s.camera.duration_s = o.blind_duration_s;
    out.push_back(std::move(s));
  };
  const std::vector<std::string> textures = {"aerial_construction_roads_1.jpg", "aerial_farm_road_nir_1.jpg",
                                             "aerial_island_town_1.jpg"};
  for (const CorpusPhoto& p : corpusPhotos()) {
    const std::string file = std::string("horizon/") + p.file;
    const cv::Rect2d sky(p.sky_left, p.sky_top, p.sky_right - p.sky_left, p.sky_bottom - p.sky_top);
    if (p.has_horizon) {
      for (const char* profile : {"rolled", "shifted", "blurred", "noised"}) {
        CorpusSequence s;
        s.name = std::string("photo/") + p.name + "/" + profile;
        s.group = std::string("photo ") + p.name;
        s.scene = CorpusScene::photo;
        s.profile = profile;
        s.hard = p.hard;
        s.horizon_visible = !p.terrain_skyline;
        s.tilt_deg = p.tilt_deg;
        s.photo_file = file;
        s.camera = baseCamera(o, ++seed);
        s.camera.photo_centre_row = p.centre_row;
        const std::string prof = profile;
        s.attitude = prof == "shifted" ? shiftedProfile(0.0, seed) : rolledProfile(0.0, seed);
        if (prof == "blurred") s.camera.blur_sigma_px = 2.5;  // defocus or motion smear
        if (prof == "noised") s.camera.noise_sigma = 10.0;    // low light
        add(std::move(s));
      }
    } else {
      for (const char* profile : {"rolled", "noised"}) {
        CorpusSequence s;
        s.name = std::string("ground/") + p.name + "/" + profile;
        s.group = std::string("ground ") + p.name;
        s.scene = CorpusScene::ground_only;
        s.profile = profile;
        s.hard = p.hard;
        s.horizon_visible = false;
        s.photo_file = file;
        s.camera = baseCamera(o, ++seed);
        s.camera.photo_centre_row = p.centre_row;
        s.attitude = rolledProfile(0.0, seed);
        if (std::string(profile) == "noised") s.camera.noise_sigma = 10.0;
        add(std::move(s));
      }
    }
    for (const std::string& texture : textures) {
      CorpusSequence s;
      s.name = std::string("line/") + p.name + "/" + texture.substr(0, texture.size() - 4);
      s.group = std::string("line ") + p.name;
      s.scene = CorpusScene::line;
      s.profile = "line";
      s.hard = p.hard;
      s.photo_file = file;
      s.ground_file = "textures/" + texture;
      s.sky = sky;
      s.camera = baseCamera(o, ++seed);
      s.attitude = lineProfile(0.0, seed);
      add(std::move(s));
    }
    CorpusSequence s;
    s.name = std::string("sky/") + p.name;
    s.group = "sky only";
    s.scene = CorpusScene::sky_only;
    s.profile = "rolled";
    s.hard = p.hard;
    s.horizon_visible = false;
    s.photo_file = file;
    s.sky = sky;
    s.camera = baseCamera(o, ++seed);
    s.attitude = rolledProfile(0.0, seed);
    add(std::move(s));
  }
  for (const double road_tilt_deg : {0.0, 6.0}) {
    // A new user's scene: a dark road below the horizon, parallel to it or 6 degrees off, its
    // edges stronger than the horizon's (pale haze over washed-out ground).
    for (const std::string& texture : {std::string("aerial_construction_roads_1.jpg")}) {
      CorpusSequence s;
      s.name = "line/road_" + std::to_string(static_cast<int>(road_tilt_deg)) + "deg/" +
               texture.substr(0, texture.size() - 4);
      s.group = "line road below the horizon";
      s.scene = CorpusScene::line;
      s.profile = "line";
      s.photo_file = "horizon/horizon_aerial_city_tilted_haze_1.jpg";
      s.ground_file = "textures/" + texture;
      s.sky = {0.0, 0.0, 0.35, 0.08};
      s.camera = baseCamera(o, ++seed);
      s.attitude = lineProfile(0.0, seed);
      s.road_tilt_deg = road_tilt_deg;
      add(std::move(s));
    }
  }
  {
    // Woods over a meadow, no sky in view (the mountain photo below its ridge), through a lossy
    // codec: the smoothed treeline is nearly straight, with smooth-looking woods above it and
    // rougher grass below (a trial's H.264 forward video gave such a false line at confidence 1).
    CorpusSequence s;
    s.name = "ground/meadow_woods/compressed";
    s.group = "ground meadow_woods (jpeg)";
    s.scene = CorpusScene::ground_only;
    s.profile = "compressed";
    s.horizon_visible = false;
    s.photo_file = "horizon/horizon_mountains_meadow_1.jpg";
    s.camera = baseCamera(o, ++seed);
    s.camera.photo_centre_row = 0.5;
    s.attitude = rolledProfile(0.0, seed);
    s.jpeg_quality = 40;
    add(std::move(s));
  }
  for (const std::string& texture : textures) {
    CorpusSequence s;
    s.name = "ground/" + texture.substr(0, texture.size() - 4);
    s.group = "ground textures";
    s.scene = CorpusScene::ground_only;
    s.profile = "rolled";
    s.horizon_visible = false;
    s.ground_file = "textures/" + texture;
    s.camera = baseCamera(o, ++seed);
    s.attitude = rolledProfile(0.0, seed);
    add(std::move(s));
  }
  return out;
}

CorpusRenderer::CorpusRenderer(const CorpusSequence& sequence)
    : sequence_(sequence), simulator_(makeSimulator(sequence)) {}

CorpusFrame CorpusRenderer::frame(int k) const {
  CorpusFrame f;
  f.index = k;
  f.utc_s = simulator_.frameUtc(k);
  f.image = simulator_.renderFrame(k);
  if (sequence_.jpeg_quality > 0) {
    std::vector<uchar> jpeg;
    cv::imencode(".jpg", f.image, jpeg, {cv::IMWRITE_JPEG_QUALITY, sequence_.jpeg_quality});
    f.image = cv::imdecode(jpeg, cv::IMREAD_COLOR);
  }
  f.horizon_visible = sequence_.horizon_visible;
  // The top field's exposure is the frame time; the truth is the attitude then.
  const sim::ForwardTruthRow t = simulator_.truth(k);
  f.roll_true_deg = f.horizon_visible ? t.roll_true_deg + sequence_.tilt_deg : kNaN;
  f.offset_true_px = f.horizon_visible && sequence_.scene == CorpusScene::line ? t.horizon_offset_true_px : kNaN;
  return f;
}

bool isFalseLine(const FrameOutcome& o) {
  if (!o.valid) return false;
  if (!o.visible) return true;
  if (std::abs(o.roll_deg - o.roll_true_deg) > kFalseRoll_deg) return true;
  return std::isfinite(o.offset_true_px) && std::abs(o.offset_px - o.offset_true_px) > kFalseOffset_px;
}

double CorpusScore::availability() const {
  return visible > 0 ? static_cast<double>(found) / visible : kNaN;
}

CorpusScore scoreOutcomes(const std::vector<FrameOutcome>& outcomes) {
  CorpusScore s;
  std::vector<double> roll, offset;
  for (const FrameOutcome& o : outcomes) {
    ++s.frames;
    if (o.visible) ++s.visible;
    if (o.valid && o.visible) {
      ++s.found;
      roll.push_back(std::abs(o.roll_deg - o.roll_true_deg));
      if (std::isfinite(o.offset_true_px)) offset.push_back(std::abs(o.offset_px - o.offset_true_px));
    }
    if (o.valid && !o.visible) ++s.valid_blind;
    if (isFalseLine(o)) ++s.false_lines;
  }
  s.roll_median_deg = percentile(roll, 0.5);
  s.roll_p95_deg = percentile(roll, 0.95);
  s.offset_median_px = percentile(offset, 0.5);
  return s;
}

std::vector<SequenceRun> runCorpus(const std::vector<CorpusSequence>& corpus, const session::SessionSettings& settings,
                                   const FrameHook& on_frame) {
  using Clock = std::chrono::steady_clock;
  std::vector<SequenceRun> runs;
  for (const CorpusSequence& seq : corpus) {
    SequenceRun run;
    run.sequence = &seq;
    const CorpusRenderer renderer(seq);
    session::ForwardPipeline pipeline(settings);
    const vision::SkylineParams params = pipeline.params();
    vision::SkylineWorkspace workspace;
    for (int k = 0; k < renderer.frameCount(); ++k) {
      const CorpusFrame f = renderer.frame(k);
      // The raw detector on the field the pipeline takes (every other row from its row offset).
      const int offset = static_cast<int>(params.row_offset_px);
      const cv::Mat field = params.row_scale == 2
                                ? cv::Mat(f.image.rows / 2, f.image.cols, f.image.type(),
                                          const_cast<uchar*>(f.image.ptr(offset)), 2 * f.image.step[0])
                                : f.image;
      const auto t0 = Clock::now();
      const vision::SkylineResult raw = vision::detectSkyline(field, params, workspace);
      const auto t1 = Clock::now();
      const session::SkylineSample gated = pipeline.process(core::Frame{f.utc_s, k, f.image});
      const auto t2 = Clock::now();
      run.detect_s += std::chrono::duration<double>(t1 - t0).count();
      run.pipeline_s += std::chrono::duration<double>(t2 - t1).count();
      run.raw.push_back(outcome(f, raw));
      run.gated.push_back(outcome(f, gated.result, gated.unconfirmed, gated.off_track));
      if (on_frame) on_frame(seq, f, run.raw.back(), run.gated.back());
    }
    runs.push_back(std::move(run));
  }
  return runs;
}

std::vector<CorpusRow> corpusRows(const std::vector<SequenceRun>& runs) {
  std::vector<std::string> order;
  std::map<std::string, std::pair<std::vector<FrameOutcome>, std::vector<FrameOutcome>>> groups;
  const auto append = [&](const std::string& name, const SequenceRun& r) {
    if (!groups.count(name)) order.push_back(name);
    auto& g = groups[name];
    g.first.insert(g.first.end(), r.raw.begin(), r.raw.end());
    g.second.insert(g.second.end(), r.gated.begin(), r.gated.end());
  };
  for (const SequenceRun& r : runs) append(r.sequence->group, r);
  for (const SequenceRun& r : runs) {
    const CorpusSequence& s = *r.sequence;
    if (s.scene == CorpusScene::photo) append(s.hard ? "TOTAL hard photos" : "TOTAL plain photos", r);
    if (s.scene == CorpusScene::line) append("TOTAL line composites", r);
    if (!s.horizon_visible) append("TOTAL no horizon", r);
  }
  for (const SequenceRun& r : runs)
    if (r.sequence->horizon_visible) append("TOTAL all with a horizon", r);
  std::vector<CorpusRow> rows;
  for (const std::string& name : order) {
    const auto& g = groups[name];
    rows.push_back({name, scoreOutcomes(g.first), scoreOutcomes(g.second)});
  }
  return rows;
}

std::string formatCorpusTable(const std::vector<CorpusRow>& rows) {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "%-28s %6s %5s | %-38s | %-38s\n", "", "", "", "raw detector (field)",
                "ForwardPipeline (gated)");
  out += line;
  std::snprintf(line, sizeof line, "%-28s %6s %5s | %6s %5s %5s %5s %6s %6s | %6s %5s %5s %5s %6s %6s\n", "row",
                "frames", "vis", "avail", "valid", "false", "blind", "r.med", "r.p95", "avail", "valid", "false",
                "blind", "r.med", "r.p95");
  out += line;
  const auto side = [](const CorpusScore& s) {
    char b[96];
    char avail[16] = "     -";
    if (s.visible > 0) std::snprintf(avail, sizeof avail, "%5.1f%%", 100.0 * s.availability());
    char med[16] = "     -", p95[16] = "     -";
    if (s.found > 0) {
      std::snprintf(med, sizeof med, "%6.2f", s.roll_median_deg);
      std::snprintf(p95, sizeof p95, "%6.2f", s.roll_p95_deg);
    }
    std::snprintf(b, sizeof b, "%s %5d %5d %5d %s %s", avail, s.found + s.valid_blind, s.false_lines, s.valid_blind,
                  med, p95);
    return std::string(b);
  };
  for (const CorpusRow& r : rows) {
    std::snprintf(line, sizeof line, "%-28s %6d %5d | %s | %s\n", r.name.c_str(), r.raw.frames, r.raw.visible,
                  side(r.raw).c_str(), side(r.gated).c_str());
    out += line;
  }
  out +=
      "avail = valid / frames with a visible horizon; false = valid with |roll error| > 2 deg, |offset error| > 10 px "
      "(line composites), or no horizon visible (blind); r.med, r.p95 = |roll error| (deg) over valid frames with a "
      "horizon\n";
  return out;
}

}  // namespace monoalt::test
