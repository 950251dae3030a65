// MAVLink v2 frames against bytes derived independently: tests/unit/mavlink/reference_frames.py,
// a separate implementation written from the published definitions (mavlink.io serialization,
// common.xml), whose output is pasted below; and CRC_EXTRA recomputed here from the field lists.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "monoalt/mavlink/messages.hpp"

namespace monoalt::mavlink {
namespace {

using Bytes = std::vector<std::uint8_t>;

std::uint16_t crcOf(const std::string& s, std::uint16_t crc = 0xFFFF) {
  return crcX25(std::span(reinterpret_cast<const std::uint8_t*>(s.data()), s.size()), crc);
}

TEST(MavlinkCrc, IsCrc16Mcrf4xx) {
  // The catalogue check value of CRC-16/MCRF4XX (poly 0x1021 reflected, init 0xFFFF, no xorout).
  EXPECT_EQ(crcOf("123456789"), 0x6F91);
}

struct Field {
  std::string type, name;
  int size;
  int array_length;
};

// CRC_EXTRA as mavgen computes it: the name, then each base field (in wire order: by element
// size, largest first, stable) as "type name " plus its array length, folded to one byte.
std::uint8_t crcExtraOf(const std::string& message, std::vector<Field> base_fields) {
  std::stable_sort(base_fields.begin(), base_fields.end(),
                   [](const Field& a, const Field& b) { return a.size > b.size; });
  std::uint16_t crc = crcOf(message + " ");
  for (const Field& f : base_fields) {
    crc = crcOf(f.type + " ", crc);
    crc = crcOf(f.name + " ", crc);
    if (f.array_length > 0) {
      const auto n = static_cast<std::uint8_t>(f.array_length);
      crc = crcX25(std::span(&n, 1), crc);
    }
  }
  return static_cast<std::uint8_t>((crc & 0xFF) ^ (crc >> 8));
}

TEST(MavlinkCrc, CrcExtraFollowsFromTheFieldLists) {
  // Fields as common.xml / minimal.xml list them (extensions excluded: they do not enter CRC_EXTRA).
  EXPECT_EQ(crcExtraOf("HEARTBEAT", {{"uint8_t", "type", 1, 0},
                                     {"uint8_t", "autopilot", 1, 0},
                                     {"uint8_t", "base_mode", 1, 0},
                                     {"uint32_t", "custom_mode", 4, 0},
                                     {"uint8_t", "system_status", 1, 0},
                                     {"uint8_t", "mavlink_version", 1, 0}}),
            kHeartbeatCrcExtra);
  EXPECT_EQ(crcExtraOf("DISTANCE_SENSOR", {{"uint32_t", "time_boot_ms", 4, 0},
                                           {"uint16_t", "min_distance", 2, 0},
                                           {"uint16_t", "max_distance", 2, 0},
                                           {"uint16_t", "current_distance", 2, 0},
                                           {"uint8_t", "type", 1, 0},
                                           {"uint8_t", "id", 1, 0},
                                           {"uint8_t", "orientation", 1, 0},
                                           {"uint8_t", "covariance", 1, 0}}),
            kDistanceSensorCrcExtra);
  EXPECT_EQ(crcExtraOf("ATTITUDE", {{"uint32_t", "time_boot_ms", 4, 0},
                                    {"float", "roll", 4, 0},
                                    {"float", "pitch", 4, 0},
                                    {"float", "yaw", 4, 0},
                                    {"float", "rollspeed", 4, 0},
                                    {"float", "pitchspeed", 4, 0},
                                    {"float", "yawspeed", 4, 0}}),
            kAttitudeCrcExtra);
  // The published values, for the record: 50, 85, 39.
  EXPECT_EQ(kHeartbeatCrcExtra, 50);
  EXPECT_EQ(kDistanceSensorCrcExtra, 85);
  EXPECT_EQ(kAttitudeCrcExtra, 39);
}

// --- frames from reference_frames.py (python3 tests/unit/mavlink/reference_frames.py) ---

// HEARTBEAT seq 0, sys 1, comp 158: type 18 (onboard controller), autopilot 8 (invalid),
// base_mode 0, custom_mode 0, status 4 (active), version 3 (21 bytes)
const Bytes kHeartbeatFrame = {0xfd, 0x09, 0x00, 0x00, 0x00, 0x01, 0x9e, 0x00, 0x00, 0x00, 0x00,
                               0x00, 0x00, 0x00, 0x12, 0x08, 0x00, 0x04, 0x03, 0xfb, 0x1d};
// DISTANCE_SENSOR seq 7, sys 1, comp 158: t 123456 ms, min 100, max 65535, current 3012 cm, type 4
// (unknown), id 0, orientation 25 (pitch 270), covariance 255, fov 0, q 0, signal 87 % (51 bytes)
const Bytes kDistanceFrame = {0xfd, 0x27, 0x00, 0x00, 0x07, 0x01, 0x9e, 0x84, 0x00, 0x00, 0x40, 0xe2, 0x01,
                              0x00, 0x64, 0x00, 0xff, 0xff, 0xc4, 0x0b, 0x04, 0x00, 0x19, 0xff, 0x00, 0x00,
                              0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
                              0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x57, 0x08, 0x8d};
// DISTANCE_SENSOR seq 255, sys 42, comp 1: t 0, min 0, max 2000, current 1500, type 4, id 0,
// orientation 25, covariance 0, signal 0 (extensions all zero: truncated) (25 bytes)
const Bytes kTruncatedDistanceFrame = {0xfd, 0x0d, 0x00, 0x00, 0xff, 0x2a, 0x01, 0x84, 0x00, 0x00, 0x00, 0x00, 0x00,
                                       0x00, 0x00, 0x00, 0xd0, 0x07, 0xdc, 0x05, 0x04, 0x00, 0x19, 0x49, 0xbf};
// ATTITUDE seq 3, sys 1, comp 1: t 5000 ms, roll 0.1, pitch -0.05, yaw 1.5 rad, rates 0.01, -0.02,
// 0.03 rad/s (40 bytes)
const Bytes kAttitudeFrame = {0xfd, 0x1c, 0x00, 0x00, 0x03, 0x01, 0x01, 0x1e, 0x00, 0x00, 0x88, 0x13, 0x00, 0x00,
                              0xcd, 0xcc, 0xcc, 0x3d, 0xcd, 0xcc, 0x4c, 0xbd, 0x00, 0x00, 0xc0, 0x3f, 0x0a, 0xd7,
                              0x23, 0x3c, 0x0a, 0xd7, 0xa3, 0xbc, 0x8f, 0xc2, 0xf5, 0x3c, 0x45, 0xec};

DistanceSensor referenceDistance() {
  DistanceSensor d;
  d.time_boot_ms = 123456;
  d.min_distance_cm = 100;
  d.max_distance_cm = 65535;
  d.current_distance_cm = 3012;
  d.signal_quality_pct = 87;
  return d;  // type 4, id 0, orientation 25, covariance 255, fov 0, quaternion 0 by default
}

Attitude referenceAttitude() { return {5000, 0.1F, -0.05F, 1.5F, 0.01F, -0.02F, 0.03F}; }

TEST(MavlinkEncode, HeartbeatMatchesTheReferenceFrame) {
  EXPECT_EQ(encode(Heartbeat{}, Sender{1, kMavCompIdPeripheral, 0}), kHeartbeatFrame);
}

TEST(MavlinkEncode, DistanceSensorWithItsExtensionsMatchesTheReferenceFrame) {
  EXPECT_EQ(encode(referenceDistance(), Sender{1, 158, 7}), kDistanceFrame);
}

TEST(MavlinkEncode, TrailingZerosOfThePayloadAreDropped) {
  DistanceSensor d;
  d.max_distance_cm = 2000;
  d.current_distance_cm = 1500;
  d.covariance_cm2 = 0;
  d.signal_quality_pct = 0;
  const Bytes f = encode(d, Sender{42, 1, 255});
  EXPECT_EQ(f, kTruncatedDistanceFrame);
  EXPECT_EQ(f[1], 13);  // 39 bytes, the last 26 zero (covariance and every extension)
}

TEST(MavlinkEncode, AttitudeMatchesTheReferenceFrame) {
  EXPECT_EQ(encode(referenceAttitude(), Sender{1, 1, 3}), kAttitudeFrame);
}

TEST(MavlinkEncode, AnAllZeroPayloadKeepsItsFirstByte) {
  const Bytes zeros(9, 0);
  const Bytes f = frameV2(kHeartbeatId, kHeartbeatCrcExtra, zeros, Sender{});
  ASSERT_EQ(f.size(), kHeaderLength + 1 + kChecksumLength);
  EXPECT_EQ(f[1], 1);
  const DecodeResult r = decodeFrame(f);
  ASSERT_TRUE(r.frame.has_value());
  EXPECT_EQ(r.frame->payload, zeros);
}

// --- decoding ---

TEST(MavlinkDecode, ReadsTheReferenceFramesBack) {
  const DecodeResult h = decodeFrame(kHeartbeatFrame);
  ASSERT_TRUE(h.frame.has_value());
  EXPECT_EQ(h.consumed, kHeartbeatFrame.size());
  EXPECT_EQ(h.frame->system_id, 1);
  EXPECT_EQ(h.frame->component_id, 158);
  const auto hb = decodeHeartbeat(*h.frame);
  ASSERT_TRUE(hb.has_value());
  EXPECT_EQ(hb->type, 18);
  EXPECT_EQ(hb->autopilot, 8);
  EXPECT_EQ(hb->system_status, 4);
  EXPECT_EQ(hb->mavlink_version, 3);

  const DecodeResult t = decodeFrame(kTruncatedDistanceFrame);
  ASSERT_TRUE(t.frame.has_value());
  EXPECT_EQ(t.frame->sequence, 255);
  EXPECT_EQ(t.frame->system_id, 42);
  const auto d = decodeDistanceSensor(*t.frame);
  ASSERT_TRUE(d.has_value());
  EXPECT_EQ(d->max_distance_cm, 2000);
  EXPECT_EQ(d->current_distance_cm, 1500);
  EXPECT_EQ(d->orientation, 25);
  EXPECT_EQ(d->covariance_cm2, 0);
  EXPECT_EQ(d->signal_quality_pct, 0);

  const auto a = decodeAttitude(*decodeFrame(kAttitudeFrame).frame);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->time_boot_ms, 5000U);
  EXPECT_FLOAT_EQ(a->roll_rad, 0.1F);
  EXPECT_FLOAT_EQ(a->pitch_rad, -0.05F);
  EXPECT_FLOAT_EQ(a->yaw_rad, 1.5F);
  EXPECT_FLOAT_EQ(a->yawspeed_rad_s, 0.03F);
}

TEST(MavlinkDecode, FindsEveryFrameOfADatagramAndSkipsTheRest) {
  // Noise, a false STX, three frames back to back, a frame of a message we do not know, a
  // damaged copy, and a frame cut short by the end of the datagram.
  Bytes unknown = frameV2(33, 104, Bytes{1, 2, 3, 4}, Sender{});  // GLOBAL_POSITION_INT-sized id
  Bytes damaged = kDistanceFrame;
  damaged[20] ^= 0x01;
  Bytes dgram = {0x00, 0x55, 0xfd, 0x03};
  for (const Bytes* b :
       std::initializer_list<const Bytes*>{&kHeartbeatFrame, &kDistanceFrame, &kAttitudeFrame, &unknown, &damaged}) {
    dgram.insert(dgram.end(), b->begin(), b->end());
  }
  dgram.insert(dgram.end(), kHeartbeatFrame.begin(), kHeartbeatFrame.end() - 3);
  const Decoded d = decodeAll(dgram);
  ASSERT_EQ(d.frames.size(), 3U);
  EXPECT_EQ(d.frames[0].message_id, kHeartbeatId);
  EXPECT_EQ(d.frames[1].message_id, kDistanceSensorId);
  EXPECT_EQ(d.frames[2].message_id, kAttitudeId);
  EXPECT_EQ(decodeDistanceSensor(d.frames[1])->current_distance_cm, 3012);
  EXPECT_EQ(decodeDistanceSensor(d.frames[1])->signal_quality_pct, 87);
  EXPECT_EQ(d.bad_frames, 2U);  // the damaged copy, the cut one
}

TEST(MavlinkDecode, EveryFlippedBitIsCaught) {
  for (std::size_t i = 1; i < kDistanceFrame.size(); ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      Bytes f = kDistanceFrame;
      f[i] ^= static_cast<std::uint8_t>(1U << bit);
      const DecodeResult r = decodeFrame(f);
      ASSERT_FALSE(r.frame.has_value()) << "byte " << i << " bit " << bit;
    }
  }
}

TEST(MavlinkDecode, SignedFramesAreSkippedWhole) {
  Bytes f = kHeartbeatFrame;
  f[2] = 0x01;  // incompat flag: signed, 13 signature bytes follow the checksum (which covers the flag)
  std::uint16_t crc = crcX25(std::span(f).subspan(1, kHeaderLength - 1 + f[1]));
  crc = crcX25(std::span(&kHeartbeatCrcExtra, 1), crc);
  f[f.size() - 2] = static_cast<std::uint8_t>(crc & 0xFF);
  f[f.size() - 1] = static_cast<std::uint8_t>(crc >> 8);
  f.insert(f.end(), 13, 0xAA);
  f.insert(f.end(), kAttitudeFrame.begin(), kAttitudeFrame.end());
  const DecodeResult r = decodeFrame(f);
  EXPECT_FALSE(r.frame.has_value());
  EXPECT_EQ(r.error, DecodeError::signed_frame);
  EXPECT_EQ(r.consumed, kHeartbeatFrame.size() + 13);
  const Decoded d = decodeAll(f);
  ASSERT_EQ(d.frames.size(), 1U);
  EXPECT_EQ(d.frames[0].message_id, kAttitudeId);
}

}  // namespace
}  // namespace monoalt::mavlink
