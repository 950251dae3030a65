// MAVLink v2 frames of HEARTBEAT, DISTANCE_SENSOR and ATTITUDE, written from the published
// definitions: fields little-endian, base fields ordered by element size (largest first, XML order
// among equals), extension fields after them in XML order, trailing zero bytes of the payload
// dropped; CRC-16/MCRF4XX over the frame after STX, then the message's CRC_EXTRA.
#include "monoalt/mavlink/messages.hpp"

#include <bit>
#include <cstring>

namespace monoalt::mavlink {
namespace {

constexpr std::uint8_t kIncompatSigned = 0x01;  // MAVLINK_IFLAG_SIGNED
constexpr std::size_t kSignatureLength = 13;

// Full (untruncated) payload lengths.
constexpr std::size_t kHeartbeatLength = 9;
constexpr std::size_t kDistanceSensorLength = 39;  // 14 base + 25 extension bytes
constexpr std::size_t kAttitudeLength = 28;

/// Little-endian writer over a payload buffer.
class Writer {
 public:
  void u8(std::uint8_t v) { out_.push_back(v); }
  void u16(std::uint16_t v) {
    u8(static_cast<std::uint8_t>(v & 0xFF));
    u8(static_cast<std::uint8_t>(v >> 8));
  }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) u8(static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF));
  }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
  [[nodiscard]] const std::vector<std::uint8_t>& bytes() const { return out_; }

 private:
  std::vector<std::uint8_t> out_;
};

/// Little-endian reader over a full-length payload.
class Reader {
 public:
  explicit Reader(const std::vector<std::uint8_t>& p) : p_(p) {}
  std::uint8_t u8() { return p_[at_++]; }
  std::uint16_t u16() {
    const std::uint16_t lo = u8();
    return static_cast<std::uint16_t>(lo | (u8() << 8));
  }
  std::uint32_t u32() {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(u8()) << (8 * i);
    return v;
  }
  float f32() { return std::bit_cast<float>(u32()); }

 private:
  const std::vector<std::uint8_t>& p_;
  std::size_t at_ = 0;
};

struct Known {
  std::uint8_t crc_extra;
  std::size_t length;
};

std::optional<Known> known(std::uint32_t message_id) {
  switch (message_id) {
    case kHeartbeatId:
      return Known{kHeartbeatCrcExtra, kHeartbeatLength};
    case kAttitudeId:
      return Known{kAttitudeCrcExtra, kAttitudeLength};
    case kDistanceSensorId:
      return Known{kDistanceSensorCrcExtra, kDistanceSensorLength};
    default:
      return std::nullopt;
  }
}

}  // namespace

std::uint16_t crcX25(std::span<const std::uint8_t> bytes, std::uint16_t crc) {
  for (const std::uint8_t b : bytes) {
    auto tmp = static_cast<std::uint8_t>(b ^ (crc & 0xFF));
    tmp = static_cast<std::uint8_t>(tmp ^ (tmp << 4));
    crc = static_cast<std::uint16_t>((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4));
  }
  return crc;
}

std::vector<std::uint8_t> frameV2(std::uint32_t message_id, std::uint8_t crc_extra,
                                  std::span<const std::uint8_t> payload, const Sender& sender) {
  std::size_t length = payload.size();
  while (length > 1 && payload[length - 1] == 0) --length;  // v2 truncation; one byte stays
  std::vector<std::uint8_t> f;
  f.reserve(kHeaderLength + length + kChecksumLength);
  f.push_back(kStxV2);
  f.push_back(static_cast<std::uint8_t>(length));
  f.push_back(0);  // incompat_flags: not signed
  f.push_back(0);  // compat_flags
  f.push_back(sender.sequence);
  f.push_back(sender.system_id);
  f.push_back(sender.component_id);
  for (int i = 0; i < 3; ++i) f.push_back(static_cast<std::uint8_t>((message_id >> (8 * i)) & 0xFF));
  f.insert(f.end(), payload.begin(), payload.begin() + static_cast<std::ptrdiff_t>(length));
  std::uint16_t crc = crcX25(std::span(f).subspan(1));
  crc = crcX25(std::span(&crc_extra, 1), crc);
  f.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  f.push_back(static_cast<std::uint8_t>(crc >> 8));
  return f;
}

std::vector<std::uint8_t> encode(const Heartbeat& m, const Sender& sender) {
  Writer w;
  w.u32(m.custom_mode);
  w.u8(m.type);
  w.u8(m.autopilot);
  w.u8(m.base_mode);
  w.u8(m.system_status);
  w.u8(m.mavlink_version);
  return frameV2(kHeartbeatId, kHeartbeatCrcExtra, w.bytes(), sender);
}

std::vector<std::uint8_t> encode(const DistanceSensor& m, const Sender& sender) {
  Writer w;
  w.u32(m.time_boot_ms);
  w.u16(m.min_distance_cm);
  w.u16(m.max_distance_cm);
  w.u16(m.current_distance_cm);
  w.u8(m.type);
  w.u8(m.id);
  w.u8(m.orientation);
  w.u8(m.covariance_cm2);
  w.f32(m.horizontal_fov_rad);  // extensions, in XML order
  w.f32(m.vertical_fov_rad);
  for (const float q : m.quaternion) w.f32(q);
  w.u8(m.signal_quality_pct);
  return frameV2(kDistanceSensorId, kDistanceSensorCrcExtra, w.bytes(), sender);
}

