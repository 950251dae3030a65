// `monoalt simulate`: renders a synthetic flight bundle from an aerial photograph.
#include <cstdio>
#include <filesystem>
#include <memory>

#include <spdlog/spdlog.h>

#include "cli/commands.hpp"
#include "cli/console_log.hpp"
#include "monoalt/runtime/bundle_writer.hpp"
#include "monoalt/sim/flight.hpp"
#include "monoalt/ui/cv_gui.hpp"

namespace monoalt::cli {

namespace {

struct SimulateArgs {
  std::string texture, out, terrain = "flat", codec = "ffv1";
  sim::TerrainParams terrain_params;
  sim::CameraParams camera;
  sim::FlightParams flight;
  sim::GpsNoiseParams gps;
  bool progressive = false;
  bool quiet = false;
  std::vector<double> dist;
  // Forward camera (present when --horizon is given).
  std::string horizon, forward_scene = "photo";
  sim::ForwardCameraParams forward;
  double forward_delay_s = 0.0137;  ///< the cameras are not synchronised
  // Attitude motion of the aircraft, seen by both cameras; level by default.
  double roll_amplitude_deg = 0.0, roll_period_s = 8.0;
  double pitch_amplitude_deg = 0.0, pitch_period_s = 11.0;
  double yaw_amplitude_deg = 0.0, yaw_period_s = 13.0;
};

int runSimulate(SimulateArgs& a) {
  // OpenCV's JPEG decoder (its pixels make the flight), loaded only here: see ui/cv_gui.hpp.
  // A missing file is said here, in monoalt's words, not by OpenCV's own warning on the way.
  for (const std::string* photo : {&a.texture, &a.horizon}) {
    if (!photo->empty() && !std::filesystem::is_regular_file(*photo)) {
      throw std::runtime_error(*photo + ": cannot read image (no such file)");
    }
  }
  ui::CvGui& images = ui::cvGui("reading the texture and horizon photographs");
  const cv::Mat texture = images.readColourImage(a.texture);
  if (texture.empty()) throw std::runtime_error(a.texture + ": cannot read texture image");
  a.terrain_params.kind = a.terrain == "hills" ? sim::TerrainKind::hills : sim::TerrainKind::flat;
  a.camera.interlaced = !a.progressive;
  for (std::size_t i = 0; i < a.dist.size() && i < a.camera.dist.size(); ++i) a.camera.dist[i] = a.dist[i];
  a.camera.cx_px = (a.camera.width - 1) / 2.0;
  a.camera.cy_px = (a.camera.height - 1) / 2.0;
  if (a.flight.ground_sample_m <= 0.0) {
    // Texture pixels about half an image pixel on the ground: the photo is never magnified much.
    a.flight.ground_sample_m = 0.5 * a.flight.altitude_m / a.camera.focal_length_px;
  }
  a.terrain_params.seed = a.flight.seed;
  a.flight.attitude = sim::makeAttitudeProfile(a.flight.start_utc_s, a.roll_amplitude_deg, a.roll_period_s,
                                               a.pitch_amplitude_deg, a.pitch_period_s, a.flight.seed,
                                               a.yaw_amplitude_deg, a.yaw_period_s);
  const sim::FlightSimulator simulator(texture, a.terrain_params, a.camera, a.flight, a.gps);
  runtime::BundleWriteOptions opt;
  opt.dir = a.out;
  opt.codec = a.codec == "h264" ? runtime::VideoCodec::h264
              : a.codec == "mjpeg" ? runtime::VideoCodec::mjpeg
                                   : runtime::VideoCodec::ffv1;
  if (!a.quiet) {
    opt.progress = [](int done, int total) {
      if (done % 30 == 0 || done == total) std::fprintf(stderr, "\rmonoalt: simulate: frame %d/%d", done, total);
      if (done == total) std::fputc('\n', stderr);
    };
  }
  std::unique_ptr<sim::ForwardCameraSimulator> forward;
  if (!a.horizon.empty()) {
    const cv::Mat photo = images.readColourImage(a.horizon);
    if (photo.empty()) throw std::runtime_error(a.horizon + ": cannot read horizon photograph");
    a.forward.start_utc_s = a.flight.start_utc_s + a.forward_delay_s;
    a.forward.duration_s = a.flight.duration_s;
    a.forward.frame_rate_hz = a.flight.frame_rate_hz;
    a.forward.interlaced = !a.progressive;
    a.forward.seed = a.flight.seed;
    forward = std::make_unique<sim::ForwardCameraSimulator>(
        a.forward_scene == "line" ? sim::HorizonScene::line : sim::HorizonScene::photo, photo, texture, a.forward,
        a.flight.attitude);
    opt.forward = forward.get();
  }
  const std::vector<std::string> removed = runtime::writeSimulatedBundle(simulator, a.camera, opt);
  if (!removed.empty()) {
    std::string names;
    for (const std::string& n : removed) names += (names.empty() ? "" : ", ") + n;
    spdlog::warn("{}: removed {} of an earlier flight (this one has no forward camera)", a.out, names);
  }
  if (!a.quiet) spdlog::info("wrote {} ({} frames)", a.out, simulator.frameCount());
  return 0;
}

}  // namespace

void addSimulate(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<SimulateArgs>();
  CLI::App* sub = app.add_subcommand("simulate", "Render a synthetic flight bundle (video, NMEA, truth)");
  sub->add_option("--texture", args->texture, "Aerial photograph laid on the ground, north up")->required();
  sub->add_option("--out", args->out, "Flight bundle directory to write")->required();
  sub->add_option("--altitude", args->flight.altitude_m, "Camera height above the datum, m")
      ->capture_default_str()->check(CLI::Range(1.0, 1000.0));
  sub->add_option("--speed", args->flight.speed_mps, "Mean ground speed, m/s")->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  sub->add_option("--speed-wobble", args->flight.speed_wobble_mps, "Speed variation amplitude, m/s")
      ->capture_default_str()->check(CLI::Range(0.0, 20.0));
  sub->add_option("--speed-end", args->flight.speed_end_mps,
                  "Ground speed at the end, m/s: a smooth ramp from --speed over the flight (default: none)")
      ->check(CLI::Range(0.0, 100.0));
  sub->add_option("--turn-rate", args->flight.turn_rate_deg_s,
                  "Heading change, degrees per second, clockwise positive (a flat turn)")
      ->capture_default_str()->check(CLI::Range(-90.0, 90.0));
  sub->add_option("--heading", args->flight.heading_deg, "Nose direction, degrees true")->capture_default_str();
  sub->add_option("--crab", args->flight.crab_deg, "Track minus heading, degrees (positive: track right of nose)")
      ->capture_default_str()->check(CLI::Range(-60.0, 60.0));
  sub->add_option("--duration", args->flight.duration_s, "Flight length, s")->capture_default_str()
      ->check(CLI::Range(0.05, 3600.0));
  sub->add_option("--terrain", args->terrain, "flat or hills")->capture_default_str()
      ->check(CLI::IsMember({"flat", "hills"}));
  sub->add_option("--hill-amplitude", args->terrain_params.amplitude_m, "Hill height, m")->capture_default_str();
  sub->add_option("--hill-wavelength", args->terrain_params.wavelength_m, "Hill wavelength, m")
      ->capture_default_str();
  sub->add_option("--focal", args->camera.focal_length_px, "Focal length, frame pixels")->capture_default_str()
      ->check(CLI::Range(10.0, 1e5));
  sub->add_option("--width", args->camera.width, "Frame width, pixels")->capture_default_str();
  sub->add_option("--height", args->camera.height, "Frame height, pixels")->capture_default_str();
  sub->add_flag("--progressive", args->progressive, "Progressive camera (no interlacing)");
  sub->add_option("--dist-coeffs", args->dist,
                  "Lens distortion K1,K2[,P1,P2[,K3]] (OpenCV's model, flat terrain; written to flight.yaml)")
      ->delimiter(',')->expected(1, 5);
  sub->add_option("--noise", args->camera.noise_sigma, "Sensor noise sigma, grey levels")->capture_default_str();
  sub->add_option("--blur", args->camera.blur_sigma_px, "Optics blur sigma, pixels")->capture_default_str();
  sub->add_option("--gsd", args->flight.ground_sample_m, "Texture metres per pixel (0: half an image pixel)")
      ->default_val(0.0);
  sub->add_option("--gps-drift", args->gps.drift_sigma_m, "GPS slow position wander sigma, m")->capture_default_str();
  sub->add_option("--gps-speed-sigma", args->gps.speed_sigma_mps, "GPS Doppler speed noise, m/s")
      ->capture_default_str();
  sub->add_option("--gps-speed-latency", args->gps.speed_latency_s,
                  "GPS speed and course are this old at their fix time, s")
      ->capture_default_str()->check(CLI::Range(0.0, 2.0));
  sub->add_option("--seed", args->flight.seed, "Random seed")->capture_default_str();
  sub->add_option("--codec", args->codec, "ffv1 (lossless, for measuring the pipeline), h264 (x264 CRF 23: small files, about "
                  "0.3 Mbit/s on simulated scenes, which smooths the ground's texture and costs the "
                  "altitude 1-2 % median) or mjpeg (a capture card's software, about 6 Mbit/s)")->capture_default_str()
      ->check(CLI::IsMember({"ffv1", "h264", "mjpeg"}));
  sub->add_option("--horizon", args->horizon,
                  "Landscape photograph for a forward camera (sky above, ground below); none: no forward camera");
  sub->add_option("--forward-scene", args->forward_scene,
                  "photo: the photograph rotated by the attitude (roll truth); line: its sky above the ground "
                  "texture along an exactly known line (roll and offset truth)")
      ->capture_default_str()->check(CLI::IsMember({"photo", "line"}));
  sub->add_option("--horizon-row", args->forward.photo_centre_row,
                  "photo scene: row of the photograph at the view centre when level, fraction of its height "
                  "from the top; the row the photo's horizon lies on puts it at the centre. The photo is "
                  "scaled so that the largest circle about that point within it covers the view at any roll "
                  "and 8 degrees of pitch: a row near the top or bottom zooms in")
      ->capture_default_str()->check(CLI::Range(0.05, 0.95));
  sub->add_option("--forward-focal", args->forward.focal_length_px, "Forward camera focal length, frame pixels")
      ->capture_default_str()->check(CLI::Range(10.0, 1e5));
  sub->add_option("--forward-delay", args->forward_delay_s, "Forward frame times after the downward ones, s")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  sub->add_option("--roll-amplitude", args->roll_amplitude_deg,
                  "Roll motion amplitude, degrees (both cameras; plus a gust term of a fifth of it)")
      ->capture_default_str()->check(CLI::Range(0.0, 60.0));
  sub->add_option("--roll-period", args->roll_period_s, "Roll motion period, s")->capture_default_str()
      ->check(CLI::Range(0.1, 3600.0));
  sub->add_option("--pitch-amplitude", args->pitch_amplitude_deg, "Pitch motion amplitude, degrees")
      ->capture_default_str()->check(CLI::Range(0.0, 8.0));
  sub->add_option("--pitch-period", args->pitch_period_s, "Pitch motion period, s")->capture_default_str()
      ->check(CLI::Range(0.1, 3600.0));
  sub->add_option("--yaw-amplitude", args->yaw_amplitude_deg, "Yaw motion amplitude, degrees (about the heading)")
      ->capture_default_str()->check(CLI::Range(0.0, 30.0));
  sub->add_option("--yaw-period", args->yaw_period_s, "Yaw motion period, s")->capture_default_str()
      ->check(CLI::Range(0.1, 3600.0));
  sub->add_flag("--quiet", args->quiet, "No progress output (warnings and errors are still shown)");
  sub->footer(kExitCodesHelp);
  sub->callback([args, &commands] { commands.run = [args] { return runSimulate(*args); }; });
}

}  // namespace monoalt::cli
