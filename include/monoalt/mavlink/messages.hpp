// MAVLink v2 framing and the few messages monoalt speaks, from the published definitions
// (mavlink.io "Serialization", common.xml): pure byte encoding and decoding, no sockets.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

namespace monoalt::mavlink {

/// Message ids and CRC_EXTRA bytes (common.xml; each CRC_EXTRA is also recomputed from the
/// message's field list in tests/unit/mavlink).
inline constexpr std::uint32_t kHeartbeatId = 0;
inline constexpr std::uint8_t kHeartbeatCrcExtra = 50;
inline constexpr std::uint32_t kAttitudeId = 30;
inline constexpr std::uint8_t kAttitudeCrcExtra = 39;
inline constexpr std::uint32_t kDistanceSensorId = 132;
inline constexpr std::uint8_t kDistanceSensorCrcExtra = 85;

inline constexpr std::uint8_t kStxV2 = 0xFD;
inline constexpr std::size_t kHeaderLength = 10;  ///< STX, len, incompat, compat, seq, sysid, compid, msgid x3
inline constexpr std::size_t kChecksumLength = 2;

// Enum values used (common.xml / minimal.xml).
inline constexpr std::uint8_t kMavTypeOnboardController = 18;   ///< MAV_TYPE_ONBOARD_CONTROLLER
inline constexpr std::uint8_t kMavAutopilotInvalid = 8;         ///< MAV_AUTOPILOT_INVALID: not a flight controller
inline constexpr std::uint8_t kMavStateStandby = 3;             ///< MAV_STATE_STANDBY
inline constexpr std::uint8_t kMavStateActive = 4;              ///< MAV_STATE_ACTIVE
inline constexpr std::uint8_t kMavlinkVersion = 3;              ///< HEARTBEAT.mavlink_version
inline constexpr std::uint8_t kMavDistanceSensorUnknown = 4;    ///< MAV_DISTANCE_SENSOR_UNKNOWN (no "camera" kind)
inline constexpr std::uint8_t kMavSensorRotationPitch270 = 25;  ///< MAV_SENSOR_ROTATION_PITCH_270: facing down
inline constexpr std::uint8_t kMavCompIdPeripheral = 158;       ///< MAV_COMP_ID_PERIPHERAL
inline constexpr std::uint8_t kCovarianceUnknown = 255;         ///< DISTANCE_SENSOR.covariance: UINT8_MAX

/// Who sends a frame, and its place in the sender's sequence (wraps at 256).
struct Sender {
  std::uint8_t system_id = 1;
  std::uint8_t component_id = kMavCompIdPeripheral;
  std::uint8_t sequence = 0;
};

/// HEARTBEAT (#0).
struct Heartbeat {
  std::uint8_t type = kMavTypeOnboardController;
  std::uint8_t autopilot = kMavAutopilotInvalid;
  std::uint8_t base_mode = 0;
  std::uint32_t custom_mode = 0;
  std::uint8_t system_status = kMavStateActive;
  std::uint8_t mavlink_version = kMavlinkVersion;
};

/// DISTANCE_SENSOR (#132), with its MAVLink 2 extension fields.
struct DistanceSensor {
  std::uint32_t time_boot_ms = 0;
  std::uint16_t min_distance_cm = 0;
  std::uint16_t max_distance_cm = 0;
  std::uint16_t current_distance_cm = 0;
  std::uint8_t type = kMavDistanceSensorUnknown;
  std::uint8_t id = 0;
  std::uint8_t orientation = kMavSensorRotationPitch270;
  std::uint8_t covariance_cm2 = kCovarianceUnknown;
  // extensions
  float horizontal_fov_rad = 0.0F;  ///< 0: not known
  float vertical_fov_rad = 0.0F;
  std::array<float, 4> quaternion{0.0F, 0.0F, 0.0F, 0.0F};  ///< w, x, y, z; 0: invalid (orientation is not CUSTOM)
  std::uint8_t signal_quality_pct = 0;                      ///< 0 unknown, 1 invalid, 100 perfect
};

/// ATTITUDE (#30): an autopilot's attitude estimate.
struct Attitude {
  std::uint32_t time_boot_ms = 0;
  float roll_rad = 0.0F, pitch_rad = 0.0F, yaw_rad = 0.0F;
  float rollspeed_rad_s = 0.0F, pitchspeed_rad_s = 0.0F, yawspeed_rad_s = 0.0F;
};

/// CRC-16/MCRF4XX (the X.25 accumulation of the MAVLink C library), continued from `crc`.
std::uint16_t crcX25(std::span<const std::uint8_t> bytes, std::uint16_t crc = 0xFFFF);

/// A MAVLink 2 frame: header, `payload` with its trailing zero bytes dropped (the first byte is
/// always kept), checksum over everything after STX plus `crc_extra`. No signing.
std::vector<std::uint8_t> frameV2(std::uint32_t message_id, std::uint8_t crc_extra,
                                  std::span<const std::uint8_t> payload, const Sender& sender);

std::vector<std::uint8_t> encode(const Heartbeat& m, const Sender& sender);
std::vector<std::uint8_t> encode(const DistanceSensor& m, const Sender& sender);
std::vector<std::uint8_t> encode(const Attitude& m, const Sender& sender);

/// One received frame, its payload padded with zeros back to the message's full length.
struct Frame {
  std::uint8_t sequence = 0;
  std::uint8_t system_id = 0;
  std::uint8_t component_id = 0;
  std::uint32_t message_id = 0;
  std::vector<std::uint8_t> payload;
};

/// Why bytes at a position were not a usable frame.
enum class DecodeError {
  none,
  too_short,
  not_v2,
  unknown_message,
  unsupported_flags,
  truncated,
  bad_checksum,
  signed_frame,
};

struct DecodeResult {
  std::optional<Frame> frame;  ///< set when the bytes start with one good frame of a known message
  DecodeError error = DecodeError::none;
  std::size_t consumed = 0;  ///< bytes to move on by: the whole frame once its checksum holds, else 1
};

/// Decodes the MAVLink 2 frame at the start of `bytes`. Only the messages above are known (their
/// CRC_EXTRA is needed to check the checksum); a signed frame (incompatibility flag 1) is
/// refused, its signature unchecked, and stepped over whole.
DecodeResult decodeFrame(std::span<const std::uint8_t> bytes);

/// Every good frame of a known message in `bytes` (a UDP datagram may carry several, as
/// ArduPilot's do), found by their STX; anything else between or around them is skipped.
struct Decoded {
  std::vector<Frame> frames;
  std::size_t bad_frames = 0;  ///< frames of a known message with a bad checksum or cut short
};
Decoded decodeAll(std::span<const std::uint8_t> bytes);

std::optional<Heartbeat> decodeHeartbeat(const Frame& f);
std::optional<DistanceSensor> decodeDistanceSensor(const Frame& f);
std::optional<Attitude> decodeAttitude(const Frame& f);

}  // namespace monoalt::mavlink
