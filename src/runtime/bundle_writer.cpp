// Simulated flight -> bundle files.
#include "monoalt/runtime/bundle_writer.hpp"

#include <algorithm>

#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "monoalt/capture/media_writer.hpp"
#include "monoalt/runtime/telemetry.hpp"

namespace monoalt::runtime {
namespace fs = std::filesystem;

namespace {

void writeText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) throw std::runtime_error(path + ": cannot write");
}

double frameRate(double t0, double t1) { return t1 > t0 ? 1.0 / (t1 - t0) : 30000.0 / 1001.0; }

std::string cameraYaml(const char* name, int width, int height, bool interlaced, double focal_length_px,
                       double cx_px, double cy_px) {
  char yaml[320];
  std::snprintf(yaml, sizeof yaml,
                "%s:\n  width: %d\n  height: %d\n  interlaced: %s\n  field: top\n  focal_length_px: %.6f\n"
                "  principal_point_px: [%.3f, %.3f]\n",
                name, width, height, interlaced ? "true" : "false", focal_length_px, cx_px, cy_px);
  return yaml;
}

}  // namespace

std::vector<std::string> writeSimulatedBundle(const sim::FlightSimulator& sim, const sim::CameraParams& camera,
                                              const BundleWriteOptions& options) {
  fs::create_directories(options.dir);
  const sim::ForwardCameraSimulator* forward = options.forward;
  // A forward camera left from an earlier flight in this directory would be replayed against
  // this one's downward video: a roll this flight never had compensated.
  std::vector<std::string> removed;
  if (!forward) {
    for (const char* name : {"forward.mkv", "forward.csv", "forward_truth.csv"}) {
      std::error_code ec;
      if (fs::remove(options.dir + "/" + name, ec)) removed.emplace_back(name);
      if (ec) throw std::runtime_error(options.dir + "/" + name + ": cannot remove: " + ec.message());
    }
  }
  const int down_frames = sim.frameCount();
  const int total_frames = down_frames + (forward ? forward->frameCount() : 0);
  capture::VideoFileWriter video(options.dir + "/down.mkv", options.codec,
                                 sim.frameCount() > 1 ? frameRate(sim.frameUtc(0), sim.frameUtc(1)) : 0.0,
                                 {camera.width, camera.height}, true);
  CsvFile frames(options.dir + "/down.csv", "frame,utc");
  CsvFile truth(options.dir + "/truth.csv",
                "frame,utc,altitude_true_m,speed_true_mps,direction_true_deg,disparity_true_px,height_true_m,"
                "roll_true_deg,pitch_true_deg,yaw_true_deg,roll_rate_true_deg_s,pitch_rate_true_deg_s,"
                "yaw_rate_true_deg_s,rotation_u_px,rotation_v_px");
  for (int k = 0; k < down_frames; ++k) {
    video.write(sim.renderFrame(k));
    frames.writeLine(std::to_string(k) + "," + formatValue(sim.frameUtc(k), 6));
    const sim::TruthRow t = sim.truth(k);
    std::string row = std::to_string(k);
    for (const double v : {t.utc_s, t.altitude_true_m, t.speed_true_mps, t.direction_true_deg, t.disparity_true_px,
                           t.height_true_m}) {
      row += ',';
      row += formatValue(v, 6);
    }
    // Attitude and rotation are NaN for frame 0 like the rest: there is no pair.
    const bool pair = k > 0;
    for (const double v : {t.roll_true_deg, t.pitch_true_deg, t.yaw_true_deg, t.roll_rate_true_deg_s,
                           t.pitch_rate_true_deg_s, t.yaw_rate_true_deg_s, t.rotation_u_px, t.rotation_v_px}) {
      row += ',';
      row += formatValue(pair ? v : core::kNaN, 6);
    }
    truth.writeLine(row);
    if (options.progress) options.progress(k + 1, total_frames);
  }
  video.finish();
  std::string yaml = "# Cameras of this simulated session (a config fragment; SPEC section 8).\n" +
                     cameraYaml("down", camera.width, camera.height, camera.interlaced, camera.focal_length_px,
                                camera.cx_px, camera.cy_px);
  if (std::any_of(camera.dist.begin(), camera.dist.end(), [](double c) { return c != 0.0; })) {
    // The lens the frames were rendered through, as monoalt calibrate would measure it.
    char line[160];
    std::snprintf(line, sizeof line, "down.dist_coeffs: [%.9g, %.9g, %.9g, %.9g, %.9g]\n", camera.dist[0],
                  camera.dist[1], camera.dist[2], camera.dist[3], camera.dist[4]);
    yaml += line;
  }
  if (forward) {
    const sim::ForwardCameraParams& fc = forward->camera();
    capture::VideoFileWriter fwd(options.dir + "/forward.mkv", options.codec,
                                 forward->frameCount() > 1 ? frameRate(forward->frameUtc(0), forward->frameUtc(1)) : 0.0,
                                 {fc.width, fc.height}, true);
    CsvFile fwd_frames(options.dir + "/forward.csv", "frame,utc");
    CsvFile fwd_truth(options.dir + "/forward_truth.csv", "frame,utc,roll_true_deg,horizon_offset_true_px");
    for (int k = 0; k < forward->frameCount(); ++k) {
      fwd.write(forward->renderFrame(k));
      fwd_frames.writeLine(std::to_string(k) + "," + formatValue(forward->frameUtc(k), 6));
      const sim::ForwardTruthRow t = forward->truth(k);
      fwd_truth.writeLine(std::to_string(k) + "," + formatValue(t.utc_s, 6) + "," + formatValue(t.roll_true_deg, 6) +
                          "," + formatValue(t.horizon_offset_true_px, 6));
      if (options.progress) options.progress(down_frames + k + 1, total_frames);
    }
    fwd.finish();
    yaml += cameraYaml("forward", fc.width, fc.height, fc.interlaced, fc.focal_length_px, (fc.width - 1) / 2.0,
                       (fc.height - 1) / 2.0);
  }
  writeText(options.dir + "/gps.nmea", sim.nmeaLog());
  writeText(options.dir + "/flight.yaml", yaml);
  return removed;
}

}  // namespace monoalt::runtime
