// Writes a simulated flight as a flight bundle (SPEC section 8): video, frames CSV, NMEA log,
// flight.yaml and truth.csv, and the forward camera's files when there is one.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "monoalt/capture/media_writer.hpp"
#include "monoalt/sim/flight.hpp"
#include "monoalt/sim/forward_camera.hpp"

namespace monoalt::runtime {

using capture::VideoCodec;

struct BundleWriteOptions {
  std::string dir;
  VideoCodec codec = VideoCodec::ffv1;
  std::function<void(int, int)> progress;  ///< (frames written, total), over both cameras
  /// The forward camera, when the session has one: forward.mkv, forward.csv, forward_truth.csv.
  const sim::ForwardCameraSimulator* forward = nullptr;
};

/// Renders every frame and writes the bundle. Throws std::runtime_error naming the file on failure.
/// Into a directory that holds an earlier bundle, the forward camera's files this session does not
/// write (it has none) are removed, so that no flight mixes two: their names are returned.
std::vector<std::string> writeSimulatedBundle(const sim::FlightSimulator& sim, const sim::CameraParams& camera,
                                              const BundleWriteOptions& options);

}  // namespace monoalt::runtime