std::vector<std::uint8_t> encode(const Attitude& m, const Sender& sender) {
  Writer w;
  w.u32(m.time_boot_ms);
  w.f32(m.roll_rad);
  w.f32(m.pitch_rad);
  w.f32(m.yaw_rad);
  w.f32(m.rollspeed_rad_s);
  w.f32(m.pitchspeed_rad_s);
  w.f32(m.yawspeed_rad_s);
  return frameV2(kAttitudeId, kAttitudeCrcExtra, w.bytes(), sender);
}

DecodeResult decodeFrame(std::span<const std::uint8_t> bytes) {
  DecodeResult r;
  r.consumed = 1;
  if (bytes.empty() || bytes[0] != kStxV2) {
    r.error = bytes.empty() ? DecodeError::too_short : DecodeError::not_v2;
    return r;
  }
  if (bytes.size() < kHeaderLength + kChecksumLength) {
    r.error = DecodeError::too_short;
    return r;
  }
  const std::size_t length = bytes[1];
  const bool is_signed = (bytes[2] & kIncompatSigned) != 0;
  const std::size_t total = kHeaderLength + length + kChecksumLength + (is_signed ? kSignatureLength : 0);
  const std::uint32_t id =
      bytes[7] | (static_cast<std::uint32_t>(bytes[8]) << 8) | (static_cast<std::uint32_t>(bytes[9]) << 16);
  const std::optional<Known> k = known(id);
  if (!k || (bytes[2] & ~kIncompatSigned) != 0) {
    // An unknown message's checksum cannot be checked without its CRC_EXTRA, so its length cannot
    // be trusted either (a false STX inside other bytes); an unknown incompatibility flag must not
    // be read at all (the spec's rule): resynchronise byte by byte.
    r.error = k ? DecodeError::unsupported_flags : DecodeError::unknown_message;
    return r;
  }
  if (bytes.size() < total) {
    r.error = DecodeError::truncated;
    return r;
  }
  std::uint16_t crc = crcX25(bytes.subspan(1, kHeaderLength - 1 + length));
  crc = crcX25(std::span(&k->crc_extra, 1), crc);
  const std::uint16_t got =
      static_cast<std::uint16_t>(bytes[kHeaderLength + length] | (bytes[kHeaderLength + length + 1] << 8));
  if (crc != got) {
    r.error = DecodeError::bad_checksum;
    return r;  // a false STX, or a damaged frame: resynchronise byte by byte
  }
  r.consumed = total;
  if (is_signed) {
    // A good frame, but its signature is not checked here: refused, stepped over whole.
    r.error = DecodeError::signed_frame;
    return r;
  }
  Frame f;
  f.sequence = bytes[4];
  f.system_id = bytes[5];
  f.component_id = bytes[6];
  f.message_id = id;
  f.payload.assign(bytes.begin() + kHeaderLength, bytes.begin() + static_cast<std::ptrdiff_t>(kHeaderLength + length));
  // Zeros the sender truncated come back; fields of a newer definition than ours are dropped.
  f.payload.resize(k->length, 0);
  r.frame = std::move(f);
  return r;
}

Decoded decodeAll(std::span<const std::uint8_t> bytes) {
  Decoded out;
  std::size_t at = 0;
  while (at < bytes.size()) {
    if (bytes[at] != kStxV2) {
      ++at;
      continue;
    }
    DecodeResult r = decodeFrame(bytes.subspan(at));
    if (r.frame) {
      out.frames.push_back(std::move(*r.frame));
    } else if (r.error == DecodeError::bad_checksum || r.error == DecodeError::truncated) {
      ++out.bad_frames;
    }
    at += r.consumed;
  }
  return out;
}

std::optional<Heartbeat> decodeHeartbeat(const Frame& f) {
  if (f.message_id != kHeartbeatId || f.payload.size() != kHeartbeatLength) return std::nullopt;
  Reader r(f.payload);
  Heartbeat m;
  m.custom_mode = r.u32();
  m.type = r.u8();
  m.autopilot = r.u8();
  m.base_mode = r.u8();
  m.system_status = r.u8();
  m.mavlink_version = r.u8();
  return m;
}

std::optional<DistanceSensor> decodeDistanceSensor(const Frame& f) {
  if (f.message_id != kDistanceSensorId || f.payload.size() != kDistanceSensorLength) return std::nullopt;
  Reader r(f.payload);
  DistanceSensor m;
  m.time_boot_ms = r.u32();
  m.min_distance_cm = r.u16();
  m.max_distance_cm = r.u16();
  m.current_distance_cm = r.u16();
  m.type = r.u8();
  m.id = r.u8();
  m.orientation = r.u8();
  m.covariance_cm2 = r.u8();
  m.horizontal_fov_rad = r.f32();
  m.vertical_fov_rad = r.f32();
  for (float& q : m.quaternion) q = r.f32();
  m.signal_quality_pct = r.u8();
  return m;
}

std::optional<Attitude> decodeAttitude(const Frame& f) {
  if (f.message_id != kAttitudeId || f.payload.size() != kAttitudeLength) return std::nullopt;
  Reader r(f.payload);
  Attitude m;
  m.time_boot_ms = r.u32();
  m.roll_rad = r.f32();
  m.pitch_rad = r.f32();
  m.yaw_rad = r.f32();
  m.rollspeed_rad_s = r.f32();
  m.pitchspeed_rad_s = r.f32();
  m.yawspeed_rad_s = r.f32();
  return m;
}

}  // namespace monoalt::mavlink
