// `monoalt simulate`: renders a synthetic flight bundle from an aerial photograph.
#include <cstdio>
#include <memory>

#include <opencv2/imgcodecs.hpp>
#include <spdlog/spdlog.h>

#include "cli/commands.hpp"
#include "monoalt/runtime/bundle_writer.hpp"
#include "monoalt/sim/flight.hpp"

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
};

int runSimulate(SimulateArgs& a) {
  const cv::Mat texture = cv::imread(a.texture, cv::IMREAD_COLOR);
  if (texture.empty()) throw std::runtime_error(a.texture + ": cannot read texture image");
  a.terrain_params.kind = a.terrain == "hills" ? sim::TerrainKind::hills : sim::TerrainKind::flat;
  a.camera.interlaced = !a.progressive;
  a.camera.cx_px = (a.camera.width - 1) / 2.0;
  a.camera.cy_px = (a.camera.height - 1) / 2.0;
  if (a.flight.ground_sample_m <= 0.0) {
    // Texture pixels about half an image pixel on the ground: the photo is never magnified much.
    a.flight.ground_sample_m = 0.5 * a.flight.altitude_m / a.camera.focal_length_px;
  }
  a.terrain_params.seed = a.flight.seed;
  const sim::FlightSimulator simulator(texture, a.terrain_params, a.camera, a.flight, a.gps);
  runtime::BundleWriteOptions opt;
  opt.dir = a.out;
  opt.codec = a.codec == "h264" ? runtime::VideoCodec::h264
              : a.codec == "mjpeg" ? runtime::VideoCodec::mjpeg
                                   : runtime::VideoCodec::ffv1;
  if (!a.quiet) {
    opt.progress = [](int done, int total) {
      if (done % 30 == 0 || done == total) std::fprintf(stderr, "\rsimulate: frame %d/%d", done, total);
      if (done == total) std::fputc('\n', stderr);
    };
  }
  runtime::writeSimulatedBundle(simulator, a.camera, opt);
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
  sub->add_option("--noise", args->camera.noise_sigma, "Sensor noise sigma, grey levels")->capture_default_str();
  sub->add_option("--blur", args->camera.blur_sigma_px, "Optics blur sigma, pixels")->capture_default_str();
  sub->add_option("--gsd", args->flight.ground_sample_m, "Texture metres per pixel (0: half an image pixel)")
      ->default_val(0.0);
  sub->add_option("--gps-drift", args->gps.drift_sigma_m, "GPS slow position wander sigma, m")->capture_default_str();
  sub->add_option("--gps-speed-sigma", args->gps.speed_sigma_mps, "GPS Doppler speed noise, m/s")
      ->capture_default_str();
  sub->add_option("--seed", args->flight.seed, "Random seed")->capture_default_str();
  sub->add_option("--codec", args->codec, "ffv1 (lossless), h264 or mjpeg")->capture_default_str()
      ->check(CLI::IsMember({"ffv1", "h264", "mjpeg"}));
  sub->add_flag("--quiet", args->quiet, "No progress output");
  sub->callback([args, &commands] { commands.run = [args] { return runSimulate(*args); }; });
}

}  // namespace monoalt::cli
