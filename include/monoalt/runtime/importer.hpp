// `monoalt import`: a flight bundle (SPEC section 8) from ordinary recordings: a downward video
// (and a forward one) that any FFmpeg build reads, and the NMEA log recorded beside them.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "monoalt/capture/field_order.hpp"
#include "monoalt/capture/frame_timing.hpp"

namespace monoalt::runtime {

struct ImportOptions {
  std::string down_video;
  std::string forward_video;  ///< empty: no forward camera
  std::string nmea_log;
  std::string out_dir;        ///< created; must not hold a bundle already
  /// UTC of the downward video's first picture (ISO 8601 or seconds since 1970); empty: the
  /// container's creation time, else the log's first dated fix.
  std::string start_utc;
  std::string config;  ///< a config file that becomes the bundle's flight.yaml; empty: none
  std::function<void(std::size_t)> progress;  ///< pictures read so far, over both videos
};

/// How one video became a stream of the bundle.
struct StreamImport {
  std::string video;        ///< the input file
  std::string codec;        ///< its decoder, e.g. "mjpeg"
  int width = 0;
  int height = 0;
  double start_utc_s = 0.0;
  std::string start_from;   ///< where start_utc_s came from, for the summary
  capture::FrameTimingStats timing;
  double first_utc_s = 0.0;
  double last_utc_s = 0.0;
  capture::VideoFieldOrder declared = capture::VideoFieldOrder::unknown;  ///< what the file says
  capture::FieldOrderEstimate detected;                          ///< what its motion says
  capture::VideoFieldOrder used = capture::VideoFieldOrder::top_first;     ///< what flight.yaml says
  std::string field_order_from;  ///< "the config", "the video's motion", "the container", "the default"
};

struct ImportReport {
  StreamImport down;
  bool has_forward = false;
  StreamImport forward;
  std::size_t gps_fixes = 0;
  std::vector<std::string> warnings;  ///< one line each, already said through the log too
};

/// Writes OUT_DIR/{down.mkv,down.csv,gps.nmea,flight.yaml} (and forward.mkv, forward.csv): the
/// pictures re-encoded losslessly (FFV1) as replay would decode the input, a repeated picture left
/// out, the frame times from the container's timestamps. Throws ConfigError for a bad option or
/// config (exit 2), std::runtime_error with one line naming the file otherwise, among them a log
/// that does not overlap the video in time; what it wrote is then removed.
ImportReport importRecording(const ImportOptions& options);

}  // namespace monoalt::runtime
