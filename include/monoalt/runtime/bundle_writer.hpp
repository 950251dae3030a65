// Writes a simulated flight as a flight bundle (SPEC section 8): video, frames CSV, NMEA log,
// flight.yaml and truth.csv.
#pragma once

#include <functional>
#include <string>

#include "monoalt/sim/flight.hpp"

namespace monoalt::runtime {

enum class VideoCodec { ffv1, h264, mjpeg };

struct BundleWriteOptions {
  std::string dir;
  VideoCodec codec = VideoCodec::ffv1;
  std::function<void(int, int)> progress;  ///< (frames written, total)
};

/// Renders every frame and writes the bundle. Throws std::runtime_error naming the file on failure.
void writeSimulatedBundle(const sim::FlightSimulator& sim, const sim::CameraParams& camera,
                          const BundleWriteOptions& options);

}  // namespace monoalt::runtime
