// Fuzz target: MAVLink datagrams as the link thread receives them (mavlink::decodeAll, then the
// message decoders). Never throws; every frame it returns is one our encoder writes the same way.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "monoalt/mavlink/messages.hpp"

namespace ml = monoalt::mavlink;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> bytes(data, size);
  const ml::Decoded d = ml::decodeAll(bytes);
  // Each frame takes at least a header and a checksum: a zero-length payload is a frame too (an
  // all-zero message, as the decoder pads what a sender truncated), though our encoder keeps one byte.
  if (d.frames.size() * (ml::kHeaderLength + ml::kChecksumLength) > size) std::abort();
  for (const ml::Frame& f : d.frames) {
    (void)ml::decodeHeartbeat(f);
    (void)ml::decodeDistanceSensor(f);
    (void)ml::decodeAttitude(f);
    std::uint8_t crc_extra = 0;
    switch (f.message_id) {
      case ml::kHeartbeatId:
        crc_extra = ml::kHeartbeatCrcExtra;
        break;
      case ml::kAttitudeId:
        crc_extra = ml::kAttitudeCrcExtra;
        break;
      case ml::kDistanceSensorId:
        crc_extra = ml::kDistanceSensorCrcExtra;
        break;
      default:
        std::abort();  // only known messages come out
    }
    // Framed again, it decodes to the same frame.
    const auto again = ml::frameV2(f.message_id, crc_extra, f.payload, {f.system_id, f.component_id, f.sequence});
    const ml::DecodeResult r = ml::decodeFrame(again);
    if (!r.frame || r.consumed != again.size() || r.frame->payload != f.payload) std::abort();
  }
  return 0;
}
