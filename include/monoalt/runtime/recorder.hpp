// Records a live session as a flight bundle (SPEC section 8): each camera's video (a lossless codec,
// FFVHuff by default, so replay sees the very pixels the pipeline saw) with its frames CSV, the raw NMEA, flight.yaml;
// and, beyond the bundle, what the daemon computed from them: live/altitude.csv and
// live/skyline.csv in replay's own columns, so that diffing them with a replay shows where the two
// part (live holds the newest GPS fix's speed, replay interpolates between the fixes around a pair).
#pragma once

#include <memory>
#include <string>

#include "monoalt/altitude/estimator.hpp"
#include "monoalt/capture/media_writer.hpp"
#include "monoalt/core/frame.hpp"
#include "monoalt/mavlink/messages.hpp"
#include "monoalt/session/forward_pipeline.hpp"

namespace monoalt::runtime {

/// `--record DIR` with each "{utc}" replaced by the UTC time `utc_s` as 20260528T100203Z (to the
/// second), so that a service started again with the same command line records somewhere new.
[[nodiscard]] std::string expandRecordDir(const std::string& pattern, double utc_s);

class Recorder {
public:
  /// Creates `dir` (std::runtime_error naming it on failure), writes flight.yaml and opens gps.nmea.
  /// `codec` must be lossless (ffvhuff or ffv1; std::invalid_argument otherwise).
  Recorder(const std::string& dir, const std::string& flight_yaml_text,
           capture::VideoCodec codec = capture::VideoCodec::ffvhuff);
  ~Recorder();  ///< close()
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  /// Queues a frame of stream "down" or "forward" for its writer thread (never blocks the caller;
  /// a writer more than ~10 s behind drops frames and counts them). `luma_only`: keep grey
  /// (the downward camera; the pipeline sees only luma).
  void pushFrame(const std::string& stream, const core::Frame& frame, bool luma_only);
  /// Appends one NMEA sentence (CRLF, flushed).
  void pushNmea(const std::string& sentence);
  /// Appends the daemon's result for downward frame `frame` to live/altitude.csv (flushed).
  void pushAltitude(int frame, const altitude::AltitudeSample& sample);
  /// Appends the daemon's skyline result to live/skyline.csv (made on the first one, flushed).
  void pushSkyline(const session::SkylineSample& sample);
  /// Appends one ATTITUDE of the autopilot to autopilot_attitude.csv (made on the first one,
  /// flushed): as received, with its time on the session's line (`utc_s`) and its receive time,
  /// so that replay gives the session the same samples in the same order (kAutopilotAttitudeHeader).
  void pushAutopilotAttitude(const mavlink::Attitude& attitude, double utc_s, double receive_utc_s);
  /// Writes out every queued frame and closes the files: nothing queued is lost. Idempotent.
  void close() noexcept;
  [[nodiscard]] std::uint64_t dropped(const std::string& stream) const;
  [[nodiscard]] std::string error() const;  ///< the first write error, "" if none
  [[nodiscard]] const std::string& dir() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace monoalt::runtime
