// Settings of every module, loaded from YAML with the precedence of SPEC section 8:
// built-in defaults < flight.yaml < --config FILE < --set KEY=VALUE. Every key is validated.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "monoalt/altitude/calibration_table.hpp"
#include "monoalt/capture/media_writer.hpp"
#include "monoalt/capture/open_frame_source.hpp"
#include "monoalt/dac/open_analog_sink.hpp"
#include "monoalt/gps/nmea.hpp"
#include "monoalt/gpsd/gps_source.hpp"
#include "monoalt/runtime/mavlink_link.hpp"
#include "monoalt/session/settings.hpp"

namespace monoalt::runtime {

/// A configuration problem; what() is one line naming the file and key.
class ConfigError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

using session::AttitudeSettings;
using session::CameraSettings;
using session::SkylineGate;

/// Every setting: the session's, and the live daemon's devices.
struct Settings : session::SessionSettings {
  // Live-only keys (validated and kept for the daemon).
  gpsd::GpsSourceKind gps_source = gpsd::GpsSourceKind::gpsd;
  std::string gps_host = "localhost";
  int gps_port = 2947;
  std::string gps_nmea_log;  ///< gps.source: nmea_log: the log played on the session clock
  gps::PlausibilityParams gps_plausibility;  ///< NMEA epochs beyond these are rejected (replay and live log)
  // --- live daemon (issue 4): capture.*, dac.*, control.socket, control.mode_input_channel, log.file ---
  struct StreamCapture {
    capture::SourceKind source = capture::SourceKind::v4l2;
    std::string device;            ///< v4l2: /dev/videoN
    int input = 0;                 ///< v4l2: VIDIOC_S_INPUT index
    capture::PixelFormat pixel_format = capture::PixelFormat::yuyv;  ///< v4l2
    std::string video;             ///< file: video path
    std::string frames_csv;        ///< file: frames CSV path
  };
  struct LiveSettings {
    StreamCapture down{capture::SourceKind::v4l2, "/dev/video0", 0, capture::PixelFormat::yuyv, "", ""};
    StreamCapture forward{capture::SourceKind::v4l2, "/dev/video1", 0, capture::PixelFormat::yuyv, "", ""};
    dac::DacKind dac_kind = dac::DacKind::comedi;
    std::string dac_device = "/dev/comedi0";
    int pitch_channel = 0;
    int roll_channel = 1;
    std::string dac_csv_path;
    std::string socket = "$XDG_RUNTIME_DIR/monoalt.sock";
    int mode_input_channel = -1;       ///< comedi digital input line for AUTO (-1: none)
    std::string log_file;              ///< rotating log file ("" = console only)
    capture::VideoCodec record_codec = capture::VideoCodec::ffvhuff;  ///< ffvhuff | ffv1: --record's lossless codec
    double stall_alarm_s = 1.0;  ///< an open capture source silent this long raises its camera alarm (0: never)
  };
  LiveSettings live;
  // --- end live daemon ---
  /// MAVLink output of the daemon (issue 16): mavlink.*
  struct MavlinkSettings {
    std::string endpoint;    ///< "" = off; udp:HOST:PORT (checked when loaded)
    int system_id = 1;       ///< the aircraft's: the rangefinder is one of its components
    int component_id = 158;  ///< MAV_COMP_ID_PERIPHERAL
  };
  MavlinkSettings mavlink;
};

/// Builds Settings from layers. Each layer is YAML text with a source name for messages.
class SettingsLoader {
public:
  /// Adds a YAML document (file contents). Throws ConfigError on a YAML syntax error.
  void addYaml(const std::string& text, const std::string& source);
  /// Reads and adds a file. Throws ConfigError if it cannot be read.
  void addFile(const std::string& path);
  /// Adds one "key.path=value" override (value parsed as YAML). Throws ConfigError if malformed.
  void addOverride(const std::string& assignment);

  /// Validates every key and returns the settings. Unknown keys in files become warnings; an
  /// unknown key of an override (--set) throws ConfigError naming it.
  [[nodiscard]] Settings load() const;
  [[nodiscard]] const std::vector<std::string>& warnings() const { return warnings_; }

  struct Entry {
    std::string key;     ///< dotted path, e.g. "down.focal_length_px"
    std::string value;   ///< YAML of the value
    std::string source;  ///< file name or "--set"
  };

private:
  std::vector<Entry> entries_;  // later entries win
  mutable std::vector<std::string> warnings_;
};

/// The calibration table of `down.calibration_table` (empty: none). Throws ConfigError (cannot
/// read) or the table's own one-line error naming the file and line.
altitude::CalibrationTable loadCalibrationTable(const Settings& settings);

/// The camera stream `capture.down.*` (or forward) opens, at the size of `down.*` (or forward).
capture::CaptureConfig captureConfig(const Settings::StreamCapture& stream, const CameraSettings& camera);

/// The D/A `dac.*` opens, with the mode switch line of `control.mode_input_channel`.
dac::DacConfig dacConfig(const Settings& settings);

/// The GPS `gps.source` opens (gpsd at gps.host:gps.port, or the log gps.nmea_log).
gpsd::GpsConfig gpsConfig(const Settings& settings);

/// The MAVLink link `mavlink.*` opens, with the distance range of down.min/max_altitude_m;
/// nullopt when mavlink.endpoint is empty (off).
std::optional<MavlinkConfig> mavlinkConfig(const Settings& settings);

/// Every known key with its default and documentation, for `monoalt config --list` and docs.
std::vector<std::string> knownKeys();

}  // namespace monoalt::runtime
