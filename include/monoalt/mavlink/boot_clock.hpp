// An autopilot's clock on the receiver's time line: ATTITUDE and its kin carry time_boot_ms, the
// autopilot's own milliseconds since boot, and the receiver knows only when each one arrived.
// Pure: the caller gives the receive times (no clock, no socket).
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>

namespace monoalt::mavlink {

struct BootClockParams {
  /// The offset is the minimum of (receive time - boot time) over the messages of this long: a
  /// message is never early, so the least delayed one is the nearest to the truth, and network
  /// jitter only ever delays. Short enough that the two clocks' drift (tens of ppm) stays far
  /// under a millisecond over it.
  double window_s = 10.0;
  /// time_boot_ms going back by more than this is a reboot of the autopilot: the mapping starts
  /// afresh. A smaller step back is a datagram reordered or repeated, and is dropped.
  double reboot_step_s = 1.0;
};

class BootClock {
 public:
  explicit BootClock(BootClockParams params = {}) : params_(params) {}

  /// The time, on the receiver's line, at which a message stamped `time_boot_ms` that arrived at
  /// `receive_s` was measured; nullopt for one not after the last one (reordered or repeated).
  std::optional<double> map(std::uint32_t time_boot_ms, double receive_s);

  /// receive - boot of the least delayed recent message; nullopt before the first.
  [[nodiscard]] std::optional<double> offset_s() const;
  [[nodiscard]] std::size_t reboots() const { return reboots_; }

 private:
  struct Entry {
    double receive_s, offset_s;
  };
  BootClockParams params_;
  /// The window's candidates for the minimum: receive times increasing, offsets increasing (a
  /// later message with a smaller offset makes every earlier one irrelevant).
  std::deque<Entry> window_;
  std::optional<double> last_boot_s_;
  std::size_t reboots_ = 0;
};

}  // namespace monoalt::mavlink
