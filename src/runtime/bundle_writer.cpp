// Simulated flight -> bundle files.
#include "monoalt/runtime/bundle_writer.hpp"

#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <opencv2/videoio.hpp>

#include "monoalt/runtime/telemetry.hpp"

namespace monoalt::runtime {
namespace fs = std::filesystem;

namespace {

int fourcc(VideoCodec c) {
  switch (c) {
    case VideoCodec::ffv1: return cv::VideoWriter::fourcc('F', 'F', 'V', '1');
    case VideoCodec::h264: return cv::VideoWriter::fourcc('a', 'v', 'c', '1');
    case VideoCodec::mjpeg: return cv::VideoWriter::fourcc('M', 'J', 'P', 'G');
  }
  return 0;
}

void writeText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) throw std::runtime_error(path + ": cannot write");
}

}  // namespace

void writeSimulatedBundle(const sim::FlightSimulator& sim, const sim::CameraParams& camera,
                          const BundleWriteOptions& options) {
  fs::create_directories(options.dir);
  const std::string video_path = options.dir + "/down.mkv";
  cv::VideoWriter video;
  const double fps = sim.frameCount() > 1 ? 1.0 / (sim.frameUtc(1) - sim.frameUtc(0)) : 30000.0 / 1001.0;
  if (!video.open(video_path, cv::CAP_FFMPEG, fourcc(options.codec), fps, cv::Size(camera.width, camera.height),
                  true)) {
    throw std::runtime_error(video_path + ": cannot open a video writer for this codec");
  }
  CsvFile frames(options.dir + "/down.csv", "frame,utc");
  CsvFile truth(options.dir + "/truth.csv",
                "frame,utc,altitude_true_m,speed_true_mps,direction_true_deg,disparity_true_px");
  for (int k = 0; k < sim.frameCount(); ++k) {
    video.write(sim.renderFrame(k));
    frames.writeLine(std::to_string(k) + "," + formatValue(sim.frameUtc(k), 6));
    const sim::TruthRow t = sim.truth(k);
    truth.writeLine(std::to_string(k) + "," + formatValue(t.utc_s, 6) + "," + formatValue(t.altitude_true_m, 6) +
                    "," + formatValue(t.speed_true_mps, 6) + "," + formatValue(t.direction_true_deg, 6) + "," +
                    formatValue(t.disparity_true_px, 6));
    if (options.progress) options.progress(k + 1, sim.frameCount());
  }
  video.release();
  writeText(options.dir + "/gps.nmea", sim.nmeaLog());
  char yaml[512];
  std::snprintf(yaml, sizeof yaml,
                "# Camera of this simulated session (a config fragment; SPEC section 8).\n"
                "down:\n  width: %d\n  height: %d\n  interlaced: %s\n  field: top\n  focal_length_px: %.6f\n"
                "  principal_point_px: [%.3f, %.3f]\n",
                camera.width, camera.height, camera.interlaced ? "true" : "false", camera.focal_length_px,
                camera.cx_px, camera.cy_px);
  writeText(options.dir + "/flight.yaml", yaml);
}

}  // namespace monoalt::runtime
